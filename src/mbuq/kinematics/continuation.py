"""Continuation along a motion: internal steps, branch tracking, singular passages.

The output grid of a ``[motion]`` never decides the answer. Between two output times
the solvers take internal steps:

* **From the drive.** Each output interval is cut into equal internal steps so that
  no driven coordinate moves by more than :data:`DRIVE_STEP` (rad or m) in one step,
  its motion probed on a grid of :data:`PROBE_INTERVALS` intervals over the whole
  motion plus the output times (:func:`internal_grid`). A drive that swings between
  two output times is followed even when it is back where it started.
* **From the corrector.** Every internal step is predicted by the Taylor polynomial
  ``u + u̇ h + ü h²/2`` and corrected by Newton–Raphson. A step is *trusted* when
  Newton converged and contracted (second update at most :data:`MAX_CONTRACTION` of
  the first), the correction stayed small against the step
  (``|u - u_pred| <= CORRECTION_RATIO |u - u_0|`` plus a rounding floor), the
  dependent coordinates moved by at most :data:`MOVE_STEP`, and ``det Φ_u`` kept its
  sign. An untrusted step is halved (:func:`advance_rows`), down to
  :data:`MAX_HALVINGS` halvings and at most :data:`MAX_SUBSTEPS` solves per sample.
* **Singular passages.** Where the scaled conditioning of Φ_u
  (:func:`~mbuq.kinematics.linalg.scaled_conditioning`) has a local minimum below
  :data:`WATCH` over three internal steps, a golden-section search on the path
  (:func:`singular_passages`) looks for its smallest value; below
  :data:`SINGULAR_PASSAGE` the passage is ``SINGULAR``.

What cannot be trusted at the finest step is reported, never taken: a sign change of
``det Φ_u`` that persists as the step shrinks is a singular passage (status
``SINGULAR`` at the next output time); a solution that still jumps is a lost branch
(``BRANCH_LOST``: a branch change or a winding). Because every step is a small,
checked move from the previous configuration, angles stay continuous from the guess
(no reduction modulo 2π) and the assembly branch is the guess's.
"""

from __future__ import annotations

import numpy as np

from .linalg import scaled_conditioning
from .result import Status

__all__ = ["internal_grid", "advance_rows", "trusted", "conditioning_sign",
           "passes_near_singular", "minimum_conditioning", "singular_passages", "StepState",
           "WATCH", "SINGULAR_PASSAGE", "DRIVE_STEP", "PROBE_INTERVALS", "MOVE_STEP",
           "CORRECTION_RATIO", "MAX_CONTRACTION", "MAX_HALVINGS", "FAILURE_HALVINGS",
           "MAX_SUBSTEPS", "MAX_INTERNAL_STEPS"]

#: Largest increment of a driven coordinate in one internal step (rad or m).
DRIVE_STEP = 0.1
#: Intervals of the uniform grid on which the drive is probed over the whole motion.
PROBE_INTERVALS = 1024
#: Largest move of a dependent coordinate in one trusted step (rad or m).
MOVE_STEP = 0.5
#: A trusted step's Newton correction is at most this fraction of the step itself
#: (the Taylor predictor's error is O(h³) against a step O(h): it shrinks under halving).
CORRECTION_RATIO = 0.25
#: A trusted step's second Newton update is at most this fraction of the first.
MAX_CONTRACTION = 0.5
#: Halvings of an untrusted step before its failure is reported (2^-30 of the interval).
MAX_HALVINGS = 30
#: A local minimum of the scaled conditioning of Φ_u along the motion below this is
#: searched for the smallest value between the internal steps around it.
WATCH = 0.05
#: ... and if that smallest value is below this, the passage is singular (a toggle).
SINGULAR_PASSAGE = 1e-6
#: The search stops when its bracket is this fraction of the two steps around it.
PASSAGE_RESOLUTION = 1e-9
#: Halvings of a step whose solve fails outright (no convergence, no assembly).
FAILURE_HALVINGS = 12
#: Halvings after which the predictor drops a term (see :func:`advance_rows`).
PREDICTOR_HALVINGS = 4
#: Solves (sub-steps) one internal step may take per sample before what is still
#: untrusted is reported (a path that needs more is at the edge of assembly or a
#: singular point).
MAX_SUBSTEPS = 128
#: Internal steps per motion at most (the drive-based grid is capped, not refused: the
#: corrector still checks every step).
MAX_INTERNAL_STEPS = 200_000


