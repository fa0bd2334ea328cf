"""The scenario schema: every built-in key's converter and rule, section by section.

:data:`SCHEMA` maps section -> key -> (converter, rule), read from each key's one
declaration, its field in :mod:`missionsim.sections` (default, converter, rule, meaning, unit;
docs/reference.md, Scenario file, is generated from the same fields).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping
from typing import Any

from missionsim.errors import ConfigError
from missionsim.kinds import KIND_TABLE, Kind, by_section
from missionsim.params import (
    NAME_MAX,
    Rule,
    converter_kind,
    dir_name_problem,
    rule_text,
)
from missionsim.sections import (
    SECTIONS,
    TopLevel,
    builtin_keys,
    declared_keys,
    key_declarations,
)

__all__ = ["NAME_MAX", "PLUGIN_KEYS", "RANDOM_MAP_KEYS", "SCHEMA", "converter_kind",
           "dir_name_problem", "key_label", "random_only_keys", "reject_unknown", "rule_text"]


#: section -> key -> (converter, rule); the empty section "" holds the top-level scalars.
#: Derived from the keys' declarations, the fields of :mod:`missionsim.sections`.
SCHEMA: dict[str, tuple[type | None, dict[str, tuple[Callable, Rule]]]] = {
    "": (None, {k: (d.convert, d.rule) for k, d in declared_keys(TopLevel).items()}),
    **{section: (cls, {k: (d.convert, d.rule) for k, d in declared_keys(cls).items()})
       for section, cls in SECTIONS.items()},
}


def key_label(dotted: str) -> str:
    """A scenario key as a figure's axis names it: the key, its short label where it declares
    one, and its unit (``fault.critical: critical fault [fault units]``, ``[-]`` for a pure
    number); a ``[truth]`` key as
    the ``[fault]`` key it replaces; any other key (a component's own) as it is."""
    doc = key_declarations().get(dotted.removeprefix("truth."))
    if doc is None:
        return dotted
    text = f"{dotted}: {doc.label}" if doc.label else dotted
    return f"{text} [{doc.unit or '-'}]"


#: The [map] keys of a random map: a map file gives the size and the terrain itself.
RANDOM_MAP_KEYS = ("width", "height", "seed", "terrain_values", "probabilities")

#: plugin-chosen keys: dotted key -> (plugin kind, words for the message); derived from
#: :data:`missionsim.kinds.KIND_TABLE`
PLUGIN_KEYS: dict[str, tuple[str, str]] = {k.dotted: (k.name, k.words) for k in KIND_TABLE}

for _sec, (_cls, _keys) in SCHEMA.items():  # the schema and the dataclasses must agree
    assert _cls is None or list(builtin_keys(_sec)) == list(_keys), _sec

#: section -> its component kind, for the plugin-chosen sections
PLUGIN_SECTIONS: dict[str, Kind] = by_section()


def random_only_keys(raster: Any) -> tuple[str, ...]:
    """The [map] keys that a map file makes meaningless: all the random map's, but for an
    elevation raster the terrain values its slope classes take."""
    if raster == "elevation":
        return tuple(k for k in RANDOM_MAP_KEYS if k != "terrain_values")
    return RANDOM_MAP_KEYS


def reject_unknown(table: Mapping, known: list[str], prefix: str, file: Any) -> None:
    """ConfigError for the first key of ``table`` not in ``known``, suggesting the closest."""
    for k in table:
        if k not in known:
            what = "unknown section" if not prefix and isinstance(table[k], Mapping) \
                else "unknown key"
            close = difflib.get_close_matches(str(k), known, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError(file, f"{prefix}{k}", f"{what} ({hint}known: {', '.join(known)})")
