"""Compile generated kernels once: a module file per kernel digest, numba's on-disk cache.

The source of :func:`mbuq.compiled.codegen.generate` is written to
``<cache>/mbuq_mc_<digest>.py``, so that numba's ``cache=True`` can keep the machine
code next to it (``__pycache__``): a later process — another run, a Dask worker — with
the same model loads it in a fraction of a second instead of compiling for seconds. The
file name is the SHA-256 of the source and of the runtime helpers, so a changed model
never meets a stale kernel.

What runs is always the source generated in this process: the module is compiled from
that text (never from a ``.pyc``), and only after the file's content was checked against
its hash, so the file exists for numba's cache to validate against, not as code to trust.

The cache is private. Its folder is ``$MBUQ_CACHE_DIR`` if set (an error if it is not
private), else ``$XDG_CACHE_HOME/mbuq/kernels`` (``~/.cache/mbuq/kernels``), else
``<tmp>/mbuq-kernels-<uid>``; a folder is used only if it is a real directory (not a
link) owned by this user, and it is made mode 0700. A folder owned by someone else (e.g.
one planted in the shared temporary directory) is never used: numba's cache files are
pickles, which execute code when loaded. Within a process, loaded kernels are also kept in
memory by digest.
"""

from __future__ import annotations

import hashlib
import os
import stat
import sys
import tempfile
import threading
import time
import types
from pathlib import Path

import numpy as np

from ..errors import BackendError, MissingDependencyError
from ..io.atomic import write_atomically
from . import available

__all__ = ["load", "cache_dir", "private_folder", "CompileNotice", "GeneratedSource",
           "compiled_once", "numba_array", "NOTICE_AFTER"]

#: Seconds of compiling after which :class:`CompileNotice` says on stderr that it compiles.
NOTICE_AFTER = 1.0

_MODULES: dict = {}
_LOCK = threading.Lock()
#: Held while something is built by :func:`compiled_once` (which then calls :func:`load`).
_BUILD_LOCK = threading.RLock()


def private_folder(folder: Path) -> str | None:
    """Make ``folder`` (creating it) a private directory of this user; ``None`` when it
    is, else why it cannot be used."""
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = os.lstat(folder)
    except OSError as exc:
        return f"cannot be created ({exc.strerror})"
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        return "is not a directory (a link or a file)"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return f"belongs to another user (uid {info.st_uid})"
    if stat.S_IMODE(info.st_mode) != 0o700:
        try:
            os.chmod(folder, 0o700)
        except OSError as exc:
            return f"cannot be made private ({exc.strerror})"
    if not os.access(folder, os.W_OK):
        return "is not writable"
    return None


def cache_dir() -> Path:
    """The private folder of generated kernel modules (created if needed)."""
    configured = os.environ.get("MBUQ_CACHE_DIR")
    if configured:
        why = private_folder(Path(configured))
        if why is not None:
            raise BackendError(f"MBUQ_CACHE_DIR={configured}: the kernel cache {why}; it must "
                               "be a directory of this user only (mode 0700)")
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    candidates = [Path(base) / "mbuq" / "kernels",
                  Path(tempfile.gettempdir()) / f"mbuq-kernels-{uid}"]
    refused = []
    for folder in candidates:
        why = private_folder(folder)
        if why is None:
            return folder
        refused.append(f"{folder} {why}")
    raise BackendError("no private folder for compiled kernels (" + "; ".join(refused)
                       + "); set MBUQ_CACHE_DIR to a directory of your own")


def load(code, prefix: str = "mbuq_mc"):
    """The imported module of generated code (a :class:`~mbuq.compiled.codegen.KernelCode`
    or anything with its ``source`` and ``digest``), compiled on first call of its
    functions or loaded from numba's cache; ``prefix`` names the module file."""
    with _LOCK:
        module = _MODULES.get(code.digest)
        if module is not None:
            return module
        name = f"{prefix}_{code.digest[:32]}"
        path = cache_dir() / f"{name}.py"
        expected = hashlib.sha256(code.source.encode()).hexdigest()
        if _content_digest(path) != expected:
            write_atomically(path, code.source)
            if _content_digest(path) != expected:
                raise BackendError(f"generated kernel {path}: its content does not match the "
                                   "source just written; refusing to use it")
        module = types.ModuleType(name)
        module.__file__ = str(path)  # numba's cache locates and validates against the file
        sys.modules[name] = module  # numba's cache resolves functions through their module
        try:
            exec(compile(code.source, str(path), "exec"), module.__dict__)
        except Exception as exc:
            sys.modules.pop(name, None)
            raise BackendError(f"generated kernel {path} does not import: {exc}") from exc
        _MODULES[code.digest] = module
        return module


def _content_digest(path: Path) -> str | None:
    """SHA-256 of a file's bytes; None when it does not exist or cannot be read."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class CompileNotice:
    """Say on stderr that compiling goes on, once it has taken :data:`NOTICE_AFTER` s, and
    how long it took (:meth:`done`); ``label`` names what is compiled."""

    def __init__(self, label: str):
        self.label, self.start = label, time.perf_counter()
        self.timer = threading.Timer(NOTICE_AFTER, self._say)
        self.timer.daemon = True
        self.said = False
        self.timer.start()

    def _say(self) -> None:
        self.said = True
        sys.stderr.write(f"mbuq: compiling the numba kernels of {self.label} (once per "
                         f"problem: they are cached in {cache_dir()})...\n")
        sys.stderr.flush()

    def done(self) -> None:
        self.timer.cancel()
        if self.said:
            sys.stderr.write(f"mbuq: compiled in {time.perf_counter() - self.start:.1f} s\n")
            sys.stderr.flush()


def numba_array(a) -> np.ndarray:
    """``a`` as a writable C-ordered float array, the argument type every generated
    function is compiled for; a copy only when it is not one already (numba types a
    read-only array, such as a cached grid or a broadcast, as another signature, which it
    would load or compile inside a timed run)."""
    a = np.asarray(a)
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=float, order="C")


class GeneratedSource:
    """Generated module text and its digest, what :func:`load` takes: the SHA-256 of the
    text and of ``salt`` (the generator's version and the bytes of the helpers the module
    imports), so a changed generator or helper never meets a stale module."""

    def __init__(self, source: str, salt: bytes = b""):
        self.source = source
        self.digest = hashlib.sha256(source.encode() + salt).hexdigest()


def compiled_once(store, key, label: str, build):
    """``store[key]``, else ``build()`` (which generates, loads and runs the compiled code
    once, so that later calls are not compiling) kept there; said on stderr when it takes
    over :data:`NOTICE_AFTER` seconds (:class:`CompileNotice`, ``label`` naming what).

    Raises
    ------
    MissingDependencyError
        numba is not installed.
    BackendError
        From ``build``, or any other error of it (numba's typing and lowering errors, a
        printer gap) as one naming ``label``.
    """
    if not available():
        raise MissingDependencyError("numba is not installed (pip install 'mbuq[fast]')")
    with _BUILD_LOCK:
        found = store.get(key)
        if found is not None:
            return found
        notice = CompileNotice(label)
        try:
            found = build()
        except BackendError:
            raise
        except Exception as exc:
            raise BackendError(f"{label}: the generated code does not compile "
                               f"({type(exc).__name__}: {str(exc).splitlines()[0]})") from exc
        finally:
            notice.done()
        store[key] = found
        return found
