"""One writer per output folder: an OS file lock on ``DIR/.missionsim.lock``.

A campaign and a mission take the lock of their folder before they change anything in it and
hold it until they are done; a second writer gets :class:`~missionsim.errors.FolderInUse`
(exit 2) naming the holder.  The lock is ``flock(2)``: the kernel releases it when its holder
exits, however it exits (SIGKILL included), so a stale lock file never blocks a resume.  The
file holds who took the lock (pid, host, command, time) and is removed on release.

Worker processes forked while the lock is held close their copy of it, so that a campaign
killed with SIGKILL frees its folder even while its workers finish their last run.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from types import TracebackType

from missionsim.errors import FolderInUse, MissionsimError, option

LOCK_NAME = ".missionsim.lock"

#: The lock descriptors this process holds (closed in a forked child).
_HELD: set[int] = set()


def _close_in_child() -> None:
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:  # pragma: no cover
            pass
    _HELD.clear()


os.register_at_fork(after_in_child=_close_in_child)


def make_folder(folder: Path) -> None:
    """Create ``folder`` (and its parents); MissionsimError when a file stands in the way."""
    if folder.is_dir():
        return
    if folder.exists() or folder.is_symlink():
        raise MissionsimError(f"{folder}: exists and is not a folder; choose another {option('out')}")
    for parent in folder.parents:
        if parent.exists():
            if not parent.is_dir():
                raise MissionsimError(f"{folder}: cannot create the folder: {parent} is a file, "
                                      f"not a folder; choose another {option('out')}")
            break
    folder.mkdir(parents=True, exist_ok=True)


class FolderLock:
    """The exclusive lock of an output folder, as a context manager."""

    def __init__(self, folder: Path, fd: int) -> None:
        self.folder = folder
        self.path = folder / LOCK_NAME
        self._fd: int | None = fd

    @classmethod
    def acquire(cls, folder: str | os.PathLike, what: str) -> FolderLock:
        """Create ``folder`` if needed and lock it for ``what`` (e.g. ``campaign x.toml``)."""
        folder = Path(folder)
        make_folder(folder)
        path = folder / LOCK_NAME
        for _ in range(100):
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise FolderInUse(f"{folder}: in use by another missionsim process ({holder}); "
                                  f"wait for it to finish or choose another {option('out')}") from None
            except BaseException:
                os.close(fd)
                raise
            # the last holder may have removed the file between our open and our lock: then
            # the lock is on a file nobody else will see; take the one at the path instead
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:  # pragma: no cover - a folder whose lock file is replaced a hundred times
            raise MissionsimError(f"{folder}: cannot take the lock of the folder")
        _HELD.add(fd)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "command": what,
                "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        try:
            os.ftruncate(fd, 0)
            os.write(fd, (json.dumps(info) + "\n").encode())
        except BaseException:
            _HELD.discard(fd)
            os.close(fd)
            raise
        return cls(folder, fd)

    def release(self) -> None:
        """Remove the lock file and let go of the lock (idempotent)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # still ours: we hold the lock while we remove it
        except OSError:
            pass
        finally:
            _HELD.discard(fd)
            os.close(fd)

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def _holder(fd: int) -> str:
    """Who holds the lock, from what the holder wrote into the file."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "its details are not written yet"
    parts = [f"pid {info.get('pid')} on {info.get('host', '?')}"]
    if info.get("command"):
        parts.append(str(info["command"]))
    if info.get("since"):
        parts.append(f"since {info['since']}")
    return ", ".join(parts)
