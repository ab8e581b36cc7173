"""The reduced dynamics of a closed chain by coordinate partitioning (docs/theory.md,
"Computed torque control of closed chains").

With q = (u, v) (dependent u, actuated v) and the constraints Φ(u, v; s) = 0, the
dependent coordinates follow the actuated ones: u solves Φ = 0 (Newton), and

    u̇ = A v̇,   ü = A v̈ + c,    A = -Φ_u⁻¹ Φ_v,   c = -Φ_u⁻¹ γ,

γ = (Φ_q q̇)_q q̇. With R = [A; I] (rows in coordinate order) the velocities are
q̇ = R v̇ and the accelerations q̈ = R v̈ + [c; 0]. Projecting M q̈ + N = Φ_qᵀλ + [0; f]
on R (Φ_q R = 0 removes the reactions) gives the reduced equations

    M_r(v) v̈ + N_r(v, v̇) = f,    M_r = Rᵀ M R,    N_r = Rᵀ (M [c; 0] + N),

with M_r symmetric positive definite wherever the chain is assembled away from a
singular configuration and its bodies carry inertia in every direction of motion. These
feed the computed-torque law exactly as M and N of an open chain do
(:class:`~mbuq.dynamics.closed_loop.ClosedLoopSystem`).

Arrays are batch first: ``v`` and ``vd`` ``(..., r)``, ``u`` ``(..., k)``, parameters
``(..., m)`` or ``(m,)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConvergenceError

__all__ = ["ReducedDynamics", "NEWTON_TOL", "NEWTON_ITERATIONS", "SINGULAR_CONDITIONING",
           "solve_or_nan"]

#: Newton's last step on the dependent coordinates: ``|Δu| ≤ tol · max(1, |u|)``. Newton
#: converges quadratically, so the error after that step is of the order of its square
#: (times the curvature over the conditioning): 1e-9 leaves ~1e-18.
NEWTON_TOL = 1e-9
#: Newton iterations per assembly (from a nearby iterate it converges in 2–3).
NEWTON_ITERATIONS = 50
#: Scaled conditioning σ_min(Φ_u)/σ_max(Φ_q) below which a state is at a singular
#: configuration (the kinematic solver's threshold of a singular passage): there the
#: dependent velocities, M_r and the integrator's steps all blow up.
SINGULAR_CONDITIONING = 1e-6


class ReducedDynamics:
    """M_r, N_r and the dependent coordinates of a closed chain; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
        With constraints and dynamics.
    """

    def __init__(self, problem):
        self.problem = problem
        sm = problem.symbolic
        self.u_index, self.v_index = list(sm.u_index), list(sm.v_index)
        self.n, self.k, self.r = len(sm.q), len(sm.u_index), len(sm.v_index)
        self.kernels = problem.kernels
        self.model = problem.dynamics_model

    def assemble(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """All coordinates in declaration order from u and v, ``(..., n)``."""
        shape = np.broadcast_shapes(u.shape[:-1], v.shape[:-1])
        q = np.empty(shape + (self.n,))
        q[..., self.u_index] = u
        q[..., self.v_index] = v
        return q

    def guess(self, parameters: np.ndarray) -> np.ndarray:
        """The file's guesses of u, ``(..., k)``."""
        return self.kernels.guess.numpy(parameters)

    def positions(self, v: np.ndarray, u: np.ndarray, parameters: np.ndarray,
                  where: str = "", strict: bool = True):
        """u with Φ(u, v; s) = 0 by Newton's method from ``u``, ``(..., k)``.

        With ``strict=False`` returns ``(u, assembled)``: NaN rows and False where Newton
        did not converge (``assembled`` of the batch shape).

        Raises
        ------
        ConvergenceError
            ``strict`` only, when some state does not converge (lost assembly, a
            singular configuration); ``where`` says when (e.g. ``"at t=0.3 s"``).
        """
        u = np.array(np.broadcast_to(u, np.broadcast_shapes(u.shape, v.shape[:-1] + (self.k,))),
                     dtype=float)
        done = np.zeros(u.shape[:-1], dtype=bool)
        for _ in range(NEWTON_ITERATIONS):
            q = self.assemble(u, v)
            residual = self.kernels.phi.numpy(q, parameters)
            jac_u = self.kernels.phi_u.numpy(q, parameters)
            step = solve_or_nan(jac_u, -residual)
            step = np.where(done[..., None], 0.0, step)
            u = u + step
            with np.errstate(invalid="ignore"):
                small = np.all(np.abs(step) <= NEWTON_TOL * np.maximum(1.0, np.abs(u)), axis=-1)
            done |= small & np.all(np.isfinite(u), axis=-1)
            if np.all(done | ~np.all(np.isfinite(u), axis=-1)):
                break
        if strict and not np.all(done):
            raise ConvergenceError(
                f"problem {self.problem.name!r}: the closed chain cannot be assembled {where} "
                f"({int(np.sum(~done))} of {done.size} states): the constraints have no "
                "solution near the last one, or Φ_u is singular there (a singular "
                "configuration)")
        if strict:
            return u
        return np.where(done[..., None], u, np.nan), done

    def reduce(self, v, vd, u, parameters) -> tuple:
        """M_r, N_r, the dependent velocities u̇, the full q, q̇ and whether the state is
        singular, at assembled states.

        Returns
        -------
        (M_r, N_r, ud, q, qd, singular)
            Shapes ``(..., r, r)``, ``(..., r)``, ``(..., k)``, ``(..., n)``, ``(..., n)``,
            ``(...)``: ``singular`` where σ_min(Φ_u)/σ_max(Φ_q) is below
            :data:`SINGULAR_CONDITIONING` (a singular configuration) or not finite.
        """
        q = self.assemble(u, v)
        jac_u = self.kernels.phi_u.numpy(q, parameters)                     # (..., k, k)
        jac_v = self.kernels.phi_v.numpy(q, parameters)                     # (..., k, r)
        with np.errstate(invalid="ignore"):
            singular = ~(_conditioning(jac_u, np.concatenate([jac_u, jac_v], axis=-1))
                         > SINGULAR_CONDITIONING)
        a = -_solve_matrix_or_nan(jac_u, jac_v)                             # (..., k, r)
        ud = np.einsum("...kr,...r->...k", a, vd)
        qd = self.assemble(ud, vd)
        gamma = self.kernels.gamma.numpy(q, qd, parameters)                 # (..., k)
        c = -solve_or_nan(jac_u, gamma)
        shape = a.shape[:-2]
        basis = np.zeros(shape + (self.n, self.r))
        basis[..., self.u_index, :] = a
        basis[..., self.v_index, :] = np.eye(self.r)
        offset = np.zeros(shape + (self.n,))
        offset[..., self.u_index] = c
        mass = self.model.mass.numpy(q, parameters)
        bias = self.model.bias.numpy(q, qd, parameters)
        basis_t = np.swapaxes(basis, -1, -2)
        mass_r = basis_t @ mass @ basis
        bias_r = (basis_t @ (mass @ offset[..., None] + bias[..., None]))[..., 0]
        return mass_r, bias_r, ud, q, qd, singular

    def along(self, v: np.ndarray, parameters: np.ndarray, times: np.ndarray) -> np.ndarray:
        """u along a motion v(t) ``(n_t, ..., r)`` of one set of parameters: Newton at each
        time from the previous time's u (the first from the file's guess), ``(n_t, ..., k)``."""
        u = self.guess(parameters)
        out = np.empty(v.shape[:-1] + (self.k,))
        shown = ", ".join(f"{n}={x:.6g}" for n, x in zip(self.problem.parameter_names,
                                                         np.atleast_1d(parameters)))
        for j, t in enumerate(times):
            u = self.positions(v[j], u, parameters,
                               where=f"at t={t:.6g} s of the desired motion ({shown})")
            out[j] = u
        return out


