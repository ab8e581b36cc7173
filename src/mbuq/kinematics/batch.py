"""A lean batched kinematic solver for sampling methods (Monte Carlo, NISP nodes).

Same equations, tolerances and results as :func:`mbuq.kinematics.solve`, organised
for throughput on large batches of well-behaved samples:

* the staged kernels of :mod:`mbuq.model.staged` compute each sine and cosine
  once per iteration (shared by Φ and Φ_u) and everything that does not depend
  on the unknowns once per time step;
* arrays are kept *component first* (a list of contiguous ``(batch,)`` arrays,
  one per coordinate), with the 1×1 and 2×2 Newton and velocity systems solved
  by explicit formulas on them, and constant parameters stay Python floats
  instead of columns of repeated values;
* Newton–Raphson iterates the whole batch in lockstep, without the per-iteration
  gathers and scatters of an active set (an extra step of a converged sample
  changes it by rounding only).

Samples that do not converge quickly, meet a (nearly) singular Jacobian, or have
non-finite inputs are the exception: they are handed, from the same starting
point, to the general solver, which classifies the failure (:class:`Status`)
exactly as :func:`~mbuq.kinematics.solve` does. So the statuses are those of the
general path, and the values agree with it to rounding (tested).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .continuation import (
    WATCH,
    StepState,
    advance_rows,
    singular_passages,
    trusted,
)
from .linalg import SINGULAR_TOL, scaled_conditioning, solve_stacked
from .result import KinematicsResult, Status
from .solver import (
    ASSEMBLY_TOL,
    MAX_ITER,
    TOL,
    MotionStepper,
    defined_outputs,
    motion_grid,
    output_levels,
    resolve_times,
    solve,
)

__all__ = ["solve_batch", "BatchSolver"]

#: The lockstep Newton loop stops once at most this fraction of the batch is still
#: iterating; the rest goes to the general solver (a per-sample active set is cheaper
#: than iterating everything for a few slow samples).
STRAGGLER_FRACTION = 1.0 / 32.0
#: ... or once this many lockstep iterations brought no new converged sample.
STALL_ITERATIONS = 8


def _is_array(a) -> bool:
    return isinstance(a, np.ndarray) and a.ndim > 0


def _full(a, size: int) -> np.ndarray:
    """A float array of shape (size,) from a float or an array (always a new array)."""
    return np.array(np.broadcast_to(np.asarray(a, dtype=float), (size,)))


def _max_abs(parts) -> np.ndarray | float:
    """Elementwise max_i |parts[i]| (NaN-propagating)."""
    out = np.abs(parts[0])
    for p in parts[1:]:
        out = np.maximum(out, np.abs(p))
    return out


def _finite_rows(parts, size: int) -> np.ndarray:
    """Whether every component is finite, per sample; floats count for every sample."""
    ok = np.ones(size, dtype=bool)
    for p in parts:
        if _is_array(p):
            ok &= np.isfinite(p)
        elif not np.isfinite(p):
            ok[:] = False
    return ok


class _Linear:
    """The stacked linear systems ``A x = b`` of one Jacobian (row-major list ``a`` of
    k·k components), factored once and applied to several right-hand sides."""

    def __init__(self, a, k: int, size: int, singular_tol: float):
        self.k = k
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if k == 1:
                (a00,) = a
                self.inv = 1.0 / a00
                # The Hadamard ratio of a 1×1 matrix is 1 unless it is 0 or not finite.
                self.singular = ~np.isfinite(np.broadcast_to(self.inv, (size,))) | (
                    np.broadcast_to(a00, (size,)) == 0)
            elif k == 2:
                a00, a01, a10, a11 = a
                det = a00 * a11 - a01 * a10
                inv = 1.0 / det
                self.m = (a11 * inv, -a01 * inv, -a10 * inv, a00 * inv)
                # Hadamard ratio |det| / (|row0| |row1|) < tol, in squares (no hypot).
                norms = (a00 * a00 + a01 * a01) * (a10 * a10 + a11 * a11)
                self.singular = ~(det * det >= singular_tol**2 * norms)
                self.singular = np.broadcast_to(self.singular, (size,))
            else:
                self.a = np.empty((size, k, k))
                for i, entry in enumerate(a):
                    self.a[:, i // k, i % k] = entry
                self.singular_tol = singular_tol
                self.singular = None

    def solve(self, b, size: int) -> list:
        """``x = A⁻¹ b`` for a list ``b`` of k components; NaN where A is singular (k > 2)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.k == 1:
                return [b[0] * self.inv]
            if self.k == 2:
                m00, m01, m10, m11 = self.m
                return [m00 * b[0] + m01 * b[1], m10 * b[0] + m11 * b[1]]
            rhs = np.empty((size, self.k))
            for i, entry in enumerate(b):
                rhs[:, i] = entry
            x, singular = solve_stacked(self.a, rhs, self.singular_tol)
            self.singular = singular if self.singular is None else self.singular | singular
            return [x[:, i] for i in range(self.k)]