def internal_grid(times: np.ndarray, fine: np.ndarray, moves: np.ndarray):
    """Internal times of a motion and where its output times lie among them.

    Parameters
    ----------
    times : ndarray, shape (n_t,)
        Output times (s), increasing.
    fine : ndarray, shape (n_f,)
        A fine probe grid (s) that contains every output time.
    moves : ndarray, shape (n_f - 1,)
        The largest move of any driven coordinate over each interval of ``fine``
        (rad or m), over the parameter sets the grid must serve.

    Returns
    -------
    internal : ndarray, shape (n_i,)
        Increasing times including every output time: each output interval cut into
        equal steps, as many as its drive's variation needs at :data:`DRIVE_STEP` a step.
    output : ndarray of int, shape (n_t,)
        Index of each output time in ``internal``.
    """
    times = np.asarray(times, dtype=float)
    if times.size < 2:
        return times.copy(), np.arange(times.size)
    moves = np.where(np.isfinite(moves), moves, 0.0)
    ends = np.searchsorted(fine, times)
    variation = np.add.reduceat(moves, ends[:-1]) if moves.size else np.zeros(times.size - 1)
    variation[ends[1:] == ends[:-1]] = 0.0
    pieces = np.maximum(np.ceil(variation / DRIVE_STEP).astype(np.int64), 1)
    total = int(pieces.sum())
    if total > MAX_INTERNAL_STEPS:
        pieces = np.maximum(1, (pieces * (MAX_INTERNAL_STEPS / total)).astype(np.int64))
    h = np.diff(times)
    starts = np.repeat(times[:-1], pieces)
    fractions = np.concatenate([np.arange(p) / p for p in pieces])
    internal = np.append(starts + fractions * np.repeat(h, pieces), times[-1])
    output = np.concatenate([[0], np.cumsum(pieces)])
    internal[output] = times  # exactly the output times, not their rounded sums
    return internal, output


class StepState:
    """The configuration of a set of samples at one time, rows first.

    Attributes
    ----------
    u, ud, udd : ndarray, shape (B, k)
        Dependent coordinates and their rates.
    sign : ndarray, shape (B,)
        Sign of ``det Φ_u`` (0 where not known).
    """

    __slots__ = ("u", "ud", "udd", "sign")

    def __init__(self, u, ud, udd, sign):
        self.u, self.ud, self.udd, self.sign = u, ud, udd, sign

    def take(self, rows) -> StepState:
        return StepState(self.u[rows], self.ud[rows], self.udd[rows], self.sign[rows])

    def put(self, rows, other: StepState) -> None:
        self.u[rows], self.ud[rows], self.udd[rows] = other.u, other.ud, other.udd
        self.sign[rows] = other.sign

    def predict(self, h: float, order: int = 2) -> np.ndarray:
        """The Taylor predictor ``u + u̇ h + ü h²/2`` (``h``: a step or one per row), or
        its first ``order + 1`` terms."""
        h = np.asarray(h, dtype=float)
        h = h[:, None] if h.ndim else h
        out = self.u.copy()
        if order >= 1:
            out = out + self.ud * h
        if order >= 2:
            out = out + 0.5 * self.udd * h * h
        return out


