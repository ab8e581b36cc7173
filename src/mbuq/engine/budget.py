"""Up-front budgets of a propagation: the memory it needs and the time it may take.

Before a method runs, :func:`check` estimates from the sizes alone — never by building
them — what the run will hold in memory, and refuses it at once
(:class:`BudgetError`, ``mbuq run`` exits 2) when that exceeds the memory available,
with the estimate in the message. It also refuses Monte Carlo runs beyond the 64-bit
sample index (:data:`MAX_SAMPLES`). A run that fits but is expected to take more than
:data:`LONG_RUN_S` (a day) is announced before it starts by a :class:`LongRunWarning`
(``mbuq run`` prints it as ``mbuq: note: ...`` on stderr); it is not refused and asks
for no confirmation (Ctrl-C stops it).

What is counted (8-byte floats):

- **PCE methods**: basis terms ``T`` (binomial coefficients,
  :func:`~mbuq.pce.multi_index.count_terms`), quadrature nodes ``N`` (tensor
  ``(2P + 1)^d`` or the Smolyak grid's count,
  :func:`~mbuq.pce.quadrature.product_grid_size`, and the nodes its construction holds
  before merging), the design matrix and projector (``N × T`` each, and one
  temporary), the node solutions (``N × n_t × n_quantities`` per level, and the
  solver's temporaries), the coefficients, and for ``galerkin`` the Jacobians at the
  nodes and the block Jacobian ``(T·k)²`` where it is formed densely; ``regression``
  adds its design points' matrix and pseudo-inverse.
- **sparse** (:func:`estimate_sparse`): its design points (``N``, given or
  :func:`~mbuq.engine.sparse.default_samples`), the largest candidate matrix it will form
  (``N × T`` and two working copies, its Gram matrix when ``T ≤ N``; candidates above
  :data:`~mbuq.engine.sparse.MAX_CANDIDATE_BYTES` are skipped by the method, and a design
  too large for even the order-1 candidate is refused), the final design matrix and
  projector, and the node solutions.
- **Monte Carlo**: a grid design's values (``d × n``) and the chunks in flight
  (``chunk × n_t × n_quantities`` per level and the solver's temporaries, per worker);
  the plan of blocks itself is lazy and costs nothing.

Time: only runs of more than :data:`PILOT_FROM` sample-time points are timed. Monte Carlo
solves two pilot chunks of the run's first samples (growing by fours from 64 until the
larger takes 20 ms or is a whole chunk: :func:`chunk_cost`), fits a cost per call plus
a cost per sample, and extrapolates to the run's chunks and workers; the PCE methods
time their node solves the same way and count their linear algebra at :data:`FLOPS`.

The memory available is ``MemAvailable`` of ``/proc/meminfo`` (else
``os.sysconf("SC_AVPHYS_PAGES")`` pages, else the physical memory), bounded by a cgroup
limit when one is set; the environment variable ``MBUQ_MEMORY_LIMIT`` (bytes, or with a
suffix ``K``, ``M``, ``G``, ``T``: powers of 1024) or :data:`MEMORY_LIMIT` overrides it.
"""

from __future__ import annotations

import math
import os
import re
import time
import warnings
from dataclasses import dataclass, field

from ..errors import OptionError
from ..pce.multi_index import count_terms
from ..pce.quadrature import MAX_TENSOR_NODES, product_grid_size, smolyak_size
from .sparse import MAX_CANDIDATE_BYTES, Q_NORMS, default_samples, most_terms

__all__ = ["BudgetError", "LongRunWarning", "Estimate", "check", "available_memory",
           "estimate_pce", "estimate_monte_carlo", "estimate_sparse", "chunk_cost",
           "note_long_run",
           "pce_seconds", "format_bytes", "format_duration", "MEMORY_ENV", "MEMORY_LIMIT",
           "MAX_SAMPLES", "LONG_RUN_S", "PILOT_FROM", "FLOPS"]