def _newton_step(a, f, k: int, size: int, singular_tol: float):
    """``Δu = -A⁻¹ f`` and the singular flags, for a row-major list ``a`` of k·k
    components; 2×2 written out (the common planar loop: fewest temporaries)."""
    if k != 2:
        system = _Linear(a, k, size, singular_tol)
        return system.solve([-x for x in f], size), system.singular
    a00, a01, a10, a11 = a
    f0, f1 = f
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        det = a00 * a11 - a01 * a10
        inv = 1.0 / det
        du = [(a01 * f1 - a11 * f0) * inv, (a10 * f0 - a00 * f1) * inv]
        norms = (a00 * a00 + a01 * a01) * (a10 * a10 + a11 * a11)
        singular = ~(det * det >= singular_tol**2 * norms)
    return du, np.broadcast_to(singular, (size,))


class BatchSolver:
    """The lean solver of one problem; build with ``BatchSolver(problem)`` (cheap once
    ``problem.kernels.staged`` exists) and call :meth:`solve_columns`.

    Parameters
    ----------
    problem : mbuq.model.Problem
    tol, max_iter, singular_tol, assembly_tol
        As for :func:`mbuq.kinematics.solve`.
    """

    def __init__(self, problem, *, tol: float = TOL, max_iter: int = MAX_ITER,
                 singular_tol: float = SINGULAR_TOL, assembly_tol: float = ASSEMBLY_TOL):
        if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
        if not tol > 0:
            raise ValueError(f"tol must be > 0, got {tol!r}")
        self.problem = problem
        self.tol, self.max_iter = float(tol), int(max_iter)
        self.singular_tol, self.assembly_tol = float(singular_tol), float(assembly_tol)

    @cached_property
    def staged(self):
        return self.problem.kernels.staged

    def solve_columns(self, columns, size: int, times=None, steps=None, restart: bool = True):
        """Solve a batch given as parameter columns.

        Parameters
        ----------
        columns : sequence of float or ndarray
            One entry per parameter (``problem.parameter_names`` order, SI
            units): a float for a parameter equal in every sample, else an
            array of shape ``(size,)``.
        size : int
            Batch size.
        times : ndarray or None
            1-D increasing time grid (s); None for one configuration at t = 0.
        steps : tuple (internal, output), optional
            The continuation's internal grid and the index of each of ``times`` in it
            (:func:`~mbuq.kinematics.solver.motion_grid`); default: built from this
            batch. A model passes one grid for all its batches, so that a sample's
            result does not depend on the batch it is solved in.
        restart : bool
            Whether a sample that failed is solved again at later output times from
            its last good configuration (to tell how much of the motion solves); a
            propagation only needs to know that it failed.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n, n_t, size)
        z, zd, zdd : ndarray, shape (n_o, n_t, size)
        status, iterations : ndarray, shape (n_t, size)
            As in :class:`KinematicsResult` (``n_t = 1`` without a time grid),
            but *component first*: the sample axis is last and contiguous,
            which is the fast layout for reductions over samples.
        """
        if self.problem.redundant:
            return self._least_squares(columns, size, times, steps, restart)
        sk, kern = self.staged, self.problem.kernels
        sm = self.problem.symbolic
        r, n, n_o, k = sk.r, sk.n, sk.n_o, sk.k
        u_idx, v_idx = sm.u_index, sm.v_index
        # numpy scalars, not Python floats: 0.0**-1 is inf (a failed sample), not an error.
        s = [c if _is_array(c) else np.float64(c) for c in columns]
        times = np.atleast_1d(np.asarray(0.0 if times is None else times, dtype=float))
        n_t = times.size
        Q, QD, QDD = (np.full((n, n_t, size), np.nan) for _ in range(3))
        Z, ZD, ZDD = (np.full((n_o, n_t, size), np.nan) for _ in range(3))
        status = np.zeros((n_t, size), dtype=np.int8)
        iterations = np.zeros((n_t, size), dtype=np.int32)
        s_ok = _finite_rows(s, size)
        march = _March(self, s, size, restart)
        if steps is None:
            # One configuration has no grid to build: its parameter matrix is not needed.
            steps = motion_grid(kern, march.matrix, times) if k and n_t > 1 \
                else (times, np.arange(n_t))
        internal, output = steps
        slots = {int(i): j for j, i in enumerate(output)}

        guess = np.array([_full(g, size) for g in kern.guess.function(*s)]).reshape(k, size)
        for i, t in enumerate(internal):
            t = float(t)
            start = guess if i == 0 else march.start(t - float(internal[i - 1]))
            drive = [d if _is_array(d) else np.float64(d) for d in kern.drive.function(*s, t)]
            v, vd, vdd = drive[:r], drive[r:2 * r], drive[2 * r:]
            base = s + list(v) + list(vd)
            # Samples that go singular or non-finite carry NaN through the kernels (numpy
            # warns on sin(nan) and the like); they are flagged and re-solved by the
            # general solver, so the warnings are noise.
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                out = self._instant(base, list(start), v, vd, vdd, size,
                                    s_ok & _finite_rows(drive, size) &
                                    _finite_rows(list(start), size))
            u, ud, udd, z, zd, zdd, fast_ok, it, sign, conditioning, contraction = out
            slot = slots.get(i)
            fast = march.step(i, internal, start, (u, ud, udd, sign, conditioning),
                              fast_ok, contraction, slot is not None)
            if march.late.size:  # a singular passage at or just before the last output
                last = slots[i - 1]
                status[last, march.late] = Status.SINGULAR
                for A in (Q, QD, QDD, Z, ZD, ZDD):
                    A[:, last, march.late] = np.nan
            if slot is None:
                continue
            j = slot
            # Fill the arrays (driven coordinates broadcast from floats where constant).
            for col, c in enumerate(u_idx):
                Q[c, j], QD[c, j], QDD[c, j] = march.U[col], march.UD[col], march.UDD[col]
            for col, c in enumerate(v_idx):
                Q[c, j], QD[c, j], QDD[c, j] = v[col], vd[col], vdd[col]
            for o in range(n_o):
                Z[o, j], ZD[o, j], ZDD[o, j] = z[o], zd[o], zdd[o]
            status[j], iterations[j] = march.statuses(), it
            general = np.flatnonzero(~fast)
            if general.size:
                march.fill_general(general, j, Q, QD, QDD, Z, ZD, ZDD, iterations)
            status[j, (status[j] == Status.OK) & ~defined_outputs(self.problem, Z[:, j],
                                                                  ZD[:, j], ZDD[:, j])] = \
                Status.INVALID_INPUT
            failed = status[j] != Status.OK
            if failed.any():  # six masked writes cost more than a small batch's solve
                Q[:, j, failed], QD[:, j, failed], QDD[:, j, failed] = np.nan, np.nan, np.nan
                Z[:, j, failed], ZD[:, j, failed], ZDD[:, j, failed] = np.nan, np.nan, np.nan
        return Q, QD, QDD, Z, ZD, ZDD, status, iterations

    def _least_squares(self, columns, size, times, steps, restart):
        """:meth:`solve_columns` of a problem with redundant constraints: the general
        solver (least-squares Newton steps) on the whole batch, in the lean layout."""
        s = [np.broadcast_to(np.asarray(c, dtype=float), (size,)) for c in columns]
        S = np.column_stack(s) if s else np.zeros((size, 0))
        time = np.atleast_1d(np.asarray(0.0 if times is None else times, dtype=float))
        result = solve(self.problem, S, time=time, steps=steps, tol=self.tol,
                       max_iter=self.max_iter, singular_tol=self.singular_tol,
                       assembly_tol=self.assembly_tol, restart=restart)
        arrays = (result.q, result.qd, result.qdd, result.z, result.zd, result.zdd)
        return (*(np.ascontiguousarray(a.transpose(2, 1, 0)) for a in arrays),
                np.ascontiguousarray(result.status.T), np.ascontiguousarray(result.iterations.T))

    # -- one time step ----------------------------------------------------------
    def _instant(self, base, u0, v, vd, vdd, size, valid):
        sk = self.staged
        k, n_c, r, n_o = sk.k, sk.n_c, sk.r, sk.n_o
        c = sk.prelude(*base)
        u, fast_ok, it = [a.copy() for a in u0], valid.copy(), 0
        contraction = np.zeros(size)
        if k:
            u, fast_ok, it, contraction = self._newton(u, c, base, size, fast_ok)
        sol = sk.solution(*u, *c, *base)
        kk, kr = k * k, k * r
        jac_u, jac_v = sol[:kk], sol[kk:kk + kr]
        z = sol[kk + kr:kk + kr + n_o]
        jac_psi = sol[kk + kr + n_o:kk + kr + n_o + n_o * sk.n]
        factors = sol[kk + kr + n_o + n_o * sk.n:]
        ud, udd = [], []
        if k:
            system = _Linear(jac_u, k, size, self.singular_tol)
            ud = system.solve([-_dot(jac_v[i * r:(i + 1) * r], vd) for i in range(n_c)], size)
        rates = sk.rates(*ud, *factors, *u, *base)
        gamma, psi_gamma = rates[:n_c], rates[n_c:]
        if k:
            udd = system.solve([-g - _dot(jac_v[i * r:(i + 1) * r], vdd)
                                for i, g in enumerate(gamma)], size)
            fast_ok &= ~system.singular
        sign, conditioning = _sign_conditioning(jac_u, jac_v, k, r, size)
        with np.errstate(invalid="ignore"):
            fast_ok &= conditioning >= self.singular_tol  # the general solver says SINGULAR
        qd, qdd = self._assemble(ud, vd), self._assemble(udd, vdd)
        n = sk.n
        zd = [_dot(jac_psi[o * n:(o + 1) * n], qd) for o in range(n_o)]
        zdd = [_dot(jac_psi[o * n:(o + 1) * n], qdd) + psi_gamma[o] for o in range(n_o)]
        if sk.n_w:  # outputs in the velocities: known once u̇ is, from the rates stage
            sk.velocity_output_levels(z, zd, zdd, rates[n_c + n_o:], qdd)
        return u, ud, udd, z, zd, zdd, fast_ok, it, sign, conditioning, contraction

    def _assemble(self, dependent, driven) -> list:
        """All n coordinates in declaration order from the dependent and driven lists."""
        sm = self.problem.symbolic
        full = [None] * self.staged.n
        for col, i in enumerate(sm.u_index):
            full[i] = dependent[col]
        for col, i in enumerate(sm.v_index):
            full[i] = driven[col]
        return full

    def _newton(self, u, c, base, size, fast_ok):
        """Lockstep Newton–Raphson on the whole batch; returns (u, fast_ok, iterations)."""
        sk = self.staged
        k, n_c = sk.k, sk.n_c
        pending = np.ones(size, dtype=bool)
        odd = ~fast_ok
        few = int(size * STRAGGLER_FRACTION)
        stalled, count = 0, size
        it = 0
        first, contraction = None, np.zeros(size)
        while it < self.max_iter:
            it += 1
            out = sk.newton(*u, *c, *base)
            du, singular = _newton_step(out[n_c:], out[:n_c], k, size, self.singular_tol)
            u = [a + d for a, d in zip(u, du)]
            with np.errstate(invalid="ignore", divide="ignore"):
                update, scale = _max_abs(du), np.maximum(1.0, _max_abs(u))
                converged = update <= self.tol * scale
                if it == 1:
                    first = update
                elif it == 2:
                    # Updates already at the tolerance say nothing about contraction.
                    contraction = np.where(first > 10 * self.tol * scale, update / first, 0.0)
            odd |= singular & pending
            pending &= ~converged
            previous, count = count, int(np.count_nonzero(pending & ~odd))
            stalled = stalled + 1 if count == previous else 0
            if count <= few or stalled >= STALL_ITERATIONS:
                break
        return u, ~(pending | odd), it, np.broadcast_to(contraction, (size,))



