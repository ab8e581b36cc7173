"""Reading the text files a problem names (the problem file, a URDF), checked first."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import ProblemFileError

__all__ = ["read_text"]


def read_text(path, shown: str, what: str, limit: int) -> str:
    """The UTF-8 text of the regular file ``path``, at most ``limit`` bytes; otherwise a
    :class:`~mbuq.errors.ProblemFileError` naming it as ``shown`` and saying why (``what``:
    the kind of file expected, e.g. ``"problem file"``)."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise ProblemFileError(f"{shown}: not a regular file (a directory, FIFO or "
                                   f"device); expected a {what}")
        if info.st_size > limit:
            raise ProblemFileError(f"{shown}: {info.st_size} bytes; a {what} is at most "
                                   f"{limit} bytes")
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemFileError(f"{shown}: cannot read the {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ProblemFileError(f"{shown}: not UTF-8 text ({exc.reason})") from None
