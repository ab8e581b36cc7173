"""Batched deterministic kinematics in joint coordinates (thesis ch. 3.2; docs/theory.md).

For a batch of parameter sets solved at once (numpy over a leading sample
axis; no Python loop over samples):

* position: Newton–Raphson on the dependent coordinates u,
  Φ_u Δu = -Φ, until ``max|Δu| <= tol * max(1, max|u|)`` per sample (the
  thesis's relative tolerance 1e-9; the floor 1 keeps coordinates near zero
  from demanding an absolute 1e-9·|u|), at most ``max_iter`` iterations;
* velocity: Φ_u u̇ = -Φ_v v̇;
* acceleration: Φ_u ü = -(Φ_q q̇)_q q̇ - Φ_v v̈;
* outputs: Z = Ψ, Ż = Ψ_q q̇, Z̈ = Ψ_q q̈ + (Ψ_q q̇)_q q̇; for outputs in the
  velocities, Z = Ψ(q, q̇; s), Ż = Ψ_q q̇ + Ψ_q̇ q̈ and no Z̈ (NaN).

Over a motion the time steps are solved in order, each warm-started from the
previous one by the Taylor predictor u + u̇ Δt + ü Δt²/2 (which keeps Newton
on the same assembly branch). Samples that fail are flagged with a
:class:`~mbuq.kinematics.result.Status` and hold NaN at every level.
"""

from __future__ import annotations

import numpy as np

from .continuation import (
    PROBE_INTERVALS,
    StepState,
    advance_rows,
    conditioning_sign,
    internal_grid,
    singular_passages,
)
from .linalg import SINGULAR_TOL, hadamard_ratio, solve_stacked
from .result import KinematicsResult, Status

__all__ = ["solve", "solve_samples", "output_levels", "defined_outputs", "solve_step",
           "resolve_times", "motion_grid", "MotionStepper", "TOL",
           "MAX_ITER", "ASSEMBLY_TOL", "NEAR_SINGULAR"]

#: Relative Newton–Raphson tolerance on the position update (the thesis's value).
TOL = 1e-9
#: Newton–Raphson iterations of a continuation step (a start, a restart, the last try of
#: a step and the probes of the singular-passage search have the full budget).
STEP_ITERATIONS = 12
#: Parameter sets per evaluation of the drive when the internal grid is probed.
PROBE_ROWS = 256
#: Iteration budget per configuration.
MAX_ITER = 50
#: Residual max|Φ| (constraint units, usually m) above which a failed solve is called
#: "no assembly" rather than "no convergence".
ASSEMBLY_TOL = 1e-6
#: Hadamard ratio of Φ_u below which a sample that stalls with a small residual is
#: reported as SINGULAR: at a double root (a toggle position) Newton converges only
#: linearly and stalls where the ratio is ~sqrt(machine epsilon) ~ 1e-8.
NEAR_SINGULAR = 1e-6


