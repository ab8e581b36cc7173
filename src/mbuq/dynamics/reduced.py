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

__all__ = ["ReducedDynamics", "NEWTON_TOL", "NEWTON_ITERATIONS"]

#: Newton's last step on the dependent coordinates: ``|Δu| ≤ tol · max(1, |u|)``. Newton
#: converges quadratically, so the error after that step is of the order of its square
#: (times the curvature over the conditioning): 1e-9 leaves ~1e-18.
NEWTON_TOL = 1e-9
#: Newton iterations per assembly (from a nearby iterate it converges in 2–3).
NEWTON_ITERATIONS = 50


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
                  where: str = "") -> np.ndarray:
        """u with Φ(u, v; s) = 0 by Newton's method from ``u``, ``(..., k)``.

        Raises
        ------
        ConvergenceError
            When some sample does not converge (lost assembly, a singular configuration);
            ``where`` says when (e.g. ``"at t=0.3 s"``).
        """
        u = np.array(np.broadcast_to(u, np.broadcast_shapes(u.shape, v.shape[:-1] + (self.k,))),
                     dtype=float)
        for _ in range(NEWTON_ITERATIONS):
            q = self.assemble(u, v)
            residual = self.kernels.phi.numpy(q, parameters)
            jac_u = self.kernels.phi_u.numpy(q, parameters)
            with np.errstate(all="ignore"):
                try:
                    step = np.linalg.solve(jac_u, -residual[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    step = np.full_like(u, np.nan)
            u = u + step
            if not np.all(np.isfinite(u)):
                break
            if np.all(np.abs(step) <= NEWTON_TOL * np.maximum(1.0, np.abs(u))):
                return u
        bad = ~np.all(np.isfinite(u), axis=-1)
        raise ConvergenceError(
            f"problem {self.problem.name!r}: the closed chain cannot be assembled {where} "
            f"({int(bad.sum()) or 'some'} of {int(np.prod(u.shape[:-1]))} states): the "
            "constraints have no solution near the last one, or Φ_u is singular there "
            "(a singular configuration)")

    def reduce(self, v, vd, u, parameters) -> tuple:
        """M_r, N_r, the dependent velocities u̇ and the full q, q̇ at assembled states.

        Returns
        -------
        (M_r, N_r, ud, q, qd)
            Shapes ``(..., r, r)``, ``(..., r)``, ``(..., k)``, ``(..., n)``, ``(..., n)``.
        """
        q = self.assemble(u, v)
        jac_u = self.kernels.phi_u.numpy(q, parameters)                     # (..., k, k)
        jac_v = self.kernels.phi_v.numpy(q, parameters)                     # (..., k, r)
        a = -np.linalg.solve(jac_u, jac_v)                                  # (..., k, r)
        ud = np.einsum("...kr,...r->...k", a, vd)
        qd = self.assemble(ud, vd)
        gamma = self.kernels.gamma.numpy(q, qd, parameters)                 # (..., k)
        c = -np.linalg.solve(jac_u, gamma[..., None])[..., 0]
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
        return mass_r, bias_r, ud, q, qd

    def accelerations(self, v, vd, vdd, u, parameters) -> np.ndarray:
        """ü = A v̈ + c at assembled states, ``(..., k)``."""
        q = self.assemble(u, v)
        jac_u = self.kernels.phi_u.numpy(q, parameters)
        jac_v = self.kernels.phi_v.numpy(q, parameters)
        ud = -np.linalg.solve(jac_u, np.einsum("...kr,...r->...k", jac_v, vd)[..., None])[..., 0]
        gamma = self.kernels.gamma.numpy(q, self.assemble(ud, vd), parameters)
        rhs = gamma + np.einsum("...kr,...r->...k", jac_v, vdd)
        return -np.linalg.solve(jac_u, rhs[..., None])[..., 0]

    def along(self, v: np.ndarray, parameters: np.ndarray, times: np.ndarray) -> np.ndarray:
        """u along a motion v(t) ``(n_t, ..., r)`` of one set of parameters: Newton at each
        time from the previous time's u (the first from the file's guess), ``(n_t, ..., k)``."""
        u = self.guess(parameters)
        out = np.empty(v.shape[:-1] + (self.k,))
        for j, t in enumerate(times):
            u = self.positions(v[j], u, parameters, where=f"at t={t:.6g} s")
            out[j] = u
        return out
