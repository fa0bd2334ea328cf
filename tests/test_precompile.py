"""``missionsim compile`` (missionsim.precompile): its missions cover the kernels that the
shipped scenarios use, so that a run after it compiles nothing, and bad input is one line."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from missionsim.precompile import compile_kernels, is_compiled

ROOT = Path(__file__).resolve().parents[1]

#: Runs missions of SCENARIOS in a fresh process and prints the kernels numba compiled there.
_PROBE = textwrap.dedent("""
    import sys
    from numba.core import event
    compiled = []
    class Listener(event.Listener):
        def on_start(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)
        def on_end(self, ev):
            pass
    event.register("numba:compile", Listener())
    import missionsim
    for path in sys.argv[1:]:
        missionsim.run_mission(missionsim.load_scenario(path))
    print(",".join(sorted(set(q for q in compiled if "<locals>" not in q))))
""")

SCENARIOS = ["scenarios/paper/s1_time.toml", "scenarios/paper/s4_weighted.toml",
             "scenarios/table1_base.toml"]


@pytest.fixture(scope="module")
def compiled():
    """The warm-up done (it loads what the suite's warm-up compiled already)."""
    return compile_kernels(2)


def test_after_compile_the_shipped_scenarios_compile_nothing(compiled):
    assert compiled.groups >= 2 and is_compiled()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    out = subprocess.run([sys.executable, "-c", _PROBE, *SCENARIOS], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600, check=True)
    assert out.stdout.strip() == ""  # no kernel compiled: each came from the cache


def test_the_probe_sees_a_kernel_compiled(tmp_path):
    """The probe above can fail: a kernel of its own, cached nowhere, is reported."""
    probe = _PROBE.replace("import missionsim\n", textwrap.dedent("""
        import numba
        @numba.njit
        def fresh_kernel(x):
            return x + 1
        fresh_kernel(1)
        import missionsim
    """))
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                         text=True, timeout=600, check=True)
    assert out.stdout.strip() == "fresh_kernel"


def test_compile_refuses_no_processes_in_one_line():
    out = subprocess.run([sys.executable, "-m", "missionsim", "compile", "--processes", "0"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "missionsim: error: --processes: must be at least 1, got 0"]


def test_a_failing_group_is_named(monkeypatch):
    """A group whose process fails stops the compile with its last line of error."""
    from missionsim import precompile

    def failing(index, stderr=subprocess.DEVNULL):
        code = f"import sys; print('warming', file=sys.stderr); sys.exit('group {index} broke')"
        return subprocess.Popen([sys.executable, "-c", code], stderr=stderr, text=True)

    monkeypatch.setattr(precompile, "start_group", failing)
    with pytest.raises(RuntimeError, match=r"^compiling group 0 failed: group 0 broke$"):
        precompile.compile_kernels(1)


@pytest.mark.parametrize("terminal, cached", [(True, False), (True, True), (False, False)])
def test_a_run_on_a_terminal_says_when_it_compiles(terminal, cached, tmp_path, monkeypatch):
    """The notice: on a terminal, when the cache lacks the one-call replan; never in a pipe."""
    import io

    from rich.console import Console

    from missionsim import cli, precompile

    monkeypatch.setattr(precompile, "is_compiled", lambda: cached)
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=terminal, width=200)
    args = cli._parser().parse_args(["run", str(ROOT / "scenarios/paper/s1_time.toml"),
                                     "--out", str(tmp_path / "m")])
    assert cli._cmd_run(args, console) == 0
    said = "compiling missionsim's kernels for this machine, once" in buffer.getvalue()
    assert said == (terminal and not cached)
