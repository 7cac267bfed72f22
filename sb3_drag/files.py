"""Atomic file writes and the names of the files the library writes, on the ground floor of the
package: it imports nothing of ``sb3_drag``, so any module (the representation, the callbacks, the
harness's run folders and sweeps) can save through it.

A crash leaves the old file or the new one, never half of one; a failed write is one
:class:`RunWriteError` line.
"""

from __future__ import annotations

import errno
import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: the coverage evaluations of :class:`~sb3_drag.CoverageEvalCallback` (SB3's keys plus the goals)
EVALUATIONS_FILE = "evaluations.npz"
#: the representation :class:`~sb3_drag.RepresentationCallback` saves
REPRESENTATION_FILE = "representation.pt"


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


class RunWriteError(RuntimeError):
    """A run file or checkpoint could not be written (full disk, I/O error); nothing half-written is left."""


@contextmanager
def write_errors(what: str, kept: str) -> Iterator[None]:
    """Turn an ``OSError`` (or torch's ``RuntimeError`` for a full disk) while writing ``what`` into one
    :class:`RunWriteError` line naming the cause, what is kept and the fix.

    >>> with write_errors("notes.txt", "nothing else changed"):
    ...     raise OSError(28, "No space left on device")
    Traceback (most recent call last):
    sb3_drag.files.RunWriteError: cannot write notes.txt (No space left on device); nothing else changed: free disk space, then resume

    :param what: the file, for the message
    :param kept: what survives the failed write (``"the checkpoint at step 300 is kept"``)
    """
    try:
        yield
    except RunWriteError:
        raise
    except (OSError, RuntimeError) as e:  # torch.save reports a full disk as a RuntimeError
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e).splitlines()[0]
        full = not isinstance(e, OSError) or e.errno in (errno.ENOSPC, errno.EDQUOT)  # torch names no cause
        raise RunWriteError(
            f"cannot write {what} ({reason}); {kept}: {'free disk space' if full else 'fix the cause'}, then resume"
        ) from e


__all__ = [
    "EVALUATIONS_FILE",
    "REPRESENTATION_FILE",
    "RunWriteError",
    "atomic_path",
    "fsync",
    "write_errors",
    "write_text_atomic",
]
