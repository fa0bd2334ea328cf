"""The files of a mission (docs/reference.md, Output files): summary.json, steps.parquet, plans.parquet; atomic writes,
and the one rule of the folders missionsim writes.

Every file is written to a temp file in its folder, flushed to disk (``fsync``) and renamed
over its name, so a reader sees all of a file or nothing.  A mission's ``summary.json``,
written last, names the SHA-256 of the ``steps.parquet`` and ``plans.parquet`` beside it; its
reader verifies them, so a folder whose overwrite failed half-way is an error, never a mixed
result (the mission folder's writer and reader: :mod:`missionsim.mission_files`).

The folder rule (:func:`check_output_folder`), the same for ``run``, ``report`` and
``compare``: missionsim writes into a folder that is absent, empty, or one it made (a mission's
``summary.json``, a campaign's ``campaign.json``, a comparison's ``compare.json``); any other
folder is refused.  In a folder it made it replaces only its own files, never a page
(``index.html``) it did not write, and never follows a symbolic link out of the folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from missionsim.errors import MissionsimError, option
from missionsim.lock import LOCK_NAME, FolderLock, make_folder

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

#: The files a mission writes; ``summary.json`` (with its ``config`` and ``outcome``) marks a
#: mission folder, the only kind whose files a mission overwrites.
MISSION_FILES = ("summary.json", "steps.parquet", "plans.parquet")
CAMPAIGN_MANIFEST = "campaign.json"


def json_default(v: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and paths."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _atomic(path: Path, write: Callable[[str], None],
            check: Callable[[str], None] | None = None) -> str:
    """Write ``path`` through a temp file in its folder, ``fsync`` and a rename; return the
    SHA-256 of the bytes written.  ``check(tmp)`` (raising OSError) reads the temp file back
    before it takes the name.  An OSError names ``path``; the temp file never stays."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as e:
        raise _naming(e, path) from None
    try:
        write(tmp)
        digest = _synced_digest(tmp)
        if check is not None:
            check(tmp)
        os.chmod(tmp, file_mode())  # mkstemp's 0600 -> what the umask gives a new file
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise _naming(e, path) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _enter(path, digest)
    return digest


def _enter(path: Path, digest: str) -> None:
    """Enter a file just written in a campaign folder (or its ``figures/``) in the folder's
    ``.missionsim.json``, under ``files``: its name and SHA-256.  ``--force`` removes a file
    there only while it is listed with the digest it has, so never one missionsim did not
    write, nor one a user changed since.  The run records and steps (``runs/``, ``steps/``)
    are told apart by their names and are not entered."""
    folder, rel = path.parent, path.name
    if folder.name == "figures":
        folder, rel = folder.parent, f"figures/{path.name}"
    marker = folder / CAMPAIGN_MARKER
    if path.name == CAMPAIGN_MARKER or marker.is_symlink() or not marker.is_file():
        return
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if not isinstance(data, dict):
        return
    files = data.setdefault("files", {})
    if isinstance(files, dict):
        files[rel] = digest
        atomic_write_text(marker, json.dumps(data) + "\n")


def entered_files(folder: Path) -> dict[str, str] | None:
    """The files a campaign folder's ``.missionsim.json`` lists as written (name -> SHA-256),
    or None for a marker of an earlier version (no ``files``) or none."""
    try:
        data = json.loads((folder / CAMPAIGN_MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    return dict(files) if isinstance(files, dict) else None


def _synced_digest(tmp: str) -> str:
    """Flush ``tmp`` to the disk and return the SHA-256 of its bytes (as the disk has them)."""
    digest = hashlib.sha256()
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
        for block in iter(lambda: os.read(fd, 1 << 20), b""):
            digest.update(block)
    finally:
        os.close(fd)
    return digest.hexdigest()


def read_exactly(path: Path, size: int) -> bytes | None:
    """The bytes of the file at ``path``, or None when it cannot be read or does not hold
    exactly ``size`` bytes (a shard checked against its index entry)."""
    try:
        with open(path, "rb") as fh:
            if os.fstat(fh.fileno()).st_size != size:
                return None
            data = fh.read(size + 1)
    except OSError:
        return None
    return data if len(data) == size else None


def file_digest(path: Path) -> str:
    """The SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY)
    try:
        for block in iter(lambda: os.read(fd, 1 << 20), b""):
            digest.update(block)
    finally:
        os.close(fd)
    return digest.hexdigest()


def _naming(e: OSError, path: Path) -> OSError:
    """The OSError ``e`` about ``path`` (not about a temp file, or about nothing)."""
    return OSError(e.errno, e.strerror or str(e), os.fspath(path))


def file_mode() -> int:
    """The mode a new file gets under this process's umask (0644 under umask 022): the
    temporary files below start 0600 (mkstemp) and take it before they are renamed."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: Path, text: str) -> str:
    """Write a file so that a reader (or a resumed campaign) sees all of it or nothing; the
    SHA-256 of its bytes."""
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    return _atomic(path, write)


def atomic_write_parquet(frame: pd.DataFrame | pa.Table, path: Path) -> str:
    """Write a DataFrame or a pyarrow Table to parquet atomically (a reader never sees half a
    file); the SHA-256 of the file.  A Table is written by pyarrow alone (no pandas import)."""
    if hasattr(frame, "to_parquet"):
        return _atomic(path, lambda tmp: frame.to_parquet(tmp, index=False))
    import pyarrow.parquet as pq

    return _atomic(path, lambda tmp: pq.write_table(frame, tmp))


def arrow_table(columns: dict[str, np.ndarray]) -> pa.Table:
    """A pyarrow Table of numpy columns (float, integer, bool, str), built from their buffers:
    ``pyarrow.array`` imports all of pandas on first use (~0.5 s), this does not.  A column of
    another kind goes through ``pyarrow.array``."""
    import pyarrow as pa

    arrays = []
    for values in columns.values():
        values = np.ascontiguousarray(values)
        n, kind = len(values), values.dtype.kind
        if kind in "fiu":
            arrays.append(pa.Array.from_buffers(pa.from_numpy_dtype(values.dtype), n,
                                                [None, pa.py_buffer(values)]))
        elif kind == "b":
            bits = np.packbits(values, bitorder="little")
            arrays.append(pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)]))
        elif kind == "U":
            encoded = [v.encode() for v in values.tolist()]
            offsets = np.zeros(n + 1, dtype=np.int64)
            np.cumsum([len(e) for e in encoded], out=offsets[1:])
            arrays.append(pa.Array.from_buffers(pa.large_string(), n, [
                None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]))
        else:
            arrays.append(pa.array(values))
    return pa.Table.from_arrays(arrays, names=list(columns))


