"""docs/reference.md is current and complete: the page equals what the code generates, every key
of the schema has its entry and every entry a key, and every column a real mission and a real
campaign write is on the page, and nothing on the page is a column that no file has."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, write_campaign

import missionsim
from missionsim import reference
from missionsim.config import SCHEMA

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "reference.md"


def test_the_page_is_what_the_code_generates():
    text = PAGE.read_text(encoding="utf-8")
    assert reference.MARKER in text, "the hand-written model section (§2) is missing"
    assert reference.generated_part(text) == reference.page(), \
        "docs/reference.md is stale: run python -m missionsim.reference --write"


def test_write_keeps_the_hand_written_part(tmp_path):
    page = tmp_path / "reference.md"
    page.write_text("# old tables\n\n" + reference.MARKER + " -->\n\n## The model\nby hand\n")
    reference.write(page)
    text = page.read_text()
    assert text.startswith(reference.page())
    assert text.endswith(reference.MARKER + " -->\n\n## The model\nby hand\n")
    assert "old tables" not in text


def test_the_model_sections_the_code_cites_exist():
    text = PAGE.read_text(encoding="utf-8")
    model = text[text.index(reference.MARKER):]
    for number in range(1, 9):
        assert f"### 2.{number} " in model


def schema_keys() -> set[str]:
    return {f"{section}.{key}" if section else key
            for section, (_cls, keys) in SCHEMA.items() for key in keys}


def test_every_scenario_key_has_an_entry_and_every_entry_a_key():
    documented = set(reference.SCENARIO_KEYS)
    assert schema_keys() - documented == set(), "keys without a meaning on the page"
    assert documented - schema_keys() == set(), "entries for keys the schema does not have"


def test_every_scenario_key_is_on_the_page():
    text = PAGE.read_text(encoding="utf-8")
    for key in schema_keys():
        assert f"| `{key}` |" in text, key


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mission")
    (folder / "tiny.toml").write_text(TINY_SCENARIO)
    result = missionsim.run_mission(missionsim.load_scenario(folder / "tiny.toml"))
    return result.save(folder / "out", figures=False)


@pytest.mark.parametrize("file", ["steps.parquet", "plans.parquet"])
def test_a_missions_parquet_columns_are_exactly_the_documented_ones(mission, file):
    written = list(pd.read_parquet(mission / file).columns)
    assert written == documented(file)  # with no observer: its columns are placeholders


def documented(file: str) -> list[str]:
    """The page's columns of ``file``, without the placeholders of observers' columns."""
    return [c for c in reference.COLUMNS[file] if not c.startswith("<")]


def test_a_missions_summary_keys_are_exactly_the_documented_ones(mission):
    written = json.loads((mission / "summary.json").read_text())
    assert list(written) == documented("summary.json")


def test_every_column_of_a_campaign_is_documented(tmp_path):
    body = '[[case]]\nname = "a"\n[[case]]\nname = "b"\n"cost.w_time" = 1.0\n' \
           '[sweep]\n"vehicle.sensor_range" = [2, 3]\n'
    path = write_campaign(tmp_path, body, replications=1, maps=1)
    runs = missionsim.run_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    runs_doc = reference.COLUMNS["runs.parquet"]
    scalars = set(reference.COLUMNS["summary.json"]) - {"config", "provenance"}
    for column in runs.columns:
        assert column in runs_doc or column in scalars or column in reference.SCENARIO_KEYS, \
            f"runs.parquet column {column!r} is not on the reference page"
    for column in set(runs_doc) - {"<dotted key>", "<summary scalar>"}:
        assert column in runs.columns, f"the page lists {column!r}, which runs.parquet lacks"
    assert {"vehicle.sensor_range", "cost.w_time"} <= set(runs.columns)


def test_nothing_in_the_repository_points_outside_it():
    """The contract lives in docs/reference.md: no file cites a specification or a folder
    beside the repository, which a user who clones it does not have."""
    import re
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    outside = re.compile(r"\.\./shared|SPEC\.md|\bSPEC \d")
    this = Path(__file__).resolve()
    found = []
    for name in files.stdout.splitlines():
        path = ROOT / name
        if path.resolve() == this or not path.is_file() or path.suffix in (".png", ".parquet"):
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found += [f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1)
                  if outside.search(line)]
    assert found == []