def solve_or_nan(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b for stacks ``(..., k, k)``, ``(..., k)``; NaN where ``a`` is exactly
    singular (where LAPACK would refuse the whole stack)."""
    return _solve_matrix_or_nan(a, b[..., None])[..., 0]


def _solve_matrix_or_nan(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a X = B for stacks ``(..., k, k)``, ``(..., k, m)``; NaN where ``a`` is exactly
    singular."""
    with np.errstate(all="ignore"):
        try:
            return np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            singular = np.linalg.det(a) == 0
            safe = np.where(singular[..., None, None], np.eye(a.shape[-1]), a)
            return np.where(singular[..., None, None], np.nan, np.linalg.solve(safe, b))


def _largest_singular_value(a: np.ndarray) -> np.ndarray:
    """σ_max of a stack of ``(..., 2, m)`` matrices: the square root of the larger
    eigenvalue of the 2×2 Gram matrix a aᵀ, in closed form."""
    p = np.einsum("...j,...j->...", a[..., 0, :], a[..., 0, :])
    r = np.einsum("...j,...j->...", a[..., 1, :], a[..., 1, :])
    q = np.einsum("...j,...j->...", a[..., 0, :], a[..., 1, :])
    return np.sqrt(0.5 * (p + r) + np.sqrt(0.25 * (p - r) ** 2 + q**2))


def _conditioning(jac_u: np.ndarray, full: np.ndarray) -> np.ndarray:
    """σ_min(Φ_u)/σ_max(Φ_q) per state (NaN where not finite): in closed form for one or
    two dependent coordinates (σ_min of a 2×2 matrix as |det| / σ_max, free of the
    cancellation of the smaller eigenvalue), by SVD otherwise."""
    k = jac_u.shape[-1]
    if k == 1:
        return np.abs(jac_u[..., 0, 0]) / np.linalg.norm(full[..., 0, :], axis=-1)
    if k == 2:
        det = jac_u[..., 0, 0] * jac_u[..., 1, 1] - jac_u[..., 0, 1] * jac_u[..., 1, 0]
        smallest = np.abs(det) / _largest_singular_value(jac_u)
        return smallest / _largest_singular_value(full)
    finite = np.all(np.isfinite(full), axis=(-1, -2))
    out = np.full(finite.shape, np.nan)
    if np.any(finite):
        smallest = np.linalg.svd(jac_u[finite], compute_uv=False)[..., -1]
        out[finite] = smallest / np.linalg.svd(full[finite], compute_uv=False)[..., 0]
    return out
