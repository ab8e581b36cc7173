"""Run chunks of Monte Carlo samples through a problem's compiled kernel.

:class:`CompiledKernel` holds the generated, compiled module of one problem
(:mod:`mbuq.compiled.codegen`, :mod:`mbuq.compiled.loader`), its time table
and the layout of its accumulated moments; :func:`kernel_for` keeps one per
problem. The Monte Carlo block runner (:mod:`mbuq.engine.blocks`) calls
:meth:`CompiledKernel.run` chunk by chunk and re-solves the flagged samples
with the numpy path.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import BackendError
from ..kinematics.continuation import WATCH
from ..kinematics.linalg import SINGULAR_TOL
from ..kinematics.solver import MAX_ITER, TOL
from ..moments import RunningMoments
from .codegen import ROTATION_MAX, generate
from .loader import load, numba_array

__all__ = ["CompiledKernel", "kernel_for", "kernel_loaded", "KernelState"]

_KERNELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


@dataclass
class KernelState:
    """Moments accumulated by the kernel over one block (see :mod:`mbuq.compiled.runtime`),
    and scratch arrays: ``vals`` one sample's values, ``hard`` flagged offsets."""

    shift: np.ndarray
    sums: np.ndarray
    counts: np.ndarray
    mom: np.ndarray
    vals: np.ndarray
    hard: np.ndarray


class CompiledKernel:
    """The compiled Monte Carlo kernel of one problem.

    Parameters
    ----------
    problem : mbuq.model.Problem
    steps : tuple (internal, output), optional
        The continuation's internal grid over the motion and the index of each output
        time in it (:func:`mbuq.kinematics.solver.motion_grid`); default: the output
        times alone. The kernel solves every internal step and reports the outputs.

    Attributes
    ----------
    code : mbuq.compiled.codegen.KernelCode
    n_t : int
        Output time steps (1 for one configuration).
    n_values : int
        Accumulated values per sample: 3 levels x quantities x time steps.
    """

    def __init__(self, problem, steps=None):
        from . import runtime

        self._runtime = runtime
        self.code = generate(problem)
        self.module = load(self.code)
        times = np.zeros(1) if problem.time is None else np.asarray(problem.time, dtype=float)
        internal, output = (times, np.arange(times.size)) if steps is None else steps
        self.times = np.ascontiguousarray(internal, dtype=float)
        self.outputs = np.full(self.times.size, -1, dtype=np.int64)
        self.outputs[np.asarray(output)] = np.arange(len(output))
        self.n_t = len(output)
        self.n_values = 3 * self.code.n_quantities * self.n_t
        self.tab = np.zeros((self.times.size, max(1, self.code.n_table)))
        self.module.time_table(self.times, self.tab)
        self._empty_grid = np.zeros((self.code.n_random, 1))
        self._empty_x = np.zeros((self.code.n_random, 0))
        self._no_strides = np.ones(self.code.n_random, dtype=np.int64)
        self._no_store = np.zeros((0, self.n_values))
        # Compile now (or load numba's cache), so that run times exclude it.
        self.run(self.state(1), x=self._empty_x)

    def state(self, chunk: int) -> KernelState:
        """Fresh accumulators for one block whose chunks hold at most ``chunk`` samples."""
        shift, sums, counts, mom = self._runtime.new_state(self.n_values)
        return KernelState(shift, sums, counts, mom, np.zeros(self.n_values),
                           np.zeros(max(1, chunk), dtype=np.int64))

    def run(self, state: KernelState, *, x=None, grid=None, strides=None, start: int = 0,
            size: int | None = None, store=None) -> np.ndarray:
        """Solve one chunk and accumulate it into ``state``.

        Parameters
        ----------
        x : ndarray, shape (n_random, size), optional
            Random-variable values (physical units), one column per sample.
        grid, strides, start, size
            Instead of ``x``: the full-factorial design's values per variable
            ``(n_random, n)``, the place values of its index digits, and the
            first index and count of the chunk's samples.
        store : ndarray, shape (size, n_values), optional
            Where each sample's values are written instead of accumulated
            (:meth:`values`); a flagged sample's row is left undefined.

        Returns
        -------
        ndarray of int
            Offsets (within the chunk) of the flagged samples, for the numpy path.
        """
        if x is not None:
            x = numba_array(x)
            size, grid_mode, values, strides, start = x.shape[1], False, self._empty_grid, \
                self._no_strides, 0
        else:
            grid_mode, values = True, numba_array(grid)
            x = self._empty_x
            strides = np.ascontiguousarray(strides, dtype=np.int64)
        if state.hard.size < size:
            state.hard = np.zeros(size, dtype=np.int64)
        n_hard = self.module.run(
            x, values, strides, grid_mode, int(start), int(size), self.times, self.outputs,
            self.n_t, self.tab, TOL, MAX_ITER, SINGULAR_TOL, ROTATION_MAX, WATCH, state.shift,
            state.sums, state.counts, state.mom, state.vals, state.hard,
            self._no_store if store is None else store)
        return state.hard[:n_hard].copy()

    def values(self, x) -> tuple:
        """Every sample's values, not accumulated: ``(values, flagged)`` with ``values``
        of shape ``(3, n_quantities, n_t, size)`` (levels position, velocity,
        acceleration; the problem's reported quantities) for random-variable values ``x``
        ``(n_random, size)``, and the offsets of the samples flagged for the numpy path
        (their values undefined)."""
        x = numba_array(x)
        size = x.shape[1]
        store = np.empty((size, self.n_values))
        flagged = self.run(self.state(size), x=x, store=store)
        shape = (size, 3, self.code.n_quantities, self.n_t)
        return np.moveaxis(store.reshape(shape), 0, -1), flagged

    def moments(self, state: KernelState) -> dict:
        """``{level: RunningMoments}`` of what ``state`` accumulated (flushes it), arrays of
        shape ``(n_quantities, n_t)``."""
        self._runtime.flush(state.shift, state.sums, state.counts, state.mom)
        count = int(state.counts[0])
        shape = (3, self.code.n_quantities, self.n_t)
        mean, m2, m3, m4 = (state.mom[p].reshape(shape) for p in range(4))
        out = {}
        for level, name in enumerate(("position", "velocity", "acceleration")):
            parts = [a[level] for a in (mean, m2, m3, m4)]
            out[name] = RunningMoments(count, *(p.copy() for p in parts)) if count \
                else RunningMoments()
        return out


def kernel_loaded(problem) -> bool:
    """Whether :func:`kernel_for` has the kernel of ``problem`` in memory already."""
    with _LOCK:
        return problem in _KERNELS


def kernel_for(problem, steps=None) -> CompiledKernel:
    """The compiled kernel of ``problem`` over the internal grid ``steps``, generated and
    compiled once per problem object (a problem's grid is always the same)."""
    with _LOCK:
        kernel = _KERNELS.get(problem)
        if kernel is None:
            try:
                kernel = CompiledKernel(problem, steps)
            except BackendError:
                raise
            except Exception as exc:  # numba's typing and lowering errors
                raise BackendError(f"problem {problem.name!r}: the generated kernel does not "
                                   f"compile ({type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc
            _KERNELS[problem] = kernel
        return kernel
