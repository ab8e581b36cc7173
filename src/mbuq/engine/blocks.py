"""Fixed blocks of Monte Carlo samples: the unit of seeding, of distribution and of merging.

A run of ``N`` samples is cut into blocks of :data:`BLOCK` samples (the last one
shorter), whatever executes them. Each block is solved chunk by chunk (the
chunk only bounds memory) and reduced to its own moments
(:class:`~mbuq.moments.RunningMoments` per level); the caller merges the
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
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..moments import RunningMoments
from ..pce.inputs import InputLaw
from ..status import Status
from .failures import describe_failures, error_class, first_failures, reasons

__all__ = ["BLOCK", "Block", "BlockResult", "Design", "BlockJob", "Plan", "plan"]

#: Samples per block (2**18): small enough to spread a million-sample run over a few
#: workers, large enough that a block's scheduling costs ~1 % of its solve time.
BLOCK = 2**18


@dataclass(frozen=True)
class Block:
    """Samples ``start <= i < stop`` of the run, block number ``index``."""

    index: int
    start: int
    stop: int

    @property
    def size(self) -> int:
        return self.stop - self.start


class Plan(Sequence):
    """The blocks of a run of ``total`` samples, ``block`` samples each (the last shorter).

    Lazy: a block is made when it is reached, so a plan of billions of blocks costs no
    memory (executors keep a bounded window of blocks in flight).
    """

    def __init__(self, total: int, block: int):
        self.total, self.block = int(total), int(block)

    def __len__(self) -> int:
        return -(-self.total // self.block)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(f"block {index} of a plan of {len(self)}")
        start = index * self.block
        return Block(index, start, min(self.total, start + self.block))


def plan(total: int, block: int) -> Plan:
    """The :class:`Plan` of a run of ``total`` samples in blocks of ``block``."""
    return Plan(total, block)


@dataclass
class BlockResult:
    """What one block returns: its moments (``None`` for an error), failed-sample counts by
    reason, the error to raise (failures without ``drop_failed``), and how many samples the
    compiled kernel handed back to the numpy path; when the job asks for them
    (:attr:`BlockJob.retain`, :attr:`BlockJob.thresholds`), the values of the samples kept
    (``{level: (n_quantities, n_t, kept)}``) and the exceedance counts (one ``(n_t,)``
    integer array per threshold)."""

    index: int
    count: int
    moments: dict | None
    reasons: dict = field(default_factory=dict)
    error: Exception | None = None
    resolved: int = 0
    values: dict | None = None
    exceeded: tuple = ()


class Design:
    """Which samples a run draws: random (per-block streams) or the full-factorial grid.

    Parameters
    ----------
    inputs : InputLaw or sequence of Distribution
        The random variables' joint law (:attr:`Model.inputs`), or independent
        distributions. Each variable's stream draws its germ distribution's values; the
        law's :meth:`~mbuq.pce.InputLaw.transform` makes them physical (for independent
        variables, the values drawn).
    n : int
        Samples, or values per variable for the grid.
    seed : int
    grid : bool
    """

    def __init__(self, inputs, n: int, seed: int, grid: bool):
        if not isinstance(inputs, InputLaw):
            distributions = tuple(inputs)
            inputs = InputLaw([f"x{j}" for j in range(len(distributions))], distributions)
        self.inputs = inputs
        self.distributions = inputs.germs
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
        """Grid values ``(n_random, n)`` of the germ distributions, drawn on first use
        (physical units for independent variables: :meth:`at` maps combinations)."""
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
        return self._physical([d.sample(size, rng=g)
                               for d, g in zip(self.distributions, generators)])

    def at(self, index) -> list:
        """Grid samples at combination indices ``index``, as columns."""
        index = np.asarray(index, dtype=np.int64)
        return self._physical([values[(index // stride) % self.n]
                               for values, stride in zip(self.values, self.strides)])

    def _physical(self, columns: list) -> list:
        """Columns of germ-distribution values as physical ones (the law's map; for
        independent variables, the values themselves, untouched)."""
        if self.inputs.independent:
            return columns
        return list(self.inputs.transform(np.array(columns)))

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_values"] = None  # redrawn where needed: cheaper than shipping it
        return state


# -- the block job -----------------------------------------------------------------------
_MODELS: dict = {}
_MODELS_LOCK = threading.Lock()


def _unpickled(data: bytes):
    """One model object per process and pickled model, so its kernels are built once."""
    key = hashlib.sha256(data).hexdigest()
    with _MODELS_LOCK:
        model = _MODELS.get(key)
        if model is None:
            model = _MODELS[key] = pickle.loads(data)
        return model


class BlockJob:
    """Solve one :class:`Block` and reduce it to moments; picklable for a Dask cluster.

    Parameters
    ----------
    model : mbuq.engine.Model
    design : Design
    kernel : object or None
        The model's compiled kernel (:meth:`~mbuq.engine.Model.compiled_kernel`), or
        None for the numpy path.
    drop_failed : bool
    chunk : int
        Samples per chunk (memory bound only).

    Attributes
    ----------
    retain : bool
        Return the values of the samples kept (Monte Carlo quantiles; numpy path only).
    thresholds : tuple
        ``(level, quantity index, Threshold)`` triples whose exceedances each block
        counts (numpy path only).
    """

    def __init__(self, model, design: Design, kernel, drop_failed: bool, chunk: int):
        self.model, self.design, self.kernel = model, design, kernel
        self.drop_failed, self.chunk = drop_failed, int(chunk)
        self.progress = None  # in-process only: called with the samples done per chunk
        self.retain, self.thresholds = False, ()

    def __getstate__(self):
        state = dict(self.__dict__)
        state["model"] = pickle.dumps(self.model)
        state["kernel"] = self.kernel is not None  # rebuilt in the worker
        state["progress"] = None
        return state

    def __setstate__(self, state):
        state["model"] = _unpickled(state["model"])
        state["kernel"] = state["model"].compiled_kernel() if state["kernel"] else None
        self.__dict__.update(state)

    def __call__(self, block: Block) -> BlockResult:
        if self.kernel is not None:
            if self.retain or self.thresholds:
                # The kernel folds each sample into moments and keeps nothing of it.
                raise ValueError("the compiled kernel keeps no sample values: quantiles and "
                                 "exceedances run on the numpy path")
            return self._compiled(block)
        return self._numpy(block)

    def _chunks(self, block: Block):
        return [(begin, min(block.stop, begin + self.chunk))
                for begin in range(block.start, block.stop, self.chunk)]

    def _moments(self, x, end):
        """One chunk ``x`` (``(n_random, size)``) solved and reduced:
        ``(moments, reasons, error)``; ``reasons`` counts failed samples by the status of
        their first failing time, ``error`` is the exception a failure raises."""
        model = self.model
        solution = model.solve(x)
        bad = solution.failed
        counts: dict = {}
        values = solution.values
        if np.any(bad):
            rows = np.flatnonzero(bad)
            _, codes = first_failures(solution.status, rows)
            counts = reasons(codes)
            if not self.drop_failed:
                return None, counts, _failure_error(model, x, solution.status, rows, codes,
                                                    end), None
            values = solution.keep(~bad)
        return {level: RunningMoments.of(v, axis=-1) for level, v in values.items()}, \
            counts, None, values

    def _draw(self, generators, begin, end):
        design = self.design
        if design.grid:
            return np.array(design.at(np.arange(begin, end)))
        return np.array(design.draw(generators, end - begin))

    def _numpy(self, block: Block) -> BlockResult:
        design = self.design
        generators = None if design.grid else design.generators(block)
        moments = {level: RunningMoments() for level in self.model.levels}
        counts: dict = {}
        kept = {level: [] for level in self.model.levels} if self.retain else None
        exceeded = [0] * len(self.thresholds)
        for begin, end in self._chunks(block):
            outcome = self._moments(self._draw(generators, begin, end), end)
            error = _merge(moments, counts, outcome)
            if error is not None:
                return BlockResult(block.index, block.size, None, counts, error)
            values = outcome[3]
            for i, (level, index, threshold) in enumerate(self.thresholds):
                exceeded[i] = exceeded[i] + np.count_nonzero(
                    threshold.exceeded(values[level][index]), axis=-1)
            if kept is not None:
                for level, v in values.items():
                    kept[level].append(v)
            if self.progress is not None:
                self.progress(end - begin)
        if kept is not None:
            kept = {level: np.concatenate(parts, axis=-1) for level, parts in kept.items()}
        return BlockResult(block.index, block.size, moments, counts, values=kept,
                           exceeded=tuple(exceeded))

    def _compiled(self, block: Block) -> BlockResult:
        kernel, design = self.kernel, self.design
        state = kernel.state(self.chunk)
        generators = None if design.grid else design.generators(block)
        resolved = {level: RunningMoments() for level in self.model.levels}
        counts: dict = {}
        n_resolved = 0
        for begin, end in self._chunks(block):
            if design.grid and design.inputs.independent:
                hard = kernel.run(state, grid=design.values, strides=design.strides,
                                  start=begin, size=end - begin)
            elif design.grid:
                # The kernel combines grid values itself, which a copula's map must not
                # skip: it gets the mapped combinations instead.
                x = np.array(design.at(np.arange(begin, end)))
                hard = kernel.run(state, x=x)
            else:
                x = np.array(design.draw(generators, end - begin))
                hard = kernel.run(state, x=x)
            # The numpy path decides these (its general solver classifies failures and
            # continues where the kernel's steps were not trusted), a batch at a time.
            batch = self.model.batch_size()
            for first in range(0, hard.size, batch):
                some = hard[first:first + batch]
                x_hard = np.array(design.at(begin + some)) if design.grid else x[:, some]
                n_resolved += some.size
                error = _merge(resolved, counts, self._moments(x_hard, end))
                if error is not None:
                    return BlockResult(block.index, block.size, None, counts, error, n_resolved)
            if self.progress is not None:
                self.progress(end - begin)
        moments = kernel.moments(state)
        moments = {level: moments[level].merge(resolved[level]) for level in self.model.levels}
        return BlockResult(block.index, block.size, moments, counts, None, n_resolved)


def _failure_error(model, x, status, rows, codes, done):
    """The error for a chunk with failed samples: counts by reason, first values, ranges."""
    why = "; ".join(f"{count} x {name}: {Status[name].reason}"
                    for name, count in reasons(codes).items())
    ranges = ", ".join(f"{name} in [{np.min(x[j, rows]):.6g}, {np.max(x[j, rows]):.6g}]"
                       for j, name in enumerate(model.random_variables))
    message = (f"Monte Carlo: {rows.size} of the first {done} samples failed ({why}); first "
               f"failing sample(s):\n{describe_failures(model, x, status, rows)}\nthe failing "
               f"samples have {ranges}. Statistics are not reported with failed samples: "
               "restrict the distributions to where the model exists, or drop them with "
               "drop_failed=True (mbuq run --drop-failed).")
    return error_class(Status(int(codes[0])))(message)


def _merge(moments: dict, counts: dict, outcome):
    """Fold one chunk's ``(moments, reasons, error)`` in; returns its error, if any."""
    chunk_moments, chunk_counts, error = outcome[:3]
    for name, count in chunk_counts.items():
        counts[name] = counts.get(name, 0) + count
    if error is not None:
        return error
    for level in moments:
        moments[level] = moments[level].merge(chunk_moments[level])
    return None
