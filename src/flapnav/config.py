"""Shared validation of input files (TOML): one place for type checks and error messages.

Every problem in a user's file becomes a :class:`ConfigError` that names the file, the key
(a dotted path such as ``box[2].size`` or ``motor.resistance_ohm``, ``-`` when the whole
file is at fault) and the reason. Array indices in keys count from 0.

Parameter overrides (:func:`override_dataclass`) and world files (:mod:`flapnav.world`) both
go through :func:`check_value`, so a number, a list or a table is judged the same way
everywhere.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import itertools
import json
import math
import tomllib
import types
import typing
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

WHOLE_FILE = "-"
"""The key reported when the whole file is at fault (unreadable, bad TOML syntax)."""


class ConfigError(ValueError):
    """A problem in an input file: ``str(err)`` is ``"{file}: {key}: {reason}"``."""

    def __init__(self, file: str, key: str, reason: str) -> None:
        super().__init__(file, key, reason)
        self.file = file
        self.key = key
        self.reason = reason

    def __str__(self) -> str:
        return f"{self.file}: {self.key}: {self.reason}"


def read_text(path: str | Path) -> str:
    """The UTF-8 text of the file at ``path``; ConfigError (key ``-``) if it cannot be read."""
    file = str(path)
    try:
        return Path(path).read_bytes().decode("utf-8-sig")  # a byte-order mark is allowed
    except OSError as err:
        raise ConfigError(file, WHOLE_FILE, f"cannot read file: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(file, WHOLE_FILE, f"not UTF-8 text: {err}") from err


def parse_toml(text: str, file: str) -> dict[str, Any]:
    """Parse TOML ``text`` (read from ``file``); ConfigError (key ``-``) on a syntax error."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(file, WHOLE_FILE, f"invalid TOML: {err}") from err


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read and parse the TOML file at ``path``; ConfigError naming the file on failure."""
    return parse_toml(read_text(path), str(path))


def read_json(path: str | Path) -> dict[str, Any]:
    """The JSON object in the file at ``path``; ConfigError (key ``-``) if it is none."""
    file = str(path)
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as err:
        raise ConfigError(file, WHOLE_FILE, f"not valid JSON: {err}") from err
    if not isinstance(data, dict):
        raise ConfigError(file, WHOLE_FILE, "must hold a JSON object")
    return data


def join_key(prefix: str, name: str) -> str:
    """The dotted key of ``name`` inside the table at ``prefix`` (``""`` = top level)."""
    return f"{prefix}.{name}" if prefix else name


def _describe(value: Any) -> str:
    """How a value read from TOML is named in error messages (its TOML kind and value)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"float {value}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list | tuple):
        return "array"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def check_value(value: Any, hint: Any, file: str, key: str, *, extra_keys: bool = False) -> Any:
    """``value`` checked against the type annotation ``hint`` and converted; else ConfigError.

    Supported annotations: ``float`` (an integer or a float, stored as float, finite),
    ``int`` (an integer, not a boolean), ``bool``, ``str``, an enum (by value), ``X | None``,
    ``Any`` (passed through, for the caller to check),
    a dataclass (a table, :func:`build_dataclass`), fixed-length tuples such as
    ``tuple[float, float, float]`` (an array of exactly that many elements) and variable
    tuples such as ``tuple[tuple[float, float], ...]`` (an array of any length); elements are
    checked recursively, with keys like ``size[1]``. Any other annotation is a programming
    error (TypeError).
    """
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(file, key, f"expected a number, got {_describe(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise ConfigError(file, key, f"must be a finite number, got {number}")
        return number
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, key, f"expected an integer, got {_describe(value)}")
        return value
    if hint is bool or hint is str:
        if not isinstance(value, hint):
            expected = "a boolean" if hint is bool else "a string"
            raise ConfigError(file, key, f"expected {expected}, got {_describe(value)}")
        return value
    if hint is Any:  # checked by the caller, against a shape only it knows
        return value
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            choices = ", ".join(repr(m.value) for m in hint)
            raise ConfigError(
                file, key, f"must be one of {choices}, got {_describe(value)}"
            ) from None
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return build_dataclass(hint, value, file, key, extra_keys=extra_keys)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None and len(options) < len(typing.get_args(hint)):
            return None
        if len(options) == 1:
            return check_value(value, options[0], file, key, extra_keys=extra_keys)
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ConfigError(file, key, f"expected an array, got {_describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            element_hints = (args[0],) * len(value)
        else:
            element_hints = args
            if len(value) != len(args):
                raise ConfigError(
                    file, key, f"expected an array of {len(args)} values, got {len(value)}"
                )
        return tuple(
            check_value(item, item_hint, file, f"{key}[{i}]", extra_keys=extra_keys)
            for i, (item, item_hint) in enumerate(zip(value, element_hints, strict=True))
        )
    raise TypeError(f"check_value: unsupported annotation {hint!r} for {key}")


def check_positive(value: Any, file: str, key: str, *, allow_zero: bool = False) -> None:
    """ConfigError unless the number (or every number of a tuple) is > 0 (>= 0 if allowed)."""
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            check_positive(item, file, f"{key}[{i}]", allow_zero=allow_zero)
        return
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(file, key, f"must be {bound}, got {value}")


def check_table(value: Any, file: str, key: str) -> dict[str, Any]:
    """``value`` if it is a TOML table, else ConfigError."""
    if not isinstance(value, Mapping):
        raise ConfigError(file, key, f"expected a table, got {_describe(value)}")
    return dict(value)


def check_array_of_tables(value: Any, file: str, key: str) -> list[dict[str, Any]]:
    """``value`` if it is an array of tables (``[[key]]`` in TOML), else ConfigError."""
    if not isinstance(value, list):
        raise ConfigError(
            file, key, f"expected an array of tables ([[{key}]]), got {_describe(value)}"
        )
    return [check_table(item, file, f"{key}[{i}]") for i, item in enumerate(value)]


def check_keys(
    table: Mapping[str, Any],
    allowed: Collection[str],
    required: Collection[str],
    file: str,
    prefix: str,
) -> None:
    """ConfigError for the first key of ``table`` not in ``allowed``, then the first missing
    ``required`` key (keys reported under ``prefix``)."""
    for name in table:
        if name not in allowed:
            raise ConfigError(file, join_key(prefix, name), _unknown_reason(name, allowed))
    for name in required:
        if name not in table:
            raise ConfigError(file, join_key(prefix, name), "missing required key")


def _unknown_reason(name: str, allowed: Collection[str]) -> str:
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.75)
    if close:
        return f"unknown key (did you mean {close[0]!r}?)"
    return f"unknown key (expected one of: {', '.join(allowed)})"


