"""Small host-side helpers shared by the kernel wrappers (no Warp kernels here)."""

from __future__ import annotations

# Salts keep the random streams of different kernels apart when callers reuse one seed:
# wp.rand_init(seed, tid) with the same (seed, tid) in two kernels would give the same numbers.
SALT_LABELS = 1
SALT_STATE_NOISE = 2
SALT_SHARED_OFFSET = 3
SALT_RESET_NOISE = 4


def stream_seed(seed: int, salt: int) -> int:
    """Mix a user seed (any Python int) and a per-kernel salt into a non-negative int32 (splitmix64)."""
    z = (int(seed) * 0x9E3779B97F4A7C15 + (salt + 1) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return int(z & 0x7FFFFFFF)


def check_shape(name: str, arr, shape: tuple) -> None:
    """Raise ValueError unless arr.shape matches shape (None entries match anything)."""
    got = tuple(arr.shape)
    if len(got) != len(shape) or any(s is not None and g != s for g, s in zip(got, shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {got}")


def check_dtype(name: str, arr, dtype) -> None:
    if arr.dtype != dtype:
        raise TypeError(f"{name}: expected dtype {dtype.__name__}, got {getattr(arr.dtype, '__name__', arr.dtype)}")