class _March:
    """The continuation of one batch of the lean solver along the internal grid.

    The whole batch steps in lockstep; a sample whose step is not trusted
    (:func:`~mbuq.kinematics.continuation.trusted`) is continued over that step by
    the general solver (:class:`~mbuq.kinematics.solver.MotionStepper`, which halves
    it as needed), from the same trusted state, so statuses and values are those of the
    general path. State arrays are component first, ``(k, size)``.
    """

    def __init__(self, solver: BatchSolver, s, size: int, restart: bool = True):
        self.solver, self.s, self.size = solver, s, size
        self.restart = restart
        k = solver.staged.k
        self.U, self.UD, self.UDD = (np.full((k, size), np.nan) for _ in range(3))
        self.sign = np.zeros(size, dtype=np.int8)
        self.conditioning = np.full(size, np.nan)
        self.before = np.full(size, np.nan)  # conditioning one internal step back
        self.alive = np.zeros(size, dtype=bool)
        self.reported = np.zeros(size, dtype=np.int8)
        self.fresh = np.zeros(size, dtype=bool)  # failed in the current output interval
        self.pending = np.zeros(size, dtype=bool)  # a singular passage before the next output
        self.late = np.zeros(0, dtype=np.int64)  # ... found just after the last output
        self.last_output = -1  # internal index of the last output written
        self.last_good = None
        self.path = None  # U two and one internal steps back
        self.predicted = None

    @cached_property
    def matrix(self) -> np.ndarray:
        """The parameters as a ``(size, m)`` matrix (for the general solver)."""
        if not self.s:
            return np.zeros((self.size, 0))
        return np.column_stack([np.broadcast_to(c, (self.size,)) for c in self.s])

    @cached_property
    def general(self) -> MotionStepper:
        solver, sm = self.solver, self.solver.problem.symbolic
        return MotionStepper(solver.problem.kernels, self.matrix, sm.u_index, sm.v_index,
                             len(sm.q), solver.tol, solver.max_iter, solver.singular_tol,
                             solver.assembly_tol)

    def state(self, rows) -> StepState:
        return StepState(self.U[:, rows].T.copy(), self.UD[:, rows].T.copy(),
                         self.UDD[:, rows].T.copy(), self.sign[rows].copy())

    def _put(self, rows, u, ud, udd, sign, conditioning):
        """Store rows-first values ``(len(rows), k)`` of ``rows``."""
        self.U[:, rows], self.UD[:, rows], self.UDD[:, rows] = u.T, ud.T, udd.T
        self.sign[rows], self.conditioning[rows] = sign, conditioning

    def _accept(self, rows, u, ud, udd, sign, conditioning):
        """Store the lean path's component-first values ``(k, size)`` of ``rows``."""
        self.U[:, rows], self.UD[:, rows], self.UDD[:, rows] = \
            u[:, rows], ud[:, rows], udd[:, rows]
        self.sign[rows], self.conditioning[rows] = sign[rows], conditioning[rows]

    def start(self, h: float) -> np.ndarray:
        """The starting iterates ``(k, size)`` of the next step: the Taylor predictor,
        or for failed samples their last good configuration."""
        self.predicted = self.U + self.UD * h + 0.5 * self.UDD * (h * h)
        return np.where(self.alive, self.predicted, self.last_good)

    def step(self, i, internal, start, values, fast_ok, contraction, at_output):
        """Take internal step ``i``; returns which samples hold the lean path's values."""
        u, ud, udd, sign, conditioning = values
        u, ud, udd = (np.array(x).reshape(self.U.shape) for x in (u, ud, udd))
        t = float(internal[i])
        if i == 0:
            fast = fast_ok.copy()
            self.U, self.UD, self.UDD = u, ud, udd
            self.sign, self.conditioning = np.array(sign), np.array(conditioning)
            self.alive = fast.copy()
            self._restart(np.flatnonzero(~fast), t, start)
            self.last_good = np.where(self.alive, self.U, start)
            self.path = [self.U.copy(), self.U.copy()]
            return fast & self.alive
        was_alive = self.alive.copy()
        with np.errstate(invalid="ignore"):
            trust = fast_ok & trusted(self.U.T, self.predicted.T, u.T, self.sign, sign,
                                      contraction, self.solver.tol)
        fast = was_alive & trust
        slow = np.flatnonzero(was_alive & ~trust)
        now = self.conditioning.copy()
        if slow.size:
            st, end = advance_rows(self.general.step, slow, float(internal[i - 1]), t,
                                   self.state(slow), self.solver.tol, self.general.instant)
        self._accept(np.flatnonzero(fast), u, ud, udd, sign, conditioning)
        if slow.size:
            self._put(slow, end.u, end.ud, end.udd, end.sign,
                      self.general.conditioning[slow])
            bad = st != Status.OK
            self.reported[slow[bad]] = st[bad]
            self.alive[slow[bad]] = False
            self.fresh[slow[bad]] = True
        if at_output and self.restart:
            stale = np.flatnonzero(~was_alive & ~self.fresh)
            back = stale[fast_ok[stale]]
            self._accept(back, u, ud, udd, sign, conditioning)
            self.alive[back] = True
            fast[back] = True
            self._restart(stale[~fast_ok[stale]], t, self.last_good)
        self.late = np.zeros(0, dtype=np.int64)
        if i >= 2:
            times = tuple(float(internal[m]) for m in (i - 2, i - 1, i))
            rows, where = singular_passages(
                self.general.probe, np.flatnonzero(was_alive), times,
                lambda r: (self.path[0][:, r].T, self.path[1][:, r].T, self.U[:, r].T),
                (self.before, now, self.conditioning))
            late = (where <= float(internal[i - 1])) & (self.last_output == i - 1)
            self.late, self.pending[rows[~late]] = rows[late], True
        if at_output:
            self.last_output = i
        self.before = now
        self.path = [self.path[1], self.U.copy()]
        self.last_good[:, self.alive] = self.U[:, self.alive]
        return fast & self.alive

    def _restart(self, rows, t, start):
        """Solve ``rows`` at ``t`` by the general solver from ``start`` ``(k, size)``."""
        if not rows.size:
            return
        st, u, ud, udd, sign, _, c = self.general.instant(rows, t, start[:, rows].T)
        self._put(rows, u, ud, udd, sign, c)
        self.reported[rows] = st
        self.alive[rows] = st == Status.OK

    def statuses(self) -> np.ndarray:
        """The statuses at an output time; clears what was reported for it."""
        status = np.where(self.alive, Status.OK, self.reported).astype(np.int8)
        status[self.pending] = Status.SINGULAR  # the passage explains what followed
        self.pending[:] = False
        self.fresh[:] = False
        return status

    def fill_general(self, rows, j, Q, QD, QDD, Z, ZD, ZDD, iterations):
        """Outputs and iteration counts at output ``j`` of samples the general solver
        solved last."""
        general = self.general
        iterations[j, rows] = general.iterations[rows]
        ok = rows[self.alive[rows]]
        if ok.size and Z.shape[0]:
            z, zd, zdd = output_levels(self.solver.problem.kernels, general.q[ok],
                                       general.qd[ok], general.qdd[ok], self.matrix[ok])
            Z[:, j, ok], ZD[:, j, ok], ZDD[:, j, ok] = z.T, zd.T, zdd.T


