"""numba's cache of a kernel follows the files it imports (``missionsim.numba_cache``): a kernel
that reads another module's constant is compiled again when that module changes, where numba
alone would load the old code from its cache."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import missionsim
from missionsim import numba_cache

PACKAGE = Path(missionsim.__file__).resolve().parent


def test_every_module_with_cached_kernels_installs_the_stamp_first():
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        first = re.search(r"^\s*@numba\.\w+\([^)]*cache\s*=\s*True", text, re.MULTILINE)
        first = first or re.search(r"numba\.\w+\([^)]*cache\s*=\s*True", text)
        if first is None or path.name in ("numba_cache.py", "environment.py"):
            continue
        install = text.find("\nnumba_cache.install()")
        assert 0 <= install < first.start(), f"{path}: numba_cache.install() before its kernels"


def _files(root: Path, files: dict[str, str]) -> Path:
    """The package folder ``root`` with an empty ``__init__.py`` and ``files`` (name: text)."""
    root.mkdir()
    for name, text in {"__init__.py": "", **files}.items():
        (root / name).write_text(text)
    return root


def _fresh_digest(path: str) -> str:
    """:func:`numba_cache.dependency_digest` of ``path`` read from the files as they are now."""
    numba_cache.clear_caches()
    return numba_cache.dependency_digest(path)


def _package(tmp_path: Path) -> Path:
    """pkg/: a kernel that returns a constant of another module (read at compile time), a
    module it imports only inside a function, and one it does not import."""
    root = _files(tmp_path / "pkg", {"consts.py": "K = 2.0\n", "later.py": "L = 1\n",
                                     "other.py": "X = 1\n"})
    (root / "kern.py").write_text(textwrap.dedent("""\
        import os

        import numba

        from missionsim import numba_cache
        from pkg.consts import K

        numba_cache.install(os.path.dirname(os.path.abspath(__file__)), "pkg")


        @numba.njit(cache=True)
        def f():
            return K


        def g():
            from pkg import later
            return later.L
        """))
    return root


def test_the_digest_follows_top_level_imports_only(tmp_path):
    root = _package(tmp_path)
    numba_cache.install(root, "pkg")
    kern = str(root / "kern.py")

    def digest() -> str:
        return _fresh_digest(kern)

    first = digest()
    (root / "other.py").write_text("X = 2\n")
    (root / "later.py").write_text("L = 2\n")
    assert digest() == first  # not imported at the top: no kernel can see it
    (root / "consts.py").write_text("K = 3.0\n")
    assert digest() != first
    assert numba_cache.dependency_digest(str(tmp_path / "elsewhere.py")) == ""


def test_a_kernel_is_compiled_again_when_a_module_it_imports_changes(tmp_path):
    root = _package(tmp_path)
    cache = tmp_path / "cache"
    environ = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(PACKAGE.parent)]),
               "NUMBA_CACHE_DIR": str(cache)}

    def value() -> str:
        out = subprocess.run([sys.executable, "-c", "import pkg.kern; print(pkg.kern.f())"],
                             capture_output=True, text=True, env=environ, cwd=tmp_path,
                             timeout=300)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip()

    assert value() == "2.0"
    assert any(cache.rglob("*.nbi"))  # numba cached it
    (root / "consts.py").write_text("K = 3.0\n")
    assert value() == "3.0"  # numba alone keys the cache on kern.py and would answer 2.0


def test_a_loop_module_that_takes_functions_is_stamped_with_its_importers(tmp_path):
    """A module marked ``takes_functions`` (the filters' loops, compiled for a model's
    equation) gets a stamp over the modules of the roots that import it (the models'), with
    their imports; an unmarked module's stamp does not move when an importer changes.  (With
    the loops' stamp over their own imports only, an edit of the Paris law's kernels once left
    its threaded EKF binding crashing on the old cache, in tests/test_compiled_vs_reference.py.)"""
    root = _files(tmp_path / "gen", {"loops.py": "import numba\n", "plain.py": "import numba\n",
                                     "model.py": "from gen import loops, plain\nSTEP = 2.0\n",
                                     "unrelated.py": "X = 1\n"})
    numba_cache.install(root, "gen")
    loops, plain = str(root / "loops.py"), str(root / "plain.py")
    digest = _fresh_digest

    before_plain = digest(plain)
    numba_cache.takes_functions(loops)
    try:
        before = digest(loops)
        (root / "unrelated.py").write_text("X = 2\n")
        assert digest(loops) == before  # it does not import loops
        (root / "model.py").write_text("from gen import loops, plain\nSTEP = 3.0\n")
        assert digest(loops) != before  # an importer: its functions go into the loops
        assert digest(plain) == before_plain  # not marked: its own imports only
    finally:
        numba_cache.GENERIC.discard(os.path.realpath(loops))
        numba_cache.dependency_digest.cache_clear()