_POSITIVE_SUFFIXES = ("_s", "_hz", "_m", "_kg", "_ohm", "_kg_m3", "_m2")
_POSITIVE_WORDS = frozenset({"resistance", "rate", "mass", "density"})
_ANY_SIGN_WORDS = frozenset({"height", "mid", "center", "com", "asymmetry"})
_NON_NEGATIVE_WORDS = frozenset({"noise", "margin", "friction", "delay"})


def sign_constraint(name: str) -> str | None:
    """The sign rule :func:`override_dataclass` applies to a float field called ``name``.

    Words are the ``_``-separated parts of the name. In this order:

    - a word among ``height``, ``mid``, ``center``, ``com``, ``asymmetry`` (positions,
      offsets, left-right differences): None, any finite value (``landing_ring_height_m =
      -0.03``, ``stroke_mid_rad``, ``resistance_asymmetry``);
    - a word among ``noise``, ``margin``, ``friction``, ``delay`` (may vanish): ``">= 0"``
      (``margin_m = 0``, ``coulomb_friction_n_m``, ``gyro_noise_rad_s``);
    - the name ends in ``_s``, ``_hz``, ``_m``, ``_kg``, ``_ohm``, ``_kg_m3`` or ``_m2``
      (durations, rates, lengths, masses, resistances, densities, inertias) or has a word
      among ``resistance``, ``rate``, ``mass``, ``density``: ``"> 0"``;
    - otherwise None (gains, coefficients, ratios, voltages).
    """
    words = set(name.split("_"))
    if words & _ANY_SIGN_WORDS:
        return None
    if words & _NON_NEGATIVE_WORDS:
        return ">= 0"
    if name.endswith(_POSITIVE_SUFFIXES) or words & _POSITIVE_WORDS:
        return "> 0"
    return None