def trusted(u0, predicted, u, sign0, sign, contraction, tol, order: int = 2):
    """Whether each step from ``u0`` (predicted ``predicted``) to ``u`` is trusted; see the
    module docstring. Arrays are ``(B, k)`` (``sign*``, ``contraction``: ``(B,)``).
    A predictor of lower ``order`` (the fallback where the rates are not to be trusted,
    near a singular configuration) is held to a correction ratio of 1/2 (order 1) or to
    a step of at most :data:`MOVE_STEP` alone (order 0)."""
    with np.errstate(invalid="ignore"):
        step = np.max(np.abs(u - u0), axis=1, initial=0.0)
        correction = np.max(np.abs(u - predicted), axis=1, initial=0.0)
        floor = 1e3 * tol * np.maximum(1.0, np.max(np.abs(u), axis=1, initial=0.0))
        ratio = {2: CORRECTION_RATIO, 1: 0.5}.get(order, np.inf)
        ok = (correction <= ratio * step + floor) & (step <= MOVE_STEP)
        ok &= ~(contraction > MAX_CONTRACTION)
        ok &= (sign0 == 0) | (sign == sign0)
    return ok


def advance_rows(instant, rows: np.ndarray, t0: float, t1: float, state: StepState,
                 tol: float = 1e-9, patient=None):
    """Continue the samples ``rows`` from ``t0`` to ``t1``, halving untrusted steps.

    Parameters
    ----------
    instant : callable
        ``instant(rows, t, start) -> (status, u, ud, udd, sign, contraction,
        conditioning)``: the
        solve at time ``t`` of the samples ``rows`` (indices into the caller's batch)
        from the starting iterate ``start`` ``(len(rows), k)``.
    rows : ndarray of int
        The samples, in the order of ``state``'s rows.
    t0, t1 : float
        The step (s).
    state : StepState
        The trusted configuration of the samples at ``t0``.
    tol : float
        The solver's relative Newton tolerance (the rounding floor of the trust test).
    patient : callable, optional
        As ``instant`` with the full iteration budget, for a last try of a step that
        failed outright at the finest step (Newton converges only linearly at a singular
        configuration, which must still be solved to be reported as one).

    Returns
    -------
    status : ndarray of int8, shape (B,)
        ``OK``, or why continuation stopped (the solver's status, ``SINGULAR`` for a
        singular passage, ``BRANCH_LOST`` for a jump that does not go away).
    end : StepState
        The configuration at ``t1`` (the last computed one where the status is not OK).
    """
    # Sub-steps are counted per sample, so that samples that need many (at the edge of
    # assembly) never exhaust the budget of the others solved with them.
    spent = np.zeros(int(rows.max(initial=-1)) + 1, dtype=np.int64)
    return _advance((instant, patient or instant, spent), rows, t0, t1, state, tol, 0)


def _advance(solvers, rows, t0, t1, state, tol, depth):
    instant, patient, spent = solvers
    spent[rows] += 1
    h = t1 - t0
    # Deep in the halvings the start's rates are suspect (a toggle makes them huge): the
    # predictor drops its acceleration term, then its velocity term.
    order = 2 if depth < PREDICTOR_HALVINGS else (1 if depth < 2 * PREDICTOR_HALVINGS else 0)
    predicted = state.predict(h, order)
    status, u, ud, udd, sign, contraction, _ = instant(rows, t1, predicted)
    end = StepState(u, ud, udd, sign)
    ok = status == Status.OK
    good = ok & trusted(state.u, predicted, u, state.sign, sign, contraction, tol, order)
    # A solve that fails outright is retried at most FAILURE_HALVINGS times: it is most
    # likely the edge of assembly, which halving only approaches. Its last try has the
    # full iteration budget.
    final = ~good & ((depth >= MAX_HALVINGS) | (~ok & (depth >= FAILURE_HALVINGS))
                     | (spent[rows] >= MAX_SUBSTEPS))
    last = np.flatnonzero(final & ~ok)
    if last.size and patient is not instant:
        again = patient(rows[last], t1, predicted[last])
        solved = again[0] == Status.OK
        keep = last[solved]
        status[last] = again[0]
        end.put(keep, StepState(*(a[solved] for a in again[1:5])))
        ok[keep] = True
        sign[keep] = again[4][solved]
        good[keep] = trusted(state.u[keep], predicted[keep], end.u[keep], state.sign[keep],
                             sign[keep], np.zeros(keep.size), tol, 0)
        final[keep[good[keep]]] = False
    stop = np.flatnonzero(final)
    if stop.size:
        flipped = (state.sign[stop] != 0) & (sign[stop] != state.sign[stop])
        converged = ok[stop]
        status[stop] = np.where(converged & flipped, Status.SINGULAR,
                                np.where(converged, Status.BRANCH_LOST, status[stop]))
    retry = np.flatnonzero(~good & ~final)
    if not retry.size:
        return status, end
    middle = t0 + 0.5 * h
    sub = state.take(retry)
    status_half, half = _advance(solvers, rows[retry], t0, middle, sub, tol, depth + 1)
    on = np.flatnonzero(status_half == Status.OK)
    if on.size:
        status_full, full = _advance(solvers, rows[retry[on]], middle, t1, half.take(on),
                                     tol, depth + 1)
        status_half[on] = status_full
        half.put(on, full)
    status[retry] = status_half
    end.put(retry, half)
    return status, end