def atomic_save_figure(fig: Any, path: Path) -> Path:
    """Save a matplotlib figure atomically (a full disk leaves no partial image; the OSError
    names ``path``).  The report's figures are not pyplot's (:mod:`missionsim.report.canvas`):
    there is nothing to close, the figure goes when its last reference does."""
    fmt = path.suffix.lstrip(".").lower() or "png"
    _atomic(path, lambda tmp: fig.savefig(tmp, format=fmt))
    return path


def atomic_write_file(path: Path, write: Callable[[str], None],
                      check: Callable[[str], None] | None = None) -> str:
    """Write ``path`` with ``write(tmp)`` atomically, read back by ``check(tmp)`` (which raises
    OSError when the file is not what was meant) before it takes the name."""
    return _atomic(Path(path), write, check)


def is_mission_folder(out: Path) -> bool:
    """Whether ``out/summary.json`` is a mission summary that missionsim wrote."""
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (isinstance(summary, dict) and isinstance(summary.get("config"), dict)
            and "outcome" in summary)


#: The files that mark a folder missionsim made, by kind (a campaign's start writes
#: ``.missionsim.json`` before anything else, so an unfinished start is still its own).
CAMPAIGN_MARKER = ".missionsim.json"
COMPARE_MANIFEST = "compare.json"
#: missionsim's mark in every page it writes (and the start of the pages of earlier versions).
GENERATOR = "<meta name='generator' content='missionsim'>"
_EARLIER_PAGE = "<!doctype html>\n<html><head><meta charset='utf-8'><title>"


def folder_kind(out: Path) -> str | None:
    """``mission``, ``campaign`` or ``compare`` for a folder missionsim made, else None."""
    if (out / CAMPAIGN_MANIFEST).is_file() or (out / CAMPAIGN_MARKER).is_file():
        return "campaign"
    if (out / COMPARE_MANIFEST).is_file():
        return "compare"
    return "mission" if is_mission_folder(out) else None


def is_own_page(path: Path) -> bool:
    """Whether the page ``path`` is one missionsim wrote (a regular file with its mark)."""
    if path.is_symlink() or not path.is_file():
        return False
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.read(1024)
    except OSError:
        return False
    return GENERATOR in head or head.startswith(_EARLIER_PAGE)


def check_output_folder(out: Path, kinds: tuple[str, ...], writer: str) -> None:
    """The one rule of the folders missionsim writes (``run``, ``report``, ``compare``): ``out``
    is absent, empty, or a folder missionsim made of one of ``kinds``; in it, ``figures/`` is a
    folder (not a link out of it) and ``index.html`` a page missionsim wrote.  MissionsimError
    otherwise, nothing touched."""
    if out.exists() and not out.is_dir():
        raise MissionsimError(f"{out}: exists and is not a folder; choose another {option('out')}")
    if not out.is_dir():
        return
    entries = sorted(e for e in os.listdir(out) if e != LOCK_NAME)
    if not entries:
        return
    kind = folder_kind(out)
    if kind is None:
        raise MissionsimError(f"{out}: holds {entries[0]!r} and is not a folder missionsim made "
                              f"(a mission's, a campaign's or a comparison's); {writer} writes "
                              f"only into an empty folder or one it made: choose another "
                              f"{option('out')}")
    if kind not in kinds:
        raise MissionsimError(f"{out}: is a {kind} folder; {writer} needs a folder of its own: "
                              f"choose another {option('out')}")
    figures = out / "figures"
    if figures.is_symlink() or (figures.exists() and not figures.is_dir()):
        raise MissionsimError(f"{figures}: is a link or a file, not a folder of missionsim's; "
                              f"{writer} never writes through it: move it away")
    page = out / "index.html"
    if (page.exists() or page.is_symlink()) and not is_own_page(page):
        raise MissionsimError(f"{page}: is not a page missionsim wrote; {writer} never "
                              "overwrites it: move it away")


def check_mission_folder(out: Path) -> None:
    """Raise MissionsimError unless a mission may write ``out`` (:func:`check_output_folder`:
    absent, empty, or an earlier mission's folder)."""
    if out.is_dir() and not out.is_symlink() and (out / "summary.json").exists() \
            and folder_kind(out) is None:
        raise MissionsimError(f"{out}: holds summary.json, which is not a mission's; a mission "
                              "overwrites only the files of an earlier mission: choose another "
                              f"{option('out')}")
    check_output_folder(out, ("mission",), "a mission")


@contextmanager
def mission_folder(out: str | os.PathLike, what: str = "missionsim run") -> Iterator[Path]:
    """Check ``out``, create it and hold its lock while the caller writes the mission."""
    out = Path(out)
    check_mission_folder(out)
    make_folder(out)
    with FolderLock.acquire(out, what):
        check_mission_folder(out)  # again, now that nobody else writes it
        yield out
