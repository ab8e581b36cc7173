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

Over a motion both schemes iterate every time step at once (#15): one call of each
generated kernel per Newton iteration over (time steps × nodes), the dense block
Jacobians of all steps as one matrix product, one stacked solve; a converged time step
is no longer updated, so each takes the Newton sequence it takes alone
(:func:`_per_step_coefficients`, the reference path, selected by ``_PER_STEP``). With the
``backend="numba"`` option small square systems are iterated by the compiled scheme of
:mod:`mbuq.compiled.galerkin` (:func:`compiled_scheme_applies`), larger ones here with
their kernels compiled (:mod:`mbuq.compiled.pointwise`).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from ..compiled.galerkin import COMPILED_SCHEME_WORK
from ..dynamics.constrained import constrained_inverse_dynamics
from ..errors import ConvergenceError, SingularConfigurationError
from ..kinematics.linalg import solve_stacked
from ..kinematics.solver import output_levels

__all__ = ["galerkin_coefficients", "compiled_scheme_applies", "NEWTON_RTOL", "LINEAR_RTOL",
           "NEWTON_KERNELS", "SCHEME_KERNELS", "OUTPUT_KERNELS"]

#: Largest cost (n_terms·k)²·n_nodes of forming the block Jacobian densely; above
#: it the Galerkin systems are solved matrix-free by preconditioned GMRES.
DENSE_BUDGET = 2e8
#: GMRES relative residual for Newton steps (inexact Newton: the residual itself is exact)
#: and for the final velocity and acceleration systems (the preconditioned residual
#: stagnates near 1e-13 on these systems, so asking for less than ~1e-11 only burns
#: restarts).
NEWTON_RTOL = 1e-10
LINEAR_RTOL = 1e-11
#: Doubles of the intermediate ``(time steps, nodes, n_c, k, terms)`` from which the dense
#: block Jacobians of several time steps are formed in one matrix product; more time steps
#: are formed in chunks under it (32 MiB), so a long motion does not hold them all.
DENSE_CHUNK = 2**22
#: The kernels every Newton iteration evaluates at the same points (compiled as one pass).
NEWTON_KERNELS = ("phi", "phi_u")
#: Every kernel the schemes evaluate at the nodes, for :mod:`mbuq.compiled.pointwise`.
SCHEME_KERNELS = ("phi_u", "phi_v", "gamma", "outputs", "outputs_q", "outputs_qd",
                  "psi_gamma")
#: Those of the outputs alone (what is left when the compiled iteration solves).
OUTPUT_KERNELS = ("outputs", "outputs_q", "outputs_qd", "psi_gamma")
#: Points (quadrature nodes × time steps) from which ``backend="auto"`` evaluates the
#: kernels compiled: below it the numpy kernels are used. Compiled, Φ and Φ_u of a point
#: take ~0.1 µs instead of ~0.3 µs (five-bar, 22 599 points: 1.8 ms instead of 6.1 ms
#: per Newton iteration), but a fresh process loads the compiled kernels from the cache
#: in ~0.8 s (importing numba included), which a run repays only on large grids.
COMPILED_FROM = 500_000
#: Solve each time step on its own, as before the batched scheme (#15): the reference
#: path the tests compare the batched one against.
_PER_STEP = False


def galerkin_coefficients(method, problem, quantities, setup, q_nodes, tol, max_iter,
                          kernels=None, scheme=None):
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
    kernels : mbuq.model.kernels.KernelSet or mbuq.compiled.pointwise.CompiledKernels, optional
        The kernels Φ, Φ_u, Φ_v, γ and the outputs are evaluated with (default: the
        problem's numpy kernels).
    scheme : mbuq.compiled.galerkin.CompiledGalerkin, optional
        Both schemes compiled, used where :func:`compiled_scheme_applies`; when some time
        step cannot be finished there, the whole motion is solved again by the numpy scheme
        (which raises its own error).
    """
    kernels = problem.kernels if kernels is None else kernels
    if _PER_STEP:
        return _per_step_coefficients(method, problem, quantities, setup, q_nodes, tol,
                                      max_iter, kernels)
    return _batched_coefficients(method, problem, quantities, setup, q_nodes, tol, max_iter,
                                 kernels, scheme)


def compiled_scheme_applies(method: str, setup, n_c: int, k: int) -> bool:
    """Whether the compiled scheme (:mod:`mbuq.compiled.galerkin`) solves these systems:
    square constraints, and for ``galerkin`` one block Jacobian's work within its limit
    (projected Newton solves k × k systems at the nodes, which never outgrow it)."""
    if n_c != k:
        return False
    return method != "galerkin" or \
        (setup.basis.n_terms * k) ** 2 * setup.n_nodes <= COMPILED_SCHEME_WORK


def _per_step_coefficients(method, problem, quantities, setup, q_nodes, tol, max_iter,
                           kern):
    """The reference path (the scheme before #15): each time step on its own, one Newton
    iteration of one time step per call of the kernels. Arguments and result as
    :func:`galerkin_coefficients`."""
    step = _galerkin_step if method == "galerkin" else _projected_step
    sm = problem.symbolic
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
    out[..., _index(tuple(u_idx))] = dependent
    out[..., _index(tuple(v_idx))] = driven
    return out


@functools.lru_cache(maxsize=256)
def _index(positions: tuple):
    """``positions`` as a slice when they are consecutive (the usual case: driven
    coordinates declared first), which numpy assigns several times faster than a list."""
    if positions and positions == tuple(range(positions[0], positions[-1] + 1)):
        return slice(positions[0], positions[-1] + 1)
    return list(positions)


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


# -- all time steps at once ----------------------------------------------------------------
# Arrays are time first here: coefficients ``(n_t, n_terms, k)``, node values
# ``(n_t, n_nodes, ...)``; the kernels broadcast the node parameters ``(n_nodes, m)`` over
# the time axis, so every Newton iteration evaluates Φ and Φ_u of every time step still
# iterating in one call each. A time step stops updating once it has converged, so each
# takes exactly the Newton sequence it takes on its own (:func:`_per_step_coefficients`).


def _batched_coefficients(method, problem, quantities, setup, q_nodes, tol, max_iter, kern,
                          scheme=None):
    """:func:`galerkin_coefficients` with every time step solved together."""
    sm = problem.symbolic
    u_idx, v_idx = sm.u_index, sm.v_index
    parameters = problem.parameter_values(setup.points.T)                # (n_nodes, m)
    times = problem.time if problem.time is not None else np.array([0.0])
    n_t, n, n_nodes = times.size, len(sm.q), setup.n_nodes
    P = setup.projector
    drive = kern.drive.numpy(parameters, times[:, None])                 # (n_t, nodes, 3, r)
    v, vd, vdd = drive[..., 0, :], drive[..., 1, :], drive[..., 2, :]
    U0 = P @ np.moveaxis(q_nodes[..., u_idx], 1, 0)                      # (n_t, n_terms, k)
    solved = None
    if scheme is not None and compiled_scheme_applies(method, setup, kern.phi.shape[0],
                                                      len(u_idx)):
        solved = scheme.solve(setup, parameters, U0, (v, vd, vdd), tol, max_iter, method)
    if solved is None:
        step = _batched_galerkin if method == "galerkin" else _batched_projected
        solved = step(setup, parameters, kern, U0, (v, vd, vdd), (u_idx, v_idx, n), tol,
                      max_iter, times)
    U, Ud, Udd, its = solved
    q, qd, qdd = (_assemble(setup.design @ c, x, u_idx, v_idx, n)
                  for c, x in ((U, v), (Ud, vd), (Udd, vdd)))            # (n_t, nodes, n)

    def coefficients(values):  # (n_t, n_nodes, p) -> (n_terms, n_t, p)
        return np.swapaxes(P @ values, 0, 1)

    Qc, QDc, QDDc = (np.swapaxes(_assemble(c, P @ x, u_idx, v_idx, n), 0, 1)
                     for c, x in ((U, v), (Ud, vd), (Udd, vdd)))
    n_o = len(problem.outputs)
    if n_o:
        flat = np.broadcast_to(parameters, (n_t,) + parameters.shape).reshape(n_t * n_nodes, -1)
        z, zd, zdd = output_levels(kern, *(a.reshape(n_t * n_nodes, n) for a in (q, qd, qdd)),
                                   flat)
        Zc, ZDc, ZDDc = (coefficients(a.reshape(n_t, n_nodes, n_o)) for a in (z, zd, zdd))
    else:
        Zc = ZDc = ZDDc = np.zeros((setup.basis.n_terms, n_t, 0))
    if quantities.forces:
        force, reaction = constrained_inverse_dynamics(
            problem, *(np.moveaxis(a, -1, 0) for a in (q, qd, qdd)), parameters.T)
        Fc, Rc = (coefficients(np.moveaxis(a, 0, -1)) for a in (force, reaction))
    else:
        Fc = np.zeros((setup.basis.n_terms, n_t, 0))
        Rc = np.zeros((setup.basis.n_terms, n_t, len(quantities.reactions)))
    levels = quantities.complete(quantities.from_arrays(Qc, QDc, QDDc, Zc, ZDc, ZDDc),
                                 Fc, Rc, axis=-1)
    iterations = [int(i) for i in its]
    return levels, {"newton_iterations": iterations if problem.time is not None
                    else iterations[0]}


def _converged_each(dU, U, tol):
    """:func:`_converged` of every time step of ``(n_t, n_terms, k)`` updates."""
    if dU.shape[1] * dU.shape[2] == 0:
        return np.ones(dU.shape[0], dtype=bool)
    update = np.max(np.abs(dU), axis=(1, 2))
    return update <= tol * np.maximum(1.0, np.max(np.abs(U), axis=(1, 2)))


class _BlockSystems:
    """The Galerkin block systems of several time steps at their iterates,
    ``jac_u`` ``(n_t, n_nodes, n_c, k)``; :class:`_GalerkinOperator` of each, batched.

    Dense square systems are formed together, ``P @ (Φ_u ⊙ Λ)`` as one matrix product
    over (time steps × nodes) instead of an einsum per step, and solved by one stacked
    LAPACK call; redundant constraints (least squares) and systems above
    :data:`DENSE_BUDGET` (matrix-free GMRES) are solved per time step as before.
    """

    def __init__(self, setup, jac_u, times, pairs=None):
        self.setup, self.jac_u, self.times = setup, jac_u, times
        self.batched = _batched_dense(setup, jac_u.shape[-2], jac_u.shape[-1])
        self.matrices = _block_matrices(setup, jac_u, pairs) if self.batched else None
        self.operators = None

    def solve(self, rhs: np.ndarray, what: str, rtol: float) -> np.ndarray:
        """Solutions ``(n_t, n_terms, k)`` of right-hand sides ``(n_t, n_terms, n_c)``."""
        if not self.batched:
            if self.operators is None:
                self.operators = [_GalerkinOperator(self.setup, j) for j in self.jac_u]
            return np.stack([op.solve(b, float(t), what, rtol)
                             for op, b, t in zip(self.operators, rhs, self.times)])
        try:
            x = np.linalg.solve(self.matrices, rhs.reshape(rhs.shape[0], -1, 1))
        except np.linalg.LinAlgError:
            # LAPACK refuses the whole stack: name the first time step it refuses alone.
            for matrix, t in zip(self.matrices, self.times):
                try:
                    np.linalg.solve(matrix, np.zeros(matrix.shape[0]))
                except np.linalg.LinAlgError:
                    raise _singular(what, float(t)) from None
            raise
        return x.reshape(rhs.shape[0], rhs.shape[1], self.jac_u.shape[-1])


class _PairWeights:
    """The weight of node q in block ``(l, m)``, ``P[l, q] Λ_m(ζ_q) = H[l, m, q] / c_l²``
    with ``H[l, m, q] = w_q Λ_l(ζ_q) Λ_m(ζ_q)`` symmetric in ``(l, m)``: ``weights`` holds
    H for ``l ≤ m`` only, ``(n_terms (n_terms + 1) / 2, n_nodes)``, ``index[l, m]`` its row
    of either order, ``norms`` the ``c_l²``. Fixed for the whole solve, so each Newton
    iteration forms every block of every time step as one matrix product ``H @ Φ_u``, half
    the work of all ``(l, m)``."""

    def __init__(self, setup):
        n_terms, design = setup.basis.n_terms, setup.design
        upper_l, upper_m = np.triu_indices(n_terms)
        weighted = design * setup.grid.weights[:, None]                    # w_q Λ_l(ζ_q)
        # Row block by row block (l fixed, m >= l), so nothing beside the weights is big.
        self.weights = np.empty((upper_l.size, setup.n_nodes))
        row = 0
        for l in range(n_terms):
            self.weights[row:row + n_terms - l] = (design[:, l:] * weighted[:, l:l + 1]).T
            row += n_terms - l
        self.index = np.empty((n_terms, n_terms), dtype=np.intp)
        self.index[upper_l, upper_m] = self.index[upper_m, upper_l] = np.arange(upper_l.size)
        self.norms = setup.basis.norms

    @staticmethod
    def fit(setup) -> bool:
        """Whether the weights stay within :data:`DENSE_CHUNK` doubles."""
        n_terms = setup.basis.n_terms
        return n_terms * (n_terms + 1) // 2 * setup.n_nodes <= DENSE_CHUNK


def _pair_weights(setup):
    """:class:`_PairWeights` of ``setup``; None when they would exceed :data:`DENSE_CHUNK`
    doubles (then :func:`_block_matrices` weights Φ_u by Λ instead)."""
    return _PairWeights(setup) if _PairWeights.fit(setup) else None


def _batched_dense(setup, n_c, k):
    """Whether the block systems are square and small enough to form densely."""
    return n_c == k and (setup.basis.n_terms * k) ** 2 * setup.n_nodes <= DENSE_BUDGET


def _block_matrices(setup, jac_u, pairs=None):
    """Dense block Jacobians ``(n_t, n_terms·n_c, n_terms·k)``,
    ``J[(l, c), (m, i)] = Σ_q P[l, q] Φ_u[q, c, i] Λ_m(ζ_q)``, from ``pairs``
    (:func:`_pair_weights`) when given; time steps in chunks of at most
    :data:`DENSE_CHUNK` doubles of intermediate."""
    n_t, n_nodes, n_c, k = jac_u.shape
    n_terms = setup.basis.n_terms
    out = np.empty((n_t, n_terms, n_c, n_terms, k))
    per_step = n_terms * n_terms * n_c * k if pairs is not None else n_nodes * n_c * k * n_terms
    chunk = max(1, DENSE_CHUNK // max(1, per_step))
    for start in range(0, n_t, chunk):
        jac = jac_u[start:start + chunk]
        size = jac.shape[0]
        if pairs is not None:
            nodes_first = np.moveaxis(jac, 1, 0).reshape(n_nodes, -1)      # (q, t·c·k)
            blocks = (pairs.weights @ nodes_first)[pairs.index]         # (l, m, t·c·k)
            blocks /= pairs.norms[:, None, None]
            out[start:start + chunk] = blocks.reshape(
                n_terms, n_terms, size, n_c, k).transpose(2, 0, 3, 1, 4)
        else:
            weighted = (jac[..., None] * setup.design[:, None, None, :]).reshape(
                size, n_nodes, -1)
            blocks = (setup.projector @ weighted).reshape(size, n_terms, n_c, k, n_terms)
            out[start:start + chunk] = blocks.transpose(0, 1, 2, 4, 3)
    return out.reshape(n_t, n_terms * n_c, n_terms * k)


def _batched_newton(method, setup, S, kern, U, v, index, tol, max_iter, times, update):
    """Newton on every time step at once: ``update(q, active, U_active)`` returns the new
    iterates and the updates the convergence test reads, of the time steps ``active``
    (still iterating), from their node coordinates ``q``; a converged time step is no
    longer updated. Returns the converged coefficients and each step's iteration count."""
    u_idx, v_idx, n = index
    D = setup.design
    U = U.copy()
    its = np.zeros(times.size, dtype=int)
    active = np.arange(times.size)
    for it in range(1, max_iter + 1):
        q = _assemble(D @ U[active], v[active], u_idx, v_idx, n)
        U_new, dU = update(q, active, U[active])
        U[active] = U_new
        finite = np.all(np.isfinite(U_new.reshape(U_new.shape[0], -1)), axis=-1)
        if not np.all(finite):
            bad = np.flatnonzero(~finite)[0]
            raise _not_converged(method, float(times[active[bad]]), it, dU[bad])
        done = _converged_each(dU, U_new, tol)
        its[active[done]] = it
        if np.all(done):
            return U, its
        active, dU = active[~done], dU[~done]
    raise _not_converged(method, float(times[active[0]]), max_iter, dU[0])


def _batched_galerkin(setup, S, kern, U, drive, index, tol, max_iter, times):
    """:func:`_galerkin_step` of every time step at once."""
    P = setup.projector
    v, vd, vdd = drive
    dense = _batched_dense(setup, kern.phi.shape[0], U.shape[-1])
    pairs = _pair_weights(setup) if dense else None

    def update(q, active, U_active):
        phi, jac_u = kern.together(NEWTON_KERNELS, q, S)
        residual = P @ phi
        systems = _BlockSystems(setup, jac_u, times[active], pairs)
        dU = systems.solve(-residual, "position", NEWTON_RTOL)
        return U_active + dU, dU

    U, its = _batched_newton("galerkin", setup, S, kern, U, v, index, tol, max_iter, times,
                             update)
    u_idx, v_idx, n = index
    q = _assemble(setup.design @ U, v, u_idx, v_idx, n)
    systems = _BlockSystems(setup, kern.phi_u.numpy(q, S), times, pairs)
    Ud, Udd = _batched_rates(setup, S, kern, q, vd, vdd, index,
                             lambda rhs, what: systems.solve(P @ rhs, what, LINEAR_RTOL))
    return U, Ud, Udd, its


def _batched_rates(setup, S, kern, q, vd, vdd, index, solve):
    """:func:`_rates` of every time step: ``q`` ``(n_t, n_nodes, n)``."""
    u_idx, v_idx, n = index
    jac_v = kern.phi_v.numpy(q, S)
    Ud = solve(-np.einsum("tqcr,tqr->tqc", jac_v, vd), "velocity")
    qd = _assemble(setup.design @ Ud, vd, u_idx, v_idx, n)
    Udd = solve(-(kern.gamma.numpy(q, qd, S) + np.einsum("tqcr,tqr->tqc", jac_v, vdd)),
                "acceleration")
    return Ud, Udd


def _batched_pointwise(jac_u, rhs, times, what):
    """:func:`_pointwise_solve` of every time step: ``(n_t, n_nodes, n_c, k)`` matrices."""
    n_t, n_nodes = jac_u.shape[:2]
    x, singular = solve_stacked(jac_u.reshape((n_t * n_nodes,) + jac_u.shape[2:]),
                                rhs.reshape(n_t * n_nodes, -1))
    if np.any(singular):
        singular = singular.reshape(n_t, n_nodes)
        first = np.flatnonzero(np.any(singular, axis=1))[0]
        raise SingularConfigurationError(
            f"Phi_u is singular at {int(singular[first].sum())} quadrature node(s) during "
            f"the projected-Newton {what} solve at t={float(times[first]):.6g} s"
        )
    return x.reshape(n_t, n_nodes, -1)


def _batched_projected(setup, S, kern, U, drive, index, tol, max_iter, times):
    """:func:`_projected_step` of every time step at once."""
    P = setup.projector
    v, vd, vdd = drive
    u_idx = index[0]

    def update(q, active, U_active):
        phi, jac_u = kern.together(NEWTON_KERNELS, q, S)
        step = _batched_pointwise(jac_u, -phi, times[active], "position")
        U_new = P @ (q[..., u_idx] + step)
        return U_new, U_new - U_active

    U, its = _batched_newton("projected-newton", setup, S, kern, U, v, index, tol, max_iter,
                             times, update)
    q = _assemble(setup.design @ U, v, *index)
    jac_u = kern.phi_u.numpy(q, S)
    Ud, Udd = _batched_rates(setup, S, kern, q, vd, vdd, index,
                             lambda rhs, what: P @ _batched_pointwise(jac_u, rhs, times, what))
    return U, Ud, Udd, its
