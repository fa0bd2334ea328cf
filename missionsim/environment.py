"""The ``MISSIONSIM_*`` settings of the environment, read strictly.

A bad setting is a :class:`~missionsim.errors.MissionsimError` (one line, exit 2) raised when
the command starts (:func:`check_environment`), not a traceback in the middle of a mission or a
failed run in every campaign worker.  The plugin settings (``MISSIONSIM_PLUGINS``,
``MISSIONSIM_BLOCK_PLUGINS``) are checked where the plugin manager is built.
"""

from __future__ import annotations

import os
import re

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
