"""One schema for every command's keys: dataclass fields carrying their range, choices and help.

A command's keys are the fields of a dataclass declared with `key(default, help, lo=, hi=,
choices=)` (CleanRL's `Args` style). The same declaration gives the one validator (`check`), the
word parser (`parse_words`, Hydra's override grammar: ``key=value``, lists ``[a,b]``, ``null``,
``a,b,c`` sweeps), the ``-h`` listing (`usage`) and the docs' key tables (`key_table`,
``python -m tame_warp.cli docs``). Bad input raises `ConfigError` with one line
``<key>: <what is allowed>``; the commands print it as ``error: ...`` and exit 2.

Stdlib and Hydra's parser only, so `scenarios` (which validates its YAML leaves with `coerce`) can
sit above it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser

MISSING = dataclasses.MISSING  # a key without a default: the command must be given it


class ConfigError(ValueError):
    """A bad config value or key; the message is one line naming the key and the allowed range."""


@dataclass(frozen=True)
class Spec:
    """One command key: its annotation, default, allowed values and help (from a `key` field)."""

    name: str
    type: str
    default: Any
    help: str
    lo: float | None = None
    hi: float | None = None
    # the allowed values, or a function returning them (a registry, read when a value is checked
    # or -h is printed, so what registers later is allowed too)
    choices: tuple | Callable[[], Sequence] | None = None
    # a list key's allowed items (a tuple or such a function): the value is a non-empty list of
    # them, a single item a list of one, repeats dropped
    items: tuple | Callable[[], Sequence] | None = None
    # "number": a number given for a text key is its text (Hydra reads out=123 as an int);
    # "any": every value is taken as text (a path or a name: body=true is the file True);
    # "exact": only a string is text (YAML values, where 123 means a number)
    text: str = "number"
    shown: str | None = None  # the default as the docs and -h write it, where repr would mislead
    convert: Callable[[str, Any], Any] | None = None  # replaces the annotation check (lists, mappings)
    refine: Callable[[str, Any], None] | None = None  # an extra rule after the range check (a device pattern)
    refusal: str | None = None  # when set, every refusal of this key is ``<key>: <refusal>``

    @property
    def allowed(self) -> tuple | None:
        """The allowed values now (`choices` read through its function)."""
        return _resolved(self.choices)

    @property
    def allowed_items(self) -> tuple | None:
        return _resolved(self.items)


def _resolved(values: tuple | Callable[[], Sequence] | None) -> tuple | None:
    if values is None:
        return None
    return tuple(values()) if callable(values) else tuple(values)


def str_list(where: str, value: Any, allowed: Sequence[str]) -> list[str]:
    """A list key's value -> its items in order, repeats dropped; each must be in `allowed`."""
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where}: a non-empty list of {', '.join(allowed)}")
    out: list[str] = []
    for v in value:
        if not isinstance(v, str) or v not in allowed:
            raise ConfigError(f"{where}: {v!r} is not one of {', '.join(allowed)}")
        if v not in out:
            out.append(v)
    return out


def key(
    default: Any = dataclasses.MISSING,
    help: str = "",
    *,
    lo: float | None = None,
    hi: float | None = None,
    choices: Sequence | Callable[[], Sequence] | None = None,
    items: Sequence | Callable[[], Sequence] | None = None,
    text: str = "number",
    shown: str | None = None,
    convert: Callable[[str, Any], Any] | None = None,
    refine: Callable[[str, Any], None] | None = None,
    refusal: str | None = None,
) -> Any:
    """A dataclass field that is a command key (the metadata `Spec` is built from)."""
    meta = {
        "help": help,
        "lo": lo,
        "hi": hi,
        "choices": choices if choices is None or callable(choices) else tuple(choices),
        "items": items if items is None or callable(items) else tuple(items),
        "text": text,
        "shown": shown,
        "convert": convert,
        "refine": refine,
        "refusal": refusal,
    }
    return dataclasses.field(default=default, metadata={"key": meta})


def specs(cls: type) -> dict[str, Spec]:
    """The keys of a config dataclass, in declaration order (fields declared without `key` are
    not command keys)."""
    out = {}
    for f in dataclasses.fields(cls):
        meta = f.metadata.get("key")
        if meta is None:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = dataclasses.MISSING
        out[f.name] = Spec(
            f.name, f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type)), default, **meta
        )
    return out


