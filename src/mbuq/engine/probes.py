"""Probes of the support: where the polynomial chaos methods check that the model exists.

Quadrature nodes and the corners of a box can all miss an interior region where a
mechanism cannot be assembled (a four-bar whose coupler cannot reach for a band of
crank lengths in the middle of the support). Before any expansion is built,
:meth:`~mbuq.engine.spectral.SpectralSetup.solve_nodes` also screens

* **per-variable sweeps**: each random variable over its range (:func:`probe_ranges`:
  the support of a bounded variable; for an unbounded end, as far as the quadrature
  nodes reach), the others at their means, :data:`SWEEP_POINTS` points each (fewer,
  down to :data:`SWEEP_MIN`, when many variables share :data:`SWEEP_BUDGET`);
* **a space-filling set** of :data:`FILL_POINTS` points of the box of those ranges: a
  scrambled Halton sequence of fixed seed (:func:`halton`), mapped to physical values
  through each distribution's affine germ map, for regions off the axes.

A failing sweep is reported as the intervals of the variable where the model fails,
their ends bisected (:func:`sweep_regions`) to :data:`REFINE` of the range's width.
Probes are statuses only (:meth:`~mbuq.engine.model.Model.screen`): for a kinematic
chain each is one solve over the whole motion, for a closed loop a mass-matrix check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..status import Status

__all__ = ["Probes", "Region", "probe_ranges", "halton", "sweep_regions",
           "SWEEP_POINTS", "SWEEP_MIN", "SWEEP_BUDGET", "FILL_POINTS", "FILL_SEED", "REFINE"]

#: Points of one variable's sweep (its range's ends included).
SWEEP_POINTS = 33
#: The fewest points of a sweep, however many variables there are.
SWEEP_MIN = 9
#: Points all sweeps share: ``SWEEP_POINTS`` each up to 11 variables, then fewer.
SWEEP_BUDGET = 384
#: Points of the space-filling set.
FILL_POINTS = 128
#: Seed of the scrambled Halton sequence (fixed: a run is repeatable).
FILL_SEED = 2016
#: Bisection of the ends of a failing interval, relative to the width of the range.
REFINE = 1e-4


def probe_ranges(distributions, germ_nodes: np.ndarray) -> tuple:
    """Germ-space ranges ``(low, high, bounded)`` the probes cover, one entry per variable.

    A finite end of the support is an end of the range; an infinite end is replaced by
    the farthest quadrature node (``germ_nodes``, shape ``(n_nodes, n_random)``) on that
    side. ``bounded[j]`` tells whether the range is variable ``j``'s whole support.
    """
    nodes = np.asarray(germ_nodes, dtype=float).reshape(-1, len(distributions))
    low, high, bounded = [], [], []
    for j, d in enumerate(distributions):
        a, b = d.germ_support
        low.append(a if np.isfinite(a) else float(np.min(nodes[:, j])))
        high.append(b if np.isfinite(b) else float(np.max(nodes[:, j])))
        bounded.append(bool(np.isfinite(a) and np.isfinite(b)))
    return np.array(low), np.array(high), np.array(bounded)


@lru_cache(maxsize=64)
def halton(n: int, dimension: int, seed: int = FILL_SEED) -> np.ndarray:
    """``n`` points of a scrambled Halton sequence in ``[0, 1)^dimension``, shape
    ``(n, dimension)``, read-only (cached: every run of a problem probes the same set).

    The radical inverse in the ``j``-th prime base, each digit through a random
    permutation of fixed ``seed`` (the scrambling keeps the high bases of many variables
    from lining up); digits to about 1e-9, far below any probe's resolution.
    """
    rng = np.random.default_rng(seed)
    index = np.arange(n)
    points = np.empty((n, dimension))
    for j, base in enumerate(_primes(dimension)):
        digits = index.copy()
        value = np.zeros(n)
        scale = 1.0
        for _ in range(math.ceil(30 / math.log2(base)) + 1):
            scale /= base
            value += rng.permutation(base)[digits % base] * scale
            digits //= base
        points[:, j] = value
    points.flags.writeable = False
    return points


def _primes(count: int) -> list:
    primes, candidate = [], 2
    while len(primes) < count:
        if all(candidate % p for p in primes if p * p <= candidate):
            primes.append(candidate)
        candidate += 1
    return primes


@dataclass(eq=False)
class Probes:
    """The probe points of a support: per-variable sweeps, then a space-filling set.

    Attributes
    ----------
    points : ndarray, shape (n_random, n_probes)
        Physical values, variables first (as :meth:`Model.solve` takes them).
    variable : ndarray of int, shape (n_probes,)
        The variable a sweep point sweeps; ``-1`` for a point of the space-filling set.
    low, high : ndarray, shape (n_random,)
        The physical range of each variable's sweep.
    bounded : ndarray of bool, shape (n_random,)
        Whether the range is the variable's whole support (else: the nodes' reach).
    center : ndarray, shape (n_random,)
        The means, where a sweep holds the other variables.
    """

    points: np.ndarray
    variable: np.ndarray
    low: np.ndarray
    high: np.ndarray
    bounded: np.ndarray
    center: np.ndarray

    @classmethod
    def of(cls, distributions, germ_nodes, fill: int = FILL_POINTS) -> Probes:
        """The probes of the support of ``distributions``, with quadrature nodes
        ``germ_nodes`` ``(n_nodes, n_random)`` bounding an unbounded variable."""
        distributions = list(distributions)
        n = len(distributions)
        g_low, g_high, bounded = probe_ranges(distributions, germ_nodes)
        ends = np.array([[d.to_physical(g_low[j]), d.to_physical(g_high[j])]
                         for j, d in enumerate(distributions)])
        low, high = ends.min(axis=1), ends.max(axis=1)
        center = np.array([d.mean for d in distributions])
        count = max(SWEEP_MIN, min(SWEEP_POINTS, SWEEP_BUDGET // max(n, 1)))
        columns, variable = [], []
        for j in range(n):
            if not high[j] > low[j]:
                continue  # one node, no range to sweep
            sweep = np.repeat(center[:, None], count, axis=1)
            sweep[j] = np.linspace(low[j], high[j], count)
            columns.append(sweep)
            variable += [j] * count
        if fill:
            unit = halton(fill, n)
            germ = g_low + (g_high - g_low) * unit
            columns.append(np.array([d.to_physical(germ[:, j])
                                     for j, d in enumerate(distributions)]))
            variable += [-1] * fill
        points = np.hstack(columns) if columns else np.empty((n, 0))
        return cls(np.ascontiguousarray(points), np.array(variable, dtype=int),
                   low, high, bounded, center)

    @property
    def n_probes(self) -> int:
        return self.points.shape[1]

    @property
    def n_sweep(self) -> int:
        return int(np.count_nonzero(self.variable >= 0))

    @property
    def width(self) -> np.ndarray:
        return self.high - self.low

    def along(self, j: int, values) -> np.ndarray:
        """Points ``(n_random, len(values))``: variable ``j`` at ``values``, the others
        at their means."""
        values = np.asarray(values, dtype=float)
        points = np.repeat(self.center[:, None], values.size, axis=1)
        points[j] = values
        return points


@dataclass(frozen=True)
class Region:
    """An interval of one variable's sweep where the model fails.

    ``low``/``high`` are the failing ends found by bisection (the model fails there;
    the true boundary is within ``REFINE`` of the range's width outside them), or the
    ends of the range (``low_end``/``high_end``: the failure reaches the end of the
    sweep). ``fraction`` is the interval's share of the range's width (its boundaries
    estimated at the middle of the final brackets); ``sample`` is the probe column of
    a failing sweep point inside it that fails first in time.
    """

    variable: int
    low: float
    high: float
    low_end: bool
    high_end: bool
    fraction: float
    sample: int


def sweep_regions(probes: Probes, failed: np.ndarray, status: np.ndarray, fails,
                  refine: float = REFINE) -> list:
    """The failing intervals of every sweep, their ends refined by bisection.

    Parameters
    ----------
    probes : Probes
    failed : ndarray of bool, shape (n_probes,)
        Whether each probe fails.
    status : ndarray, shape (n_t, n_probes)
        The probes' statuses (to pick the first failing time of an interval).
    fails : callable
        ``fails(x)`` with ``x`` of shape ``(n_random, B)`` → bool ``(B,)``: a screen of
        the model; called once per bisection step on all open ends together.
    refine : float
        Bisection tolerance, relative to the width of the variable's range.
    """
    runs = []  # (variable, sweep columns, first, last)
    for j in np.unique(probes.variable[probes.variable >= 0]):
        columns = np.flatnonzero(probes.variable == j)
        bad = failed[columns]
        edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
        runs += [(int(j), columns, int(a), int(b) - 1)
                 for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]
    if not runs:
        return []
    # Open ends: [variable, last good value, first failing value], bisected together.
    ends = []
    for r, (j, columns, first, last) in enumerate(runs):
        x = probes.points[j, columns]
        if first > 0:
            ends.append((r, 0, j, x[first - 1], x[first]))
        if last < columns.size - 1:
            ends.append((r, 1, j, x[last + 1], x[last]))
    bounds = {}
    if ends:
        rows = np.array([e[2] for e in ends])
        good = np.array([e[3] for e in ends])
        bad = np.array([e[4] for e in ends])
        tolerance = refine * probes.width[rows]
        steps = math.ceil(math.log2(max(np.max(np.abs(bad - good) / tolerance), 1.0)))
        for _ in range(steps):
            middle = 0.5 * (good + bad)
            points = np.repeat(probes.center[:, None], middle.size, axis=1)
            points[rows, np.arange(middle.size)] = middle
            fail = np.asarray(fails(points), dtype=bool)
            bad = np.where(fail, middle, bad)
            good = np.where(fail, good, middle)
        bounds = {(e[0], e[1]): (g, b) for e, g, b in zip(ends, good, bad)}
    regions = []
    for r, (j, columns, first, last) in enumerate(runs):
        low_end, high_end = (r, 0) not in bounds, (r, 1) not in bounds
        lo = (probes.low[j], probes.low[j]) if low_end else bounds[(r, 0)]
        hi = (probes.high[j], probes.high[j]) if high_end else bounds[(r, 1)]
        fraction = (0.5 * sum(hi) - 0.5 * sum(lo)) / probes.width[j]
        inside = columns[first:last + 1]
        failing = status[:, inside] != Status.OK
        sample = int(inside[np.argmin(np.argmax(failing, axis=0))])
        regions.append(Region(j, float(lo[1]), float(hi[1]), low_end, high_end,
                              float(fraction), sample))
    return regions
