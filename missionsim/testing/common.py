"""The building blocks of the contract checks: the paper's loads, components built the way
the engine builds them, the one convention for a check's keys, and the Monte Carlo oracle.

The convention: a check takes the keys of a scenario section as a dict, under the section's
name (``fault={"p1": 1e-4, "fracture": 2000.0}``, ``prognosis={...}``, ``cost={...}``,
``estimator={...}``), the built-in keys and the component's own alike, as a scenario file writes
them.  A section's config object (``FaultConfig``, ``CostConfig``, ``EstimatorConfig``) is
accepted for one release with a DeprecationWarning (:func:`section_keys`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

#: The paper's loads L(te, v) = 50 (v te^0.2 + te v^0.5) on its terrains at its speeds.
PAPER_TERRAINS = (0.1, 0.35, 0.55, 0.75)
PAPER_SPEEDS = (0.2, 0.25, 0.4)


def paper_load(terrain: float, speed: float) -> float:
    """The paper's load (AIAA 2011-6294 eq. 14)."""
    return 50.0 * (speed * terrain ** 0.2 + terrain * speed ** 0.5)


#: A reference load profile, one load per health tick of 1 s: easy, hard, then medium terrain.
REFERENCE_LOADS = ([paper_load(0.1, 0.2)] * 20 + [paper_load(0.75, 0.4)] * 10
                   + [paper_load(0.35, 0.25)] * 30)


def _with_defaults(config: Any, factory: Any) -> Any:
    """``config`` with the factory's declared keys (``params``) at their defaults where unset."""
    import dataclasses

    declared = dict(getattr(factory, "params", None) or {})
    given = dict(getattr(config, "params", ()) or ())
    values = tuple((k, given.get(k, p.default)) for k, p in declared.items())
    return dataclasses.replace(config, params=values) if declared else config


def section_config(section: str, factory: Any = None, **keys: Any) -> Any:
    """The config object of a scenario section (``fault``: a FaultConfig, ...) with ``keys``
    set, built-in or the component's own (``params``), the component's other own keys at
    their declared defaults."""
    from missionsim.sections import SECTIONS

    cls = SECTIONS[section]
    builtin = {f.name for f in dataclasses.fields(cls)} - {"params"}
    own = {k: v for k, v in keys.items() if k not in builtin}
    if own and "params" not in {f.name for f in dataclasses.fields(cls)}:
        raise TypeError(f"[{section}] has no key {next(iter(own))!r}")
    cfg = cls(**{k: v for k, v in keys.items() if k in builtin},
              **({"params": tuple(own.items())} if own else {}))
    return _with_defaults(cfg, factory)


def fault_config(factory: Any = None, **keys: Any) -> Any:
    """A :class:`~missionsim.config.FaultConfig` with ``keys`` set (built-in or the model's own)."""
    return section_config("fault", factory, **keys)


def config_keys(config: Any) -> dict[str, Any]:
    """A section's config object as the dict of its keys: the built-in fields and the
    component's own (``params``)."""
    keys = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)
            if f.name != "params"}
    keys.update(dict(getattr(config, "params", ()) or ()))
    return keys


def section_keys(value: Any, section: str, check: str, stacklevel: int = 3) -> dict[str, Any]:
    """The keys of a scenario section that the check ``check`` was given: a dict as it is; the
    section's config object (a FaultConfig for ``fault``), the older convention, converted with
    a DeprecationWarning; None as no keys.  Anything else is a TypeError saying what to pass."""
    from missionsim.sections import SECTIONS

    if value is None:
        return {}
    if isinstance(value, Mapping):
        return dict(value)
    cls = SECTIONS[section]
    if isinstance(value, cls):
        warnings.warn(f"{check}: pass the [{section}] keys as a dict, {section}={{...}} (the "
                      f"built-in keys and the component's own); a config object "
                      f"({cls.__name__}) is deprecated and will be refused in the next release",
                      DeprecationWarning, stacklevel=stacklevel)
        return config_keys(value)
    raise TypeError(f"{check}: {section} must be a dict of [{section}] keys (e.g. "
                    f"{section}={{...}}), got {type(value).__name__}")


def scenario_for(fault: Any, prognoser: Any = None, **dotted: Any) -> Any:
    """A default :class:`~missionsim.config.Scenario` with ``fault`` (a FaultConfig) and dotted
    overrides of other sections (``{"prognosis.particles": 2000}``), built without validation so
    that unregistered components can be tested."""
    import dataclasses

    from missionsim.config import Scenario

    sc = Scenario(fault=fault)
    sections: dict[str, dict[str, Any]] = {}
    for key, value in dotted.items():
        section, name = key.split(".")
        sections.setdefault(section, {})[name] = value
    for section, values in sections.items():
        cfg = getattr(sc, section)
        builtin = {f.name for f in dataclasses.fields(cfg)}
        own = tuple((k, v) for k, v in values.items() if k not in builtin)
        cfg = dataclasses.replace(cfg, **{k: v for k, v in values.items() if k in builtin},
                                  **({"params": own} if own else {}))
        sc = dataclasses.replace(sc, **{section: cfg})
    if prognoser is not None:
        sc = dataclasses.replace(sc, prognosis=_with_defaults(sc.prognosis, prognoser))
    return sc


# ---- the oracle --------------------------------------------------------------------------------

def monte_carlo(model: Any, mean0: float, var0: float, drives: np.ndarray, n: int = 100_000,
                seed: int = 0) -> dict[str, np.ndarray]:
    """Brute-force Monte Carlo of ``model.truth_step`` from N(mean0, var0), held at the model's
    floor as the truth's first value is, along per-tick drives.

    Returns per tick t = 1..T the sample ``mean``, ``sd`` and 0.95-``quantile``, and ``samples``
    of the fault after the last tick.
    """
    rng = np.random.default_rng(seed)
    f = np.maximum(mean0 + math.sqrt(var0) * rng.standard_normal(n), model.floor)
    means, sds, q95 = [], [], []
    for k in np.asarray(drives, dtype=float):
        f = np.asarray(model.truth_step(f, k, rng), dtype=float)
        means.append(f.mean())
        sds.append(f.std())
        q95.append(np.quantile(f, 0.95))
    return {"mean": np.array(means), "sd": np.array(sds), "quantile": np.array(q95),
            "samples": f}


def _drives(model: Any, loads: Any, dt: float = 1.0) -> np.ndarray:
    return np.asarray(model.drive(np.asarray(loads, dtype=float), np.full(len(loads), dt)),
                      dtype=float)
