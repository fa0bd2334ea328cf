"""Typed, bounded values: the converters and rules a scenario key is checked with, and
:class:`Param`, the declaration of a component's own scenario key (part of the plugin API).

A converter turns a raw (TOML) value into a typed one or raises :class:`Bad`; a rule takes the
typed value and returns an error message or None.  Both say what they accept in words
(:func:`converter_kind`, :func:`rule_text`) for the reference page.  This module imports nothing
of missionsim, so a plugin, the plugin manager and the scenario schema can all use it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import operator
import os
import unicodedata
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["KeyDoc", "Param", "Table", "converter_kind", "key", "key_doc", "param_values", "plain",
           "rule_text"]


class Bad(Exception):
    """A value's problem; the caller adds file and key."""


# ---- converters: raw value -> typed value, or Bad --------------------------------------------


def _scalar(what: str, accept: Callable[[Any], bool], cast: Callable[[Any], Any],
            kind: str) -> Callable:
    def convert(v: Any) -> Any:
        if isinstance(v, bool) or not accept(v):
            raise Bad(f"expected {what}, got {_show(v)}")
        return cast(v)
    convert.kind = kind  # type: ignore[attr-defined]  # the reference page's type column
    return convert


#: The range of a stored integer: the int64 columns of the parquet tables (and numpy's seeds)
INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


def _int(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise Bad(f"expected an integer, got {_show(v)}")
    if not INT64_MIN <= int(v) <= INT64_MAX:  # it could not be stored in a table's column
        raise Bad(f"must be a 64-bit integer (at most {INT64_MAX}), got {int(v)}")
    return int(v)


_int.kind = "integer"  # type: ignore[attr-defined]
_str = _scalar("a string", lambda v: isinstance(v, str), str, "string")
_path = _scalar("a non-empty path string",
                lambda v: isinstance(v, (str, os.PathLike)) and str(v) != "", Path, "path")
_number = _scalar("a number", lambda v: isinstance(v, numbers.Real), float, "number")


class Table(Mapping):
    """A table-valued key's value: a read-only, hashable mapping of names to TOML values
    (numbers, strings, booleans, lists as tuples, tables as Tables), so that the frozen
    sections stay hashable and compare by value.  :func:`plain` gives it back as a dict."""

    __slots__ = ("_data", "_hash")

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        self._data = {k: _frozen(v) for k, v in dict(data or {}).items()}
        self._hash: int | None = None

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(tuple(sorted(self._data.items(), key=lambda kv: kv[0])))
        return self._hash

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self.items()) == dict(other.items())

    def __repr__(self) -> str:
        return f"Table({self._data!r})"


def _frozen(v: Any) -> Any:
    if isinstance(v, Mapping):
        return v if isinstance(v, Table) else Table(v)
    if isinstance(v, list):
        return tuple(_frozen(x) for x in v)
    return v


def plain(v: Any) -> Any:
    """A value as plain data: a :class:`Table` (or any mapping) as a dict, a tuple as a list,
    recursively."""
    if isinstance(v, Mapping):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, (tuple, list)):
        return [plain(x) for x in v]
    return v


def _table_value(v: Any, where: str) -> None:
    """Bad unless ``v`` is a value a TOML table can hold (tables, lists, scalars)."""
    if isinstance(v, Mapping):
        for k, x in v.items():
            if not isinstance(k, str) or not k:
                raise Bad(f"{where}key {k!r} must be a non-empty string")
            _table_value(x, f"{where}{k}: ")
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            _table_value(x, f"{where}item {i + 1}: ")
    elif isinstance(v, float) and not math.isfinite(v):
        raise Bad(f"{where}must be finite, got {v}")
    elif not isinstance(v, (str, bool, numbers.Real)):
        raise Bad(f"{where}expected a number, string, boolean, list or table, got {_show(v)}")


def _table(v: Any) -> Table:
    if not isinstance(v, Mapping):
        raise Bad(f"expected a table, got {_show(v)}")
    _table_value(v, "")
    return Table(v)


_table.kind = "table"  # type: ignore[attr-defined]


def converter_kind(conv: Any) -> str:
    """The type a converter of :data:`missionsim.config.SCHEMA` accepts, in words."""
    return getattr(conv, "kind", "value")


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise Bad(f"expected true or false, got {_show(v)}")
    return v


def _float(v: Any) -> float:
    if not math.isfinite(x := _number(v)):
        raise Bad(f"must be finite, got {x}")
    return x


_bool.kind = "boolean"  # type: ignore[attr-defined]
_float.kind = "number"  # type: ignore[attr-defined]


