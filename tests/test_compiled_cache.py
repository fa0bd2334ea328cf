"""Where numba keeps the compiled kernels (``environment.compiled_cache_problem``): the
packages it checks are the ones with cached kernels, and it answers as numba's locators would
(``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the source, the user's cache folder)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import missionsim
from missionsim import environment
from missionsim.environment import COMPILED_PACKAGES, compiled_cache_problem

PACKAGE = Path(missionsim.__file__).resolve().parent


def test_the_checked_packages_are_those_with_cached_kernels():
    cached = {p.parent.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")
              if re.search(r"cache\s*=\s*True", p.read_text(encoding="utf-8"))
              and p.parent != PACKAGE}
    assert cached == set(COMPILED_PACKAGES)


def _package(tmp_path: Path, blocked: bool) -> Path:
    """A package tree whose kernel folders can (or, a file in the way, cannot) hold a
    ``__pycache__``."""
    root = tmp_path / "pkg"
    for sub in COMPILED_PACKAGES:
        (root / sub).parent.mkdir(parents=True, exist_ok=True)
    for sub in COMPILED_PACKAGES:
        target = root / sub / "__pycache__"
        if blocked and sub == "world":
            (root / sub).write_text("a file where the folder should be")
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
    return root


@pytest.fixture
def no_user_cache(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file" / "cache"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)


def test_a_writable_tree_is_enough(tmp_path, no_user_cache):
    assert compiled_cache_problem(_package(tmp_path, blocked=False)) is None


def test_nowhere_to_write_names_the_places_and_the_fix(tmp_path, no_user_cache):
    root = _package(tmp_path, blocked=True)
    problem = compiled_cache_problem(root)
    assert problem == ("numba cannot keep the compiled kernels: none of "
                       f"{root / 'world' / '__pycache__'}, {tmp_path / 'file' / 'cache' / 'numba'}"
                       " is writable; set NUMBA_CACHE_DIR to a folder this user can write")


def test_a_user_cache_or_numba_cache_dir_is_enough(tmp_path, monkeypatch, no_user_cache):
    root = _package(tmp_path, blocked=True)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba" / "deep"))  # made by numba
    assert compiled_cache_problem(root) is None
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "home-cache"))
    assert compiled_cache_problem(root) is None


def test_an_unusable_numba_cache_dir_falls_back_as_numba_does(tmp_path, monkeypatch,
                                                               no_user_cache):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "file" / "numba"))
    assert compiled_cache_problem(_package(tmp_path, blocked=False)) is None
    problem = compiled_cache_problem(_package(tmp_path / "b", blocked=True))
    assert problem is not None and problem.startswith(
        f"numba cannot keep the compiled kernels: none of NUMBA_CACHE_DIR={tmp_path}/file/numba, ")


def test_the_running_package_can_cache():
    """This checkout (the suite compiles into it) passes the check that run and campaign make."""
    assert environment.compiled_cache_problem() is None
