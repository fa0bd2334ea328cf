"""Reading a scenario file: TOML in, a validated :class:`~missionsim.config.Scenario` out."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from missionsim.config.scenario import Scenario, scenario_from_mapping
from missionsim.errors import ConfigError
from missionsim.reading import MAX_TEXT_BYTES, Unreadable, read_limited

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.plugins import Registry

__all__ = ["load_scenario", "read_toml", "toml_value"]


def load_scenario(source: str | os.PathLike | Mapping,
                  registry: Registry | None = None) -> Scenario:
    """Read and validate a scenario from a TOML file or an already-parsed mapping.

    ``registry`` (a :class:`missionsim.plugins.Registry`) provides the components the scenario
    picks; None uses the process's default registry (:func:`missionsim.plugins.registry`).
    """
    if isinstance(source, Mapping):
        return scenario_from_mapping(source, None, registry)
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"load_scenario expects a path or a mapping, got {type(source).__name__}")
    return scenario_from_mapping(read_toml(source, "scenario file"), source, registry)


def read_toml(source: str | os.PathLike, what: str) -> dict[str, Any]:
    """The tables of a TOML file of at most :data:`~missionsim.reading.MAX_TEXT_BYTES` (a
    leading UTF-8 byte-order mark is allowed); ConfigError naming the file otherwise.  A FIFO
    or a device is refused without waiting or reading (:mod:`missionsim.reading`)."""
    try:
        raw = read_limited(source, MAX_TEXT_BYTES, what)
    except Unreadable as e:
        raise ConfigError(source, None, f"cannot read {what}: {e}") from None
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as e:
        raise ConfigError(source, None, f"malformed TOML: not UTF-8 ({e.reason})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(source, None, f"malformed TOML: {e}") from None


def toml_value(text: str) -> Any:
    """``text`` read as a TOML value (``0.5``, ``[0.2, 0.4]``, ``"x"``, ``true``); text that is
    not one (a bare word such as ``ekf``) is that string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
