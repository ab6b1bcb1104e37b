"""Atomic file writes: a reader sees the old content or the complete new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write"]


def atomic_write(
    path: str | os.PathLike[str],
    write: Callable[[IO[Any]], object],
    *,
    binary: bool = False,
    newline: str | None = None,
    create_parents: bool = True,
) -> Path:
    """Write a file so that ``path`` is either its old content or the complete new one.

    ``write(stream)`` writes into a temporary file in the same directory, which is flushed,
    fsynced and renamed over ``path`` (``os.replace``, atomic on POSIX and Windows). If ``write``
    raises, the temporary file is removed and ``path`` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    write : callable
        Called with the open stream (text, UTF-8, or bytes with ``binary``); its return value is
        ignored.
    binary : bool
        Open the stream in binary mode.
    newline : str or None
        ``newline`` of the text stream (``open``'s meaning; ``""``: no translation).
    create_parents : bool
        Create missing parent directories (else a missing one is an ``OSError``).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    target = Path(path)
    if create_parents:
        target.parent.mkdir(parents=True, exist_ok=True)
    fd, temp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.chmod(temp_name, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        stream: IO[Any]
        with (
            os.fdopen(fd, "wb")
            if binary
            else os.fdopen(fd, "w", encoding="utf-8", newline=newline)
        ) as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temp_name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp_name)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