#: Environment variable overriding the memory available (bytes; suffixes K, M, G, T).
MEMORY_ENV = "MBUQ_MEMORY_LIMIT"
#: Memory available in bytes, when set (tests); the environment variable wins over it.
MEMORY_LIMIT: int | None = None
#: Most samples of a Monte Carlo run (with a grid: combinations), the 64-bit sample index.
MAX_SAMPLES = 2**62
#: A run expected to take longer than this (s) is announced before it starts.
LONG_RUN_S = 86_400.0
#: Runs of more sample-time points than this measure their cost on pilot chunks.
PILOT_FROM = 10**7
#: Floating-point operations per second assumed for the PCE methods' linear algebra.
FLOPS = 1e9
#: Temporaries of a batched solve, in arrays of ``n_quantities × n_t × B`` (a kinematic
#: chain's Newton iterates, Jacobians, right-hand sides and levels; generous).
SOLVE_FACTOR = 8
#: Mirrors ``mbuq.models.kinematic_galerkin.DENSE_BUDGET``: above it the block Jacobian is
#: never formed (matrix-free GMRES).
DENSE_BUDGET = 2e8
#: Mirrors ``mbuq.models.kinematic_galerkin.DENSE_CHUNK``: the most doubles of the pair
#: weights ``(terms², nodes)`` and of the block products formed from them at once.
DENSE_CHUNK = 2**22
_DOUBLE = 8


class BudgetError(OptionError):
    """A run that cannot fit in memory, or a sample count beyond the index range; the
    message gives the estimate. An :class:`~mbuq.errors.OptionError` (``mbuq run``
    exits 2)."""


class LongRunWarning(UserWarning):
    """A run expected to take more than :data:`LONG_RUN_S`; issued before it starts."""


@dataclass
class Estimate:
    """What a run will hold and do, estimated from its sizes.

    Attributes
    ----------
    what : str
        The run in words, naming the options that size it.
    sizes : list of str
        Its sizes in words ("316 251 terms", ...).
    memory : dict
        Bytes by part ("design matrix", ...), the largest first when formatted.
    points : int
        Deterministic solves times time steps (sample-time points).
    flops : float
        Floating-point work beyond the solves (linear algebra).
    """

    what: str
    sizes: list = field(default_factory=list)
    memory: dict = field(default_factory=dict)
    points: int = 0
    flops: float = 0.0

    @property
    def bytes(self) -> float:
        return float(sum(self.memory.values()))

    def describe(self) -> str:
        parts = sorted(self.memory.items(), key=lambda item: -item[1])
        largest = ", ".join(f"{name} ~{format_bytes(size)}" for name, size in parts[:3]
                            if size >= 0.01 * self.bytes)
        sizes = ", ".join(self.sizes)
        return f"{self.what}: {sizes}{'; ' if sizes else ''}{largest}; " \
               f"~{format_bytes(self.bytes)} in all"


# -- formatting -----------------------------------------------------------------------------
def format_bytes(size: float) -> str:
    """``1.7e14`` → ``"170 TB"`` (decimal units, two or three digits)."""
    size = float(size)
    for unit, scale in (("EB", 1e18), ("PB", 1e15), ("TB", 1e12), ("GB", 1e9),
                        ("MB", 1e6), ("kB", 1e3)):
        if size >= scale:
            value = size / scale
            if value >= 1e4:
                return f"{size:.2g} B"
            return f"{value:.3g} {unit}"
    return f"{size:.0f} B"


def format_duration(seconds: float) -> str:
    """Seconds in words: ``"3.2 years"``, ``"31 h"``, ``"12 min"``."""
    s = float(seconds)
    if s >= 3.156e7 * 1e6:
        return f"{s / 3.156e7:.2g} years"
    for unit, scale in (("years", 3.156e7), ("days", 86_400.0), ("h", 3600.0),
                        ("min", 60.0)):
        if s >= 2 * scale or (unit == "h" and s >= scale):
            return f"{s / scale:.3g} {unit}"
    return f"{s:.3g} s"