def conditioning_sign(jac_u: np.ndarray, jac_v: np.ndarray):
    """``(scaled conditioning, sign of det Φ_u)`` of stacked Jacobians ``(B, k, k)``
    and ``(B, k, r)``; see :func:`~mbuq.kinematics.linalg.scaled_conditioning`."""
    ratio = scaled_conditioning(jac_u, jac_v)
    if jac_u.shape[-2] != jac_u.shape[-1]:  # redundant constraints: no determinant
        return ratio, np.zeros(jac_u.shape[0], dtype=np.int8)
    with np.errstate(invalid="ignore"):
        sign = np.sign(np.linalg.det(jac_u)) if jac_u.shape[-1] else np.ones(jac_u.shape[0])
    return ratio, np.nan_to_num(sign).astype(np.int8)


def passes_near_singular(before, now, after) -> np.ndarray:
    """Whether the scaled conditioning has a local minimum below :data:`WATCH` at the
    middle of three consecutive internal steps (``(B,)`` arrays)."""
    with np.errstate(invalid="ignore"):
        return (now < WATCH) & (now <= before) & (now <= after)


def singular_passages(probe, rows: np.ndarray, times: tuple, path, values):
    """The samples among ``rows`` with a singular passage between ``times[0]`` and
    ``times[2]`` (three consecutive internal steps), and the passage times.

    Parameters
    ----------
    probe : callable
        As ``instant`` of :func:`advance_rows`, keeping nothing (off the path).
    rows : ndarray of int
        The samples solved at all three times.
    times : tuple of float
        ``(t_lo, t_mid, t_hi)`` (s).
    path : callable
        ``path(rows) -> (u_lo, u_mid, u_hi)``, the dependent coordinates ``(len(rows), k)``
        of those samples at the three times.
    values : tuple of ndarray
        The scaled conditioning of the whole batch at the three times.

    A sample is singular on the grid itself (conditioning at ``t_mid`` at most
    :data:`SINGULAR_PASSAGE`), or where a local minimum below :data:`WATCH` at ``t_mid``
    leads :func:`minimum_conditioning` below :data:`SINGULAR_PASSAGE`.
    """
    before, now, after = (v[rows] for v in values)
    on_grid = now <= SINGULAR_PASSAGE
    at = rows[on_grid]
    near = passes_near_singular(before, now, after) & ~on_grid
    if not np.any(near):
        return at, np.full(at.size, times[1])
    smallest, where = minimum_conditioning(probe, rows[near], times, path(rows[near]),
                                           (before[near], now[near], after[near]))
    singular = smallest <= SINGULAR_PASSAGE
    return (np.concatenate([at, rows[near][singular]]),
            np.concatenate([np.full(at.size, times[1]), where[singular]]))


