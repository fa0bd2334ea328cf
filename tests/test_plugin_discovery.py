"""Discovery: built-ins and installed packages through the entry-point group ``missionsim``,
blocking by name (``MISSIONSIM_BLOCK_PLUGINS``), and the errors and listing users see."""

from __future__ import annotations

import importlib.metadata as md
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import missionsim
from missionsim import plugins
from missionsim.cli import main

ROOT = Path(__file__).resolve().parents[1]

PLUGIN_SOURCE = '''\
"""A throwaway plugin: a cost function that prefers the slowest plan, and an observer."""
from missionsim.hookspecs import hookimpl
from missionsim.planning.costs import WeightedCost


class Slowest(WeightedCost):
    name = "slowest"

    def score(self, time, terrain, prognosis):
        return -time


@hookimpl
def missionsim_register_cost_functions(register):
    register("slowest", Slowest)


@hookimpl
def missionsim_mission_finished(mission, summary):
    return {"throwaway_seen": True}
'''


def install_throwaway(site: Path, name: str = "throwaway_plugin", version: str = "0.3") -> Path:
    """Install a plugin package into ``site`` the way an installer does: the module and a
    ``.dist-info`` with METADATA, entry_points.txt (group ``missionsim``) and RECORD."""
    (site / name).mkdir(parents=True)
    (site / name / "__init__.py").write_text(PLUGIN_SOURCE)
    info = site / f"{name}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name.replace('_', '-')}\n"
                                   f"Version: {version}\n")
    (info / "entry_points.txt").write_text(f"[missionsim]\n{name} = {name}\n")
    (info / "RECORD").write_text(f"{name}/__init__.py,,\n{info.name}/METADATA,,\n")
    return site


@pytest.fixture
def throwaway(tmp_path, monkeypatch):
    site = install_throwaway(tmp_path / "site")
    monkeypatch.syspath_prepend(str(site))
    plugins.reset()
    try:
        yield site
    finally:
        sys.modules.pop("throwaway_plugin", None)
        plugins.reset()


def small(**dotted):
    return missionsim.load_scenario({"name": "t", "map": {"width": 10, "height": 8, "seed": 5},
                                     "vehicle": {"start": [1, 1], "goal": [9, 7]},
                                     "fault": {"critical": 1e9}, **dotted})


def test_an_installed_package_is_found_and_used(throwaway):
    assert "slowest" in plugins.available_names("cost_function")
    assert plugins.registry().owners[("cost_function", "slowest")] == "throwaway_plugin"
    result = missionsim.run_mission(small(cost={"method": "slowest"}))
    assert (result.plans.speed == 0.2).all()  # the slowest plans won
    assert result.summary["throwaway_seen"] is True
    info = {i.name: i for i in plugins.describe()}["throwaway_plugin"]
    assert (info.origin, info.distribution, info.version) == ("entry point", "throwaway-plugin",
                                                             "0.3")
    assert info.observers == ("missionsim_mission_finished",)
    assert info.components == (("cost_function", "slowest", 'cost.method = "slowest"', ()),)


def test_blocking_by_name(throwaway, monkeypatch):
    monkeypatch.setenv("MISSIONSIM_BLOCK_PLUGINS", " throwaway_plugin , missionsim.health.particle")
    plugins.reset()
    assert "slowest" not in plugins.available_names("cost_function")
    assert "particle" not in plugins.available_names("prognoser")
    assert "ekf" in plugins.available_names("prognoser")
    result = missionsim.run_mission(small())
    assert "throwaway_seen" not in result.summary


def test_a_blocked_component_is_an_unknown_name_with_exit_2(throwaway, monkeypatch, tmp_path,
                                                           capsys):
    monkeypatch.setenv("MISSIONSIM_BLOCK_PLUGINS", "throwaway_plugin")
    plugins.reset()
    path = tmp_path / "s.toml"
    path.write_text('[cost]\nmethod = "slowest"\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"missionsim: error: {path}: cost.method: unknown cost function 'slowest' "
                   "(available: chance, cvar, weighted)")


def test_the_builtins_are_entry_points_of_missionsim_too():
    """The built-ins sit in the same group; DEFAULT_PLUGINS also registers them from a source
    tree, under the same names, so either way each is registered once."""
    try:
        dist = md.distribution("missionsim")
    except md.PackageNotFoundError:  # pragma: no cover
        pytest.skip("missionsim is not installed")
    eps = {ep.name: ep.value for ep in dist.entry_points if ep.group == "missionsim"}
    assert eps == {name: name for name in plugins.DEFAULT_PLUGINS}
    pm = plugins.get_plugin_manager()
    for name in plugins.DEFAULT_PLUGINS:
        assert pm.get_plugin(name) is not None


def test_cli_lists_plugins_and_what_they_register(throwaway, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "250")
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    for text in ("throwaway_plugin", "throwaway-plugin 0.3 (entry point)", 'cost.method = "slowest"',
                 "mission_finished", "missionsim.health.particle", "prognosis.resample_threshold",
                 'fault.model = "exponential"'):
        assert text in out, text
    # every own key with its default, bounds and meaning
    assert re.search(r"\| fault\.offset +\| 1 +\| > 0 +\| level c from which growth starts",
                     out), out
    assert re.search(r"\| prognosis\.resample_threshold +\| 0\.5 +\| > 0, <= 1 +\| resample when",
                     out)


