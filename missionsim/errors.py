"""The one exception family meant for users.

Every error a user can fix by editing their input is a :class:`MissionsimError`; the command
line maps it to exit code 2 and prints its one-line message, never a traceback.
"""

from __future__ import annotations

import contextvars
import os
import traceback
from collections.abc import Iterator
from contextlib import contextmanager


class MissionsimError(Exception):
    """An error the user can fix; its ``str`` is one line for the terminal."""


class ConfigError(MissionsimError):
    """Invalid input: names the file and the (dotted) key at fault."""

    def __init__(self, file: str | os.PathLike | None, key: str | None, message: str) -> None:
        self.file = os.fspath(file) if file is not None else "<scenario>"
        self.key = key
        self.message = message
        where = f"{self.file}: {key}" if key else self.file
        super().__init__(f"{where}: {message}")


class ResultError(MissionsimError):
    """A result file that missionsim did not write or that is broken (a foreign or truncated
    ``runs.parquet``, a mission file that is not the one its summary names); names the file."""


class PluginError(MissionsimError):
    """A plugin broke the contract (a key clash, a bad observer column); names the plugin."""


class RunTimeout(Exception):
    """A mission took longer than its ``limits.run_seconds``: the run failed (exit 1), its
    input was not at fault."""


class FolderInUse(MissionsimError):
    """Another missionsim process holds the lock of an output folder; names the holder."""


def describe(exc: BaseException) -> str:
    """``Type: message`` and where it was raised (the innermost frame of the original error:
    SimPy re-raises a process's exception from its own frame, with the original as cause)."""
    while exc.__cause__ is not None:
        exc = exc.__cause__
    text = f"{type(exc).__name__}: {exc}"
    tb = traceback.extract_tb(exc.__traceback__)
    if tb:
        frame = tb[-1]
        text += f" (at {os.path.basename(frame.filename)}:{frame.lineno} in {frame.name})"
    return text


def os_error_text(exc: OSError) -> str:
    """An OSError as ``path: reason`` (both paths of a rename), without the errno."""
    paths = [os.fsdecode(p) for p in (exc.filename, exc.filename2) if p is not None]
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


#: How messages spell an option: the command line's ``--resume`` or the Python API's
#: ``resume=True`` (the command line sets it around every command).
_SPELLING: contextvars.ContextVar[str] = contextvars.ContextVar("missionsim_spelling",
                                                                default="api")
_API_SPELLING = {"resume": "resume=True", "force": "force=True", "steps": "steps=True",
                 "out": "out", "debug": "--debug", "set": "overrides", "seed": "seed"}


def option(name: str) -> str:
    """An option as the caller writes it: ``--name`` from the command line, the keyword
    argument from Python (``resume=True``)."""
    return f"--{name}" if _SPELLING.get() == "cli" else _API_SPELLING.get(name, name)


@contextmanager
def command_line_spelling() -> Iterator[None]:
    """Messages raised inside name the command line's options."""
    token = _SPELLING.set("cli")
    try:
        yield
    finally:
        _SPELLING.reset(token)
