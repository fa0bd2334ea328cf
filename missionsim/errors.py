"""The one exception family meant for users.

Every error a user can fix by editing their input is a :class:`MissionsimError`; the command
line maps it to exit code 2 and prints its one-line message, never a traceback.
"""

from __future__ import annotations

import os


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


class PluginError(MissionsimError):
    """A plugin broke the contract (a key clash, a bad observer column); names the plugin."""