def coerce(key: str, typ: str, value: Any) -> Any:
    """Check a leaf value against its annotation (annotations are strings under `from __future__`)."""
    optional = typ.endswith("| None")
    base = typ.replace("| None", "").strip()
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{key}: must be set ({base})")
    if base.startswith("tuple["):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        inner = base[len("tuple[") : -1]
        parts = [p.strip() for p in inner.split(",")]
        if parts[-1] == "...":
            return tuple(coerce(key, parts[0], v) for v in value)
        if len(value) != len(parts):
            raise ConfigError(f"{key}: expected {len(parts)} values, got {len(value)}")
        return tuple(coerce(key, p, v) for p, v in zip(parts, value))
    if base == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if base == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
        return float(value)
    if base == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unhandled annotation {typ} for {key}")


def _shown(choice: Any) -> str:
    return "null" if choice is None else str(choice)


def check(spec: Spec, value: Any, where: str | None = None) -> Any:
    """The one validator: `value` for `spec` converted and checked, or ConfigError naming
    `where` (default: the key)."""
    name = where or spec.name
    try:
        return _check(spec, value, name)
    except ConfigError:
        if spec.refusal is None:
            raise
        raise ConfigError(f"{name}: {spec.refusal}") from None


def _check(spec: Spec, value: Any, name: str) -> Any:
    if spec.convert is not None:
        value = spec.convert(name, value)
    elif spec.items is not None:
        return None if value is None and spec.default is None else str_list(name, value, spec.allowed_items or ())
    else:
        if (
            spec.type.replace("| None", "").strip() == "str"
            and value is not None
            and not isinstance(value, str)
            and spec.text != "exact"
        ):
            if spec.text == "any" or (isinstance(value, (int, float)) and not isinstance(value, bool)):
                value = str(value)
        value = coerce(name, spec.type, value)
    if spec.refine is not None:
        spec.refine(name, value)
    if value is None:
        return None
    if (spec.lo is not None and value < spec.lo) or (spec.hi is not None and value > spec.hi):
        raise ConfigError(f"{name}: {value} is out of range [{spec.lo}, {spec.hi}]")
    allowed = spec.allowed
    if allowed is not None and value not in allowed:
        raise ConfigError(f"{name}: {value!r} is not one of {', '.join(map(_shown, allowed))}")
    return value


# ---- words -----------------------------------------------------------------------------------
class Sweep(list):
    """The values of a ``key=a,b,c`` sweep (a plain list value stays a list)."""


def parse_overrides(words: Sequence[str]) -> list[tuple[str, Any]]:
    """Hydra-grammar words -> [(key, value or Sweep of values)]; errors name the word."""
    parser = OverridesParser.create()
    out: list[tuple[str, Any]] = []
    for w in words:
        if "=" not in w:
            raise ConfigError(f"{w}: expected key=value")
        try:
            (ov,) = parser.parse_overrides([w])
        except Exception as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"{w.split('=', 1)[0]}: cannot parse {w!r} ({msg})") from None
        key_ = ov.key_or_group
        if ov.is_sweep_override():
            vals = [parser.parse_overrides([f"{key_}={s}"])[0].value() for s in ov.sweep_string_iterator()]
            out.append((key_, Sweep(vals)))
        else:
            out.append((key_, ov.value()))
    return out


def expand_sweeps(pairs: list[tuple[str, Any]], multirun: bool) -> list[list[tuple[str, Any]]]:
    """Cartesian product over sweep keys (only with -m; a sweep without -m is an error)."""
    keys = [k for k, _ in pairs]
    for k in keys:
        if keys.count(k) > 1:
            raise ConfigError(f"{k}: given twice; give each key once")
    sweep_keys = [k for k, v in pairs if isinstance(v, Sweep)]
    if sweep_keys and not multirun:
        raise ConfigError(f"{sweep_keys[0]}: several values given; add -m to sweep over them")
    fixed = [(k, v) for k, v in pairs if k not in sweep_keys]
    sweeps = [[(k, x) for x in v] for k, v in pairs if k in sweep_keys]
    return [fixed + list(combo) for combo in itertools.product(*sweeps)] if sweeps else [fixed]


