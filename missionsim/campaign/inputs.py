"""What a campaign reads, and its fingerprint: the base scenario, every run spec, and the
content (SHA-256) of every input file.

A resumed campaign folder must carry the same fingerprint: a changed map file, a changed
plugin data file or an edited base scenario is a different campaign, however the paths read.
A component names the files it reads with an optional ``input_files(config)`` (config: its
section of the scenario) returning paths, absolute or relative to the working directory.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from missionsim.config import PLUGIN_KEYS, Scenario
from missionsim.errors import MissionsimError
from missionsim.outputs import json_default


def scenario_inputs(scenario: Scenario) -> list[Path]:
    """The files a mission of ``scenario`` reads: its map file and the files its components
    name (``input_files``)."""
    from missionsim import plugins

    files: list[Path] = []
    if scenario.map.file is not None:
        files.append(Path(scenario.map.file))
    for dotted, (kind, _words) in PLUGIN_KEYS.items():
        section, key = dotted.split(".")
        config = getattr(scenario, section)
        named = getattr(plugins.component(kind, getattr(config, key)), "input_files", None)
        if callable(named):
            files.extend(Path(p).absolute() for p in named(config))
    return files


def file_hash(path: Path) -> str:
    """The SHA-256 of a file's bytes; MissionsimError when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError as e:
        raise MissionsimError(f"{path}: cannot read an input file of the campaign: "
                              f"{e.strerror or e}") from None
    return digest.hexdigest()


def input_hashes(scenario_file: Path, inputs: Iterable[Path]) -> dict[str, str]:
    """Path -> SHA-256 of the base scenario and of every input file (in a fixed order)."""
    paths = [scenario_file, *sorted(set(inputs) - {scenario_file})]
    return {str(p): file_hash(p) for p in paths}


def fingerprint(base: Mapping[str, Any], runs: Iterable[Mapping[str, Any]],
                hashes: Mapping[str, str]) -> str:
    """A hash of the base scenario, every run spec and the content of every input file."""
    data = {"base": base, "runs": list(runs), "files": dict(hashes)}
    text = json.dumps(data, sort_keys=True, default=json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def changed_inputs(recorded: Mapping[str, str], now: Mapping[str, str]) -> list[str]:
    """The input files whose content (or presence) differs between two hash tables."""
    return [p for p in dict.fromkeys([*recorded, *now]) if recorded.get(p) != now.get(p)]
