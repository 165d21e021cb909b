"""Options declared once: a configuration's options are dataclass fields made by :func:`option`,
each with its type (the annotation), default, unit, allowed range and meaning. From that one
declaration come the dataclass itself, its validation (:func:`check_options`), the Arguments
table of a docstring and the docs' tables (:func:`options_table`); tests/test_options.py fails
when an option lacks any of them or when a table in the docs differs from the declaration.

A range is ``choices`` (the allowed values), or bounds ``low``/``high`` (numbers, or functions
of the config for a bound that depends on another option, with ``range_doc`` saying so), or
``free=True`` where any value of the type is allowed (said explicitly, so that a missing range
is an error, not a default). Relations between options (a mode that needs another option) stay
in the config's own ``__post_init__``, after these checks.

>>> import dataclasses
>>> @dataclasses.dataclass(frozen=True)
... class Demo:
...     rate_hz: float = option(200.0, unit="Hz", doc="a cutoff", low=0.0, low_open=True)
...     def __post_init__(self):
...         check_options(self)
>>> Demo(50).rate_hz
50.0
>>> Demo(-1.0)
Traceback (most recent call last):
...
ValueError: rate_hz: must be in (0, inf) Hz, got -1.0
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "OptionSpec",
    "check_options",
    "option",
    "option_specs",
    "options_table",
    "undeclared",
]

Bound = float | Callable[[Any], float] | None


@dataclass(frozen=True)
class OptionSpec:
    """What :func:`option` declares besides the name, type and default."""

    unit: str  # SI unit or "-" (a count, a flag, a choice)
    doc: str  # the meaning, one sentence or two
    choices: tuple[Any, ...] | None = None
    low: Bound = None
    high: Bound = None
    low_open: bool = False
    high_open: bool = False
    free: bool = False  # any value of the type
    nullable: bool = False  # None is allowed (its meaning in ``doc``)
    range_doc: str = ""  # the range in words, where a bound depends on another option
    default_doc: str = ""  # the default in words, where it is not a plain value


def option(
    default: Any = dataclasses.MISSING,
    *,
    unit: str,
    doc: str,
    choices: tuple[Any, ...] | None = None,
    low: Bound = None,
    high: Bound = None,
    low_open: bool = False,
    high_open: bool = False,
    free: bool = False,
    nullable: bool = False,
    range_doc: str = "",
    default_doc: str = "",
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field declaring one option (module doc); ``unit`` and ``doc`` are
    required, and exactly one kind of range: ``choices``, bounds or ``free=True``.

    Examples:
        >>> import dataclasses
        >>> f = option("xy", unit="-", doc="the torque's axes", choices=("xy", "xyz"))
        >>> f.default, f.metadata["option"].choices
        ('xy', ('xy', 'xyz'))
        >>> option(1.0, unit="s", doc="no range given")
        Traceback (most recent call last):
        ...
        TypeError: option: needs a unit, a meaning and one range (choices, bounds or free)
    """
    spec = OptionSpec(
        unit, doc, choices, low, high, low_open, high_open, free, nullable, range_doc, default_doc
    )
    kinds = (choices is not None) + (low is not None or high is not None) + bool(free)
    if not unit or not doc or kinds != 1:
        raise TypeError("option: needs a unit, a meaning and one range (choices, bounds or free)")
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata={"option": spec})
    return field(default=default, metadata={"option": spec})


def option_specs(cls: Any) -> dict[str, tuple[dataclasses.Field, OptionSpec]]:
    """The declared options of a dataclass (or instance), in declaration order."""
    return {
        f.name: (f, f.metadata["option"]) for f in dataclasses.fields(cls) if "option" in f.metadata
    }


def undeclared(cls: Any) -> list[str]:
    """The fields of a dataclass that are not declared options (a test keeps this empty)."""
    return [f.name for f in dataclasses.fields(cls) if "option" not in f.metadata]


def _kind(f: dataclasses.Field) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return t.replace(" | None", "").strip()


def _bound(b: Bound, cfg: Any) -> float | None:
    return b(cfg) if callable(b) else b