def _fields_of(
    cls: type, table: Any, file: str, prefix: str, *, required: bool, extra_keys: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The table checked against the dataclass ``cls``'s init fields (unknown keys dropped
    with ``extra_keys``, else refused; fields without a default demanded if ``required``),
    and the fields' type hints."""
    table = check_table(table, file, prefix or WHOLE_FILE)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    demanded = [
        name
        for name, f in fields.items()
        if required
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if extra_keys:
        table = {k: v for k, v in table.items() if k in fields}
    check_keys(table, fields, demanded, file, prefix)
    return table, typing.get_type_hints(cls)


def build_dataclass(
    cls: type[T], table: Any, file: str, prefix: str = "", *, extra_keys: bool = False
) -> T:
    """An instance of the dataclass ``cls`` from the table (TOML) or object (JSON) ``table``.

    Keys mirror the fields; fields without a default are required; each value is checked
    against its annotation (:func:`check_value`). Unknown keys, at any depth, are errors
    unless ``extra_keys`` (documents that also carry derived values for their readers).
    """
    table, hints = _fields_of(cls, table, file, prefix, required=True, extra_keys=extra_keys)
    values = {
        name: check_value(value, hints[name], file, join_key(prefix, name), extra_keys=extra_keys)
        for name, value in table.items()
    }
    return cls(**values)


def check_increasing(values: tuple[float, ...], file: str, key: str, least: int = 2) -> None:
    """ConfigError unless ``values`` holds at least ``least`` strictly increasing numbers."""
    if len(values) < least:
        raise ConfigError(file, key, f"must hold at least {least} values")
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise ConfigError(file, key, "must be strictly increasing")


def check_grid(
    rows: tuple[tuple[float, ...], ...],
    shape: tuple[int, int],
    what: tuple[str, str],
    file: str,
    key: str,
) -> None:
    """ConfigError unless ``rows`` is a ``shape[0]`` × ``shape[1]`` grid (``what`` names the
    rows and the columns, e.g. ``("voltage", "clearance")``)."""
    row_name, column_name = what
    if len(rows) != shape[0]:
        raise ConfigError(file, key, f"must hold {shape[0]} rows, one per {row_name}")
    for j, row in enumerate(rows):
        if len(row) != shape[1]:
            raise ConfigError(
                file, f"{key}[{j}]", f"must hold {shape[1]} values, one per {column_name}"
            )


def override_dataclass(instance: T, table: Mapping[str, Any], file: str, prefix: str = "") -> T:
    """A copy of the frozen dataclass ``instance`` with the values of ``table`` applied.

    Keys mirror the field names; a sub-table overrides a nested dataclass field recursively
    (``[motor]`` → ``instance.motor``). Each value is checked against the field's annotation
    by :func:`check_value` and float fields by the sign rule of :func:`sign_constraint`
    (scalar floats only; tuple fields such as inertias or offsets may hold any finite
    numbers). Unknown keys, wrong types or lengths, non-finite numbers and sign violations
    raise ConfigError naming ``file`` and the dotted key under ``prefix``. ``instance`` is
    never mutated; the result is built with :func:`dataclasses.replace`.
    """
    if not dataclasses.is_dataclass(instance) or isinstance(instance, type):
        raise TypeError(f"override_dataclass: {instance!r} is not a dataclass instance")
    table, hints = _fields_of(type(instance), table, file, prefix, required=False)
    changes: dict[str, Any] = {}
    for name, value in table.items():
        key = join_key(prefix, name)
        hint = hints[name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            sub_table = check_table(value, file, key)
            changes[name] = override_dataclass(getattr(instance, name), sub_table, file, key)
            continue
        checked = check_value(value, hint, file, key)
        if hint is float:
            rule = sign_constraint(name)
            if rule is not None:
                check_positive(checked, file, key, allow_zero=rule == ">= 0")
        changes[name] = checked
    return dataclasses.replace(instance, **changes)


__all__ = [
    "WHOLE_FILE",
    "ConfigError",
    "build_dataclass",
    "check_array_of_tables",
    "check_grid",
    "check_increasing",
    "check_keys",
    "check_positive",
    "check_table",
    "check_value",
    "join_key",
    "override_dataclass",
    "parse_toml",
    "read_json",
    "read_text",
    "read_toml",
    "sign_constraint",
]
