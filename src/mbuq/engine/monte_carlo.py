"""Monte Carlo propagation: seeded samples, solved chunk by chunk, streaming statistics.

The baseline every polynomial-chaos method is measured against (thesis ch. 3.3–3.5; docs/theory.md).
Samples of the random variables are drawn, solved by the model in batches
(:meth:`mbuq.engine.Model.solve`: for a kinematic chain the lean batched solver,
for a closed loop one batched integration; no per-sample Python loop) and
reduced to mean and standard deviation with :class:`~mbuq.moments.RunningMoments`,
chunk by chunk, so memory is bounded at any sample count and the statistics do
not depend on the chunk size (up to rounding). Every model runs through the
same machinery: blocks, seeds, designs, executors, failure handling.

Sampling and blocks
-------------------
Samples come in fixed blocks of :data:`~mbuq.engine.blocks.BLOCK` samples, each
drawn from its own seed, child ``b`` of
``numpy.random.SeedSequence(seed).spawn(n_blocks)`` (one stream per random
variable within it: see :mod:`mbuq.engine.blocks`). Each block is reduced to its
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
model (:mod:`mbuq.compiled`; models that provide one: kinematic chains),
accumulating the moments inside the compiled loop; samples it cannot settle (no
convergence, singular, non-finite) are re-solved by the numpy path, which
classifies the failures. ``"numpy"`` is the model's batched solve alone;
``"auto"`` (default) takes numba when it is installed and the model has a
kernel. Both draw the same samples and agree to rounding.
``executor`` runs the blocks in this process (default; threads with
``workers > 1``) or on Dask (:mod:`mbuq.engine.executors`).

Failures
--------
A sample fails when its solve fails at any time step (no assembly, no
convergence, singular configuration, invalid input, unphysical parameters).
Unless ``drop_failed`` is given, the first chunk with failures stops the run with an
error naming how many samples failed, why, and the random-variable values of the first ones;
with ``drop_failed`` they are left out of the statistics and counted in the
result's ``failed`` / ``dropped``.
"""

from __future__ import annotations

import os
import time as _time

import numpy as np

from ..errors import AssemblyError, OptionError
from ..model.options import choose_backend
from ..moments import RunningMoments
from .blocks import BLOCK, Block, BlockJob, Design, plan
from .budget import MAX_SAMPLES, PILOT_FROM, BudgetError, chunk_cost, note_long_run
from .executors import OrderedMerge, check_executor, executor_name, run_blocks
from .progress import Progress
from .quantiles import Request, attach, effective_samples, from_samples
from .result import PropagationResult, QuantityResult

__all__ = ["monte_carlo", "COMPILED_CHUNK"]

#: Samples per chunk of the compiled kernel: it keeps no per-sample arrays, so a chunk
#: only holds the drawn samples (2 variables: 1 MiB).
COMPILED_CHUNK = 2**16


def _kernel(model, backend):
    """``(kernel or None, backend name, note)``: the compiled kernel to use, and why
    ``auto`` fell back to numpy."""
    # Generated and compiled now, outside the timed run.
    kernel, name, note = choose_backend(backend, model.compiled_kernel)
    if name == "numpy":
        return None, name, note
    if kernel is None:
        if backend == "numba":
            # The option does not apply to this kind (an invalid flag, exit 2), unlike a
            # kernel that fails to build for this problem (BackendError, exit 3).
            raise OptionError(f"backend='numba': problem {model.name!r} ({model.kind}) has no "
                              "compiled kernel; use backend='numpy' or 'auto'")
        return None, "numpy", f"no compiled kernel for {model.kind} problems"
    return kernel, "numba", None