def solve(
    problem,
    parameters=None,
    *,
    time=None,
    guess=None,
    tol: float = TOL,
    max_iter: int = MAX_ITER,
    singular_tol: float = SINGULAR_TOL,
    assembly_tol: float = ASSEMBLY_TOL,
    steps=None,
    restart: bool = True,
) -> KinematicsResult:
    """Solve positions, velocities and accelerations for one or many parameter sets.

    Parameters
    ----------
    problem : mbuq.model.Problem
    parameters : array_like, optional
        Parameter values (SI units), shape ``(m,)`` or ``(n, m)``, columns in
        ``problem.parameter_names`` order. Default: the nominal parameters.
        (To start from random-variable samples use :func:`solve_samples`.)
    time : float or array_like, optional
        Time (s) or 1-D increasing time grid. Default: the problem's
        ``[motion]`` grid if it has one, else a single configuration at t = 0.
    guess : array_like, optional
        Initial guess of the dependent coordinates, shape ``(k,)`` or ``(n, k)``
        in ``problem.dependent_names`` order (rad, m). Default: the file's guesses.
    tol : float
        Relative tolerance of Newton–Raphson on the update, ``max|Δu| <= tol·max(1, max|u|)``.
    max_iter : int
        Iteration budget per configuration.
    singular_tol : float
        Threshold of the Hadamard ratio of Φ_u below which a sample is singular.
    assembly_tol : float
        Failed samples whose smallest residual max|Φ| stayed above this
        (constraint units) are reported as NO_ASSEMBLY, others as NO_CONVERGENCE.
    steps : tuple (internal, output), optional
        The internal time grid of the continuation and the index of each output time
        in it (:func:`motion_grid`); default: built from these parameters.
    restart : bool
        Whether a sample that failed is solved again at later times from its last good
        configuration (so the result tells how much of the motion solves).

    Returns
    -------
    KinematicsResult
        Arrays of shape ``batch + time + (components,)``; see its docstring.
    """
    if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol!r}")
    kern = problem.kernels
    m = len(problem.parameters)
    s = problem.nominal_parameters if parameters is None else np.asarray(parameters, dtype=float)
    if s.ndim not in (1, 2) or s.shape[-1] != m:
        raise ValueError(f"parameters must have shape (m,) or (n, m) with m = {m} "
                         f"({list(problem.parameter_names)}), got {s.shape}")
    single = s.ndim == 1
    S = np.atleast_2d(s)
    batch = S.shape[0]

    times, timed = resolve_times(problem, time)

    sm = problem.symbolic
    u_idx, v_idx = sm.u_index, sm.v_index
    n, k = len(sm.q), len(u_idx)
    if guess is None:
        guess0 = kern.guess.numpy(S)
    else:
        g = np.asarray(guess, dtype=float)
        if g.shape[-1:] != (k,) or g.ndim > 2 or (g.ndim == 2 and g.shape[0] != batch):
            raise ValueError(f"guess must have shape ({k},) or ({batch}, {k}) for "
                             f"{list(problem.dependent_names)}, got {g.shape}")
        guess0 = np.broadcast_to(g, (batch, k)).copy()

    n_t, n_o = times.size, len(problem.outputs)
    Q, QD, QDD = (np.full((batch, n_t, n), np.nan) for _ in range(3))
    Z, ZD, ZDD = (np.full((batch, n_t, n_o), np.nan) for _ in range(3))
    status = np.empty((batch, n_t), dtype=np.int8)
    iterations = np.zeros((batch, n_t), dtype=np.int32)
    if steps is None:
        steps = motion_grid(kern, S, times) if k else (times, np.arange(times.size))
    stepper = MotionStepper(kern, S, u_idx, v_idx, n, tol, int(max_iter), singular_tol,
                            assembly_tol, restart)
    for j, (st, q, qd, qdd, it) in enumerate(stepper.run(guess0, *steps)):
        Q[:, j], QD[:, j], QDD[:, j] = q, qd, qdd
        status[:, j], iterations[:, j] = st, it
        if n_o:
            idx = np.flatnonzero(st == Status.OK)
            if idx.size:
                z, zd, zdd = output_levels(kern, q[idx], qd[idx], qdd[idx], S[idx])
                Z[idx, j], ZD[idx, j], ZDD[idx, j] = z, zd, zdd
                undefined = idx[~defined_outputs(problem, z.T, zd.T, zdd.T)]
                status[undefined, j] = Status.INVALID_INPUT
                for A in (Q, QD, QDD, Z, ZD, ZDD):
                    A[undefined, j] = np.nan

    def shape(a):
        a = a if timed else a[:, 0]
        return a[0] if single else a

    return KinematicsResult(
        coordinate_names=problem.coordinate_names,
        output_names=problem.output_names,
        time=times if timed else None,
        parameters=S[0].copy() if single else S.copy(),
        q=shape(Q), qd=shape(QD), qdd=shape(QDD),
        z=shape(Z), zd=shape(ZD), zdd=shape(ZDD),
        status=shape(status), iterations=shape(iterations),
    )


def resolve_times(problem, time) -> tuple[np.ndarray, bool]:
    """The time points (s) of a solve and whether they form a motion.

    ``time`` None means the problem's ``[motion]`` grid, or one configuration at t = 0.
    """
    if time is None:
        time = problem.time
    timed = time is not None and np.ndim(time) == 1
    times = np.atleast_1d(np.asarray(0.0 if time is None else time, dtype=float))
    if times.ndim != 1 or (times.size > 1 and np.any(np.diff(times) <= 0)):
        raise ValueError("time must be a number or a 1-D increasing array (s)")
    return times, timed


