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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["KeyDoc", "Param", "converter_kind", "key", "key_doc", "param_values", "rule_text"]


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
    any other key.  The type follows the default: bool, int, float, str, or a list of numbers.
    """

    default: Any
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None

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
            return self._convert(value)
        except Bad as e:
            raise ValueError(str(e)) from None

    def _convert(self, value: Any) -> Any:
        d = self.default
        conv: Callable[[Any], Any]
        if isinstance(d, bool):
            conv = _bool
        elif isinstance(d, numbers.Integral):
            conv = _int
        elif isinstance(d, numbers.Real):
            conv = _float
        elif isinstance(d, str):
            conv = _str
        elif isinstance(d, (list, tuple)):
            conv = _list_of(_float)
        else:
            raise Bad(f"unsupported parameter type {type(d).__name__}")
        v = conv(value)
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
