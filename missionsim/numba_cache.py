"""numba's cache of missionsim's kernels, invalidated by the files a kernel depends on.

numba keys a ``cache=True`` kernel on its own source file only.  A kernel that calls a kernel
of another module, or reads a constant of another module (the Paris law's floors in
``health/paris.py``, ``censor1`` in ``health/base.py``), keeps that code compiled in: after an
edit of the other module, the cache would go on giving the old numbers, silently.

:func:`install` puts locators in front of numba's own that find the same folders
(``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the source, the user's cache) for the files
under a registered root (missionsim's package, and any a plugin registers), and stamp each
file with its own bytes and the bytes of every module of that root it imports, transitively
(:func:`dependency_digest`).  Any edit of a kernel's file or of one it imports then compiles
that kernel again.  Files outside the roots are left to numba's locators.  A kernel module
calls ``numba_cache.install()`` after ``import numba`` and before its first cached kernel; a
test keeps every such module in step.
"""

from __future__ import annotations

import hashlib
import os
import re
import warnings
from collections.abc import Iterable
from functools import cache
from pathlib import Path

#: The folders whose files get the stamp of their imports (each with its package name)
ROOTS: dict[str, str] = {os.path.dirname(os.path.realpath(__file__)): "missionsim"}

_THIS = os.path.realpath(__file__)

#: A top-level import (the imports in functions run later: a compiled kernel never sees them)
_IMPORT = re.compile(r"^(?:from[ \t]+([\w.]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n]+)"
                     r"|import[ \t]+([\w., \t]+))", re.MULTILINE)


@cache
def _module_file(root: str, package: str, dotted: str) -> str | None:
    """The file of module ``dotted`` when it is ``package`` or under it, else None."""
    if dotted == package:
        parts: list[str] = []
    elif dotted.startswith(package + "."):
        parts = dotted.split(".")[1:]
    else:
        return None
    here = os.path.join(root, *parts)
    if os.path.isfile(init := os.path.join(here, "__init__.py")):
        return init
    return here + ".py" if parts and os.path.isfile(here + ".py") else None


def _file_bytes(path: str) -> bytes:
    with open(path, "rb") as f:
        return f.read()


@cache
def _file_digest(path: str) -> bytes:
    return hashlib.sha256(_file_bytes(path)).digest()


@cache
def _imports(path: str, root: str, package: str) -> tuple[str, ...]:
    """The files of ``package`` that ``path`` imports at its top level: ``import a.b`` names
    ``a/b``; ``from a.b import c`` names ``a/b/c`` when ``c`` is a module, else ``a/b``."""
    with open(path, encoding="utf-8") as f:
        return tuple(_scan(f.read(), root, package))


def _scan(text: str, root: str, package: str) -> Iterable[str]:
    for match in _IMPORT.finditer(text):
        source, names, plain = match.groups()
        if plain:
            dotted = [n.split(" as ")[0].strip() for n in plain.split(",")]
        else:
            listed = [n.split("#")[0].split(" as ")[0].strip(" \t\n()") for n in
                      names.split("\n") for n in n.split(",")]
            submodules = [f"{source}.{n}" for n in listed if n]
            found = [m for m in submodules if _module_file(root, package, m) is not None]
            dotted = found + ([source] if len(found) < len(submodules) else [])
        for name in dotted:
            file = _module_file(root, package, name)
            if file is not None and file != _THIS:  # the stamp's own code holds no kernel
                yield file


#: Files whose kernels take other modules' compiled functions as arguments (the filters' loops
#: over a model's equations): a kernel compiled for a model's function holds that function's
#: code, so their stamp also covers every file of the roots that imports them (the models'
#: modules), transitively (:func:`takes_functions`).
GENERIC: set[str] = set()


