"""Writing files so that no reader ever sees a partial one."""

from __future__ import annotations

import os
import tempfile

__all__ = ["write_atomically"]

# The process's umask, read once at import (os.umask can only be read by setting it, which
# would race with threads creating files later).
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def write_atomically(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename.

    A failed or interrupted write leaves no file (and no partial one passed off as
    complete); concurrent writers (e.g. Dask workers) each replace the file whole.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.",
                                         suffix=".tmp")
    try:
        # mkstemp creates the file private (0600); give it the mode an ordinary open()
        # would, so a result file is as readable as any other the user writes.
        os.chmod(temporary, 0o666 & ~_UMASK)
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
