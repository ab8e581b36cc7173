"""Intrusive polynomial chaos for kinematics (thesis ch. 3.3–3.5; docs/theory.md).

``galerkin`` — the stochastic Galerkin method. The dependent coordinates are
expanded, ``u(ζ) = Σ_m U_m Λ_m(ζ)``, and the projected constraints
``⟨Φ(u(ζ), v(ζ), s(ζ)), Λ_l⟩ = 0`` for every ``l`` are solved by Newton's
method on the block system whose Jacobian has the blocks
``⟨Φ_u Λ_m, Λ_l⟩ / c_l²``. Velocity and acceleration coefficients solve the
block-linear Galerkin systems with the same matrix,
``⟨Φ_u u̇, Λ_l⟩ = -⟨Φ_v v̇, Λ_l⟩`` and ``⟨Φ_u ü, Λ_l⟩ = -⟨γ + Φ_v v̈, Λ_l⟩``.

``projected-newton`` — the thesis's literal scheme: each Newton step is taken
on the expansions, pointwise in ζ, and the new iterate projected onto the
basis; velocities and accelerations are the pointwise linear solves with the
expanded coordinates, projected.

Every inner product ``⟨f, Λ_l⟩`` is computed with the quadrature grid of
:func:`mbuq.engine.spectral.default_grid`: ``2 p_j + 1`` Gauss nodes per
variable (``p_j`` its highest degree), exact for integrands of degree
``4 p_j + 1``. The integrands are smooth but not polynomial (Φ holds sines
and cosines of the expansions); with that grid their aliasing error is far
below the truncation error of the expansion at the same order, so the result
is the Galerkin solution to the accuracy that matters. The grid falls back to
a Smolyak grid of level ``P + 1`` (:func:`mbuq.engine.spectral.default_grid`) when the
tensor grid would exceed 20 000 nodes.
Outputs ``Z = Ψ(q; s)``, random driven coordinates and, with dynamics, the driving
forces and reactions (the inverse dynamics of :mod:`mbuq.dynamics.constrained` at the
nodes, from the expanded motion) are projected with the same grid.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from ..dynamics.constrained import constrained_inverse_dynamics
from ..errors import ConvergenceError, SingularConfigurationError
from ..kinematics.linalg import solve_stacked
from ..kinematics.solver import output_levels

__all__ = ["galerkin_coefficients", "NEWTON_RTOL", "LINEAR_RTOL"]

#: Largest cost (n_terms·k)²·n_nodes of forming the block Jacobian densely; above
#: it the Galerkin systems are solved matrix-free by preconditioned GMRES.
DENSE_BUDGET = 2e8
#: GMRES relative residual for Newton steps (inexact Newton: the residual itself is exact)
#: and for the final velocity and acceleration systems (the preconditioned residual
#: stagnates near 1e-13 on these systems, so asking for less than ~1e-11 only burns
#: restarts).
NEWTON_RTOL = 1e-10
LINEAR_RTOL = 1e-11


def galerkin_coefficients(method, problem, quantities, setup, q_nodes, tol, max_iter):
    """Coefficients ``{level: (n_terms, n_t, n_quantities)}`` and information of one
    intrusive scheme on a closed chain; see the module docstring.

    Parameters
    ----------
    method : {"galerkin", "projected-newton"}
    problem : mbuq.model.Problem
    quantities : mbuq.model.quantities.QuantitySet
    setup : mbuq.engine.spectral.SpectralSetup
    q_nodes : ndarray, shape (n_nodes, n_t, n)
        The deterministic solutions at the nodes (the starting iterate).
    tol : float
        Relative Newton tolerance on the coefficient update,
        ``max|ΔU| ≤ tol · max(1, max|U|)`` (the thesis's 1e-9).
    max_iter : int
        Iteration budget per time step.
    """
    step = _galerkin_step if method == "galerkin" else _projected_step
    kern, sm = problem.kernels, problem.symbolic
    u_idx, v_idx = sm.u_index, sm.v_index
    parameters = problem.parameter_values(setup.points.T)
    times = problem.time if problem.time is not None else np.array([0.0])
    n_terms, n_t, n = setup.basis.n_terms, times.size, len(sm.q)
    shape = (n_terms, n_t, n)
    Qc, QDc, QDDc = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    n_o = len(problem.outputs)
    Zc, ZDc, ZDDc = (np.zeros((n_terms, n_t, n_o)) for _ in range(3))
    Fc = np.zeros((n_terms, n_t, len(quantities.forces)))
    Rc = np.zeros((n_terms, n_t, len(quantities.reactions)))
    iterations = []
    for j, t in enumerate(times):
        drive = kern.drive.numpy(parameters, float(t))
        v, vd, vdd = drive[:, 0], drive[:, 1], drive[:, 2]
        U0 = setup.project(q_nodes[:, j][:, u_idx])
        U, Ud, Udd, its = step(setup, parameters, kern, U0, v, vd, vdd, u_idx, v_idx, n, tol,
                               max_iter, float(t))
        iterations.append(its)
        q, qd, qdd = (_assemble(setup.at_nodes(c), x, u_idx, v_idx, n)
                      for c, x in ((U, v), (Ud, vd), (Udd, vdd)))
        Qc[:, j], QDc[:, j], QDDc[:, j] = (
            _assemble(c, setup.project(x), u_idx, v_idx, n)
            for c, x in ((U, v), (Ud, vd), (Udd, vdd))
        )
        if n_o:
            z, zd, zdd = output_levels(kern, q, qd, qdd, parameters)
            Zc[:, j], ZDc[:, j], ZDDc[:, j] = (setup.project(a) for a in (z, zd, zdd))
        if quantities.forces:
            force, reaction = constrained_inverse_dynamics(problem, q.T, qd.T, qdd.T,
                                                           parameters.T)
            Fc[:, j], Rc[:, j] = setup.project(force.T), setup.project(reaction.T)
    levels = quantities.complete(quantities.from_arrays(Qc, QDc, QDDc, Zc, ZDc, ZDDc),
                                 Fc, Rc, axis=-1)
    return levels, {"newton_iterations": iterations if problem.time is not None
                    else iterations[0]}


def _assemble(dependent, driven, u_idx, v_idx, n):
    out = np.empty(dependent.shape[:-1] + (n,))
    out[..., u_idx] = dependent
    out[..., v_idx] = driven
    return out


class _GalerkinOperator:
    """The block operator ``X ↦ ⟨Φ_u X(ζ), Λ_l⟩ / c_l²`` at the current iterate.

    ``J[(l, c), (m, i)] = Σ_k P[l, k] Φ_u[k, c, i] Λ_m(ζ_k)``. Small systems form
    it densely and solve it directly. Large ones (many terms, many nodes) never
    form it: GMRES applies it through the nodes, ``P @ (Φ_u ⊙ (D @ X))``, at
    ``O(n_nodes · n_terms · k)`` per product instead of ``O(n_nodes · (n_terms k)²)``
    to build, preconditioned by the mean Jacobian ``E[Φ_u]`` on every block
    (the mean-based preconditioner of stochastic Galerkin methods).
    """

    def __init__(self, setup, jac_u):
        self.setup = setup
        self.jac_u = jac_u
        n_terms, n_c, k = setup.basis.n_terms, jac_u.shape[-2], jac_u.shape[-1]
        self.shape = (n_terms, k)
        # Redundant constraints (n_c > k) make the block system tall: least squares, dense.
        self.square = n_c == k
        self.dense = (n_terms * k) ** 2 * setup.n_nodes <= DENSE_BUDGET or not self.square
        if self.dense:
            blocks = np.einsum("lq,qci,qm->lcmi", setup.projector, jac_u, setup.design,
                               optimize=True)
            self.matrix = blocks.reshape(n_terms * n_c, n_terms * k)
        else:
            self.mean_jacobian = np.tensordot(setup.grid.weights, jac_u, axes=(0, 0))

    def apply(self, X: np.ndarray) -> np.ndarray:
        values = np.einsum("qci,qi->qc", self.jac_u, self.setup.at_nodes(X))
        return self.setup.project(values)

    def solve(self, rhs: np.ndarray, t: float, what: str, rtol: float) -> np.ndarray:
        if self.dense:
            if not self.square:
                x, _, rank, _ = np.linalg.lstsq(self.matrix, rhs.reshape(-1), rcond=None)
                if rank < self.matrix.shape[1]:
                    raise _singular(what, t)
                return x.reshape(self.shape)
            try:
                x = np.linalg.solve(self.matrix, rhs.reshape(-1))
            except np.linalg.LinAlgError:
                raise _singular(what, t) from None
            return x.reshape(rhs.shape)
        return self._gmres(rhs, t, what, rtol)

    def _gmres(self, rhs, t, what, rtol):
        size = rhs.size
        try:
            inverse_mean = np.linalg.inv(self.mean_jacobian)
        except np.linalg.LinAlgError:
            raise _singular(what, t) from None
        shape = self.shape
        A = LinearOperator((size, size),
                           matvec=lambda x: self.apply(x.reshape(shape)).ravel())
        M = LinearOperator((size, size),
                           matvec=lambda x: (x.reshape(shape) @ inverse_mean.T).ravel())
        b = rhs.ravel()
        x, info = gmres(A, b, M=M, rtol=rtol, atol=0.0, restart=50, maxiter=4)
        # GMRES stops on the preconditioned residual; near machine precision it may
        # stagnate there while the true residual is already small enough.
        residual = np.linalg.norm(A @ x - b) / max(np.linalg.norm(b), np.finfo(float).tiny)
        if (info != 0 and residual > 100 * rtol) or not np.all(np.isfinite(x)):
            raise ConvergenceError(
                f"GMRES on the Galerkin {what} system did not converge at t={t:.6g} s "
                f"(relative residual {residual:.1e}); the mechanism may be near a singular "
                "configuration"
            )
        return x.reshape(shape)


def _singular(what, t):
    return SingularConfigurationError(
        f"the Galerkin {what} system is singular at t={t:.6g} s: the mechanism is at "
        "or near a singular configuration somewhere in the parameter support"
    )


def _converged(dU, U, tol):
    return np.max(np.abs(dU), initial=0.0) <= tol * max(1.0, np.max(np.abs(U), initial=0.0))


def _not_converged(method, t, max_iter, dU):
    return ConvergenceError(
        f"{method} Newton iteration did not converge at t={t:.6g} s within {max_iter} "
        f"iterations (last coefficient update {np.max(np.abs(dU)):.3g})"
    )


def _galerkin_step(setup, S, kern, U, v, vd, vdd, u_idx, v_idx, n, tol, max_iter, t):
    for its in range(1, max_iter + 1):
        q = _assemble(setup.at_nodes(U), v, u_idx, v_idx, n)
        residual = setup.project(kern.phi.numpy(q, S))
        J = _GalerkinOperator(setup, kern.phi_u.numpy(q, S))
        dU = J.solve(-residual, t, "position", NEWTON_RTOL)
        U = U + dU
        if not np.all(np.isfinite(U)):
            raise _not_converged("galerkin", t, its, dU)
        if _converged(dU, U, tol):
            break
    else:
        raise _not_converged("galerkin", t, max_iter, dU)
    q = _assemble(setup.at_nodes(U), v, u_idx, v_idx, n)
    J = _GalerkinOperator(setup, kern.phi_u.numpy(q, S))
    Ud, Udd = _rates(setup, S, kern, q, vd, vdd, u_idx, v_idx, n,
                     lambda rhs, what: J.solve(setup.project(rhs), t, what, LINEAR_RTOL))
    return U, Ud, Udd, its


def _rates(setup, S, kern, q, vd, vdd, u_idx, v_idx, n, solve):
    """Velocity and acceleration coefficients; ``solve(rhs_at_nodes, what)`` is the
    method's linear solve: ``Φ_u u̇ = -Φ_v v̇``, then ``Φ_u ü = -γ - Φ_v v̈``."""
    jac_v = kern.phi_v.numpy(q, S)
    Ud = solve(-np.einsum("qcr,qr->qc", jac_v, vd), "velocity")
    qd = _assemble(setup.at_nodes(Ud), vd, u_idx, v_idx, n)
    Udd = solve(-(kern.gamma.numpy(q, qd, S) + np.einsum("qcr,qr->qc", jac_v, vdd)),
                "acceleration")
    return Ud, Udd


def _pointwise_solve(jac_u, rhs, t, what):
    x, singular = solve_stacked(jac_u, rhs)
    if np.any(singular):
        raise SingularConfigurationError(
            f"Phi_u is singular at {int(singular.sum())} quadrature node(s) during the "
            f"projected-Newton {what} solve at t={t:.6g} s"
        )
    return x


def _projected_step(setup, S, kern, U, v, vd, vdd, u_idx, v_idx, n, tol, max_iter, t):
    for its in range(1, max_iter + 1):
        u = setup.at_nodes(U)
        q = _assemble(u, v, u_idx, v_idx, n)
        step = _pointwise_solve(kern.phi_u.numpy(q, S), -kern.phi.numpy(q, S), t, "position")
        U_new = setup.project(u + step)
        dU = U_new - U
        U = U_new
        if not np.all(np.isfinite(U)):
            raise _not_converged("projected-newton", t, its, dU)
        if _converged(dU, U, tol):
            break
    else:
        raise _not_converged("projected-newton", t, max_iter, dU)
    q = _assemble(setup.at_nodes(U), v, u_idx, v_idx, n)
    jac_u = kern.phi_u.numpy(q, S)
    Ud, Udd = _rates(setup, S, kern, q, vd, vdd, u_idx, v_idx, n,
                     lambda rhs, what: setup.project(_pointwise_solve(jac_u, rhs, t, what)))
    return U, Ud, Udd, its