def to_word(value: Any) -> str:
    """A value written back in Hydra's grammar (a scenario override string of config.json)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(to_word(v) for v in value) + "]"
    return str(value)


SINGLE = "several values given; this command takes one"


def pairs_from_words(words: Sequence[str], positional: str | None = None) -> list[tuple[str, Any]]:
    """Words -> (key, value) pairs; `positional` names the key one bare word (no ``=``) sets,
    e.g. ``report <run dir>``."""
    words = list(words)
    bare = [w for w in words if "=" not in w]
    if bare and positional is None:
        raise ConfigError(f"{bare[0]}: expected key=value")
    if len(bare) > 1:
        raise ConfigError(f"{positional}: one value expected, got {len(bare)} ({', '.join(bare)})")
    pairs = parse_overrides([w for w in words if "=" in w])
    if bare:
        assert positional is not None  # a bare word without a positional key was refused above
        if any(k == positional for k, _ in pairs):
            raise ConfigError(f"{positional}: given twice ({bare[0]} and {positional}=...)")
        pairs.append((positional, bare[0]))
    return pairs


def from_pairs(
    cls: type,
    pairs: Sequence[tuple[str, Any]] | dict[str, Any],
    single: str = SINGLE,
    nested: Mapping[str, type] | None = None,
):
    """(key, value) pairs (or a dict: the study's) -> a `cls` with every key checked and the rest
    at their defaults. `nested` maps a field of `cls` to a config class whose keys the command
    takes as its own (the evaluation's PPO keys: `lr=`, not `ppo.lr=`)."""
    nested = nested or {}
    owners: dict[str, str | None] = {name: None for name in specs(cls)}
    for field_name, sub in nested.items():
        owners.update({name: field_name for name in specs(sub)})
    all_specs = keys_of(cls, nested)
    items = list(pairs.items()) if isinstance(pairs, dict) else list(pairs)
    values: dict[str | None, dict[str, Any]] = {None: {}, **{f: {} for f in nested}}
    for key_, value in items:
        if key_ not in owners:
            raise ConfigError(f"{key_}: unknown key; allowed: {', '.join(owners)}")
        if isinstance(value, Sweep):
            raise ConfigError(f"{key_}: {single}")
        values[owners[key_]][key_] = check(all_specs[key_], value)
    return cls(**values[None], **{f: sub(**values[f]) for f, sub in nested.items()})


def keys_of(cls: type, nested: Mapping[str, type] | None = None) -> dict[str, Spec]:
    """Every command key of `cls` and its `nested` config classes."""
    out = dict(specs(cls))
    for sub in (nested or {}).values():
        out.update(specs(sub))
    return out


def parse_words(
    cls: type,
    words: Sequence[str],
    positional: str | None = None,
    single: str = SINGLE,
    nested: dict[str, type] | None = None,
):
    """Command words -> a `cls` instance (see `pairs_from_words`, `from_pairs`)."""
    return from_pairs(cls, pairs_from_words(words, positional), single, nested)


# ---- -h and the docs -------------------------------------------------------------------------
def shown_default(spec: Spec) -> str:
    if spec.shown is not None:
        return spec.shown
    d = spec.default
    if d is dataclasses.MISSING:
        return "required"
    if d is None:
        return "null"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, (list, tuple, dict)) and not d:
        return "[]" if not isinstance(d, dict) else "{}"
    return str(d)


def usage(doc: str, keys: dict[str, Spec], extra: str = "") -> str:
    """-h: the command's docstring, then one line per key (default, choices, help)."""
    lines = [doc.strip(), "", "keys:"]
    for k, s in keys.items():
        values = s.allowed or s.allowed_items
        allowed = f" ({', '.join(map(_shown, values))})" if values else ""
        lines.append(f"  {k}={shown_default(s)}{allowed}  {s.help}".replace("`", ""))
    if extra:
        lines.append(extra)
    return "\n".join(lines)


def key_table(keys: dict[str, Spec]) -> str:
    """The markdown key table of a command, as the docs hold it between
    ``<!-- keys: <command> -->`` markers (tests/test_schema.py checks they agree)."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for k, s in keys.items():
        listed = ""  # a registry's names (static choices are in the help text)
        if callable(s.choices) or callable(s.items):
            listed = " One of: " + ", ".join(f"`{_shown(v)}`" for v in (s.allowed or s.allowed_items or ())) + "."
        rows.append(f"| `{k}` | {_md_default(s)} | {s.help}{listed} |")
    return "\n".join(rows)


def _md_default(spec: Spec) -> str:
    text = shown_default(spec)
    return text if spec.shown is not None or text == "required" else f"`{text}`"