def _announce(model, job, total, block, backend, executor, workers) -> None:
    """A :class:`~mbuq.engine.budget.LongRunWarning` before a run expected to take more
    than a day: the cost of a chunk measured on pilot chunks of block 0 (the same samples
    the run draws first), extrapolated to the run's chunks and spread over its workers."""
    chunk = job.chunk
    fixed, per_sample, pilot = chunk_cost(lambda m: job(Block(0, 0, m)), min(chunk, total))
    chunks = (total // block) * -(-block // chunk) + -(-(total % block) // chunk)
    if isinstance(executor, str) and executor.startswith("dask://") or \
            not isinstance(executor, (str, type(None))):
        parallel, where = 1, "per worker of the cluster"
    else:
        if executor == "dask":
            parallel = workers or os.cpu_count() or 1
        else:
            parallel = min(workers or 1, os.cpu_count() or 1)
        where = f"on {parallel} worker{'s' if parallel > 1 else ''}"
    seconds = (chunks * fixed + total * per_sample) / parallel
    note_long_run(seconds, f"monte-carlo of {float(total):.3g} samples",
                  f"{(fixed / chunk + per_sample):.2g} s per sample measured on {pilot} "
                  f"samples, {backend} backend, {where}", stacklevel=5)


def monte_carlo(model, *, samples, seed, grid, drop_failed, chunk, workers, progress,
                backend, executor, block, answers: Request | None = None) -> PropagationResult:
    """Monte Carlo propagation through any model; see the module docstring.

    Parameters
    ----------
    model : mbuq.engine.Model
    samples : int
        Number of samples; with ``grid=True``, the number ``n`` of values per
        random variable (``n ** N_u`` solves in all).
    seed : int or None
        Seed of ``numpy.random.SeedSequence`` (None: fresh entropy, reported).
    grid : bool
        The thesis's full-factorial design.
    drop_failed : bool
        Leave failed samples out of the statistics instead of raising.
    chunk : int or None
        Samples per chunk (default: the model's :meth:`~mbuq.engine.Model.batch_size`
        for numpy, :data:`COMPILED_CHUNK` for numba). Only speed and memory depend on it.
    workers : int or None
        In-process (default 1): threads solving blocks concurrently (numpy and the compiled
        kernels release the GIL). With ``executor="dask"``: the local cluster's
        worker processes. The blocks are merged in order, so the result does not
        depend on it.
    progress : bool or None
        Show a progress bar on stderr; None: when stderr is a terminal.
    backend : {"auto", "numba", "numpy"}
        Compiled kernels (numba) or the model's numpy solve; reported in
        ``result.extra["backend"]``.
    executor : str or dask.distributed.Client or None
        Where blocks run: None/``"local"`` (this process), ``"dask"`` (a local
        Dask cluster) or ``"dask://HOST:PORT"`` (an existing scheduler); see
        :mod:`mbuq.engine.executors`.
    block : int or None
        Samples per block (default :data:`~mbuq.engine.blocks.BLOCK`). Part of the
        sampling design: with a random design, another block size draws other samples.
    answers : mbuq.engine.quantiles.Request, optional
        Quantiles (the blocks return their kept samples' values, merged in block order)
        and exceedances (counted per block) to answer; they need each sample's values,
        so they run on the numpy path (``backend="numba"`` is refused, ``"auto"`` says
        so in ``extra["backend_note"]``).

    Returns
    -------
    PropagationResult
        Method ``"monte-carlo"``; per quantity the sample mean, the sample
        standard deviation and their standard errors (arrays over time over
        a motion). ``samples`` is the number of samples drawn (``n ** N_u``
        for a grid), ``failed``/``dropped`` the failed samples left out.

    Raises
    ------
    AssemblyError, SingularConfigurationError, ConvergenceError, NonPhysicalParameterError
        When samples fail and ``drop_failed`` is False (or every sample fails).
    MissingDependencyError
        ``backend="numba"`` without numba, a Dask executor without dask.distributed.
    BackendError
        A kernel that cannot be generated (``backend="numba"``), a Dask block lost
        beyond its retries, a scheduler that cannot be reached.
    """
    n = samples
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)  # reported, so the run can be repeated
    block = BLOCK if block is None else block
    local = executor is None or executor == "local"
    if workers is None and local:
        workers = 1
    n_random = len(model.random_variables)
    if not n_random:
        raise OptionError(f"problem {model.name!r} has no random variables to propagate")
    if (n ** n_random if grid else n) > MAX_SAMPLES:
        raise BudgetError(f"monte-carlo with samples={n}{' with grid' if grid else ''}: more "
                          f"than 2**62 {'combinations' if grid else 'samples'} (the 64-bit "
                          "sample index)")
    if (n ** n_random if grid else n) < 2:
        raise OptionError(f"Monte Carlo needs at least 2 samples for a standard deviation, "
                         f"got samples={n}" + (" (per variable, with grid)" if grid else ""))
    # An address where no scheduler answers fails now, before kernels are compiled.
    check_executor(executor)

    generating = _time.perf_counter()
    asked = bool(answers)
    if asked and backend == "numba":
        raise OptionError("backend='numba': the compiled kernel folds each sample into "
                          "moments and keeps no values, which quantiles and exceedances "
                          "need; use backend='numpy' or 'auto'")
    kernel, backend, note = _kernel(model, "numpy" if asked else backend)
    if asked:
        note = ("quantiles and exceedances need each sample's values, which the compiled "
                "kernel does not keep: numpy path")
    if chunk is None:
        chunk = COMPILED_CHUNK if kernel is not None else model.batch_size()
    design = Design(model.inputs, n, seed, grid)
    total = design.total
    job = BlockJob(model, design, kernel, drop_failed, min(chunk, block))
    if asked:
        job.retain = bool(answers.probabilities)
        job.thresholds = tuple((t.level, t.index, t.threshold) for t in answers.targets)
    if total * model.n_times > PILOT_FROM:
        _announce(model, job, total, block, backend, executor, workers)
    generated = _time.perf_counter() - generating

    start = _time.perf_counter()
    blocks = plan(total, block)
    bar = Progress("monte-carlo", total, progress)
    moments = {level: RunningMoments() for level in model.levels}
    failed = resolved = done = 0
    reasons: dict = {}
    # Quantiles: the kept samples' values, in block order (the budget counted them).
    kept_values = {level: np.empty((len(model.quantities), model.n_times, total))
                   for level in model.levels} if asked and job.retain else None
    exceeded = [0] * len(job.thresholds)
    offset = 0
    if local:
        # In this process the bar follows chunks; from a cluster, whole blocks.
        def advance(count):
            nonlocal done
            done += count
            bar.update(done)

        job.progress = advance if workers == 1 else None

    def consume(result):
        # Blocks arrive here in block order, each exactly once (OrderedMerge).
        nonlocal failed, resolved, done, offset
        for name, count in result.reasons.items():
            reasons[name] = reasons.get(name, 0) + count
            failed += count
        if result.error is not None:
            raise result.error
        resolved += result.resolved
        for level in model.levels:
            moments[level] = moments[level].merge(result.moments[level])
        for i, count in enumerate(result.exceeded):
            exceeded[i] = exceeded[i] + count
        if kept_values is not None:
            size = result.moments[model.levels[0]].count
            for level, values in result.values.items():
                kept_values[level][..., offset:offset + size] = values
            offset += size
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

    inflation = 1.0
    if grid and total > n:
        # The n^N_u combinations of n draws per variable are not independent samples:
        # the grid mean's variance is sum_u sigma_u^2 / n^|u| over the ANOVA terms u,
        # at most sigma^2 / n (equality for additive functions). The standard errors
        # therefore use the n draws per variable (times the fraction of samples kept),
        # not the n^N_u runs, which understated them by up to sqrt(n^(N_u - 1)).
        inflation = np.sqrt(total / n)
    timed = model.times is not None
    results = {}
    for level in model.levels:
        m = moments[level]
        stats = [np.asarray(a) for a in (m.mean, m.std, m.stderr_mean * inflation,
                                         m.stderr_std * inflation)]
        if not timed:
            stats = [a[:, 0] for a in stats]
        mean, std, se_mean, se_std = stats
        results[level] = {
            name: QuantityResult(mean=mean[i].copy(), std=std[i].copy(),
                                 stderr_mean=se_mean[i].copy(), stderr_std=se_std[i].copy())
            for i, name in enumerate(model.quantities)}
    extra = {**model.settings(), "chunk": chunk, "grid": grid, "backend": backend,
             "block": block, "blocks": len(blocks), "executor": executor_name(executor)}
    if note:
        extra["backend_note"] = note
    if kernel is not None:
        extra["resolved_by_numpy"] = resolved
    if grid:
        extra["samples_per_variable"] = n
    if not model.inputs.independent:
        extra["correlation"] = model.inputs.to_dict()["copulas"]
    if reasons:
        extra["failures"] = reasons
    result = PropagationResult(
        problem=model.name, method="monte-carlo", order=None, terms=None, samples=total,
        seed=seed, wall_time_s=wall, setup_time_s=generated, results=results,
        random_variables=tuple(model.random_variables), time=model.times,
        failed=failed, dropped=failed, extra=extra)
    if asked:
        _answer(result, answers, model, kept_values, exceeded)
    return result


def _answer(result, answers: Request, model, kept_values, exceeded) -> None:
    """Attach the quantiles of the kept samples and the exceedance frequencies to
    ``result`` (:mod:`mbuq.engine.quantiles`), timed apart from ``wall_time_s``."""
    start = _time.perf_counter()
    kept = result.samples - result.dropped
    grid = bool(result.extra.get("grid")) and result.samples > result.extra.get(
        "samples_per_variable", result.samples)
    effective = effective_samples(result)
    quantiles = {}
    if kept_values is not None:
        result.sample_values = {
            level: {name: kept_values[level][i, :, :kept]
                    for i, name in enumerate(model.quantities) if name in result.results[level]}
            for level in model.levels}
        quantiles = from_samples(result.sample_values, answers.probabilities,
                                 answers.confidence, effective if grid else None)
    frequencies = {t.spec: np.asarray(exceeded[i], dtype=float) / kept
                   for i, t in enumerate(answers.targets)}
    info = {"from": "samples", "samples": kept, "confidence": answers.confidence}
    if grid:
        info["effective_samples"] = effective
    attach(result, answers.probabilities, quantiles, answers.targets, frequencies, effective,
           info)
    info["time_s"] = _time.perf_counter() - start