def takes_functions(py_file: str) -> None:
    """Mark ``py_file`` (a kernel module's ``__file__``) as one whose kernels are compiled for
    functions passed in from the modules that import it (:data:`GENERIC`)."""
    GENERIC.add(os.path.realpath(py_file))
    dependency_digest.cache_clear()


@cache
def _root_files(root: str) -> tuple[str, ...]:
    """Every Python file under ``root``."""
    return tuple(sorted(os.path.join(here, name) for here, _, names in os.walk(root)
                        for name in names if name.endswith(".py")))


@cache
def dependency_digest(py_file: str) -> str:
    """SHA-256 over ``py_file`` and every file of its root it imports, transitively, in a fixed
    order (for a :data:`GENERIC` file, also every file of the roots that imports it, with
    their imports); "" for a file outside the roots."""
    path = os.path.realpath(py_file)
    root = _root_of(path)
    if root is None:
        return ""
    seen: set[str] = set()
    todo = [path]
    if path in GENERIC:  # the modules whose functions its kernels are compiled for
        stem = os.path.splitext(os.path.basename(path))[0].encode()
        todo.extend(f for r, pkg in ROOTS.items() for f in _root_files(r)
                    if stem in _file_bytes(f) and path in _imports(f, r, pkg))
    while todo:
        here = todo.pop()
        if here not in seen:
            seen.add(here)
            home = _root_of(here) or root
            todo.extend(_imports(here, home, ROOTS[home]))
    digest = hashlib.sha256()
    for file in sorted(seen):
        home = _root_of(file) or root
        name = ROOTS[home] + "/" + os.path.relpath(file, home).replace(os.sep, "/")
        digest.update(name.encode() + b"\0")
        digest.update(_file_digest(file))
    return digest.hexdigest()


def _root_of(path: str) -> str | None:
    """The root of :data:`ROOTS` that holds ``path`` (a real path), or None."""
    return next((r for r in ROOTS if path.startswith(r + os.sep)), None)


def clear_caches() -> None:
    """Forget the files read and the digests computed (a root was added, or files changed)."""
    for cached in (dependency_digest, _imports, _module_file, _file_digest, _root_files):
        cached.cache_clear()


def _stamped(base: type) -> type:
    """``base`` (a numba locator) for the files under :data:`ROOTS`, stamped with
    :func:`dependency_digest` beside numba's own stamp of the file."""

    class Stamped(base):  # type: ignore[misc,valid-type]
        @classmethod
        def from_function(cls, py_func, py_file):
            if not dependency_digest(py_file):
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return super().get_source_stamp(), dependency_digest(self._py_file)

    Stamped.__name__ = Stamped.__qualname__ = f"Stamped{base.__name__}"
    return Stamped


def install(root: str | Path | None = None, package: str | None = None) -> None:
    """Put the stamped locators first in numba's list (once), and add ``root`` (a plugin's
    package folder, named ``package``) to the stamped roots."""
    if root is not None:
        resolved = os.path.realpath(root)
        if resolved not in ROOTS:
            ROOTS[resolved] = package or os.path.basename(resolved)
            clear_caches()
    from numba.core import caching

    # numba >= 0.61 names them without the underscore
    def named(name: str) -> type | None:
        found = getattr(caching, name, None) or getattr(caching, f"_{name}", None)
        return found if isinstance(found, type) else None

    impl = named("CacheImpl")
    bases = [named(n) for n in
             ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    if impl is None or not hasattr(impl, "_locator_classes") or None in bases:
        warnings.warn("this numba has other cache locators: a missionsim kernel's cache is "
                      "keyed on its own file only", stacklevel=2)
        return
    current = impl._locator_classes  # type: ignore[attr-defined]
    if any(getattr(c, "_missionsim", False) for c in current):
        return
    stamped = [_stamped(b) for b in bases if b is not None]
    for cls in stamped:
        cls._missionsim = True  # type: ignore[attr-defined]
    impl._locator_classes = [*stamped, *current]  # type: ignore[attr-defined]