def _list_of(item: Callable[[Any], Any], length: int | None = None) -> Callable[[Any], tuple]:
    def convert(v: Any) -> tuple:
        if not isinstance(v, (list, tuple)):
            raise Bad(f"expected a list, got {_show(v)}")
        if length is not None and len(v) != length:
            raise Bad(f"expected a list of {length} items, got {len(v)}")
        if not v:
            raise Bad("must not be empty")
        out = []
        for i, x in enumerate(v):
            try:
                out.append(item(x))
            except Bad as e:
                raise Bad(f"item {i + 1}: {e}") from None
        return tuple(out)
    items = converter_kind(item)
    convert.kind = (f"list of {length} {items}s" if length  # type: ignore[attr-defined]
                    else f"list of {items}s")
    return convert


def _names(v: Any) -> tuple[str, ...]:
    """A list of names, which may be empty (``[observers] use = []``: none)."""
    return () if isinstance(v, (list, tuple)) and not v else _list_of(_str)(v)


_names.kind = "list of strings"  # type: ignore[attr-defined]


def _optional(conv: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def convert(v: Any) -> Any:
        return None if v is None else conv(v)
    convert.kind = converter_kind(conv)  # type: ignore[attr-defined]
    return convert


def _show(v: Any) -> str:
    return f"{type(v).__name__} {v!r}"


# ---- rules: typed value -> error message or None ---------------------------------------------

Rule = Callable[[Any], "str | None"]


_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}


def _described(text: str, rule: Any) -> Rule:
    """A rule that says what it asks (``rule.text``, e.g. "> 0"): the reference page's bounds."""
    rule.text = text
    return rule


def rule_text(rule: Any) -> str:
    """What a rule of :data:`missionsim.config.SCHEMA` asks, in words ("" for none)."""
    return getattr(rule, "text", "")


