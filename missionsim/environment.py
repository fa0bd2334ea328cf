"""The ``MISSIONSIM_*`` settings of the environment, read strictly.

A bad setting is a :class:`~missionsim.errors.MissionsimError` (one line, exit 2) raised when
the command starts (:func:`check_environment`), not a traceback in the middle of a mission or a
failed run in every campaign worker.  The plugin settings (``MISSIONSIM_PLUGINS``,
``MISSIONSIM_BLOCK_PLUGINS``) are checked where the plugin manager is built.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from missionsim.errors import MissionsimError

#: Caps the threads of a compiled kernel (campaign workers set it to 1).
THREADS_ENV = "MISSIONSIM_THREADS"

_DIGITS = re.compile(r"[0-9]+")


def strict_int(text: str) -> int:
    """The decimal integer ``text`` (an optional sign, digits only: no ``1_0``, no spaces);
    ValueError otherwise."""
    body = text[1:] if text[:1] in "+-" else text
    if not _DIGITS.fullmatch(body):
        raise ValueError(f"not a decimal integer: {text!r}")
    return int(text)


def thread_cap() -> int | None:
    """The thread count ``MISSIONSIM_THREADS`` asks for; None when it is not set."""
    raw = os.environ.get(THREADS_ENV)
    if raw is None or raw == "":
        return None
    try:
        value = strict_int(raw)
    except ValueError:
        value = 0
    if value < 1:
        raise MissionsimError(f"{THREADS_ENV}: expected a positive whole number of threads, "
                              f"got {raw!r}")
    return value


def check_environment() -> None:
    """Raise the MissionsimError of the first bad ``MISSIONSIM_*`` setting."""
    thread_cap()


#: The packages whose modules hold numba kernels compiled with ``cache=True`` (a test keeps
#: this in step with the sources)
COMPILED_PACKAGES = ("health", "planning", "planning/fields", "world")
CACHE_DIR_ENV = "NUMBA_CACHE_DIR"


def _can_write(folder: Path) -> bool:
    """Whether ``folder`` could be made (if missing) and written: its nearest ancestor that
    can be seen is a writable, searchable folder.  Nothing is created."""
    here = folder
    while not os.path.isdir(here):
        if os.path.lexists(here) or here.parent == here:  # a file in the way, or no root
            return False
        here = here.parent
    return os.access(here, os.W_OK | os.X_OK)


def compiled_cache_problem(package: Path | None = None) -> str | None:
    """Why numba could not keep missionsim's compiled kernels, or None when it can.

    numba caches a kernel in the first writable place of ``NUMBA_CACHE_DIR``, the
    ``__pycache__`` beside the kernel's source and the user's cache folder; with none it raises
    "cannot cache function" at the kernel's first use, in the middle of a mission or in every
    campaign worker.  This asks the same question before anything runs (a system-wide install
    run by an account without a home is the usual case)."""
    root = package or Path(__file__).resolve().parent
    chosen = os.environ.get(CACHE_DIR_ENV)
    if chosen and _can_write(Path(chosen)):
        return None
    beside = [root / sub / "__pycache__" for sub in COMPILED_PACKAGES]
    unwritable = [p for p in beside if not _can_write(p)]
    if not unwritable:
        return None
    from numba.misc.appdirs import AppDirs  # only here: numba's own choice of user folder

    user = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    if _can_write(user):
        return None
    tried = (f"{CACHE_DIR_ENV}={chosen}, " if chosen else "") + f"{unwritable[0]}, {user}"
    return (f"numba cannot keep the compiled kernels: none of {tried} is writable; set "
            f"{CACHE_DIR_ENV} to a folder this user can write")


def check_compiled_cache() -> None:
    """Raise a MissionsimError (one line, exit 2) when numba could not cache the kernels."""
    problem = compiled_cache_problem()
    if problem:
        raise MissionsimError(problem)