def minimum_conditioning(instant, rows, times, path, values) -> tuple:
    """The smallest scaled conditioning of Φ_u between three consecutive internal steps,
    per sample, by golden section search on the path.

    Parameters
    ----------
    instant : callable
        As for :func:`advance_rows` (its results must not be kept: these are probes).
    rows : ndarray of int
    times : tuple of float
        ``(t_lo, t_mid, t_hi)`` (s).
    path : tuple of ndarray
        The dependent coordinates ``(len(rows), k)`` at the three times; each probe
        starts from their quadratic interpolation (not from a Taylor predictor: at a
        toggle the rates are meaningless).
    values : tuple of ndarray
        The conditioning at the three times.

    Returns
    -------
    smallest, where : ndarray, shape (len(rows),)
        The smallest conditioning found and its time (s).

    The search stops at :data:`SINGULAR_PASSAGE`, when its bracket is below
    :data:`PASSAGE_RESOLUTION` of its width, or when the bracket is so small that the
    conditioning cannot fall below :data:`SINGULAR_PASSAGE` inside it, judged by twice
    the steepest slope between the three steps (a toggle's conditioning falls linearly
    to 0; a smooth minimum is left after a few steps).
    """
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    t_lo, t_mid, t_hi = times
    u_lo, u_mid, u_hi = path
    size = rows.size
    lo, hi = np.full(size, t_lo), np.full(size, t_hi)

    def conditioning(t):
        w_lo = (t - t_mid) * (t - t_hi) / ((t_lo - t_mid) * (t_lo - t_hi))
        w_mid = (t - t_lo) * (t - t_hi) / ((t_mid - t_lo) * (t_mid - t_hi))
        w_hi = (t - t_lo) * (t - t_mid) / ((t_hi - t_lo) * (t_hi - t_mid))
        start = w_lo[:, None] * u_lo + w_mid[:, None] * u_mid + w_hi[:, None] * u_hi
        st, *_, c = instant(rows, t, start)
        # A probe that does not converge says nothing; one found singular is the answer.
        return np.where(st == Status.OK, c, np.where(st == Status.SINGULAR, 0.0, np.inf))

    x1, x2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    c1, c2 = conditioning(x1), conditioning(x2)
    c_lo, c_mid, c_hi = (np.asarray(v, dtype=float) for v in values)
    # The steepest slope between the points known exactly (the ends only below WATCH: above
    # it the lean solver gives a lower bound instead); of three points around a minimum two
    # lie on one side of it.
    known = [(t_lo, np.where(c_lo < WATCH, c_lo, np.nan)), (x1, c1), (t_mid, c_mid),
             (x2, c2), (t_hi, np.where(c_hi < WATCH, c_hi, np.nan))]
    known.sort(key=lambda point: float(np.mean(point[0])))
    slope = np.zeros(size)
    with np.errstate(invalid="ignore"):
        for (ta, ca), (tb, cb) in zip(known, known[1:]):
            slope = np.fmax(slope, np.abs(cb - ca) / np.abs(tb - ta))
    slope *= 2
    best = c_mid.copy()
    where = np.full(size, t_mid)
    for x, c in ((x1, c1), (x2, c2)):
        better = c < best
        best, where = np.where(better, c, best), np.where(better, x, where)
    width = t_hi - t_lo
    while True:
        with np.errstate(invalid="ignore"):
            possible = ~(best - slope * (hi - lo) > SINGULAR_PASSAGE)
        active = (best > SINGULAR_PASSAGE) & (hi - lo > PASSAGE_RESOLUTION * width) & possible
        if not np.any(active):
            return best, where
        left = c1 <= c2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new = np.where(left, hi - ratio * (hi - lo), lo + ratio * (hi - lo))
        c_new = conditioning(new)
        x1, c1, x2, c2 = (np.where(left, new, x2), np.where(left, c_new, c2),
                          np.where(left, x1, new), np.where(left, c1, c_new))
        better = c_new < best
        best, where = np.where(better, c_new, best), np.where(better, new, where)
