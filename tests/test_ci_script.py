""".ci/run runs the README's test command, read from the README, inside a fresh venv."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / ".ci" / "run"


def readme_block(heading: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(rf"^{heading}.*?^```bash\n(.*?)^```", text, flags=re.M | re.S)
    assert match, heading
    return match.group(1).strip()


def test_the_script_reads_the_readmes_test_command():
    if shutil.which("bash") is None:  # pragma: no cover
        pytest.skip("no bash")
    script = SCRIPT.read_text(encoding="utf-8")
    function = re.search(r"^readme_test_command\(\) \{.*?^\}", script, flags=re.M | re.S)
    assert function, "the script has no readme_test_command"
    out = subprocess.run(["bash", "-c", f"{function.group(0)}\nreadme_test_command"],
                         cwd=ROOT, capture_output=True, text=True, check=True, timeout=60)
    command = readme_block("Run the tests")
    assert out.stdout.strip() == command
    assert "pip install" in command and "pytest" in command


def test_the_script_runs_it_in_a_fresh_venv():
    lines = [line.split("#")[0].strip() for line in
             SCRIPT.read_text(encoding="utf-8").splitlines()]
    code = [line for line in lines if line]
    venv = next(i for i, line in enumerate(code) if line.startswith('python -m venv "$venv"'))
    activate = code.index('source "$venv/bin/activate"')
    run = code.index('bash -euo pipefail -c "$command_line"')
    assert venv < activate < run
    assert not any("--system-site-packages" in line for line in code)
    assert code.index("python -m ruff check .") > activate
    assert code.index("python -m mypy missionsim") > activate
