"""docs/plugins.md's tutorial works as written: its files, put in a fresh folder, make a plugin
that passes its own tests and runs the tutorial's scenario."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "plugins.md"


def tutorial_files() -> dict[str, str]:
    """The code blocks of the tutorial tagged ``file=PATH``."""
    blocks = re.findall(r"^```\w+ file=(\S+)\n(.*?)^```", DOC.read_text(), flags=re.M | re.S)
    return dict(blocks)


def test_the_tutorial_has_its_files():
    assert set(tutorial_files()) == {"missionsim_wear/__init__.py", "tests/test_wear.py",
                                     "pyproject.toml", "scenario.toml"}


def test_the_entry_point_names_the_module():
    project = tomllib.loads(tutorial_files()["pyproject.toml"])
    assert project["project"]["entry-points"]["missionsim"] == {"missionsim_wear":
                                                                 "missionsim_wear"}


def test_the_tutorial_plugin_passes_its_tests_and_runs_its_scenario(tmp_path):
    pkg = tmp_path / "missionsim-wear"
    for name, text in tutorial_files().items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(text)
    (pkg / "tests" / "test_scenario.py").write_text(textwrap.dedent('''
        from pathlib import Path
        import missionsim
        import missionsim_wear

        def test_the_tutorial_scenario(missionsim_use):
            missionsim_use(missionsim_wear)
            sc = missionsim.load_scenario(Path(__file__).parents[1] / "scenario.toml")
            result = missionsim.run_mission(sc)
            assert result.summary["outcome"] == "goal_reached"
            assert result.summary["config"]["fault"]["wear_rate"] == 0.08
        '''))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pkg), str(ROOT)])}
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests"], cwd=pkg, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "4 passed" in run.stdout
