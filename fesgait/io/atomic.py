"""Atomic file output: a result appears complete or not at all."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from fesgait.errors import InputError


def check_can_write(path: str | Path, force: bool) -> None:
    """Refuse to overwrite an existing output unless ``force``; refuse a missing parent folder."""
    path = Path(path)
    if path.exists() and not force:
        raise InputError(str(path), ["output exists; pass --force to overwrite it"])
    if not path.parent.exists():
        raise InputError(str(path), [f"folder {path.parent} does not exist"])


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it into place only if the block finishes.

    The temporary file lives in the same folder (so the final rename is atomic on POSIX), is flushed to disk
    before the rename, and is removed on any exception, including ``KeyboardInterrupt``.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        # mkstemp creates the file readable by its owner only; give it the permissions of a normal new file.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
        # Make the rename itself durable: flush the folder entry too.
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