def value_text(value: Any) -> str:
    """A key's value as the reference page and ``missionsim plugins`` show it: TOML's spelling
    (``true``, ``"fast"``, ``[0.2, 0.4]``), numbers in the short ``g`` form, None as
    ``absent``."""
    if value is None:
        return "absent"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if isinstance(value, Mapping):  # a table-valued key
        return "{" + ", ".join(f"{k} = {value_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def number_text(x: float) -> str:
    """A number as a user wrote it: an integer as an integer (4194304, not 4.1943e+06), any
    other number in the short ``g`` form."""
    if isinstance(x, numbers.Integral) and not isinstance(x, bool):
        return str(int(x))
    return f"{x:g}"


def _cmp(op: str, bound: float) -> Rule:
    return _described(f"{op} {number_text(bound)}", lambda x: None if _OPS[op](x, bound)
                      else f"must be {op} {number_text(bound)}, got {number_text(x)}")


def _all(*rules: Rule) -> Rule:
    return _described(", ".join(t for t in map(rule_text, rules) if t),
                      lambda x: next((m for m in (r(x) for r in rules) if m), None))


def _each(rule: Rule) -> Rule:
    return _described(f"each {rule_text(rule)}", lambda xs: None if xs is None else next(
        (f"item {i + 1} {m}" for i, m in enumerate(rule(x) for x in xs) if m), None))


def _one_of(*choices: str) -> Rule:
    return _described("one of " + ", ".join(f'"{c}"' for c in choices),
                      lambda x: None if x in choices
                      else f"must be one of {', '.join(choices)}; got {x!r}")


def _distinct(xs: tuple) -> str | None:
    return None if len(set(xs)) == len(xs) else f"must not repeat a value, got {list(xs)}"


def _increasing(xs: tuple) -> str | None:
    ok = all(a < b for a, b in zip(xs, xs[1:]))
    return None if ok else f"must increase, got {list(xs)}"


_distinct.text = "no value twice"  # type: ignore[attr-defined]
_increasing.text = "increasing"  # type: ignore[attr-defined]
_ok: Rule = lambda x: None  # noqa: E731


#: The longest folder name common file systems take (NAME_MAX, in bytes of UTF-8).
NAME_MAX = 255


def dir_name_problem(s: str) -> str | None:
    """Why ``s`` cannot be a folder name (a scenario's or campaign's ``name`` becomes
    reports/<name>/), or None."""
    if not s.strip():
        return "must be a non-empty string"
    if "/" in s or "\\" in s or s in (".", ".."):
        return f"must not contain a path separator or be '.'/'..', got {s!r}"
    control = next((c for c in s if unicodedata.category(c) == "Cc"), None)
    if control is not None:  # NUL, a newline, a tab: no folder should carry them
        return f"must not contain a control character ({control!r}), got {s!r}"
    size = len(s.encode("utf-8", "surrogatepass"))
    if size > NAME_MAX:
        return f"must be at most {NAME_MAX} bytes long (it becomes a folder name), got {size}"
    return None


def _unless_none(rule: Rule) -> Rule:
    """``rule`` for a value that may be None (an optional key left unset)."""
    def check(x: Any) -> str | None:
        return None if x is None else rule(x)
    check.text = rule_text(rule)  # type: ignore[attr-defined]
    return check


# ---- a built-in scenario key: one declaration ------------------------------------------------

@dataclass(frozen=True)
class KeyDoc:
    """What a built-in scenario key is, besides its default: its converter and rule (the
    schema), its meaning and unit (docs/reference.md), and a short label for figure axes."""

    convert: Callable[[Any], Any]
    rule: Rule
    meaning: str
    unit: str = ""
    label: str = ""


def key(default: Any, convert: Callable[[Any], Any], rule: Rule, meaning: str, unit: str = "",
        label: str = "") -> Any:
    """A field of a scenario section's dataclass that declares its key once: default,
    converter, rule, meaning, unit and label (read back with :func:`key_doc`)."""
    return dataclasses.field(default=default, metadata={
        "key": KeyDoc(convert, rule, meaning, unit, label)})


def key_doc(f: dataclasses.Field) -> KeyDoc:
    """The declaration of a section field made with :func:`key`."""
    return f.metadata["key"]


# ---- a component's own keys ------------------------------------------------------------------

@dataclass(frozen=True)
class Param:
    """A component's own scenario key: its default, what it means, and its bounds.

    A component factory declares its keys in a ``params`` attribute, e.g.
    ``params = {"rate": Param(0.05, "growth per unit drive", gt=0)}``; the scenario then accepts
    exactly these keys (besides the built-in ones) in the component's section, validated like
    any other key.  The type follows the default: bool, int, float, str, a list of numbers, or
    a dict: a table (``[fault.parameters]``) of TOML values, kept as a read-only
    :class:`Table` and handed to the component as it is.  ``by_name = True`` also accepts a
    table of such values by name (``process_noise = { tb = 0.01, qb = 0.5 }``), each checked
    by the bounds; the component checks the names.
    """

    default: Any
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None
    by_name: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.default, Mapping):  # frozen, so that the sections stay hashable
            object.__setattr__(self, "default", Table(self.default))

    @property
    def kind(self) -> str:
        """What the key accepts, in words (the reference page's type column)."""
        kind = converter_kind(self._converter())
        return f"{kind}, or a table of {kind}s by name" if self.by_name else kind

    @property
    def bounds(self) -> str:
        """Its bounds in words (``> 0, <= 1``, ``one of fast, slow``; "" for none)."""
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        return ", ".join(f"{op} {number_text(b)}" for op, b in
                         ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le))
                         if b is not None)

    def convert(self, value: Any) -> Any:
        """The typed, checked value; raises ValueError with a one-line reason."""
        try:
            if self.by_name and isinstance(value, Mapping):
                out = {}
                for name, item in value.items():
                    try:
                        out[name] = self._convert(item)
                    except Bad as e:
                        raise Bad(f"{name}: {e}") from None
                return Table(out)
            return self._convert(value)
        except Bad as e:
            raise ValueError(str(e)) from None

    def _converter(self) -> Callable[[Any], Any]:
        d = self.default
        if isinstance(d, bool):
            return _bool
        if isinstance(d, numbers.Integral):
            return _int
        if isinstance(d, numbers.Real):
            return _float
        if isinstance(d, str):
            return _str
        if isinstance(d, (list, tuple)):
            return _list_of(_float)
        if isinstance(d, Mapping):
            return _table
        raise Bad(f"unsupported parameter type {type(d).__name__}")

    def _convert(self, value: Any) -> Any:
        v = self._converter()(value)
        if isinstance(v, Table):
            return v
        rules = [_cmp(op, b) for op, b in ((">", self.gt), (">=", self.ge), ("<", self.lt),
                                             ("<=", self.le)) if b is not None]
        if self.choices is not None:
            rules.append(_one_of(*self.choices))
        rule = _all(*rules)
        msg = (_each(rule) if isinstance(v, tuple) else rule)(v)
        if msg:
            raise Bad(msg)
        return v


def param_values(config: Any, params: Mapping[str, Param]) -> dict[str, Any]:
    """A component's own keys: the declared defaults, overridden by ``config.params``."""
    values = {k: p.default for k, p in params.items()}
    values.update(getattr(config, "params", ()) or ())
    return values