def _count(n) -> str:
    """An integer with thin grouping (``316 251``), or ``6.8e+07`` style when huge."""
    n = int(n)
    return f"{n:,}".replace(",", " ") if n < 10**9 else f"{float(n):.3g}"


# -- memory available -----------------------------------------------------------------------
_SUFFIX = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}
_BYTES = re.compile(r"\s*([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([KMGT]?)(?:i?B)?\s*", re.IGNORECASE)


def _parse_bytes(text: str) -> int:
    match = _BYTES.fullmatch(text)
    value = float(match[1]) * _SUFFIX[match[2].upper()] if match else math.nan
    if not math.isfinite(value) or value <= 0:
        raise BudgetError(f"environment variable {MEMORY_ENV}={text!r}: expected a positive "
                          "number of bytes, optionally with a suffix K, M, G or T (e.g. 4G)")
    return int(value)


def _meminfo_available():
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room():
    """Room left under a cgroup v2 memory limit, or None."""
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as handle:
            limit = handle.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as handle:
            current = int(handle.read().strip())
        return max(0, int(limit) - current)
    except (OSError, ValueError):
        return None


def available_memory() -> tuple[int, str]:
    """``(bytes, where the figure comes from)``: the memory a run may use."""
    text = os.environ.get(MEMORY_ENV)
    if text:
        return _parse_bytes(text), f"{MEMORY_ENV}={text}"
    if MEMORY_LIMIT is not None:
        return int(MEMORY_LIMIT), "mbuq.engine.budget.MEMORY_LIMIT"
    found = _meminfo_available()
    if found is None:
        try:
            found = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            try:
                found = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            except (ValueError, OSError, AttributeError):
                found = 2**62  # nothing to measure: no refusal on memory
    room = _cgroup_room()
    if room is not None and room < found:
        return room, "available (cgroup limit)"
    return int(found), "available"


# -- estimates ------------------------------------------------------------------------------
def _where(name, given, model, value) -> str:
    """Option ``name`` with its value and where it was set, for messages."""
    if isinstance(value, int) and not isinstance(value, bool) and value >= 10**12:
        value = _Big(value)
    if name in given:
        return f"{name}={value!r}"
    analysis = getattr(model, "analysis", None) or {}
    if analysis.get(name) is not None:
        return f"[analysis] {name} = {value!r}"
    return f"{name}={value!r} (default)"


class _Big(int):
    """An integer too long to print in full: ``1e+99``."""

    def __repr__(self) -> str:
        return f"{float(self):.6g}"


def _variables(model) -> str:
    names = list(model.random_variables)
    listing = f" ({', '.join(names)})" if len(names) <= 6 else ""
    return f"{len(names)} random variable{'s' if len(names) != 1 else ''}{listing}"


def _grid(distributions, order: int, method: str, options: dict):
    """``(kind, nodes, built, words)`` of the grid ``method`` integrates on."""
    d = len(distributions)
    if method == "nisp" and options.get("quadrature") == "smolyak":
        level = order if options.get("level") is None else int(options["level"])
        nodes, built = smolyak_size(distributions, level)
        return "smolyak", nodes, built, f"Smolyak level {level}"
    if method == "nisp" and options.get("nodes") is not None:
        nodes = int(options["nodes"]) ** d
        return "tensor", nodes, nodes, f"tensor, {options['nodes']} per variable"
    kind, nodes, built = product_grid_size(distributions, order, order + 1)
    words = f"tensor, {2 * order + 1} per variable" if kind == "tensor" else \
        f"Smolyak level {order + 1}, as the tensor grid's {_count((2 * order + 1) ** d)} " \
        f"would exceed {_count(MAX_TENSOR_NODES)}"
    return kind, nodes, built, words