def test_cli_plugins_fits_the_width_columns_asks_for(throwaway, capsys, monkeypatch):
    """In a pipe (a notebook's !missionsim plugins) too; cells are folded, never cut."""
    monkeypatch.setenv("COLUMNS", "90")
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert max(map(len, out.splitlines())) <= 90
    assert "throwaway_plugin" in out and re.search(r"\| default +\|", out)
    monkeypatch.delenv("COLUMNS")
    assert main(["plugins"]) == 0
    wide = capsys.readouterr().out
    assert max(map(len, wide.splitlines())) > 90  # its natural width: every name whole
    assert "missionsim.health.particle" in wide


def test_a_mission_runs_with_the_package_in_a_fresh_process(tmp_path):
    """A separate interpreter whose environment has the package installed (on its path)."""
    site = install_throwaway(tmp_path / "site")
    scenario = tmp_path / "s.toml"
    scenario.write_text(textwrap.dedent("""\
        name = "throwaway"
        [map]
        width = 10
        height = 8
        [vehicle]
        start = [1, 1]
        goal = [9, 7]
        [cost]
        method = "slowest"
        """))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)]),
           "COLUMNS": "200"}
    env.pop("MISSIONSIM_BLOCK_PLUGINS", None)
    run = subprocess.run([sys.executable, "-m", "missionsim", "run", str(scenario), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    summary = (tmp_path / "out" / "summary.json").read_text()
    assert '"throwaway_seen": true' in summary
    listing = subprocess.run([sys.executable, "-m", "missionsim", "plugins"], capture_output=True,
                             text=True, env=env, cwd=tmp_path, timeout=120)
    assert listing.returncode == 0 and "throwaway-plugin 0.3" in listing.stdout


def test_a_plugin_module_that_raises_on_import_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    from missionsim import plugins
    from missionsim.cli import main

    (tmp_path / "boom_plugin.py").write_text('raise RuntimeError("boom")\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "boom_plugin")
    plugins.reset()
    try:
        assert main(["plugins"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert "MISSIONSIM_PLUGINS" in err and "boom_plugin" in err and "RuntimeError" in err
    finally:
        plugins.reset()


def test_a_failed_runs_error_names_the_original_frame():
    import simpy

    from missionsim.campaign.worker import describe

    def process(env):
        yield env.timeout(1)
        raise ValueError("inside the plugin")

    env = simpy.Environment()
    env.process(process(env))
    try:
        env.run()
    except ValueError as exc:
        text = describe(exc)
    assert text.startswith("ValueError: inside the plugin")
    assert "test_plugin_discovery.py" in text  # not simpy's core.py


def test_a_broken_entry_point_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    from missionsim.cli import main

    site = tmp_path / "site"
    info = site / "broken_pkg-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-pkg\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[missionsim]\nbroken = no_such_module_xyz\n")
    (info / "RECORD").write_text(f"{info.name}/METADATA,,\n")
    monkeypatch.syspath_prepend(str(site))
    plugins.reset()
    try:
        assert main(["plugins"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert "broken" in err and "no_such_module_xyz" in err and "broken-pkg" in err
        # blocking it by name makes missionsim usable again
        monkeypatch.setenv("MISSIONSIM_BLOCK_PLUGINS", "broken")
        plugins.reset()
        assert main(["plugins"]) == 0
    finally:
        plugins.reset()


def test_a_missionsim_plugins_module_in_the_current_folder_needs_no_pythonpath(tmp_path):
    """The console script's import path does not hold the current folder; the lookup adds it."""
    (tmp_path / "here_observer.py").write_text(
        "from missionsim.hookspecs import hookimpl\n\n@hookimpl\n"
        "def missionsim_mission_finished(mission, summary):\n    return {'seen_here': True}\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text('[map]\nwidth = 10\nheight = 8\n[vehicle]\nstart = [1, 1]\n'
                        'goal = [9, 7]\n')
    # as the console script runs: sys.path[0] is its bin folder, not the current folder
    code = ("import sys; sys.path[0] = sys.prefix; from missionsim.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    env = {**os.environ, "MISSIONSIM_PLUGINS": "here_observer", "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-c", code, "run", str(scenario), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert '"seen_here": true' in (tmp_path / "out" / "summary.json").read_text()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = subprocess.run([sys.executable, "-c", code, "plugins"], capture_output=True,
                         text=True, env=env, cwd=elsewhere, timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().endswith(
        f"MISSIONSIM_PLUGINS: cannot import plugin module 'here_observer': "
        f"ModuleNotFoundError: No module named 'here_observer' (looked on the import path "
        f"and in the current folder {elsewhere}; put the module's folder on PYTHONPATH, or "
        f"run from that folder)"), run.stderr
