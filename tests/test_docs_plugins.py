"""docs/plugins.md's tutorial works as written: its files, put in a fresh folder, make a plugin
that passes its own tests and runs the tutorial's scenario."""

from __future__ import annotations

import os
import re
import site
import subprocess
import sys
import textwrap
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "plugins.md"
#: pytest plugins installed here that are neither the tutorial's nor missionsim's: each loads in
#: every pytest process (hypothesis' alone ~1.7 s of CPU) and none is what these tests try
NOT_THE_TUTORIALS = ["-p", "no:hypothesispytest", "-p", "no:benchmark", "-p", "no:xdist"]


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


def _tutorial_package(tmp_path: Path) -> Path:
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
    return pkg


def test_the_tutorial_plugin_passes_its_tests_and_runs_its_scenario(tmp_path):
    pkg = _tutorial_package(tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pkg), str(ROOT)])}
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          *NOT_THE_TUTORIALS, "tests"], cwd=pkg, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "4 passed" in run.stdout


def venv_seeing_this_one(path: Path) -> Path:
    """A fresh virtual environment at ``path`` that also sees every package this interpreter
    sees (its site folders, added by a .pth file, with their own .pth files: editable installs
    included); returns its python.  What is installed there stays there.

    Not ``python -m venv --system-site-packages``: from inside a virtual environment that sees
    the base interpreter's packages, not this environment's (issue 19: the README's test
    command then failed in a venv with ``No module named 'rich'``)."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(path)], check=True,
                   timeout=120)
    python = path / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"], check=True,
                             capture_output=True, text=True, timeout=60).stdout.strip()
    here = [*site.getsitepackages(), *([site.getusersitepackages()] if site.ENABLE_USER_SITE
                                        else [])]
    lines = [f"import site; site.addsitedir({d!r})" for d in here if os.path.isdir(d)]
    (Path(purelib) / "_the_parent_environment.pth").write_text("\n".join(lines) + "\n")
    return python


def test_a_venv_seeing_this_one_imports_what_this_one_does(tmp_path):
    python = venv_seeing_this_one(tmp_path / "venv")
    probe = ("import sys, rich, pluggy, missionsim; "
             "print(sys.prefix); print(missionsim.__file__)")
    out = subprocess.run([str(python), "-c", probe], capture_output=True, text=True,
                         timeout=120, env={k: v for k, v in os.environ.items()
                                           if k != "PYTHONPATH"}, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    prefix, module = out.stdout.split()
    assert Path(prefix) == tmp_path / "venv"  # installs go there, not here
    import missionsim

    if "PYTHONPATH" not in os.environ:  # the missionsim this interpreter has installed
        assert Path(module) == Path(missionsim.__file__)


def test_the_tutorial_in_its_own_order_the_tests_pass_once_the_package_is_installed(tmp_path):
    """The tutorial's order: write the test, install the package (its entry point now registers
    the plugin), run the test, whose missionsim_use(missionsim_wear) then finds it registered.
    In a virtual environment of its own that sees this one's packages, so nothing here is
    installed for the other tests."""
    pkg = _tutorial_package(tmp_path)
    python = venv_seeing_this_one(tmp_path / "venv")
    install = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "-e",
                              str(pkg)],
                             capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stdout + install.stderr
    listed = subprocess.run([str(python), "-m", "missionsim.cli", "plugins"],
                            capture_output=True, text=True, timeout=120)
    assert "missionsim_wear" in listed.stdout and "wear" in listed.stdout
    run = subprocess.run([str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          *NOT_THE_TUTORIALS, "tests"], cwd=pkg, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "4 passed" in run.stdout