def defined_outputs(problem, z, zd, zdd) -> np.ndarray:
    """Whether every output is finite, per sample, from ``(n_o, B)`` levels; an output in
    the velocities has no acceleration level (NaN by design). A solved configuration whose
    output is undefined (a ratio over a velocity that is zero) is a failed sample."""
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(z), axis=0) & np.all(np.isfinite(zd), axis=0)
        rows = [o for o in range(z.shape[0]) if o not in problem.symbolic.velocity_outputs]
        if rows:
            ok &= np.all(np.isfinite(zdd[rows]), axis=0)
    return ok


def motion_grid(kern, S, times):
    """The continuation's internal grid for parameter sets ``S`` ``(B, m)`` and output
    ``times``: ``(internal, output)`` of :func:`~mbuq.kinematics.continuation.internal_grid`,
    the drive probed on a uniform grid of ``PROBE_INTERVALS`` intervals plus the outputs."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.size < 2:
        return times.copy(), np.arange(times.size)
    fine = np.union1d(times, np.linspace(times[0], times[-1], PROBE_INTERVALS + 1))
    moves = np.zeros(fine.size - 1)
    for begin in range(0, S.shape[0], PROBE_ROWS):
        with np.errstate(all="ignore"):
            driven = kern.drive.numpy(S[begin:begin + PROBE_ROWS], fine[:, None])[:, :, 0]
        step = np.abs(np.diff(driven, axis=0)).reshape(fine.size - 1, -1)
        if step.shape[1]:
            moves = np.fmax(moves, np.nanmax(np.where(np.isfinite(step), step, np.nan),
                                             axis=1, initial=0.0))
    return internal_grid(times, fine, moves)


def solve_step(kern, S, t, u0, u_idx, v_idx, n, tol, max_iter, singular_tol, assembly_tol):
    """All levels at one time for the whole batch (failed samples come back as NaN) and
    what continuation checks: ``(status, iterations, q, qd, qdd, sign, contraction,
    conditioning)``, with ``sign`` the sign of det Φ_u at the
    solution, ``contraction`` Newton's ratio of its second update to its first and
    ``conditioning`` :func:`~mbuq.kinematics.linalg.scaled_conditioning` (NaN where the
    solve failed). ``t`` is a time (s) or one per sample."""
    batch, k = S.shape[0], len(u_idx)
    drive = np.broadcast_to(kern.drive.numpy(S, t), (batch,) + kern.drive.shape)
    v, vd, vdd = drive[:, 0], drive[:, 1], drive[:, 2]
    valid = _rows_finite(S) & _rows_finite(drive) & _rows_finite(u0)
    q = np.full((batch, n), np.nan)
    qd, qdd = q.copy(), q.copy()
    q[:, v_idx], qd[:, v_idx], qdd[:, v_idx] = v, vd, vdd
    status = np.full(batch, Status.OK, dtype=np.int8)
    iterations = np.zeros(batch, dtype=np.int32)
    sign = np.zeros(batch, dtype=np.int8)
    contraction, conditioning = np.zeros(batch), np.ones(batch)
    status[~valid] = Status.INVALID_INPUT
    if k:
        u, st, it, contraction = _newton(kern, S, q, u0, valid, u_idx, tol, max_iter,
                                         singular_tol, assembly_tol)
        status[valid], iterations[:] = st[valid], it
        q[:, u_idx] = u
        idx = np.flatnonzero(status == Status.OK)
        if idx.size:
            qi, Si = q[idx], S[idx]
            jac_u = kern.phi_u.numpy(qi, Si)
            jac_v = kern.phi_v.numpy(qi, Si)
            ud, singular = solve_stacked(jac_u, -np.einsum("bkr,br->bk", jac_v, vd[idx]),
                                         singular_tol)
            qdi = qd[idx]
            qdi[:, u_idx] = ud
            gamma = kern.gamma.numpy(qi, qdi, Si)
            udd, _ = solve_stacked(jac_u, -gamma - np.einsum("bkr,br->bk", jac_v, vdd[idx]),
                                   singular_tol)
            qd[idx[:, None], u_idx] = ud
            qdd[idx[:, None], u_idx] = udd
            conditioning[idx], sign[idx] = conditioning_sign(jac_u, jac_v)
            # Scaled to the whole constraint gradient, so a 1×1 Φ_u is judged too.
            status[idx[singular | ~(conditioning[idx] >= singular_tol)]] = Status.SINGULAR
            if jac_u.shape[1] > k:
                # Redundant constraints: least squares converged; they must also hold.
                residual = _row_max_abs(kern.phi.numpy(qi, Si))
                status[idx[~(residual <= assembly_tol)]] = Status.NO_ASSEMBLY
    failed = status != Status.OK
    q[failed], qd[failed], qdd[failed] = np.nan, np.nan, np.nan
    conditioning[failed] = np.nan
    return status, iterations, q, qd, qdd, sign, contraction, conditioning


class MotionStepper:
    """The general solver's continuation over a motion, for a batch of parameter sets.

    Call :meth:`run` with the starting guess and the internal grid; it yields the
    levels at each output time. Samples continue along the internal grid by
    :func:`~mbuq.kinematics.continuation.advance_rows` (halving untrusted steps); a
    local minimum of the scaled conditioning of Φ_u is searched between the steps
    around it, and a singular passage is reported as SINGULAR at the next output time.
    A sample that fails is reported at the output time that follows, and restarted at
    later output times from its last good configuration (no predictor), unless
    ``restart`` is False (propagation only needs to know that it failed).
    """

    def __init__(self, kern, S, u_idx, v_idx, n, tol, max_iter, singular_tol, assembly_tol,
                 restart: bool = True):
        self.kern, self.S = kern, S
        self.restart = restart
        self.u_idx, self.v_idx, self.n = u_idx, v_idx, n
        self.options = (tol, max_iter, singular_tol, assembly_tol)
        batch = S.shape[0]
        self.q, self.qd, self.qdd = (np.full((batch, n), np.nan) for _ in range(3))
        self.iterations = np.zeros(batch, dtype=np.int32)
        self.conditioning = np.full(batch, np.nan)

    def instant(self, rows, t, start, keep: bool = True, budget: int | None = None):
        """Solve ``rows`` at ``t`` from ``start`` with at most ``budget`` Newton iterations
        (default: the solver's); keeps the full coordinates per row unless ``keep`` is
        False."""
        tol, max_iter, singular_tol, assembly_tol = self.options
        st, it, q, qd, qdd, sign, contraction, c = solve_step(
            self.kern, self.S[rows], t, start, self.u_idx, self.v_idx, self.n, tol,
            max_iter if budget is None else min(max_iter, budget), singular_tol,
            assembly_tol)
        if keep:
            self.q[rows], self.qd[rows], self.qdd[rows] = q, qd, qdd
            self.iterations[rows], self.conditioning[rows] = it, c
        u = self.u_idx
        return st, q[:, u], qd[:, u], qdd[:, u], sign, contraction, c

    def step(self, rows, t, start):
        """:meth:`instant` as a continuation step: it starts close to the path, so Newton
        converges fast or the step is too long (and is halved)."""
        return self.instant(rows, t, start, budget=STEP_ITERATIONS)

    def probe(self, rows, t, start):
        """:meth:`instant` without keeping anything (searches off the path)."""
        return self.instant(rows, t, start, keep=False)

    def run(self, guess, internal, output):
        batch = self.S.shape[0]
        every = np.arange(batch)
        st, u, ud, udd, sign, _, _ = self.instant(every, float(internal[0]), guess)
        state = StepState(u, ud, udd, sign)
        alive = st == Status.OK
        last_good = np.array(guess, dtype=float)
        last_good[alive] = u[alive]
        reported = st.copy()
        pending = np.zeros(batch, dtype=bool)  # a singular passage before the next output
        fresh = np.zeros(batch, dtype=bool)  # failed during the current output interval
        before = np.full(batch, np.nan)  # conditioning one internal step back
        path = [state.u.copy(), state.u.copy()]  # u two and one internal steps back
        # An output is held back one internal step: a passage is only seen as a minimum
        # of the conditioning one step after it.
        held, held_at = self._levels(alive, reported, pending), 0
        next_output = 1
        for i in range(1, internal.size):
            t0, t1 = float(internal[i - 1]), float(internal[i])
            now = self.conditioning.copy()  # at t0
            rows = np.flatnonzero(alive)
            if rows.size:
                st, end = advance_rows(self.step, rows, t0, t1, state.take(rows),
                                       self.options[0], self.instant)
                state.put(rows, end)
                bad = st != Status.OK
                reported[rows[bad]] = st[bad]
                alive[rows[bad]] = False
                fresh[rows[bad]] = True
                last_good[rows[~bad]] = end.u[~bad]
                if i >= 2:
                    times = tuple(float(internal[m]) for m in (i - 2, i - 1, i))
                    passage, where = singular_passages(
                        self.probe, rows, times,
                        lambda r, back=path, u=state.u: (back[0][r], back[1][r], u[r]),
                        (before, now, self.conditioning))
                    late = where <= t0 if held_at == i - 1 else np.zeros(where.size, bool)
                    _flag(held, passage[late])
                    pending[passage[~late]] = True
            before = now
            path = [path[1], state.u.copy()]
            if held is not None:
                yield held
                held = None
            if next_output < output.size and i == output[next_output]:
                next_output += 1
                stale = np.flatnonzero(~alive & ~fresh) if self.restart else every[:0]
                if stale.size:
                    st, u, ud, udd, sign, _, _ = self.instant(stale, t1, last_good[stale])
                    reported[stale] = st
                    back = st == Status.OK
                    alive[stale[back]] = True
                    state.put(stale[back], StepState(u[back], ud[back], udd[back], sign[back]))
                    last_good[stale[back]] = u[back]
                held, held_at = self._levels(alive, reported, pending), i
                pending[:] = False
                fresh[:] = False
        if held is not None:
            yield held

    def _levels(self, alive, reported, pending):
        """``(status, q, qd, qdd, iterations)`` of the whole batch now."""
        status = np.where(alive, Status.OK, reported).astype(np.int8)
        keep = alive[:, None]
        held = (status, np.where(keep, self.q, np.nan), np.where(keep, self.qd, np.nan),
                np.where(keep, self.qdd, np.nan), self.iterations.copy())
        _flag(held, np.flatnonzero(pending))  # the passage explains what followed
        return held


def _flag(levels, rows) -> None:
    """Mark ``rows`` of held output ``levels`` as SINGULAR (a singular passage)."""
    if levels is None or not rows.size:
        return
    status, q, qd, qdd, _ = levels
    status[rows] = Status.SINGULAR
    q[rows], qd[rows], qdd[rows] = np.nan, np.nan, np.nan


def _newton(kern, S, q, u0, valid, u_idx, tol, max_iter, singular_tol, assembly_tol):
    """Batched Newton–Raphson; iterates only the samples not yet settled."""
    batch = S.shape[0]
    u = np.array(u0, dtype=float)
    status = np.full(batch, Status.NO_CONVERGENCE, dtype=np.int8)
    iterations = np.zeros(batch, dtype=np.int32)
    smallest = np.full(batch, np.inf)  # smallest residual seen: separates the failure kinds
    first_update, contraction = np.zeros(batch), np.zeros(batch)
    active = np.flatnonzero(valid)
    for it in range(1, max_iter + 1):
        if not active.size:
            break
        # While every sample is still iterating, views avoid copying the whole batch.
        every = active.size == batch
        sel = slice(None) if every else active
        qa, Sa = (q.copy(), S) if every else (q[active], S[active])
        qa[:, u_idx] = u[sel]
        residual = kern.phi.numpy(qa, Sa)
        smallest[sel] = np.fmin(smallest[sel], _row_max_abs(residual))
        du, singular = solve_stacked(kern.phi_u.numpy(qa, Sa), -residual, singular_tol)
        ua = u[sel] + du
        iterations[sel] = it
        with np.errstate(invalid="ignore"):
            size = _row_max_abs(ua)
            finite = np.isfinite(size)
            update = _row_max_abs(du)
            converged = finite & (update <= tol * np.maximum(1.0, size))
            if it == 1:
                first_update[sel] = update
            elif it == 2:
                # Updates already at the tolerance say nothing about contraction.
                big = first_update[sel] > 10 * tol * np.maximum(1.0, size)
                contraction[sel] = np.where(big, update / first_update[sel], 0.0)
        if every and np.all(finite):
            u[:] = ua
        else:
            u[active[finite]] = ua[finite]
        # A singular Jacobian at the guess, or with a small residual, is a true singular
        # configuration; met later with a large residual it means Newton is wandering
        # where no solution is near (typically: no assembly).
        sing = singular & ((smallest[sel] <= assembly_tol) | (it == 1))
        lost = (~finite & ~sing) | (singular & ~sing)
        status[active[sing]] = Status.SINGULAR
        status[active[lost]] = Status.NO_ASSEMBLY
        status[active[converged]] = Status.OK
        active = active[~(converged | sing | lost)]
    if active.size:
        qa = q[active]
        qa[:, u_idx] = u[active]
        with np.errstate(invalid="ignore"):
            stalled_singular = hadamard_ratio(kern.phi_u.numpy(qa, S[active])) < NEAR_SINGULAR
        status[active] = np.where(
            smallest[active] > assembly_tol, Status.NO_ASSEMBLY,
            np.where(stalled_singular, Status.SINGULAR, Status.NO_CONVERGENCE))
    u[status != Status.OK] = np.nan
    return u, status, iterations, contraction


def _row_max_abs(a: np.ndarray) -> np.ndarray:
    """max_j |a[:, j]|, NaN-propagating; a column loop, much faster than a reduction
    along a short trailing axis."""
    out = np.abs(a[:, 0])
    for j in range(1, a.shape[1]):
        np.maximum(out, np.abs(a[:, j]), out=out)
    return out


def _rows_finite(a: np.ndarray) -> np.ndarray:
    """Whether every entry of each row is finite (True for rows of length 0)."""
    if a.ndim > 2:
        a = a.reshape(a.shape[0], -1)
    if a.shape[1] == 0:
        return np.ones(a.shape[0], dtype=bool)
    return np.isfinite(_row_max_abs(a))


def output_levels(kern, q, qd, qdd, S):
    """Outputs ``Z = Ψ(q, q̇; s)``, ``Ż = Ψ_q q̇ + Ψ_q̇ q̈`` and ``Z̈ = Ψ_q q̈ + Ψ̇_q q̇`` for
    a batch ``(B, n)`` of coordinates and parameters ``S`` ``(B, m)``. Velocity outputs
    (``kern.symbolic.velocity_outputs``) have no acceleration level: NaN in ``Z̈``.
    An output undefined at a configuration (a ratio over a zero velocity) comes back
    non-finite, without a warning: the solvers report it (:func:`defined_outputs`)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = kern.outputs.numpy(q, qd, S)
        jac = kern.outputs_q.numpy(q, qd, S)
        zd = np.einsum("bon,bn->bo", jac, qd)
        zdd = np.einsum("bon,bn->bo", jac, qdd) + kern.psi_gamma.numpy(q, qd, S)
        velocity = list(kern.symbolic.velocity_outputs)
        if velocity:
            rates = kern.outputs_qd.numpy(q, qd, S)[:, velocity]
            zd[:, velocity] += np.einsum("bon,bn->bo", rates, qdd)
            zdd[:, velocity] = np.nan
    return z, zd, zdd


def solve_samples(problem, samples=None, **options) -> KinematicsResult:
    """Deterministic kinematics at the nominal values or at samples of the random variables.

    Parameters
    ----------
    problem : mbuq.model.Problem
    samples : array_like, optional
        Random-variable values in physical units, shape ``(n, n_random)``
        (columns in ``problem.random_variable_names`` order). Default: solve
        once at the nominal values.
    **options
        As for :func:`solve` (``time``, ``guess``, ``tol``, ``max_iter``, ...).

    Returns
    -------
    KinematicsResult
        Arrays with a leading sample axis when ``samples`` is given, then a
        time axis when the problem has a motion.
    """
    if samples is None:
        return solve(problem, problem.nominal_parameters, **options)
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2:
        raise ValueError(
            f"samples must have shape (n, n_random) = (n, {len(problem.random_variables)}), "
            f"got {x.shape}"
        )
    return solve(problem, problem.parameter_values(x), **options)
