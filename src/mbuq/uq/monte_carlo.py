"""Monte Carlo propagation: seeded samples, solved chunk by chunk, streaming statistics.

The baseline every polynomial-chaos method is measured against (SEED-NOTES §3).
Samples of the random variables are drawn, mapped to parameters, solved by the
lean batched solver (:mod:`mbuq.kinematics.batch`: the general generated
kernels, no per-sample Python loop) and reduced to mean and standard deviation
with :class:`~mbuq.uq.statistics.RunningMoments`, chunk by chunk, so memory is
bounded at any sample count and the statistics do not depend on the chunk size
(up to rounding).

Sampling and blocks
-------------------
Samples come in fixed blocks of :data:`~mbuq.uq.blocks.BLOCK` samples, each
drawn from its own seed, child ``b`` of
``numpy.random.SeedSequence(seed).spawn(n_blocks)`` (one stream per random
variable within it: see :mod:`mbuq.uq.blocks`). Each block is reduced to its
own moments and the blocks are merged exactly, in block order, so the result
depends neither on the chunk size (up to rounding) nor on the executor, the
number of workers or where blocks ran. Without a seed one is drawn from fresh
OS entropy and reported in the result, so every run can be reproduced.

With ``grid=True`` (the thesis's design) ``samples`` is the number ``n`` of
values drawn per variable, and every one of the ``n ** N_u`` combinations is
solved; the combinations are generated chunk by chunk from their index
(first variable slowest, as ``itertools.product``), never all at once.

Backends and executors
----------------------
``backend="numba"`` solves each sample in a kernel compiled from the symbolic
model (:mod:`mbuq.compiled`), accumulating the moments inside the compiled
loop; samples it cannot settle (no convergence, singular, non-finite) are
re-solved by the numpy path, which classifies the failures. ``"numpy"`` is the
lean batched solver alone; ``"auto"`` (default) takes numba when it is
installed. Both draw the same samples and agree to rounding.
``executor`` runs the blocks in this process (default; threads with
``workers > 1``) or on Dask (:mod:`mbuq.uq.executors`).

Failures
--------
A sample fails when its solve fails at any time step (no assembly, no
convergence, singular configuration, invalid input). Unless ``drop_failed`` is
given, the first chunk with failures stops the run with an error naming how
many samples failed, why, and the random-variable values of the first ones;
with ``drop_failed`` they are left out of the statistics and counted in the
result's ``failed`` / ``dropped``.
"""

from __future__ import annotations

import sys
import time as _time

import numpy as np

from ..errors import AssemblyError, BackendError, ConvergenceError, MissingDependencyError, \
    ProblemFileError, SingularConfigurationError
from ..kinematics.batch import BatchSolver
from ..kinematics.memory import keep_heap_pad
from ..kinematics.result import Status
from .quantities import QuantitySet
from .result import LEVELS, PropagationResult, QuantityResult
from .blocks import BLOCK, BlockJob, Design, plan
from .executors import OrderedMerge, executor_name, run_blocks
from .statistics import RunningMoments

__all__ = ["monte_carlo", "DEFAULT_SAMPLES", "chunk_size", "BACKENDS"]

#: Samples when neither the call nor the file's ``[analysis]`` gives a count.
DEFAULT_SAMPLES = 10_000
#: Samples per chunk for one configuration: measured fastest on a 2-core machine for
#: the four-bar (arrays of 128 KiB stay in the L2 cache; larger chunks are ~30 % slower).
CHUNK = 2**14
#: Bound on samples × time steps per chunk, so a long motion keeps chunks small.
CHUNK_POINTS = 2**16
#: Failing samples whose values the error message lists.
SHOWN_FAILURES = 3
#: Samples per chunk of the compiled kernel: it keeps no per-sample arrays, so a chunk
#: only holds the drawn samples (2 variables: 1 MiB).
COMPILED_CHUNK = 2**16
#: Accepted values of ``backend``.
BACKENDS = ("auto", "numba", "numpy")


