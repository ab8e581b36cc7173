"""Keep freed heap memory for reuse during chunked sampling (glibc only).

A chunk of a Monte Carlo run allocates and frees a few megabytes of numpy
temporaries (arrays of 2**14 doubles, 128 KiB each). With glibc's default
settings the freed top of the heap is returned to the operating system after
almost every chunk, and the next chunk page-faults all of it back in: measured
on the four-bar, ~3300 page faults per chunk and two thirds of the run time.
Asking glibc to keep a pad of free memory at the top of the heap (``M_TOP_PAD``)
removes them (the same run becomes ~3x faster) at the cost of up to the pad in
resident memory. Only the pad is set: glibc's dynamic mmap and trim thresholds
stay in force.

The setting is process-wide, applied once, only where glibc's ``mallopt`` exists,
and skipped when the environment variable ``MBUQ_MALLOC_TOP_PAD`` is ``0``
(any other integer value sets the pad in bytes).
"""

from __future__ import annotations

import ctypes
import os

__all__ = ["keep_heap_pad", "DEFAULT_TOP_PAD"]

#: Bytes of free memory glibc keeps at the top of the heap (default 64 MiB).
DEFAULT_TOP_PAD = 64 << 20
_M_TOP_PAD = -2  # glibc's mallopt parameter number
_applied = False


def keep_heap_pad(pad: int | None = None) -> bool:
    """Set glibc's ``M_TOP_PAD`` once per process; returns whether it is in effect."""
    global _applied
    if _applied:
        return True
    if pad is None:
        text = os.environ.get("MBUQ_MALLOC_TOP_PAD", "")
        try:
            pad = int(text) if text.strip() else DEFAULT_TOP_PAD
        except ValueError:
            pad = DEFAULT_TOP_PAD
    if pad <= 0:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl without mallopt)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _applied = bool(mallopt(_M_TOP_PAD, int(min(pad, 2**31 - 1))))
    return _applied
