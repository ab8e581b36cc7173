"""Fixed blocks of Monte Carlo samples: the unit of seeding, of distribution and of merging.

A run of ``N`` samples is cut into blocks of :data:`BLOCK` samples (the last one
shorter), whatever executes them. Each block is solved chunk by chunk (the
chunk only bounds memory) and reduced to its own moments
(:class:`~mbuq.uq.statistics.RunningMoments` per level); the caller merges the
blocks' moments in block order. So which thread, process or machine ran a
block, and how many there were, changes nothing in the result.

Sampling
--------
Random design: block ``b`` draws from its own seed, child ``b`` of
``numpy.random.SeedSequence(seed).spawn(n_blocks)``, and within it each random
variable ``j`` from that child's ``j``-th spawned child (one stream per
variable: chunks take consecutive draws from it). A child is rebuilt from its
spawn key, ``SeedSequence(seed, spawn_key=(b, j))``, never by spawning from a
shared object, so a retried block draws exactly the same samples. A run's first
blocks are those of any longer run with the same seed.

Grid design (the thesis's): the ``n`` values of variable ``j`` are drawn once
from child ``j`` of ``SeedSequence(seed)``; blocks are ranges of the
combination index (first variable slowest, as ``itertools.product``).
"""

from __future__ import annotations

import hashlib
import pickle
import threading
from dataclasses import dataclass, field

import numpy as np

from .statistics import RunningMoments

__all__ = ["BLOCK", "Block", "BlockResult", "Design", "BlockJob", "plan"]

#: Samples per block (2**18): small enough to spread a million-sample run over a few
#: workers, large enough that a block's scheduling costs ~1 % of its solve time.
BLOCK = 2**18
LEVELS = ("position", "velocity", "acceleration")


@dataclass(frozen=True)
class Block:
    """Samples ``start <= i < stop`` of the run, block number ``index``."""

    index: int
    start: int
    stop: int

    @property
    def size(self) -> int:
        return self.stop - self.start


def plan(total: int, block: int) -> list:
    """The blocks of a run of ``total`` samples, ``block`` samples each (the last shorter)."""
    return [Block(b, start, min(total, start + block))
            for b, start in enumerate(range(0, total, block))]


@dataclass
class BlockResult:
    """What one block returns: its moments (``None`` for an error), failed-sample counts by
    reason, the error to raise (failures without ``drop_failed``), and how many samples the
    compiled kernel handed back to the numpy path."""

    index: int
    count: int
    moments: dict | None
    reasons: dict = field(default_factory=dict)
    error: Exception | None = None
    resolved: int = 0


