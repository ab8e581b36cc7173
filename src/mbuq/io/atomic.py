"""Writing files so that no reader ever sees a partial one, and only where meant."""

from __future__ import annotations

import os
import stat
import tempfile

from ..errors import OutputPathError

__all__ = ["write_atomically", "check_output_path", "prepare_output_dir"]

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
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)  # an existing file keeps its mode
    except OSError:
        # mkstemp creates the file private (0600); give a new one the mode an ordinary
        # open() would, so a result file is as readable as any other the user writes.
        mode = 0o666 & ~_UMASK
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.",
                                         suffix=".tmp")
    try:
        os.chmod(temporary, mode)
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def check_output_path(path, inputs=()) -> None:
    """Refuse, before any work, an output ``path`` that cannot or must not be replaced.

    Accepted: a new name in an existing, writable folder, or an existing regular file
    that is writable and is none of ``inputs``. Refused: a symbolic link, a FIFO, a device
    or a directory (a rename would replace them by a regular file), a read-only file, an
    input file (e.g. the problem file itself).

    Raises
    ------
    OutputPathError
        Naming the path and why.
    """
    shown = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(shown))
    if not os.path.isdir(folder):
        raise OutputPathError(f"{shown}: folder {folder} does not exist")
    if os.path.lexists(shown):
        info = os.lstat(shown)
        if stat.S_ISLNK(info.st_mode):
            raise OutputPathError(f"{shown}: is a symbolic link; give a regular file or a new "
                                  "name")
        if not stat.S_ISREG(info.st_mode):
            raise OutputPathError(f"{shown}: is not a regular file (a directory, FIFO or "
                                  "device); give a regular file or a new name")
        for source in inputs:
            if os.path.exists(source) and os.path.samefile(shown, source):
                raise OutputPathError(f"{shown}: is the input file {os.fspath(source)}; "
                                      "refusing to overwrite it")
        if not info.st_mode & 0o222 or not os.access(shown, os.W_OK):
            raise OutputPathError(f"{shown}: is read-only")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputPathError(f"{shown}: folder {folder} is not writable")


def prepare_output_dir(path) -> None:
    """Create the output folder ``path`` (and its parents), before any work.

    Refused: an existing path that is not a folder (a file, a FIFO, a device) and a folder
    that cannot be written, so that a long run does not fail only when it writes its
    figures.

    Raises
    ------
    OutputPathError
        Naming the path and why.
    """
    shown = os.fspath(path)
    if os.path.exists(shown) and not os.path.isdir(shown):
        raise OutputPathError(f"{shown}: exists and is not a folder; give a folder (new or "
                              "existing) for the figures")
    try:
        os.makedirs(shown, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{shown}: cannot create the folder "
                              f"({exc.strerror or exc})") from None
    if not os.access(shown, os.W_OK | os.X_OK):
        raise OutputPathError(f"{shown}: folder is not writable")
