"""Atomic file writes, on the ground floor of the package: it imports nothing of ``sb3_drag``, so
any module (the representation, the run folders, the sweeps) can save through it.

A crash leaves the old file or the new one, never half of one.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def fsync(path: str | os.PathLike[str]) -> None:
    """Flush a file or a folder (the names in it) to the disk.

    :param path: the file or folder
    """
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; on success it is fsynced and renamed onto ``path``.

    The temporary name keeps the file's suffix (``np.savez`` and ``model.save`` would add theirs).
    On an error (or an interrupt) it is removed and ``path`` is left as it was.

    >>> import tempfile
    >>> with atomic_path(Path(tempfile.mkdtemp()) / "note.txt") as tmp:
    ...     _ = tmp.write_text("written")

    :param path: the file to write
    """
    path = Path(path)
    tmp = path.with_name(f".tmp_{os.getpid()}_{secrets.token_hex(4)}_{path.name}")  # created by the writer (umask)
    try:
        yield tmp
        fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`atomic_path`).

    :param path: the file
    :param text: its new content
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text)


__all__ = ["atomic_path", "fsync", "write_text_atomic"]
