"""Quantiles and exceedance probabilities: the answers designers ask for.

Asked with ``propagate(..., quantiles=[0.01, 0.5, 0.99], exceed=["theta3>1.2"])`` (any
method; ``draws=`` for a PCE method), or after the fact with
:meth:`~mbuq.engine.result.PropagationResult.quantiles` and
:meth:`~mbuq.engine.result.PropagationResult.exceedance`. The options are parsed by
:mod:`mbuq.model.answers`; the quantities they name are checked here
(:func:`request_of`).

From an expansion (PCE methods)
-------------------------------
``draws`` germ points (default 10⁶) are drawn with a seeded generator
(:meth:`Basis.sample_germ <mbuq.pce.Basis.sample_germ>`, seed :data:`SEED` unless given:
the same points as ``result.sample(draws, seed)``) and the expansion is evaluated there,
in blocks of quantity-time columns so that no array exceeds :data:`VALUE_FLOATS` values
(the design matrix, ``draws × terms``, is kept whole up to :data:`DESIGN_FLOATS` values
and otherwise rebuilt in chunks per block). Per column:

- the quantile of level ``p`` is ``numpy.quantile``'s default (linear interpolation
  between the order statistics around ``(draws - 1) p``);
- its interval is the distribution-free one of the order statistics
  ``[X_(j), X_(k)]`` (:func:`interval_ranks`: the binomial law of the number of draws
  below the quantile, at least :data:`CONFIDENCE` coverage). It measures the *sampling*
  error of the surrogate's quantile, not the error of the expansion itself (the
  expansion's a-posteriori estimate, ``error_estimate``, speaks of mean and std);
- the probability of exceedance is the fraction of draws beyond the threshold, with the
  sampling standard error ``sqrt(p (1 - p) / draws)`` (again of the surrogate).

From Monte Carlo
----------------
Exceedances are counted per block while the samples stream (no storage): the empirical
frequency, standard error ``sqrt(p (1 - p) / n)`` over the ``n`` samples kept (failed
samples dropped with ``drop_failed`` are left out; ``extra["answers"]["samples"]`` says
how many were used). Quantiles need the sample values: with ``quantiles`` the blocks
return them (:class:`~mbuq.engine.blocks.BlockJob`), merged in block order into one array
per level, refused up front when it cannot fit (:mod:`mbuq.engine.budget`); the
empirical quantiles and their order-statistic intervals follow as above. A ``grid``
design's ``n^N_u`` runs are not independent: its standard errors and intervals use the
effective sample size of its moments (``n`` values per variable times the fraction
kept), conservative as theirs are.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.special import bdtr, ndtri

from ..errors import OptionError
from ..model.answers import Threshold, parse_probabilities, parse_threshold, probability_key
from ..model.options import DEFAULT_DRAWS

__all__ = ["Request", "Target", "request_of", "target_of", "interval_ranks",
           "order_statistics", "from_expansion", "from_samples", "answer_from_expansion",
           "attach", "quantiles_of", "exceedance_of", "effective_samples", "stderr_of",
           "CONFIDENCE", "SEED", "VALUE_FLOATS", "DESIGN_FLOATS", "SUBSAMPLE", "ANSWER_KEYS"]

#: Coverage of the quantiles' order-statistic intervals.
CONFIDENCE = 0.95
#: Seed of the draws from an expansion unless one is given.
SEED = 0
#: Most values of one block of evaluated draws (2**24 doubles: 128 MiB).
VALUE_FLOATS = 2**24
#: Most values of a design matrix kept whole (2**25 doubles: 256 MiB).
DESIGN_FLOATS = 2**25
#: Values of the subsample that brackets an order statistic of a long row (``_select``).
SUBSAMPLE = 2**14
#: The options of the answers, as :func:`mbuq.engine.methods.resolve` returns them.
ANSWER_KEYS = ("quantiles", "exceed", "draws")


@dataclass(frozen=True)
class Target:
    """A :class:`~mbuq.model.answers.Threshold` and the quantity it names: ``level``,
    ``name`` and ``index`` (in the model's quantities; -1 on a result)."""

    threshold: Threshold
    level: str
    name: str
    index: int = -1

    @property
    def spec(self) -> str:
        return self.threshold.spec


@dataclass(frozen=True)
class Request:
    """What a run was asked beyond mean and std (empty: nothing; ``bool`` is False)."""

    probabilities: tuple = ()
    targets: tuple = ()
    draws: int | None = None
    seed: int = SEED
    confidence: float = CONFIDENCE

    def __bool__(self) -> bool:
        return bool(self.probabilities or self.targets)


def target_of(threshold: Threshold, names: dict, quantities=None) -> Target:
    """The :class:`Target` of ``threshold`` among ``names`` (``{level: [names]}``, levels
    in order; the first is the default level).

    Raises
    ------
    OptionError
        A name that is not a quantity (at the level given), listing the valid names.
    """
    levels = list(names)
    level, dot, name = threshold.target.partition(".")
    if dot and level not in names:
        # Quantity names are identifiers: a dot always names a level.
        raise OptionError(f"exceed {threshold.spec!r}: no level {level!r} in this problem; "
                          f"its levels are {', '.join(levels)} (a quantity of the first "
                          "level needs no prefix)")
    if not dot:
        level, name = levels[0], threshold.target
    if name not in names[level]:
        valid = ", ".join(names[level])
        others = ", ".join(lv for lv in levels if lv != level)
        where = f"at level {level!r}" + ("" if dot and level != levels[0] else
                                         " (the first level)")
        raise OptionError(f"exceed {threshold.spec!r}: no quantity {name!r} {where}; valid "
                          f"names: {valid}" + (f"; other levels as LEVEL.NAME with LEVEL in "
                                               f"{others}" if others else ""))
    index = -1 if quantities is None else list(quantities).index(name)
    return Target(threshold, level, name, index)


def _reported(model) -> dict:
    """``{level: [names]}`` the model's results report (less the omitted ones)."""
    omitted = model.settings().get("omitted", {})
    return {level: [n for n in model.quantities if n not in omitted.get(level, ())]
            for level in model.levels}


def request_of(options: dict, model) -> Request:
    """The :class:`Request` in a run's resolved ``options`` (``quantiles``, ``exceed``,
    ``draws``), its thresholds checked against ``model``'s quantities."""
    probabilities = tuple(options.get("quantiles") or ())
    thresholds = tuple(options.get("exceed") or ())
    if not (probabilities or thresholds):
        return Request()
    names = _reported(model)
    targets = tuple(target_of(t, names, model.quantities) for t in thresholds)
    return Request(probabilities, targets, options.get("draws"))


# -- order statistics -----------------------------------------------------------------------
def _cdf(i: int, n: int, p: float) -> float:
    """P(B <= i) for B ~ Binomial(n, p)."""
    if i < 0:
        return 0.0
    if i >= n:
        return 1.0
    return float(bdtr(i, n, p))


def interval_ranks(n: int, p: float, confidence: float = CONFIDENCE, effective=None) -> tuple:
    """``(j, k)``: 0-based positions of the order statistics that bracket the ``p``-quantile
    of the law of ``n`` independent draws with probability at least ``confidence``.

    With ``B ~ Binomial(m, p)`` the number of draws below the quantile,
    ``P(X_(j) <= ξ_p <= X_(k)) = P(j <= B <= k - 1)`` (1-based ranks, any continuous law):
    ``j`` is the largest rank with ``P(B < j) <= α/2``, ``k`` the smallest with
    ``P(B < k) >= 1 - α/2``. ``effective`` (< n: a grid design's dependent runs) computes
    the ranks for that many independent draws and scales them to ``n``, widening the
    interval. ``j == -1`` (``k == n``): no lower (upper) bound at this sample size.
    """
    m = n if effective is None else max(1, min(n, int(effective)))
    half = (1.0 - confidence) / 2.0
    spread = ndtri(1.0 - half) * math.sqrt(m * p * (1.0 - p))
    j = min(m, max(0, math.floor(m * p - spread)))
    while j > 0 and _cdf(j - 1, m, p) > half:
        j -= 1
    while j < m and _cdf(j, m, p) <= half:
        j += 1
    k = min(m + 1, max(1, math.ceil(m * p + spread)))
    while k <= m and _cdf(k - 1, m, p) < 1.0 - half:
        k += 1
    while k > 1 and _cdf(k - 2, m, p) >= 1.0 - half:
        k -= 1
    if m != n:
        j = math.floor(j * n / m)
        k = min(n + 1, math.ceil(k * n / m))
    return j - 1, k - 1


def _lerp(a, b, t):
    # numpy.quantile's own interpolation (exact at both ends).
    return np.where(t < 0.5, a + (b - a) * t, b - (b - a) * (1.0 - t))


def _select(values: np.ndarray, ranks, p: float) -> np.ndarray:
    """The order statistics of 0-based ``ranks`` (close to ``(n - 1) p``) of each row of
    ``values`` (``(m, n)``): ``(m, len(ranks))``.

    Exact either way. A long row is not partitioned whole (numpy's selection costs ~20 ns
    a value): the quantiles of a strided subsample of :data:`SUBSAMPLE` values bracket
    the ranks in a value window 4 subsample standard deviations wide, the values below it
    are counted and the few inside selected; a row whose window misses a rank (rare: the
    subsample is not the law) is partitioned whole.
    """
    m, n = values.shape
    ranks = np.asarray(ranks, dtype=np.int64)
    if n < 2 * SUBSAMPLE:
        return np.partition(values, np.unique(ranks), axis=1)[:, ranks]
    sub = values[:, ::n // SUBSAMPLE]
    size = sub.shape[1]
    margin = 4.0 * math.sqrt(p * (1.0 - p) / size) + 2.0 / size
    low = math.floor((ranks.min() / (n - 1) - margin) * (size - 1))
    high = math.ceil((ranks.max() / (n - 1) + margin) * (size - 1))
    inside_ranks = [r for r in (low, high) if 0 <= r < size]
    window = np.partition(sub, inside_ranks, axis=1) if inside_ranks else None
    a = window[:, low] if low >= 0 else np.full(m, -np.inf)
    b = window[:, high] if high < size else np.full(m, np.inf)
    # Two passes over the values, the rest on booleans.
    under = values < a[:, None]
    inside = values <= b[:, None]
    below = np.count_nonzero(under, axis=1)
    inside &= ~under
    found = np.empty((m, ranks.size))
    for row in range(m):
        first = below[row]
        candidates = values[row][inside[row]]
        if first <= ranks.min() and first + candidates.size > ranks.max():
            local = ranks - first
            found[row] = np.partition(candidates, np.unique(local))[local]
        else:
            found[row] = np.partition(values[row], np.unique(ranks))[ranks]
    return found


def order_statistics(values, probabilities, confidence: float = CONFIDENCE,
                     effective=None) -> tuple:
    """Quantiles and their intervals of each row of ``values`` (``(m, n)``, samples last).

    Returns
    -------
    (q, lower, upper) : ndarray, each ``(n_p, m)``
        ``q`` as ``numpy.quantile(values, probabilities, axis=1)`` (linear); ``lower``,
        ``upper`` the order statistics of :func:`interval_ranks` (``-inf``/``inf`` where
        the sample is too small to bound the quantile).
    """
    values = np.asarray(values, dtype=float)
    m, n = values.shape
    q = np.empty((len(probabilities), m))
    lower, upper = np.full_like(q, -np.inf), np.full_like(q, np.inf)
    for i, p in enumerate(probabilities):
        h = (n - 1) * p
        below = min(n - 1, math.floor(h))
        above = min(n - 1, below + 1)
        j, k = interval_ranks(n, p, confidence, effective)
        ranks = [below, above] + [r for r in (j, k) if 0 <= r < n]
        found = _select(values, ranks, p)
        q[i] = _lerp(found[:, 0], found[:, 1], h - below)
        column = 2
        if j >= 0:
            lower[i] = found[:, column]
            column += 1
        if k < n:
            upper[i] = found[:, column]
    return q, lower, upper


# -- from an expansion ------------------------------------------------------------------------
def _columns(result, pairs) -> tuple:
    """Coefficients ``(n_terms, n_columns)`` of the quantities ``pairs`` (``(level, name)``),
    each ``n_t`` columns, and the first column of each pair."""
    blocks, offsets, start = [], {}, 0
    for level, name in pairs:
        c = np.asarray(result.results[level][name].coefficients, dtype=float)
        c = c.reshape(c.shape[0], -1)
        blocks.append(c)
        offsets[level, name] = start
        start += c.shape[1]
    return np.hstack(blocks), offsets


def _expansion_blocks(basis, coefficients: np.ndarray, germ: np.ndarray):
    """``(start, values)`` per block of columns: the expansion of columns ``start ..`` at
    the draws ``germ``, ``values`` of shape ``(columns, draws)``."""
    draws, terms = germ.shape[0], basis.n_terms
    width = max(1, VALUE_FLOATS // draws)
    design = basis.evaluate(germ).T if draws * terms <= DESIGN_FLOATS else None
    rows = max(1, DESIGN_FLOATS // (4 * terms))
    for start in range(0, coefficients.shape[1], width):
        c = coefficients[:, start:start + width].T
        if design is not None:
            yield start, c @ design
            continue
        values = np.empty((c.shape[0], draws))
        for first in range(0, draws, rows):
            values[:, first:first + rows] = c @ basis.evaluate(germ[first:first + rows]).T
        yield start, values


def _count_exceedances(targets, offsets, n_t, start, values, counts) -> None:
    """Add the exceedances in ``values`` (columns ``start ..``) to ``counts`` by spec."""
    stop = start + values.shape[0]
    for target in targets:
        first = offsets[target.level, target.name]
        low, high = max(first, start), min(first + n_t, stop)
        if low < high:
            counts[target.spec][low - first:high - first] += np.count_nonzero(
                target.threshold.exceeded(values[low - start:high - start]), axis=1)


def from_expansion(result, probabilities=(), targets=(), draws: int = DEFAULT_DRAWS,
                   seed=SEED, confidence: float = CONFIDENCE, pairs=None) -> tuple:
    """Quantiles and exceedances of a PCE ``result``'s quantities from ``draws`` draws.

    Returns
    -------
    (quantiles, exceedances) : dict, dict
        ``{level: {name: (q, lower, upper)}}``, arrays ``(n_p, n_t)``, when
        ``probabilities`` are given: of every quantity, or of the ``(level, name)``
        ``pairs`` only (the thresholds' quantities must be among them);
        ``{spec: probability}``, arrays ``(n_t,)``.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    germ = result.basis.sample_germ(int(draws), rng)
    n_t = 1 if result.time is None else len(result.time)
    if probabilities and pairs is None:
        pairs = [(level, name) for level, qs in result.results.items() for name in qs]
    elif not probabilities:
        pairs = list(dict.fromkeys((t.level, t.name) for t in targets))
    coefficients, offsets = _columns(result, pairs)
    n_p = len(probabilities)
    stats = np.empty((3, n_p, coefficients.shape[1]))
    counts = {t.spec: np.zeros(n_t, dtype=np.int64) for t in targets}
    for start, values in _expansion_blocks(result.basis, coefficients, germ):
        if n_p:
            stats[:, :, start:start + values.shape[0]] = order_statistics(
                values, probabilities, confidence)
        _count_exceedances(targets, offsets, n_t, start, values, counts)
    quantiles = {}
    if n_p:
        for level, name in pairs:
            first = offsets[level, name]
            part = stats[:, :, first:first + n_t]
            quantiles.setdefault(level, {})[name] = (part[0], part[1], part[2])
    return quantiles, {spec: c / float(draws) for spec, c in counts.items()}


# -- from samples ---------------------------------------------------------------------------
def from_samples(values: dict, probabilities, confidence: float = CONFIDENCE,
                 effective=None) -> dict:
    """Empirical quantiles of kept samples ``{level: {name: (n_t, n)}}``.

    Returns
    -------
    dict
        ``{level: {name: (q, lower, upper)}}``, arrays ``(n_p, n_t)``.
    """
    out = {}
    for level, names in values.items():
        out[level] = {}
        for name, array in names.items():
            n_t, n = array.shape
            rows = max(1, VALUE_FLOATS // max(1, n))
            stats = np.empty((3, len(probabilities), n_t))
            for first in range(0, n_t, rows):
                stats[:, :, first:first + rows] = order_statistics(
                    array[first:first + rows], probabilities, confidence, effective)
            out[level][name] = (stats[0], stats[1], stats[2])
    return out


def effective_samples(result) -> float:
    """The independent-sample count behind a Monte Carlo result's frequencies: the samples
    kept, or for a grid design ``n`` per variable times the fraction kept."""
    kept = (result.samples or 0) - result.dropped
    n = result.extra.get("samples_per_variable")
    if result.extra.get("grid") and n and result.samples:
        return kept * n / result.samples
    return float(kept)


def stderr_of(probability, n: float):
    """The standard error ``sqrt(p (1 - p) / n)`` of a frequency ``p`` of ``n`` draws."""
    p = np.asarray(probability, dtype=float)
    return np.asarray(np.sqrt(p * (1.0 - p) / n))


# -- attaching to a result ----------------------------------------------------------------------
def attach(result, probabilities, quantiles: dict, targets, exceedances: dict, n: float,
           info: dict) -> None:
    """Put the answers on ``result``'s quantities (``quantiles``, ``quantiles_interval``,
    ``exceedance``, the standard errors of ``n`` draws) and ``info`` in
    ``extra["answers"]``."""
    keys = [probability_key(p) for p in probabilities]
    for level, names in quantiles.items():
        for name, (q, lower, upper) in names.items():
            quantity = result.results.get(level, {}).get(name)
            if quantity is None:
                continue  # a quantity the level does not report (extra["omitted"])
            shape = np.shape(quantity.mean)
            quantity.quantiles = {k: q[i].reshape(shape) for i, k in enumerate(keys)}
            quantity.quantiles_interval = {
                k: {"lower": lower[i].reshape(shape), "upper": upper[i].reshape(shape)}
                for i, k in enumerate(keys)}
    for target in targets:
        quantity = result.results[target.level][target.name]
        shape = np.shape(quantity.mean)
        probability = exceedances[target.spec].reshape(shape)
        quantity.exceedance = {**(quantity.exceedance or {}), target.spec: {
            "probability": probability, "stderr": stderr_of(probability, n)}}
    result.extra["answers"] = info


def answer_from_expansion(result, request: Request) -> None:
    """Compute ``request`` from a PCE ``result``'s expansion and attach it (timed in
    ``extra["answers"]["time_s"]``, not in ``wall_time_s``)."""
    start = time.perf_counter()
    draws = DEFAULT_DRAWS if request.draws is None else int(request.draws)
    quantiles, exceedances = from_expansion(result, request.probabilities, request.targets,
                                            draws, request.seed, request.confidence)
    info = {"from": "expansion", "draws": draws, "seed": request.seed,
            "confidence": request.confidence}
    attach(result, request.probabilities, quantiles, request.targets, exceedances, draws,
           info)
    info["time_s"] = time.perf_counter() - start


# -- after the fact -------------------------------------------------------------------------------
def _has_expansion(result) -> bool:
    return result.basis is not None and all(
        q.coefficients is not None for qs in result.results.values() for q in qs.values())


def _check_draws(result, draws, seed):
    if _has_expansion(result):
        draws = DEFAULT_DRAWS if draws is None else draws
        if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
            raise ValueError(f"draws must be a positive integer, got {draws!r}")
        if not (seed is None or isinstance(seed, np.random.Generator)
                or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
                    and seed >= 0)):
            raise ValueError(f"seed must be a non-negative integer or a numpy Generator, "
                             f"got {seed!r}")
        return int(draws), SEED if seed is None else seed
    if draws is not None or seed is not None:
        raise ValueError(f"a {result.method} result answers from its own samples: draws and "
                         "seed apply to results with an expansion (PCE methods)")
    return None, None


def _no_samples(result, what: str) -> ValueError:
    return ValueError(f"a {result.method} result keeps no samples to compute {what} from; "
                      f"propagate with quantiles=[...] to keep them (mbuq run --quantiles)")


def _result_names(result) -> dict:
    return {level: list(qs) for level, qs in result.results.items()}


def quantiles_of(result, probabilities, draws=None, seed=None, interval: bool = False) -> dict:
    """See :meth:`PropagationResult.quantiles <mbuq.engine.result.PropagationResult.quantiles>`."""
    probabilities = parse_probabilities(probabilities)
    draws, seed = _check_draws(result, draws, seed)
    if draws is not None:
        found, _ = from_expansion(result, probabilities, (), draws, seed)
    elif getattr(result, "sample_values", None) is not None:
        found = from_samples(result.sample_values, probabilities,
                             effective=effective_samples(result))
    else:
        keys = [probability_key(p) for p in probabilities]
        found = {}
        for level, qs in result.results.items():
            for name, q in qs.items():
                if q.quantiles is None or not set(keys) <= set(q.quantiles):
                    raise _no_samples(result, f"the quantiles {keys}")
                found.setdefault(level, {})[name] = tuple(
                    np.array([np.atleast_1d(part[k]) for k in keys]) for part in (
                        q.quantiles, {k: v["lower"] for k, v in q.quantiles_interval.items()},
                        {k: v["upper"] for k, v in q.quantiles_interval.items()}))
    out = {}
    for level, qs in result.results.items():
        out[level] = {}
        for name, quantity in qs.items():
            shape = (len(probabilities),) + np.shape(quantity.mean)
            parts = tuple(np.asarray(a).reshape(shape) for a in found[level][name])
            out[level][name] = parts if interval else parts[0]
    return out


def exceedance_of(result, spec, draws=None, seed=None) -> tuple:
    """See :meth:`PropagationResult.exceedance
    <mbuq.engine.result.PropagationResult.exceedance>`."""
    try:
        threshold = spec if isinstance(spec, Threshold) else parse_threshold(spec)
    except ValueError as exc:
        raise OptionError(f"exceed: {exc}") from None
    target = target_of(threshold, _result_names(result))
    quantity = result.results[target.level][target.name]
    shape = np.shape(quantity.mean)
    draws, seed = _check_draws(result, draws, seed)
    if draws is not None:
        _, found = from_expansion(result, (), (target,), draws, seed)
        probability, n = found[target.spec], draws
    elif getattr(result, "sample_values", None) is not None:
        values = result.sample_values[target.level][target.name]
        probability = np.count_nonzero(threshold.exceeded(values), axis=-1) / values.shape[-1]
        n = effective_samples(result)
    elif quantity.exceedance is not None and target.spec in quantity.exceedance:
        stored = quantity.exceedance[target.spec]
        return stored["probability"], stored["stderr"]
    else:
        raise _no_samples(result, f"P({target.spec})")
    probability = np.asarray(probability, dtype=float).reshape(shape)
    return probability, stderr_of(probability, n)