def estimate_pce(method: str, model, options: dict, quantities=None, given=(),
                 limit: float | None = None) -> Estimate:
    """The :class:`Estimate` of a PCE ``method`` on ``model`` with resolved ``options``.

    ``quantities``: the number of quantities (None: asked of the model only if the parts
    that do not depend on it fit ``limit``, since a kinematic chain derives its equations
    to know them).
    """
    distributions = tuple(model.inputs.germs)
    d = len(distributions)
    order = int(options["order"])
    truncation = options.get("truncation") or "total"
    q = options.get("q")
    keys = [_where("order", given, model, order)]
    if truncation != "total":
        keys.append(_where("truncation", given, model, truncation))
    if q is not None:
        keys.append(_where("q", given, model, q))
    for name in ("quadrature", "nodes", "level", "oversampling"):
        if options.get(name) is not None and name in given:
            keys.append(_where(name, given, model, options[name]))
    estimate = Estimate(f"{method} with {', '.join(keys)} on {_variables(model)}")
    if d == 0:
        return estimate
    kind, nodes, built, grid_words = _grid(distributions, order, method, options)
    # Terms: counted, never listed; a count far above what could fit stops early.
    cap = None if limit is None else int(limit // (2 * _DOUBLE * max(1, nodes))) + 1
    terms = count_terms(d, order, truncation, q, cap=cap)
    over = truncation == "hyperbolic" and cap is not None and terms > cap
    estimate.sizes = [f"{'more than ' if over else ''}{_count(terms)} terms",
                      f"{_count(nodes)} quadrature nodes ({grid_words})"]
    mem = estimate.memory
    mem["multi-indices"] = terms * (d * _DOUBLE + min(d, order) * 6 * _DOUBLE)
    mem["quadrature grid"] = nodes * (3 * d + 1) * _DOUBLE + \
        (built * 3 * d * _DOUBLE if kind == "smolyak" else 0)
    mem["design matrix and projector (nodes x terms)"] = 3.0 * nodes * terms * _DOUBLE
    flops = float(terms) * nodes * (d + 3)  # evaluating the basis at the nodes
    solves = nodes
    if method == "regression":
        points = math.ceil(float(options.get("oversampling") or 3.0) * terms)
        solves += points
        estimate.sizes.append(f"{_count(points)} design points")
        mem["regression design and pseudo-inverse"] = (5.0 * points * terms +
                                                       2.0 * terms * terms) * _DOUBLE
        flops += 8.0 * points * terms * terms + 4.0 * terms**3
    n_t = model.n_times
    n_levels = len(model.levels)
    if quantities is None and limit is not None and estimate.bytes > limit:
        return estimate  # refused already; do not derive equations to say so
    n_q = len(model.quantities) if quantities is None else int(quantities)
    mem["node solutions"] = float(solves) * n_t * n_q * (n_levels + 1 + SOLVE_FACTOR) * _DOUBLE
    mem["coefficients"] = 2.0 * terms * n_t * n_q * n_levels * _DOUBLE
    flops += 2.0 * terms * solves * n_t * n_q * n_levels  # projections
    if method in ("galerkin", "projected-newton"):
        k = n_q  # at most: the dependent coordinates are among the quantities
        mem["Jacobians at the nodes"] = 2.0 * nodes * k * (k + 2) * _DOUBLE
        size = float(terms) * k
        dense = size * size * nodes <= DENSE_BUDGET
        if dense:
            mem["block Jacobian (terms*k)^2"] = 2.0 * size * size * n_t * _DOUBLE
            pairs = float(terms) * (terms + 1) / 2 * nodes
            if pairs <= DENSE_CHUNK:
                # The weights that form every block of every time step in one product
                # (l <= m: the blocks are symmetric in them but for the norms), and a
                # chunk of those products (with its transposed copy).
                mem["pair weights terms^2/2 x nodes"] = pairs * _DOUBLE
                mem["block products"] = 2.0 * min(DENSE_CHUNK, size * size * n_t) * _DOUBLE
            per_step = 2.0 * size * size * nodes + size**3
        else:
            per_step = 120.0 * nodes * terms * k  # matrix-free GMRES products
        flops += 7.0 * n_t * per_step  # Newton iterations and the two linear systems
    if options.get("quantiles") or options.get("exceed"):
        # Draws from the expansion (mbuq.engine.quantiles): the germ points, a block of
        # evaluated columns and its partitioned copy, the design matrix (kept whole up to
        # 2**25 values, else rebuilt in chunks).
        draws = int(options.get("draws") or 10**6)
        mem["draws from the expansion (draws x variables, blocks)"] = (
            float(draws) * d + 2.0 * max(draws, 2**24) + min(float(draws) * terms, 2**25)
        ) * _DOUBLE
        columns = n_q * n_t * n_levels if options.get("quantiles") else n_t
        flops += float(draws) * terms * (d + 2.0 * columns)
    estimate.points = int(solves) * n_t
    estimate.flops = flops
    return estimate


def estimate_monte_carlo(model, options: dict, given=(), compiled_chunk: int = 2**16) \
        -> Estimate:
    """The :class:`Estimate` of a Monte Carlo run on ``model`` with resolved ``options``.

    Raises
    ------
    BudgetError
        More than :data:`MAX_SAMPLES` samples (with a grid: combinations).
    """
    d = len(model.random_variables)
    n = int(options["samples"])
    grid = bool(options.get("grid"))
    where = _where("samples", given, model, n)
    if grid:
        where += " with grid"
    estimate = Estimate(f"monte-carlo with {where} on {_variables(model)}")
    if d == 0:
        return estimate
    total = n**d if grid else n
    if total > MAX_SAMPLES:
        runs = f"{_count(n)}^{d} = {float(total):.3g} combinations" if grid else \
            f"{float(total):.3g} samples"
        raise BudgetError(f"{_prefix(model)}{estimate.what}: {runs}; expected at most "
                          f"2**62 = {float(MAX_SAMPLES):.3g} (the 64-bit sample index), and "
                          "far fewer to finish: Monte Carlo's error falls like "
                          "1/sqrt(samples)")
    estimate.sizes = [f"{float(total):.3g} runs" if total >= 10**9 else f"{_count(total)} runs"]
    mem = estimate.memory
    if grid:
        mem["grid values (variables x samples)"] = (d + 3.0) * n * _DOUBLE
    block = int(options.get("block") or 2**18)
    chunk = options.get("chunk")
    chunk = min(int(chunk) if chunk else max(model.batch_size(), compiled_chunk), block)
    workers = int(options.get("workers") or 1)
    in_flight = workers if options.get("executor") in (None, "local", "dask") else 1
    n_t = model.n_times
    # A chunk's draws (d × chunk); its solves run model.solve on at most a batch at a time
    # (the compiled kernel keeps no per-sample arrays, and re-solves what it flags in
    # batches too).
    solved = min(chunk, model.batch_size())
    mem["chunks in flight"] = float(in_flight) * (d * chunk + solved * n_t * len(
        model.quantities) * (len(model.levels) + 1 + SOLVE_FACTOR)) * _DOUBLE
    if options.get("quantiles"):
        # Empirical quantiles need every kept sample's values, at every level, quantity
        # and time (mbuq.engine.quantiles).
        n_q, n_levels = len(model.quantities), len(model.levels)
        estimate.sizes.append(f"values kept for quantiles: {_count(total)} samples x "
                              f"{n_q} quantities x {n_t} times x {n_levels} levels")
        mem["samples kept for quantiles (samples x quantities x times x levels)"] = \
            float(total) * n_q * n_t * n_levels * _DOUBLE
    estimate.points = int(total) * n_t
    return estimate


def estimate_sparse(model, options: dict, quantities=None, given=(),
                    limit: float | None = None) -> Estimate:
    """The :class:`Estimate` of a ``sparse`` run on ``model`` with resolved ``options``.

    ``quantities`` as for :func:`estimate_pce`.

    Raises
    ------
    BudgetError
        A design so large that even the order-1 candidate matrix (``N × (d + 1)``) would
        exceed :data:`~mbuq.engine.sparse.MAX_CANDIDATE_BYTES`.
    """
    distributions = tuple(model.distributions)
    d = len(distributions)
    order = int(options["order"])
    design = options.get("design") or "lhs"
    samples = options.get("samples")
    n = default_samples(d, design) if samples is None else int(samples)
    where = _where("samples", given, model, n) if samples is not None else \
        f"samples={n} (default for {d} variables)"
    estimate = Estimate(f"sparse with {_where('order', given, model, order)}, {where} on "
                        f"{_variables(model)}")
    if d == 0:
        return estimate
    cap = MAX_CANDIDATE_BYTES // (_DOUBLE * n)
    largest = max((t for p in range(1, order + 1) for q in Q_NORMS
                   for t in [count_terms(d, p, "hyperbolic", q, cap=cap)] if t <= cap),
                  default=0)
    if largest == 0:
        raise BudgetError(
            f"{_prefix(model)}{estimate.what}: its order-1 candidate matrix ({_count(n)} "
            f"points x {d + 1} terms) would exceed the "
            f"{format_bytes(MAX_CANDIDATE_BYTES)} a candidate may take; expected at most "
            f"{_count(MAX_CANDIDATE_BYTES // (_DOUBLE * (d + 1)))} samples (fewer points "
            "suffice for a sparse expansion)")
    kept = min(largest, most_terms(n))
    estimate.sizes = [f"{_count(n)} design points", f"largest candidate {_count(largest)} terms"]
    mem = estimate.memory
    mem["design points"] = 3.0 * n * d * _DOUBLE
    mem["candidate matrix and working copies"] = 3.0 * n * largest * _DOUBLE + \
        (float(largest) ** 2 * _DOUBLE if largest <= n else 0.0)
    n_t = model.n_times
    n_levels = len(model.levels)
    if quantities is None and limit is not None and estimate.bytes > limit:
        return estimate  # refused already; do not derive equations to say so
    n_q = len(model.quantities) if quantities is None else int(quantities)
    union = min(float(largest) * order, float(kept) * n_q * n_levels)
    mem["final design and projector"] = 2.0 * n * union * _DOUBLE
    mem["node solutions"] = float(n) * n_t * n_q * (n_levels + 1 + SOLVE_FACTOR) * _DOUBLE
    mem["coefficients"] = 2.0 * union * n_t * n_q * n_levels * _DOUBLE
    # Per quantity and candidate: a selection path (LARS: N T per step) and its
    # leave-one-out QR (N k per step), over at most N / 2 steps; Q_NORMS candidates per degree.
    paths = float(order) * len(Q_NORMS) * n_q * n_levels
    estimate.flops = paths * (2.0 * n * largest * kept + 4.0 * n * kept * kept)
    estimate.points = int(n) * n_t
    return estimate


def _prefix(model) -> str:
    source = getattr(model, "source", "") or ""
    return f"{source}: " if source else ""


def check(method, model, options: dict, given=()) -> Estimate:
    """Refuse now what cannot fit; return the :class:`Estimate` of a run that can.

    Parameters
    ----------
    method : mbuq.engine.methods.Method
    model : mbuq.engine.Model
        Not yet prepared: counting needs only its random variables and sizes.
    options : dict
        The method's resolved options.
    given : collection of str
        Options the caller gave (the others came from the file or the defaults), so the
        message says where a value came from.

    Raises
    ------
    BudgetError
        With the estimate, when it exceeds the memory available, or for a Monte Carlo
        run beyond :data:`MAX_SAMPLES`.
    """
    limit, where = available_memory()
    if method.name == "sparse":
        estimate = estimate_sparse(model, options, given=given, limit=limit)
    elif method.polynomial_chaos:
        estimate = estimate_pce(method.name, model, options, given=given, limit=limit)
    elif method.name == "monte-carlo":
        estimate = estimate_monte_carlo(model, options, given=given)
    else:
        return Estimate(method.name)
    if estimate.bytes > limit:
        raise BudgetError(
            f"{_prefix(model)}{estimate.describe()} > {format_bytes(limit)} {where}. "
            + _advice(method.name, options))
    return estimate


def _advice(method: str, options: dict) -> str:
    if method == "monte-carlo" and options.get("quantiles"):
        return ("Expected a run that fits: fewer samples or no quantiles (exceedance "
                "probabilities are counted as the samples stream and need no stored values; "
                "a PCE method's quantiles come from draws of its expansion).")
    if method == "monte-carlo":
        return ("Expected a run that fits: fewer values per variable (a grid's error falls "
                "like n^(-1/2) anyway), or a random design (no grid: no stored values).")
    if method == "sparse":
        return ("Expected a run that fits: fewer samples (mbuq run --samples N) or a lower "
                f"order (the memory available is measured now; {MEMORY_ENV} overrides it).")
    return ("Expected a basis and grid that fit: a lower order, truncation='hyperbolic' "
            "with q < 1 (mbuq run --truncation hyperbolic --q 0.6), or fewer random "
            f"variables (the memory available is measured now; {MEMORY_ENV} overrides it).")


# -- time -------------------------------------------------------------------------------
def chunk_cost(run, largest: int, smallest: int = 64, enough_s: float = 0.02) \
        -> tuple[float, float, int]:
    """``(a, b, m)``: the cost ``a + b·m`` (s) of solving ``m`` samples in one call, fitted
    to ``run(m)`` timed at two pilot sizes ``m/4`` and ``m``, after a warm-up call of a
    few samples; ``m`` grows from ``4 * smallest`` by fours until the larger pilot takes
    ``enough_s`` or reaches ``largest``.

    Batched solves cost a fixed part per call (a closed loop's ODE steps) and a part per
    sample; the fit extrapolates both to the run's chunks.
    """
    largest = max(1, int(largest))
    run(min(8, largest))
    small = max(1, min(smallest, largest // 4))
    while True:
        big = min(4 * small, largest)
        times = []
        for m in (small, big):
            start = time.perf_counter()
            run(m)
            times.append(time.perf_counter() - start)
        if times[1] >= enough_s or big >= largest:
            break
        small = big
    (t1, t2) = times
    per_sample = max(0.0, (t2 - t1) / (big - small)) if big > small else t2 / big
    fixed = max(0.0, t1 - per_sample * small)
    if per_sample == 0.0 and fixed == 0.0:
        per_sample = t2 / big
    return fixed, per_sample, big


def pce_seconds(estimate: Estimate, model) -> float:
    """Seconds a PCE run is expected to take: its linear algebra at :data:`FLOPS`, plus
    its node solves measured on pilot chunks (only beyond :data:`PILOT_FROM` points)."""
    seconds = estimate.flops / FLOPS
    if estimate.points > PILOT_FROM:
        chunk = model.batch_size()
        x = model.inputs.sample(chunk, rng=0)
        fixed, per_sample, _ = chunk_cost(lambda m: model.solve(x[:, :m]), chunk)
        samples = estimate.points / model.n_times
        seconds += math.ceil(samples / chunk) * fixed + samples * per_sample
    return seconds


def note_long_run(seconds: float, what: str, how: str = "", stacklevel: int = 3) -> bool:
    """Issue a :class:`LongRunWarning` when ``seconds`` exceeds :data:`LONG_RUN_S`."""
    if not seconds > LONG_RUN_S:
        return False
    warnings.warn(f"{what} is expected to take about {format_duration(seconds)}"
                  f"{' (' + how + ')' if how else ''}; it starts now and asks for no "
                  "confirmation (Ctrl-C stops it)", LongRunWarning, stacklevel=stacklevel)
    return True
