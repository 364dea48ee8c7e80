"""Host-side shape and dtype checks of the kernel launchers (metadata only, no device reads)."""

from __future__ import annotations


def check_shape(name: str, arr, shape: tuple) -> None:
    """Raise ValueError unless arr.shape matches shape (None entries match anything)."""
    got = tuple(arr.shape)
    if len(got) != len(shape) or any(s is not None and g != s for g, s in zip(got, shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {got}")


def check_dtype(name: str, arr, dtype) -> None:
    if arr.dtype != dtype:
        raise TypeError(f"{name}: expected dtype {dtype.__name__}, got {getattr(arr.dtype, '__name__', arr.dtype)}")
