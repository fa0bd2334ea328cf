"""What a campaign reads, and its fingerprint: the base scenario, every run spec, the
content (SHA-256) of every input file and the code that runs (:mod:`.code`).

A resumed campaign folder must carry the same fingerprint: a changed map file, a changed
plugin data file, an edited base scenario or an edited plugin is a different campaign,
however the paths read.  Paths are fingerprinted by content: every string of the scenario
that names an input file stands for that file's SHA-256, so a project folder that moved (with
its inputs) still resumes.
A component names the files it reads with an optional ``input_files(config)`` (config: its
section of the scenario) returning paths, absolute or relative to the working directory.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from missionsim.campaign.model import RunList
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


def fingerprint(base: Mapping[str, Any], runs: Iterable[Mapping[str, Any]] | RunList,
                hashes: Mapping[str, str], code: Mapping[str, str] | None = None) -> str:
    """A hash of the base scenario, every run spec (``RunSpec.to_dict()``s, or the
    :class:`~missionsim.campaign.model.RunList` itself, whose texts are hashed as they are
    made), the content of every input file (not its path) and the ``code`` table."""
    by_content = _content_names(hashes)
    data = {"base": _by_content(base, by_content), "files": sorted(hashes.values()),
            "code": dict(code or {})}
    if not isinstance(runs, RunList):
        data["runs"] = _by_content([dict(r) for r in runs], by_content)
        text = json.dumps(data, sort_keys=True, default=json_default)
        return hashlib.sha256(text.encode()).hexdigest()
    # the same text, streamed: "runs" sorts last, each run's text from its group's template
    digest = hashlib.sha256()
    head = json.dumps(data, sort_keys=True, default=json_default)
    digest.update(head[:-1].encode() + b', "runs": [')
    texts = runs.texts(lambda v: json.dumps(_by_content(v, by_content), sort_keys=True,
                                            default=json_default))
    sep = b""
    while True:
        chunk = list(itertools.islice(texts, 10_000))
        if not chunk:
            break
        digest.update(sep + ", ".join(chunk).encode())
        sep = b", "
    digest.update(b"]}")
    return digest.hexdigest()


def _content_names(hashes: Mapping[str, str]) -> dict[str, str]:
    """Every spelling of an input file's path (as given, absolute, resolved) -> its content."""
    names: dict[str, str] = {}
    for path, sha in hashes.items():
        p = Path(path)
        for spelling in (path, str(p.absolute()), str(p.resolve())):
            names[spelling] = f"sha256:{sha}"
    return names


def _by_content(value: Any, names: Mapping[str, str]) -> Any:
    """``value`` with every string that names an input file replaced by its content hash."""
    if isinstance(value, Mapping):
        return {k: _by_content(v, names) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_by_content(v, names) for v in value]
    if isinstance(value, (str, Path)) and str(value):
        text = str(value)
        return names.get(text) or names.get(str(Path(text).absolute()), value)
    return value


def changed_inputs(recorded: Mapping[str, str], now: Mapping[str, str]) -> list[str]:
    """The input files whose content (or presence) differs between two hash tables (matched
    by path, and when the paths differ, as in a moved folder, by content)."""
    changed = [p for p in dict.fromkeys([*recorded, *now]) if recorded.get(p) != now.get(p)]
    if sorted(recorded.values()) == sorted(now.values()):
        return []  # the same files at other paths: the folder moved
    return [p for p in changed if p in now] or changed
