"""Compile generated kernels once: a module file per kernel digest, numba's on-disk cache.

The source of :func:`mbuq.compiled.codegen.generate` is written to
``<cache>/mbuq_mc_<digest>.py`` and imported from there, so that numba's
``cache=True`` can keep the machine code next to it (``__pycache__``): a later
process — another run, a Dask worker — with the same model loads it in a fraction
of a second instead of compiling for seconds. The file name is the SHA-256 of
the source and of the runtime helpers, so a changed model never meets a stale
kernel, and an existing file is imported only if its text is exactly the
source just generated (it is rewritten otherwise).

The cache folder is ``$MBUQ_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/mbuq/kernels``
(``~/.cache/mbuq/kernels``), else a per-user folder in the temporary directory
when those are not writable. Within a process, loaded kernels are also kept in
memory by digest.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import threading
from pathlib import Path

from ..errors import BackendError
from ..io.atomic import write_atomically

__all__ = ["load", "cache_dir"]

_MODULES: dict = {}
_LOCK = threading.Lock()


def cache_dir() -> Path:
    """The folder of generated kernel modules (created if needed)."""
    candidates = []
    if os.environ.get("MBUQ_CACHE_DIR"):
        candidates.append(Path(os.environ["MBUQ_CACHE_DIR"]))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates.append(Path(base) / "mbuq" / "kernels")
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    candidates.append(Path(tempfile.gettempdir()) / f"mbuq-kernels-{uid}")
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            continue
    raise BackendError(f"no writable folder for compiled kernels (tried "
                       f"{', '.join(str(c) for c in candidates)}); set MBUQ_CACHE_DIR")



def load(code):
    """The imported module of a :class:`~mbuq.compiled.codegen.KernelCode` (compiled on
    first call of its functions, or loaded from numba's cache)."""
    with _LOCK:
        module = _MODULES.get(code.digest)
        if module is not None:
            return module
        name = f"mbuq_mc_{code.digest[:32]}"
        path = cache_dir() / f"{name}.py"
        try:
            current = path.read_text(encoding="utf-8") if path.exists() else None
        except OSError:
            current = None
        if current != code.source:
            write_atomically(path, code.source)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # numba's cache resolves functions through their module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            sys.modules.pop(name, None)
            raise BackendError(f"generated kernel {path} does not import: {exc}") from exc
        _MODULES[code.digest] = module
        return module
