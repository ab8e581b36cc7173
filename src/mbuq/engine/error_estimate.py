"""A-posteriori estimates of the error of a PCE result's mean and std.

Every polynomial chaos method returns, beside each quantity's mean and std, an
estimate of their errors (absolute, per time step; see ``docs/decisions.md``,
"Error estimates"). The estimators, best first:

``reference`` (:func:`reference_estimate`)
    The deterministic solves at the Gauss nodes of the default grid
    (``2p + 1`` nodes per variable), which every PCE method has at hand on a
    kinematic chain (the intrusive methods solve there for the assembly check,
    regression checks the same grid), integrated directly:
    ``m_R = Σ w_k f_k`` and ``s_R² = Σ w_k (f_k - m_R)²``. These moments are
    exact to degree ``4p + 1`` in each variable, where an order-``p`` expansion
    resolves degree ``p`` only, so ``|mean - m_R|`` and ``|std - s_R|``
    measure the expansion's error at no extra solve. (The truncation of the
    expansion to order ``p - 1`` would not: its mean is the same ``c_0``.)
``quadrature`` (:func:`quadrature_estimate`)
    NISP's mean *is* ``m_R``: its error is the error of the Gauss rule itself,
    far below the std's. It is estimated along the line through the centre of
    the grid in each variable (the other variables at their middle node): the
    rule of the grid (``n`` nodes, on the grid already) against the rule with
    ``n + 1`` nodes (``Σ_j (n_j + 1)`` new solves, one batched call), summed
    over the variables. The dominant error terms of a tensor Gauss rule are the
    pure ones, of degree ``2n`` in one variable, which the lines see.
``tail`` (:func:`tail_estimate`), where no reference is at hand
    (a closed loop's intrusive scheme, whose screen does not solve; NISP on a
    grid too coarse to resolve beyond the basis): the variance the expansion
    lacks, from the decay of its energy by total degree (the embedded
    lower-order expansions with an estimated rate); the mean's error is taken
    as large as the std's (conservative: for a projection it is smaller).
``jackknife`` (:func:`jackknife_estimate`), regression without a reference
    (closed loops): leave-one-out refits in closed form,
    ``c^(-i) = c - G[:, i] r_i / (1 - h_i)``, and the jackknife standard error
    of the mean and std they give.
``loo``, the ``sparse`` method (:mod:`mbuq.engine.sparse`), computed with its selection
    at no extra solve: ``e = sqrt(T · PRESS / N)`` with ``PRESS = Σ_i (r_i / (1 - h_i))²``
    of the quantity's least-squares fit and Chapelle's factor
    ``T = N / (N - k) (1 + tr((ΨᵀΨ)⁻¹))``, the leave-one-out estimate of the surrogate's
    L2 error ``‖f - f̂‖``; it bounds both ``|E f - E f̂|`` (Cauchy-Schwarz) and
    ``|σ_f - σ_f̂|`` (the triangle inequality for the centred functions), so the mean's and
    the std's estimates are both ``e`` — conservative for the std, whose error is nearer
    ``e² / (2σ)`` for a converged fit. No Gauss reference is solved: with many variables its
    grid would cost more than the design.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..pce.polynomials import max_nodes
from ..pce.quadrature import gauss
from .result import ErrorEstimate

__all__ = ["Estimate", "coefficient_moments", "node_moments", "reference_estimate",
           "quadrature_estimate", "tail_estimate", "jackknife_estimate", "line_sizes",
           "combine"]


@dataclass(eq=False)
class Estimate:
    """Estimated absolute errors of every quantity's mean and std.

    Attributes
    ----------
    levels : dict
        ``{level: (mean_error, std_error)}``, arrays of shape ``(n_t, n_quantities)``.
    info : dict
        JSON-ready: ``estimator`` (the names of the module docstring, joined by
        ``+``), ``solves`` (deterministic solves made for the estimate alone) and,
        set by the caller, ``time_s`` (its cost, outside ``wall_time_s``).
    """

    levels: dict
    info: dict = field(default_factory=dict)

    def quantity(self, level: str, index: int, timed: bool = True) -> ErrorEstimate:
        """The :class:`~mbuq.engine.result.ErrorEstimate` of quantity ``index`` at
        ``level``: arrays ``(n_t,)``, or scalars for one configuration."""
        mean, std = self.levels[level]
        mean, std = mean[:, index], std[:, index]
        return ErrorEstimate(mean, std) if timed else ErrorEstimate(mean[0], std[0])


def coefficient_moments(coefficients: dict, basis) -> dict:
    """``{level: (mean, std)}`` of coefficients ``{level: (n_terms, n_t, n_q)}``."""
    norms = np.asarray(basis.norms, dtype=float)[1:]
    out = {}
    for level, c in coefficients.items():
        c = np.asarray(c, dtype=float)
        out[level] = (c[0], np.sqrt(np.tensordot(norms, c[1:] ** 2, axes=(0, 0))))
    return out


def node_moments(weights, values: dict) -> dict:
    """``{level: (mean, std)}`` ``(n_t, n_q)`` of node values ``{level: (n_q, n_t, B)}``
    under quadrature ``weights`` ``(B,)``."""
    weights = np.asarray(weights, dtype=float)
    out = {}
    for level, v in values.items():
        mean = v @ weights
        var = ((v - mean[..., None]) ** 2) @ weights
        # Smolyak weights may be negative: a variance at rounding level can come out < 0.
        out[level] = (mean.T, np.sqrt(np.maximum(var, 0.0)).T)
    return out


def reference_estimate(coefficients: dict, basis, weights, values: dict) -> Estimate:
    """``|mean - m_R|``, ``|std - s_R|`` against the quadrature moments of ``values``
    (``{level: (n_q, n_t, B)}``, solves at nodes with ``weights``)."""
    answer = coefficient_moments(coefficients, basis)
    reference = node_moments(weights, values)
    levels = {level: (np.abs(answer[level][0] - reference[level][0]),
                      np.abs(answer[level][1] - reference[level][1]))
              for level in coefficients}
    return Estimate(levels, {"estimator": "reference", "solves": 0})


def line_sizes(grid, basis, level=None) -> tuple:
    """``(nodes per variable of the centre lines' rule, centre germ values)`` of ``grid``.

    A tensor grid's line rule is its own 1-D rule, its centre the middle node; a Smolyak
    grid of ``level`` (default: that of the default grid, order + 1) has the
    ``level + 1``-node rules on the lines through the one-node rule's node.
    """
    dists = basis.distributions
    if grid.kind == "tensor":
        sizes = tuple(int(np.unique(grid.nodes[:, j]).size) for j in range(len(dists)))
        centre = tuple(float(gauss(d, n)[0][n // 2]) for d, n in zip(dists, sizes))
    else:
        lv = basis.order + 1 if level is None else int(level)
        sizes = (lv + 1,) * len(dists)
        centre = tuple(float(gauss(d, 1)[0][0]) for d in dists)
    return sizes, centre


def quadrature_estimate(model, basis, grid, values: dict, sizes, centre) -> Estimate:
    """The error of the grid's quadrature of the mean, from the centre lines.

    For each variable ``j``: ``|Q_n(f on line j) - Q_{n+1}(f on line j)|`` with the
    other variables at ``centre``; summed over ``j``. Points of the line already in
    ``grid`` are taken from ``values``; the others are solved in one call. A line
    where the model fails contributes nothing (and the estimator says so).
    """
    dists = basis.distributions
    d = len(dists)
    index = {tuple(row): k for k, row in enumerate(grid.nodes.tolist())}
    rules, points = [], []  # each rule's spots: ("grid", node) or ("new", point)
    for j in range(d):
        # A data measure has no rule beyond its n points, and its n-node rule is the
        # measure itself (exact): the refinement stops there, and then adds nothing.
        top = max_nodes(dists[j].family)
        for n in (sizes[j], sizes[j] + 1):
            nodes, weights = gauss(dists[j], n if top is None else min(n, top))
            spots = []
            for z in nodes:
                point = list(centre)
                point[j] = float(z)
                k = index.get(tuple(point))
                if k is None:
                    spots.append(("new", len(points)))
                    points.append(point)
                else:
                    spots.append(("grid", k))
            rules.append((j, np.asarray(weights, dtype=float), spots))
    new = None
    failed = np.zeros(0, dtype=bool)
    if points:
        solution = model.solve(model.inputs.physical(basis, np.asarray(points, dtype=float)))
        new, failed = solution.values, np.asarray(solution.failed)
    levels, skipped = {}, set()
    for level, v in values.items():
        total = np.zeros(v.shape[1::-1])  # (n_t, n_q)
        sums = {}
        for j, weights, spots in rules:
            if any(kind == "new" and failed[i] for kind, i in spots):
                skipped.add(j)
                continue
            line = np.stack([v[..., i] if kind == "grid" else new[level][..., i]
                             for kind, i in spots], axis=-1)
            sums.setdefault(j, []).append((line @ weights).T)
        for pair in sums.values():
            if len(pair) == 2:
                total += np.abs(pair[0] - pair[1])
        levels[level] = total
    info = {"estimator": "quadrature", "solves": len(points)}
    if skipped:
        info["note"] = ("the model fails on the refined line of "
                        f"{sorted(int(j) for j in skipped)}: those variables are left out")
    return Estimate({level: (total, np.zeros_like(total)) for level, total in levels.items()},
                    info)


def tail_estimate(coefficients: dict, basis) -> Estimate:
    """The std's error from the decay of the coefficients' energy by total degree.

    With ``E_k`` the variance in the terms of total degree ``k`` and ``P`` the highest,
    the rate per degree is ``κ = (E_P + E_{P-1}) / (E_{P-1} + E_{P-2})`` (two degrees
    at a time, so that a function with only even or odd terms is not mistaken for a
    converged one; ``E_2 / E_1`` at order 2; over a motion the energies are summed over
    time first, one rate per quantity), the missing variance
    ``T = max(E_P, κ E_{P-1}) κ / (1 - κ)`` and the std's error ``sqrt(σ² + T) - σ``.
    Below order 2, or when ``κ ≥ 1`` (no convergence seen), the estimate is the std
    itself, and it never exceeds the std. The mean's error is taken as the std's.
    """
    degrees = np.asarray(basis.degrees)
    norms = np.asarray(basis.norms, dtype=float)
    top = int(degrees.max(initial=0))
    levels = {}
    for level, c in coefficients.items():
        c = np.asarray(c, dtype=float)                       # (T, n_t, n_q)
        energy = np.stack([np.tensordot(norms[degrees == k], c[degrees == k] ** 2,
                                        axes=(0, 0)) for k in range(top + 1)])
        var = energy[1:].sum(axis=0)
        std = np.sqrt(var)
        if top >= 2:
            pooled = energy.sum(axis=1)                      # (top + 1, n_q)
            if top >= 3:
                last, before = pooled[top] + pooled[top - 1], pooled[top - 1] + pooled[top - 2]
            else:
                last, before = pooled[2], pooled[1]
            with np.errstate(divide="ignore", invalid="ignore"):
                rate = np.where(before > 0, last / before, np.where(last > 0, np.inf, 0.0))
            converging = rate < 1
            safe = np.where(converging, rate, 0.0)
            tail = np.maximum(energy[top], safe * energy[top - 1]) * (safe / (1 - safe))
            # sqrt(σ² + T) - σ written without the cancellation that zeroes it when T
            # is below σ²'s rounding.
            with np.errstate(divide="ignore", invalid="ignore"):
                grown = np.where(tail > 0, tail / (np.sqrt(var + tail) + std), 0.0)
            # A rate just below 1 extrapolates a tail far beyond the variance seen; the
            # estimate is then capped by what it is when no convergence is seen (the std),
            # so that it does not jump from large to small as the rate crosses 1.
            err = np.where(converging, np.minimum(grown, std), std)
        else:
            err = std
        levels[level] = (err.copy(), err)
    return Estimate(levels, {"estimator": "tail", "solves": 0})


def jackknife_estimate(design, projector, basis, coefficients: dict, values: dict) -> Estimate:
    """Jackknife standard errors of a least-squares expansion's mean and std.

    ``design`` ``(N, n_terms)`` holds ``Λ_j`` at the design points, ``projector``
    ``(n_terms, N)`` the least-squares pseudo-inverse ``G``; the leave-one-out
    coefficients are ``c^(-i) = c - G[:, i] r_i / (1 - h_i)`` with residuals ``r`` and
    leverages ``h_i = (design G)_ii``.
    """
    design = np.asarray(design, dtype=float)
    G = np.asarray(projector, dtype=float)
    n = design.shape[0]
    norms = np.asarray(basis.norms, dtype=float)
    leverage = np.einsum("ij,ji->i", design, G)
    g_norm2 = np.einsum("j,ji->i", norms[1:], G[1:] ** 2)  # Σ_j c_j² G[j,i]²
    factor = (n - 1) / n
    levels = {}
    for level, v in values.items():
        c = np.asarray(coefficients[level], dtype=float)               # (T, n_t, n_q)
        f = np.moveaxis(v, -1, 0)                                       # (N, n_q, n_t)
        f = np.swapaxes(f, 1, 2)                                        # (N, n_t, n_q)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (f - np.tensordot(design, c, axes=(1, 0))) / (1 - leverage)[:, None, None]
        means = c[0] - G[0][:, None, None] * rho
        var = np.tensordot(norms[1:], c[1:] ** 2, axes=(0, 0))
        cross = np.einsum("j,ji,jtq->itq", norms[1:], G[1:], c[1:])
        stds = np.sqrt(np.maximum(var - 2 * rho * cross + rho ** 2 * g_norm2[:, None, None],
                                  0.0))
        levels[level] = (np.sqrt(factor * np.sum((means - means.mean(axis=0)) ** 2, axis=0)),
                         np.sqrt(factor * np.sum((stds - stds.mean(axis=0)) ** 2, axis=0)))
    return Estimate(levels, {"estimator": "jackknife", "solves": 0})


def combine(*estimates: Estimate) -> Estimate:
    """The sum of several estimates (their errors add), with their info merged."""
    first, *rest = estimates
    levels = {level: (m.copy(), s.copy()) for level, (m, s) in first.levels.items()}
    names, solves, notes = [first.info["estimator"]], first.info.get("solves", 0), []
    if "note" in first.info:
        notes.append(first.info["note"])
    for other in rest:
        for level, (m, s) in other.levels.items():
            levels[level] = (levels[level][0] + m, levels[level][1] + s)
        names.append(other.info["estimator"])
        solves += other.info.get("solves", 0)
        if "note" in other.info:
            notes.append(other.info["note"])
    info = {"estimator": "+".join(names), "solves": solves}
    if notes:
        info["note"] = "; ".join(notes)
    return Estimate(levels, info)