def _num(x: float) -> str:
    if x in (math.inf, -math.inf):
        return "inf" if x > 0 else "-inf"
    if float(x).is_integer() and abs(x) < 1e15:
        return f"{int(x):,}" if abs(x) >= 10_000 else str(int(x))
    return f"{x:g}"


def _interval(spec: OptionSpec, cfg: Any | None) -> str:
    lo = _bound(spec.low, cfg) if cfg is not None or not callable(spec.low) else None
    hi = _bound(spec.high, cfg) if cfg is not None or not callable(spec.high) else None
    lo_s = "-inf" if spec.low is None else (_num(lo) if lo is not None else "?")
    hi_s = "inf" if spec.high is None else (_num(hi) if hi is not None else "?")
    left = "(" if spec.low_open or spec.low is None else "["
    right = ")" if spec.high_open or spec.high is None else "]"
    return f"{left}{lo_s}, {hi_s}{right}"


def _check_value(name: str, f: dataclasses.Field, spec: OptionSpec, v: Any, cfg: Any) -> Any:
    """The value normalized (an int given for a float option becomes a float), or
    ValueError."""
    if v is None and spec.nullable:
        return None
    kind = _kind(f)
    unit = "" if spec.unit == "-" else f" {spec.unit}"
    if kind == "bool":
        if not isinstance(v, bool):
            raise ValueError(f"{name}: must be True or False, got {v!r}")
    elif kind == "int":
        if not isinstance(v, numbers.Integral) or isinstance(v, bool):
            raise ValueError(f"{name}: must be an int, got {v!r}")
        v = int(v)
    elif kind == "float":
        if not isinstance(v, numbers.Real) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{name}: must be a finite number, got {v!r}")
        if isinstance(v, numbers.Integral):
            v = float(v)  # an int given for a float option (other reals are kept as given)
    if spec.choices is not None and v not in spec.choices:
        raise ValueError(f"{name}: must be one of {list(spec.choices)}, got {v!r}")
    if spec.low is not None or spec.high is not None:
        lo, hi = _bound(spec.low, cfg), _bound(spec.high, cfg)
        ok = (lo is None or (v > lo if spec.low_open else v >= lo)) and (
            hi is None or (v < hi if spec.high_open else v <= hi)
        )
        if not ok:
            raise ValueError(f"{name}: must be in {_interval(spec, cfg)}{unit}, got {v!r}")
    return v


def check_options(cfg: Any, skip: tuple[str, ...] = ()) -> None:
    """Validate every declared option of a frozen dataclass instance in declaration order,
    writing back normalized values; ValueError "name: must ..., got ..." on the first bad one.
    ``skip``: options the config checks itself (their kind is not a plain value)."""
    for name, (f, spec) in option_specs(cfg).items():
        if name in skip:
            continue
        v = _check_value(name, f, spec, getattr(cfg, name), cfg)
        object.__setattr__(cfg, name, v)


def _value_text(v: Any) -> str:
    return f'`"{v}"`' if isinstance(v, str) else f"`{v!r}`"


def _default_text(f: dataclasses.Field, spec: OptionSpec) -> str:
    if spec.default_doc:
        return spec.default_doc
    d = f.default
    return "-" if d is dataclasses.MISSING else _value_text(d)


def _range_text(f: dataclasses.Field, spec: OptionSpec) -> str:
    if spec.range_doc:
        return spec.range_doc
    if spec.choices is not None:
        text = ", ".join(_value_text(c) for c in spec.choices)
    elif spec.free:
        text = "any"
    else:
        text = _interval(spec, None)
    return text + (", or `None`" if spec.nullable else "")


def options_table(cls: Any, indent: str = "") -> str:
    """The Markdown table of a dataclass's declared options: name, type, unit, default,
    allowed values, meaning (one row per option, in declaration order)."""
    rows = [
        "| option | type | unit | default | allowed | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for name, (f, spec) in option_specs(cls).items():
        t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        cells = (f"`{name}`", t, spec.unit, _default_text(f, spec), _range_text(f, spec), spec.doc)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(indent + r for r in rows)
