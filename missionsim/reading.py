"""Reading input files within bounds: never more than a size limit, never blocking.

Every file missionsim parses (a scenario, a campaign, a map) is opened here: a FIFO, a device
(``/dev/zero``), a socket or a folder is refused at once, before a byte is read (the open never
waits for a writer), and a file larger than its limit is refused from its size, so no input can
make missionsim block or fill the memory.  Standard library only: the command line reads a
scenario before it imports the engine.
"""

from __future__ import annotations

import os
import stat
from typing import BinaryIO

__all__ = ["MAX_TEXT_BYTES", "Unreadable", "file_kind", "open_regular", "read_limited"]

#: The largest scenario or campaign file read (TOML text): far beyond any real one, small
#: enough that parsing it takes well under a second.
MAX_TEXT_BYTES = 8 << 20

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


class Unreadable(Exception):
    """Why a file cannot be read as an input, one line that does not name the file (the caller
    writes ``cannot read <what>: <reason>`` with the file and the key)."""


def _kind(mode: int) -> str | None:
    """What a file of ``mode`` is when it is not a regular file, in words; None for one."""
    return next((words for test, words in _KINDS if test(mode)), None)


def file_kind(path: str | os.PathLike) -> str | None:
    """None when ``path`` is a regular file (a link to one included), else what it is in words:
    ``"missing"``, ``"a character device"``, ``"a FIFO (named pipe)"``, ``"a folder"``..."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "missing"
    except OSError as e:
        return f"unreadable ({e.strerror or e})"
    return _kind(mode) or (None if stat.S_ISREG(mode) else "not a regular file")


def open_regular(path: str | os.PathLike) -> tuple[BinaryIO, int]:
    """A regular file opened for reading, and its size; :class:`Unreadable` for anything else.

    The file is opened without blocking (``O_NONBLOCK``: a FIFO with no writer does not wait)
    and checked on the opened descriptor, so what is read is what was checked."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise Unreadable(e.strerror or str(e)) from None
    try:
        st = os.fstat(fd)
        kind = _kind(st.st_mode) or (None if stat.S_ISREG(st.st_mode) else "not a regular file")
        if kind is not None:
            raise Unreadable(f"it is {kind}, not a regular file")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb"), st.st_size
    except BaseException:
        os.close(fd)
        raise


def read_limited(path: str | os.PathLike, limit: int, what: str) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (``what`` names it in the
    message: "scenario file"); :class:`Unreadable` otherwise, before it is read whole."""
    fh, size = open_regular(path)
    with fh:
        data = fh.read(limit + 1) if size <= limit else b""  # it may grow while it is read
    if size > limit or len(data) > limit:
        raise Unreadable(f"it is {max(size, len(data))} bytes, more than a {what} may be "
                         f"({limit} bytes)")
    return data