def chunk_size(n_time: int) -> int:
    """Default samples per chunk for a motion of ``n_time`` steps (1 without a motion)."""
    return max(64, min(CHUNK, CHUNK_POINTS // max(1, n_time)))


def _option(problem, name, value, default):
    """``value`` if given, else the file's ``[analysis] name``, else ``default``;
    returns ``(value, from_file)``."""
    if value is not None:
        return value, False
    if name in problem.analysis:
        return problem.analysis[name], True
    return default, False


def _count(name, value, from_file, problem) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        if from_file:
            raise ProblemFileError(f"{problem.source}: analysis.{name}: expected a positive "
                                   f"integer, got {value!r}")
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _seed(value, from_file, problem) -> int:
    if value is None:
        # Fresh entropy, reported in the result so the run can be repeated.
        return int(np.random.SeedSequence().entropy)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        if from_file:
            raise ProblemFileError(f"{problem.source}: analysis.seed: expected a non-negative "
                                   f"integer, got {value!r}")
        raise ValueError(f"seed must be a non-negative integer, got {value!r}")
    return int(value)


def _flag(name, value, from_file, problem) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        if from_file:
            raise ProblemFileError(f"{problem.source}: analysis.{name}: expected true or "
                                   f"false, got {value!r}")
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


class _Progress:
    """A one-line text progress bar on stderr (carriage-return updates, ~5 per second)."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled = total, enabled
        self.last = 0.0
        self.start = _time.perf_counter()

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        now = _time.perf_counter()
        if now - self.last < 0.2 and done < self.total:
            return
        self.last = now
        fraction = done / self.total
        bar = "#" * int(30 * fraction)
        rate = done / max(now - self.start, 1e-9)
        sys.stderr.write(f"\rmonte-carlo [{bar:<30}] {100 * fraction:5.1f}% "
                         f"{done:.3g}/{self.total:.3g} samples, {rate:.3g}/s")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _failure_error(problem, x_cols, status, failed, done, times):
    """The error for a chunk with failed samples: counts by reason, first values, ranges."""
    names = problem.random_variable_names
    rows = np.flatnonzero(failed)
    first_step = np.argmax(status[rows] != Status.OK, axis=1)
    codes = status[rows, first_step]
    reasons = {Status(int(c)): int(np.sum(codes == c)) for c in np.unique(codes)}
    why = "; ".join(f"{count} x {code.name}: {code.reason}" for code, count in reasons.items())
    shown = []
    for i, row in enumerate(rows[:SHOWN_FAILURES]):
        values = ", ".join(f"{name}={x_cols[j][row]:.6g}" for j, name in enumerate(names))
        at = f" at t={times[first_step[i]]:.6g} s" if times is not None else ""
        shown.append(f"({values}){at}")
    ranges = ", ".join(f"{name} in [{np.min(x_cols[j][rows]):.6g}, {np.max(x_cols[j][rows]):.6g}]"
                       for j, name in enumerate(names))
    message = (f"Monte Carlo: {rows.size} of the first {done} samples failed ({why}); first "
               f"failing sample(s): {'; '.join(shown)}; the failing samples have {ranges}. "
               "Statistics are not reported with failed samples: restrict the distributions "
               "to where the mechanism assembles, or drop them with drop_failed=True "
               "(mbuq run --drop-failed).")
    worst = Status(int(codes[0]))
    if worst in (Status.NO_ASSEMBLY, Status.INVALID_INPUT):
        return AssemblyError(message)
    if worst == Status.SINGULAR:
        return SingularConfigurationError(message)
    return ConvergenceError(message)


def _workers(workers) -> int:
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return int(workers)


def _executor(executor):
    if executor is None or not isinstance(executor, str):
        return executor
    if executor in ("local", "dask") or (executor.startswith("dask://")
                                         and len(executor) > len("dask://")):
        return executor
    raise ValueError(f"executor must be 'local', 'dask' or 'dask://HOST:PORT', got {executor!r}")


def _backend(problem, backend):
    """``(backend, note)``: the backend to use, and why auto fell back to numpy."""
    from .. import compiled

    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if backend == "numpy":
        return "numpy", None
    if not compiled.available():
        if backend == "numba":
            raise MissingDependencyError("backend='numba' needs numba: pip install 'mbuq[fast]' "
                                         "(or use backend='numpy')")
        return "numpy", "numba is not installed"
    from ..compiled.backend import kernel_for

    try:
        kernel_for(problem)  # generate and compile now, outside the timed run
    except BackendError as exc:
        if backend == "numba":
            raise
        return "numpy", str(exc)
    return "numba", None


class _ChunkJob:
    """Solve one chunk and reduce it to moments: ``(moments, reasons, error, end)``.

    ``reasons`` counts the failed samples by the status of their first failing time
    step; ``error`` is the exception to raise (failures without ``drop_failed``).
    """

    def __init__(self, problem, solver, quantities, times, drop_failed):
        self.problem, self.solver, self.quantities = problem, solver, quantities
        self.times, self.drop_failed = times, drop_failed

    def __call__(self, x_cols, end):
        size = len(x_cols[0])
        columns = self.problem.kernels.parameters.function(*x_cols)
        q, qd, qdd, z, zd, zdd, status, _ = self.solver.solve_columns(columns, size, self.times)
        # (n_quantities, n_t, size): the sample axis last, contiguous for the reductions.
        index = self.quantities.coordinate_index
        levels = {"position": np.concatenate([q[index], z]),
                  "velocity": np.concatenate([qd[index], zd]),
                  "acceleration": np.concatenate([qdd[index], zdd])}
        reasons = {}
        bad = np.any(status != Status.OK, axis=0)
        if np.any(bad):
            status = status.T  # (size, n_t)
            if not self.drop_failed:
                error = _failure_error(self.problem, x_cols, status, bad, end, self.times)
                return None, reasons, error, end
            rows = status[bad]
            first = rows[np.arange(rows.shape[0]), np.argmax(rows != Status.OK, axis=1)]
            for c in np.unique(first):
                reasons[Status(int(c)).name] = int(np.sum(first == c))
            levels = {level: values[..., ~bad] for level, values in levels.items()}
        moments = {}
        for level, values in levels.items():
            if self.times is None:
                values = values[:, 0]
            moments[level] = RunningMoments.of(values, axis=-1)
        return moments, reasons, None, end


def monte_carlo(problem, *, samples=None, seed=None, grid=None, drop_failed=None,
                chunk=None, workers=1, progress=None, order=None, backend="auto",
                executor=None, block=None) -> PropagationResult:
    """Monte Carlo propagation of the problem's random variables to its kinematics.

    Parameters
    ----------
    problem : mbuq.model.Problem
    samples : int, optional
        Number of samples; with ``grid=True``, the number ``n`` of values per
        random variable (``n ** N_u`` solves in all). Default: the file's
        ``[analysis] samples``, else :data:`DEFAULT_SAMPLES`.
    seed : int, optional
        Seed of ``numpy.random.SeedSequence`` (default: the file's
        ``[analysis] seed``, else fresh entropy; reported in the result).
    grid : bool, optional
        The thesis's full-factorial design (default: ``[analysis] grid``, else False).
    drop_failed : bool, optional
        Leave failed samples out of the statistics instead of raising
        (default: ``[analysis] drop_failed``, else False).
    chunk : int, optional
        Samples per chunk (default: :func:`chunk_size` for numpy, at most 2**14,
        fewer over a long motion; :data:`COMPILED_CHUNK` for numba). Only speed
        and memory depend on it.
    workers : int, optional
        In-process: threads solving blocks concurrently (numpy and the compiled
        kernels release the GIL). Default 1: more help only on otherwise idle
        cores. With ``executor="dask"``: the local cluster's worker processes
        (default: one per CPU). The blocks are merged in order, so the result
        does not depend on it.
    progress : bool, optional
        Show a progress bar on stderr; default: when stderr is a terminal.
    order : ignored
        Accepted so that one set of options can be passed to every method.
    backend : {"auto", "numba", "numpy"}
        Compiled kernels (numba) or the numpy solver; ``"auto"`` takes numba when
        installed and the problem compiles. Reported in ``result.extra["backend"]``.
    executor : str or dask.distributed.Client, optional
        Where blocks run: ``None``/``"local"`` (this process), ``"dask"`` (a local
        Dask cluster) or ``"dask://HOST:PORT"`` (an existing scheduler); see
        :mod:`mbuq.uq.executors`.
    block : int, optional
        Samples per block (default :data:`~mbuq.uq.blocks.BLOCK`). Part of the
        sampling design: with a random design, another block size draws other samples.

    Returns
    -------
    PropagationResult
        Method ``"monte-carlo"``; per quantity the sample mean, the sample
        standard deviation and their standard errors (arrays over time over
        a motion). ``samples`` is the number of samples drawn (``n ** N_u``
        for a grid), ``failed``/``dropped`` the failed samples left out.

    Raises
    ------
    AssemblyError, SingularConfigurationError, ConvergenceError
        When samples fail and ``drop_failed`` is False (or every sample fails).
    MissingDependencyError
        ``backend="numba"`` without numba, a Dask executor without dask.distributed.
    BackendError
        A kernel that cannot be generated (``backend="numba"``), a Dask block lost
        beyond its retries, a scheduler that cannot be reached.
    """
    del order  # not a Monte Carlo option
    value, from_file = _option(problem, "samples", samples, DEFAULT_SAMPLES)
    n = _count("samples", value, from_file, problem)
    value, from_file = _option(problem, "seed", seed, None)
    seed = _seed(value, from_file, problem)
    value, from_file = _option(problem, "grid", grid, False)
    grid = _flag("grid", value, from_file, problem)
    value, from_file = _option(problem, "drop_failed", drop_failed, False)
    drop_failed = _flag("drop_failed", value, from_file, problem)
    times = problem.time
    n_t = 1 if times is None else times.size
    if chunk is not None:
        chunk = _count("chunk", chunk, False, problem)
    block = BLOCK if block is None else _count("block", block, False, problem)
    workers = _workers(workers)
    executor = _executor(executor)
    if not problem.random_variables:
        raise ValueError(f"problem {problem.name!r} has no random variables to propagate")
    if grid and n ** len(problem.random_variables) > 2**62:
        raise ValueError(f"grid of {n} values per variable for {len(problem.random_variables)} "
                         "variables has more than 2**62 combinations")

    quantities = QuantitySet.of(problem)
    generating = _time.perf_counter()
    backend, note = _backend(problem, backend)
    if backend == "numpy":
        solver = BatchSolver(problem)
        _ = solver.staged, problem.kernels.parameters.function  # generated before the clock
        keep_heap_pad()  # chunks reuse freed memory instead of page-faulting it back
    if chunk is None:
        chunk = COMPILED_CHUNK if backend == "numba" else chunk_size(n_t)
    generated = _time.perf_counter() - generating

    start = _time.perf_counter()
    design = Design(problem.distributions, n, seed, grid)
    total = design.total
    if total < 2:
        raise ValueError(f"Monte Carlo needs at least 2 samples for a standard deviation, "
                         f"got samples={n}" + (" (per variable, with grid)" if grid else ""))
    blocks = plan(total, block)
    bar = _Progress(total, sys.stderr.isatty() if progress is None else bool(progress))
    job = BlockJob(problem, design, backend, drop_failed, min(chunk, block))
    moments = {level: RunningMoments() for level in LEVELS}
    failed = resolved = 0
    reasons: dict = {}
    done = 0
    if executor is None or executor == "local":
        # In this process the bar follows chunks; from a cluster, whole blocks.
        def advance(count):
            nonlocal done
            done += count
            bar.update(done)

        job.progress = advance if workers == 1 else None

    def consume(result):
        # Blocks arrive here in block order, each exactly once (OrderedMerge).
        nonlocal failed, resolved, done
        for name, count in result.reasons.items():
            reasons[name] = reasons.get(name, 0) + count
            failed += count
        if result.error is not None:
            raise result.error
        resolved += result.resolved
        for level in LEVELS:
            moments[level] = moments[level].merge(result.moments[level])
        if job.progress is None:
            done += result.count
            bar.update(done)

    try:
        run_blocks(job, blocks, OrderedMerge(len(blocks), consume), executor=executor,
                   workers=workers)
    finally:
        bar.close()
    if failed == total:
        raise AssemblyError(f"Monte Carlo: all {total} samples failed ({reasons}); "
                            "no statistics to report")
    wall = _time.perf_counter() - start

    results = {}
    for level in LEVELS:
        m = moments[level]
        mean, std = np.asarray(m.mean), np.asarray(m.std)
        se_mean, se_std = np.asarray(m.stderr_mean), np.asarray(m.stderr_std)
        if grid and total > n:
            # The n^N_u combinations of n draws per variable are not independent samples:
            # the grid mean's variance is sum_u sigma_u^2 / n^|u| over the ANOVA terms u,
            # at most sigma^2 / n (equality for additive functions). The standard errors
            # therefore use the n draws per variable (times the fraction of samples kept),
            # not the n^N_u runs, which understated them by up to sqrt(n^(N_u - 1)).
            se_mean, se_std = se_mean * np.sqrt(total / n), se_std * np.sqrt(total / n)
        results[level] = {
            name: QuantityResult(mean=mean[i].copy(), std=std[i].copy(),
                                 stderr_mean=se_mean[i].copy(), stderr_std=se_std[i].copy())
            for i, name in enumerate(quantities.names)}
    extra = {"chunk": chunk, "grid": grid, "backend": backend, "block": block,
             "blocks": len(blocks), "executor": executor_name(executor)}
    if note:
        extra["backend_note"] = note
    if backend == "numba":
        extra["resolved_by_numpy"] = resolved
    if grid:
        extra["samples_per_variable"] = n
    if reasons:
        extra["failures"] = reasons
    return PropagationResult(
        problem=problem.name, method="monte-carlo", order=None, terms=None, samples=total,
        seed=seed, wall_time_s=wall, setup_time_s=generated, results=results,
        random_variables=problem.random_variable_names, time=times,
        failed=failed, dropped=failed, extra=extra)