class Design:
    """Which samples a run draws: random (per-block streams) or the full-factorial grid.

    Parameters
    ----------
    distributions : sequence of Distribution
    n : int
        Samples, or values per variable for the grid.
    seed : int
    grid : bool
    """

    def __init__(self, distributions, n: int, seed: int, grid: bool):
        self.distributions = tuple(distributions)
        self.n, self.seed, self.grid = int(n), int(seed), bool(grid)
        n_random = len(self.distributions)
        self.total = self.n**n_random if grid else self.n
        # Place values of the grid's index digits, first variable slowest (a random
        # design has none: n ** N_u need not fit in 64 bits there).
        self.strides = np.array([self.n ** (n_random - 1 - j) if grid else 1
                                 for j in range(n_random)], dtype=np.int64)
        self._values = None

    @property
    def values(self) -> np.ndarray:
        """Grid values ``(n_random, n)`` (physical units), drawn on first use."""
        if self._values is None:
            streams = np.random.SeedSequence(self.seed).spawn(len(self.distributions))
            self._values = np.array([d.sample(self.n, rng=np.random.default_rng(s))
                                     for d, s in zip(self.distributions, streams)])
        return self._values

    def generators(self, block: Block) -> list:
        """The block's generators, one per random variable (random design)."""
        return [np.random.default_rng(np.random.SeedSequence(self.seed,
                                                             spawn_key=(block.index, j)))
                for j in range(len(self.distributions))]

    def draw(self, generators, size: int) -> list:
        """The next ``size`` samples of a block's streams, as a list of ``(size,)`` columns."""
        return [d.sample(size, rng=g) for d, g in zip(self.distributions, generators)]

    def at(self, index) -> list:
        """Grid samples at combination indices ``index``, as columns."""
        index = np.asarray(index, dtype=np.int64)
        return [values[(index // stride) % self.n]
                for values, stride in zip(self.values, self.strides)]

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_values"] = None  # redrawn where needed: cheaper than shipping it
        return state


# -- the block job -----------------------------------------------------------------------
_PROBLEMS: dict = {}
_PROBLEMS_LOCK = threading.Lock()


def _portable(problem) -> bytes:
    """The problem pickled without its derived caches (sympy matrices, generated
    functions), which every process rebuilds once."""
    state = {k: v for k, v in problem.__dict__.items() if k not in ("symbolic", "kernels",
                                                                    "dynamics_model")}
    clone = object.__new__(type(problem))
    clone.__dict__.update(state)
    return pickle.dumps(clone)


def _unpickled(data: bytes):
    """One problem object per process and pickled problem, so its kernels are built once."""
    key = hashlib.sha256(data).hexdigest()
    with _PROBLEMS_LOCK:
        problem = _PROBLEMS.get(key)
        if problem is None:
            problem = _PROBLEMS[key] = pickle.loads(data)
        return problem


class BlockJob:
    """Solve one :class:`Block` and reduce it to moments; picklable for a Dask cluster.

    Parameters
    ----------
    problem : mbuq.model.Problem
    design : Design
    backend : {"numba", "numpy"}
    drop_failed : bool
    chunk : int
        Samples per chunk (memory bound only).
    """

    def __init__(self, problem, design: Design, backend: str, drop_failed: bool, chunk: int):
        self.problem, self.design, self.backend = problem, design, backend
        self.drop_failed, self.chunk = drop_failed, int(chunk)
        self.progress = None  # in-process only: called with the samples done per chunk

    def __getstate__(self):
        state = dict(self.__dict__)
        state["problem"] = _portable(self.problem)
        state["progress"] = None
        return state

    def __setstate__(self, state):
        state["problem"] = _unpickled(state["problem"])
        self.__dict__.update(state)

    def __call__(self, block: Block) -> BlockResult:
        if self.backend == "numba":
            return self._compiled(block)
        return self._numpy(block)

    def _chunks(self, block: Block):
        return [(begin, min(block.stop, begin + self.chunk))
                for begin in range(block.start, block.stop, self.chunk)]

    def _numpy_job(self):
        from ..kinematics.batch import BatchSolver
        from .monte_carlo import _ChunkJob
        from .quantities import QuantitySet

        problem = self.problem
        return _ChunkJob(problem, BatchSolver(problem), QuantitySet.of(problem), problem.time,
                         self.drop_failed)

    def _numpy(self, block: Block) -> BlockResult:
        job, design = self._numpy_job(), self.design
        generators = None if design.grid else design.generators(block)
        moments = {level: RunningMoments() for level in LEVELS}
        reasons: dict = {}
        for begin, end in self._chunks(block):
            x = design.at(np.arange(begin, end)) if design.grid else \
                design.draw(generators, end - begin)
            error = _merge(moments, reasons, job(x, end))
            if error is not None:
                return BlockResult(block.index, block.size, None, reasons, error)
            if self.progress is not None:
                self.progress(end - begin)
        return BlockResult(block.index, block.size, moments, reasons)

    def _compiled(self, block: Block) -> BlockResult:
        from ..compiled.backend import kernel_for

        kernel, design = kernel_for(self.problem), self.design
        job = None
        state = kernel.state(self.chunk)
        generators = None if design.grid else design.generators(block)
        resolved = {level: RunningMoments() for level in LEVELS}
        reasons: dict = {}
        n_resolved = 0
        for begin, end in self._chunks(block):
            if design.grid:
                hard = kernel.run(state, grid=design.values, strides=design.strides,
                                  start=begin, size=end - begin)
            else:
                x = np.array(design.draw(generators, end - begin))
                hard = kernel.run(state, x=x)
            if hard.size:
                # The numpy path decides these: its general solver classifies failures.
                job = job or self._numpy_job()
                x_hard = design.at(begin + hard) if design.grid else [c[hard] for c in x]
                n_resolved += hard.size
                error = _merge(resolved, reasons, job(x_hard, end))
                if error is not None:
                    return BlockResult(block.index, block.size, None, reasons, error, n_resolved)
            if self.progress is not None:
                self.progress(end - begin)
        moments = kernel.moments(state, self.problem.time is not None)
        moments = {level: moments[level].merge(resolved[level]) for level in LEVELS}
        return BlockResult(block.index, block.size, moments, reasons, None, n_resolved)


def _merge(moments: dict, reasons: dict, outcome):
    """Fold one chunk's ``(moments, reasons, error, end)`` in; returns its error, if any."""
    chunk_moments, chunk_reasons, error, _ = outcome
    for name, count in chunk_reasons.items():
        reasons[name] = reasons.get(name, 0) + count
    if error is not None:
        return error
    for level in LEVELS:
        moments[level] = moments[level].merge(chunk_moments[level])
    return None