def _sign_conditioning(jac_u, jac_v, k: int, r: int, size: int):
    """Sign of det Φ_u and :func:`~mbuq.kinematics.linalg.scaled_conditioning` from the
    row-major component lists of Φ_u (k·k) and Φ_v (k·r); explicit for k <= 2."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if k == 0:
            return np.zeros(size, dtype=np.int8), np.ones(size)
        if k > 2:
            a = np.empty((size, k, k))
            b = np.empty((size, k, r))
            for i, entry in enumerate(jac_u):
                a[:, i // k, i % k] = entry
            for i, entry in enumerate(jac_v):
                b[:, i // r, i % r] = entry
            det = np.linalg.det(a)
            # σ_min(Φ_u) = |det| / Π_{i<k} σ_i >= |det| / (||Φ_u||_F² / (k-1))^((k-1)/2) (the
            # mean of the other σ_i² is at most ||Φ_u||_F² / (k-1)) and σ_max(Φ_q) <= ||Φ_q||_F:
            # where this lower bound already reaches WATCH the exact value is not needed
            # (continuation only looks closer below WATCH), and the bound stands in for it.
            square_u = np.einsum("bij,bij->b", a, a)
            frobenius_q = np.sqrt(square_u + np.einsum("bij,bij->b", b, b))
            conditioning = np.abs(det) / ((square_u / (k - 1)) ** ((k - 1) / 2) * frobenius_q)
            close = np.flatnonzero(~(conditioning >= WATCH))
            if close.size:
                conditioning[close] = scaled_conditioning(a[close], b[close])
            sign = np.nan_to_num(np.sign(det)).astype(np.int8)
            return sign, conditioning
        rows = [jac_u[i * k:(i + 1) * k] + jac_v[i * r:(i + 1) * r] for i in range(k)]
        if k == 1:
            (a00,) = jac_u
            det = a00
            smallest = np.abs(a00)
            largest2 = sum(x * x for x in rows[0])
        else:
            a00, a01, a10, a11 = jac_u
            det = a00 * a11 - a01 * a10
            total = a00 * a00 + a01 * a01 + a10 * a10 + a11 * a11
            # σ_min² of a 2×2 matrix: (T - sqrt(T² - 4 det²)) / 2, written without the
            # cancellation as 2 det² / (T + sqrt(T² - 4 det²)).
            root = np.sqrt(np.maximum(total * total - 4 * det * det, 0.0))
            smallest = np.sqrt(2 * det * det / (total + root))
            g00 = sum(x * x for x in rows[0])
            g11 = sum(x * x for x in rows[1])
            g01 = sum(x * y for x, y in zip(rows[0], rows[1]))
            largest2 = 0.5 * (g00 + g11) + np.sqrt(0.25 * (g00 - g11) ** 2 + g01 * g01)
        conditioning = np.broadcast_to(smallest / np.sqrt(largest2), (size,))
        sign = np.broadcast_to(np.nan_to_num(np.sign(det)), (size,)).astype(np.int8)
    return sign, np.where(np.isfinite(conditioning), conditioning, np.nan)


def _dot(row, x):
    """Σ_j row[j]·x[j], skipping constant-zero entries (common in sparse Jacobians)."""
    total = 0.0
    for a, b in zip(row, x):
        if not _is_array(a) and a == 0:
            continue
        total = total + a * b
    return total


def solve_batch(problem, parameters, *, time=None, **options) -> KinematicsResult:
    """:func:`mbuq.kinematics.solve` for a batch ``(n, m)`` of parameters, by the lean path.

    Parameters
    ----------
    problem : mbuq.model.Problem
    parameters : array_like, shape (n, m)
        Parameter values (SI units), columns in ``problem.parameter_names`` order.
    time : float or array_like, optional
        As for :func:`~mbuq.kinematics.solve` (default: the problem's motion grid).
    **options
        ``tol``, ``max_iter``, ``singular_tol``, ``assembly_tol``.

    Returns
    -------
    KinematicsResult
        As :func:`~mbuq.kinematics.solve` would return (batch axis always present).
    """
    S = np.asarray(parameters, dtype=float)
    m = len(problem.parameters)
    if S.ndim != 2 or S.shape[1] != m:
        raise ValueError(f"parameters must have shape (n, m) with m = {m} "
                         f"({list(problem.parameter_names)}), got {S.shape}")
    times, timed = resolve_times(problem, time)
    columns = [np.ascontiguousarray(S[:, j]) for j in range(m)]
    q, qd, qdd, z, zd, zdd, status, iterations = BatchSolver(problem, **options).solve_columns(
        columns, S.shape[0], times)

    def shape(a):
        a = np.ascontiguousarray(a.T)  # (n, n_t, size) -> (size, n_t, n); (n_t, size) likewise
        return a if timed else a[:, 0]

    return KinematicsResult(
        coordinate_names=problem.coordinate_names, output_names=problem.output_names,
        time=times if timed else None, parameters=S.copy(),
        q=shape(q), qd=shape(qd), qdd=shape(qdd), z=shape(z), zd=shape(zd), zdd=shape(zdd),
        status=shape(status), iterations=shape(iterations))
