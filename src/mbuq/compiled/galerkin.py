"""The stochastic Galerkin Newton iteration of a kinematic chain, compiled (#15).

:mod:`mbuq.models.kinematic_galerkin` solves the Galerkin block systems of all time steps
with numpy: a handful of array operations and BLAS/LAPACK calls per Newton iteration.
For a small system (a few terms, a few dependent coordinates, tens of nodes: the thesis's
four-bar has 20 unknowns and 49 nodes) those calls cost far more than their arithmetic.
The generated function here runs the whole scheme of every time step in one compiled
loop: the dependent coordinates at the nodes from the coefficients, Φ and Φ_u there (the
pointwise code of :mod:`mbuq.compiled.pointwise`, one pass), the projected residual
``R[l, c] = Σ_q P[l, q] Φ_c(q)`` and block Jacobian ``J[(l, c), (m, i)] = Σ_q P[l, q]
Φ_u[q, c, i] Λ_m(ζ_q)``, its LU with partial pivoting (:mod:`mbuq.compiled.runtime`),
the update and the convergence test ``max|ΔU| ≤ tol · max(1, max|U|)`` of the numpy
scheme; then, at the converged coefficients, the velocity and acceleration systems with
the same factors. Each time step starts from its own iterate and takes the same Newton
sequence as the numpy scheme; the numbers agree to rounding.

Used where the block systems are square and small (``(n_terms · k)² · n_nodes`` up to
:data:`COMPILED_SCHEME_WORK`; above it BLAS forms the blocks faster). When a time step
cannot be finished here (an exactly zero pivot, no convergence, a non-finite value), the
whole motion is handed back: the caller runs the numpy scheme, which raises its own
error.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..kinematics.linalg import SINGULAR_TOL
from .codegen import source_salt
from .loader import GeneratedSource, compiled_once, load, numba_array
from .pointwise import pointwise_function

__all__ = ["CompiledGalerkin", "compiled_galerkin", "COMPILED_SCHEME_WORK"]

#: Largest ``(n_terms · k)² · n_nodes`` (multiply-adds of one block Jacobian) the compiled
#: loop forms: above it the numpy scheme's one BLAS product over all time steps is faster.
COMPILED_SCHEME_WORK = 400_000

_SCHEMES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: The driver: every time step's Newton iteration and rates. Arrays: U (n_t, T, k) the
#: starting coefficients (overwritten), D (Q, T) the design, P (T, Q) the projector,
#: S (Q, m) the node parameters, V, VD, VDD (n_t, Q, r) the drive at the nodes.
_DRIVER = '''
@numba.njit(cache=True, nogil=True, error_model="numpy")
def _nodes(U, D, V, t, u_idx, v_idx, q):
    for a in range(D.shape[0]):
        for i in range(U.shape[2]):
            total = 0.0
            for m in range(D.shape[1]):
                total += D[a, m] * U[t, m, i]
            q[a, u_idx[i]] = total
        for i in range(V.shape[2]):
            q[a, v_idx[i]] = V[t, a, i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pairs(P, D):
    """G[l, m, a] = P[l, a] D[a, m]: node a's weight in block (l, m), fixed for the solve."""
    T, Q = P.shape
    G = np.empty((T, T, Q))
    for l in range(T):
        for m in range(T):
            for a in range(Q):
                G[l, m, a] = P[l, a] * D[a, m]
    return G


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _jacobian(G, newton, k, jt, A):
    T, Q = G.shape[1], G.shape[2]
    for ci in range(k * k):  # Φ_u node-last, so the sums below run over contiguous memory
        for a in range(Q):
            jt[ci, a] = newton[a, k + ci]
    for l in range(T):
        for m in range(T):
            g = G[l, m]
            for c in range(k):
                for i in range(k):
                    j = jt[c * k + i]
                    total = 0.0
                    for a in range(Q):
                        total += g[a] * j[a]
                    A[l * k + c, m * k + i] = total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _project(P, values, k, b):
    T, Q = P.shape
    for l in range(T):
        for c in range(k):
            total = 0.0
            for a in range(Q):
                total += P[l, a] * values[a, c]
            b[l * k + c] = total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rate_rhs(jac_v, W, t, base, rhs):
    """``rhs = -(base + Φ_v w)`` at every node, ``w = W[t]`` (the drive's rate)."""
    Q, k = rhs.shape
    r = W.shape[2]
    for a in range(Q):
        for c in range(k):
            total = base[a, c]
            for i in range(r):
                total += jac_v[a, c * r + i] * W[t, a, i]
            rhs[a, c] = -total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rate(P, A, piv, jac_v, W, t, base, rhs, b, out):
    """``out[t]``: the Galerkin system with the factored ``A`` for the right-hand side
    ``-(base + Φ_v w)`` at the nodes (velocities: base 0, w = v̇; accelerations: γ, v̈)."""
    k = rhs.shape[1]
    _rate_rhs(jac_v, W, t, base, rhs)
    _project(P, rhs, k, b)
    lu_solve(A, piv, b)
    for m in range(P.shape[0]):
        for i in range(k):
            out[t, m, i] = b[m * k + i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def solve_motion(U, D, P, S, V, VD, VDD, u_idx, v_idx, tol, max_iter, Ud, Udd, its):
    """Returns 0, or 1 + the first time step it could not finish."""
    n_t, T, k = U.shape
    Q, r = D.shape[0], V.shape[2]
    n = k + r
    size = T * k
    q = np.empty((Q, n))
    qd = np.empty((Q, n))
    newton = np.empty((Q, k + k * k))
    jac_v = np.empty((Q, k * r))
    gam = np.empty((Q, k))
    rhs = np.empty((Q, k))
    zero = np.zeros((Q, k))
    A = np.empty((size, size))
    b = np.empty(size)
    piv = np.zeros(size, dtype=np.int64)
    G = _pairs(P, D)
    jt = np.empty((k * k, Q))
    for t in range(n_t):
        converged = False
        for it in range(1, max_iter + 1):
            _nodes(U, D, V, t, u_idx, v_idx, q)
            newton_kernel(q, S, newton)
            _project(P, newton, k, b)
            _jacobian(G, newton, k, jt, A)
            lu_factor(A, piv)
            for j in range(size):
                if A[j, j] == 0.0:
                    return 1 + t
                b[j] = -b[j]
            lu_solve(A, piv, b)
            step, largest = 0.0, 0.0
            for m in range(T):
                for i in range(k):
                    U[t, m, i] += b[m * k + i]
                    if not (abs(U[t, m, i]) < np.inf):
                        return 1 + t
                    step = max(step, abs(b[m * k + i]))
                    largest = max(largest, abs(U[t, m, i]))
            if step <= tol * max(1.0, largest):
                converged = True
                its[t] = it
                break
        if not converged:
            return 1 + t
        _nodes(U, D, V, t, u_idx, v_idx, q)
        newton_kernel(q, S, newton)
        _jacobian(G, newton, k, jt, A)
        lu_factor(A, piv)
        for j in range(size):
            if A[j, j] == 0.0:
                return 1 + t
        jac_v_kernel(q, S, jac_v)
        _rate(P, A, piv, jac_v, VD, t, zero, rhs, b, Ud)
        _nodes(Ud, D, VD, t, u_idx, v_idx, qd)
        gamma_kernel(q, qd, S, gam)
        _rate(P, A, piv, jac_v, VDD, t, gam, rhs, b, Udd)
    return 0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _solve_nodes(newton, rhs, singular_tol, M, piv, x):
    """``x[a]``: Φ_u x = rhs at every node a (Φ_u from ``newton``); False where Φ_u is
    singular (the Hadamard ratio test of the numpy path's stacked solve)."""
    Q, k = rhs.shape
    for a in range(Q):
        for c in range(k):
            for i in range(k):
                M[c, i] = newton[a, k + c * k + i]
        ratio = lu_factor(M, piv)
        if not (abs(ratio) >= singular_tol):
            return False
        for c in range(k):
            x[a, c] = rhs[a, c]
        lu_solve(M, piv, x[a])
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _projected_rate(P, newton, jac_v, W, t, base, singular_tol, M, piv, rhs, x, out):
    """``out[t] = P @ x``, x the pointwise solutions of Φ_u x = -(base + Φ_v w)."""
    Q, k = rhs.shape
    _rate_rhs(jac_v, W, t, base, rhs)
    if not _solve_nodes(newton, rhs, singular_tol, M, piv, x):
        return False
    for m in range(P.shape[0]):
        for i in range(k):
            total = 0.0
            for a in range(Q):
                total += P[m, a] * x[a, i]
            out[t, m, i] = total
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def solve_projected(U, D, P, S, V, VD, VDD, u_idx, v_idx, tol, max_iter, singular_tol, Ud,
                    Udd, its):
    """The projected-Newton scheme of every time step: a Newton step at every node, its
    result projected; then the pointwise rates, projected. Returns as solve_motion."""
    n_t, T, k = U.shape
    Q, r = D.shape[0], V.shape[2]
    q = np.empty((Q, k + r))
    qd = np.empty((Q, k + r))
    newton = np.empty((Q, k + k * k))
    jac_v = np.empty((Q, k * r))
    gam = np.empty((Q, k))
    rhs = np.empty((Q, k))
    x = np.empty((Q, k))
    zero = np.zeros((Q, k))
    M = np.empty((k, k))
    piv = np.zeros(k, dtype=np.int64)
    for t in range(n_t):
        converged = False
        for it in range(1, max_iter + 1):
            _nodes(U, D, V, t, u_idx, v_idx, q)
            newton_kernel(q, S, newton)
            for a in range(Q):
                for c in range(k):
                    rhs[a, c] = -newton[a, c]
            if not _solve_nodes(newton, rhs, singular_tol, M, piv, x):
                return 1 + t
            step, largest = 0.0, 0.0
            for m in range(T):
                for i in range(k):
                    total = 0.0
                    for a in range(Q):
                        total += P[m, a] * (q[a, u_idx[i]] + x[a, i])
                    if not (abs(total) < np.inf):
                        return 1 + t
                    step = max(step, abs(total - U[t, m, i]))
                    largest = max(largest, abs(total))
                    U[t, m, i] = total
            if step <= tol * max(1.0, largest):
                converged = True
                its[t] = it
                break
        if not converged:
            return 1 + t
        _nodes(U, D, V, t, u_idx, v_idx, q)
        newton_kernel(q, S, newton)
        jac_v_kernel(q, S, jac_v)
        if not _projected_rate(P, newton, jac_v, VD, t, zero, singular_tol, M, piv, rhs, x,
                               Ud):
            return 1 + t
        _nodes(Ud, D, VD, t, u_idx, v_idx, qd)
        gamma_kernel(q, qd, S, gam)
        if not _projected_rate(P, newton, jac_v, VDD, t, gam, singular_tol, M, piv, rhs, x,
                               Udd):
            return 1 + t
    return 0
'''


class CompiledGalerkin:
    """The compiled Galerkin scheme of one problem (see the module docstring)."""

    def __init__(self, problem):
        kernels, sm = problem.kernels, problem.symbolic
        lines = ["import math", "import numba", "import numpy as np",
                 "from mbuq.compiled.runtime import lu_factor, lu_solve", "", ""]
        lines += pointwise_function([kernels.phi, kernels.phi_u], "newton_kernel")
        lines += pointwise_function([kernels.phi_v], "jac_v_kernel")
        lines += pointwise_function([kernels.gamma], "gamma_kernel")
        self.code = GeneratedSource("\n".join(lines) + _DRIVER, source_salt())
        module = load(self.code, prefix="mbuq_gk")
        self._schemes = {"galerkin": module.solve_motion,
                         "projected-newton": module.solve_projected}
        self.u_idx = np.asarray(sm.u_index, dtype=np.int64)
        self.v_idx = np.asarray(sm.v_index, dtype=np.int64)
        self.n_parameters = len(sm.s)

    def compile(self) -> None:
        """Compile now (or load numba's cache): one call of each scheme on an empty motion,
        with the argument types of :meth:`solve`."""
        k, r, m = self.u_idx.size, self.v_idx.size, self.n_parameters
        empty, drive = np.zeros((0, 1, k)), np.zeros((0, 1, r))
        for method in self._schemes:
            self._run(method, empty, np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, m)),
                      (drive, drive.copy(), drive.copy()), 1e-9, 1, empty.copy(),
                      empty.copy(), np.zeros(0, dtype=np.int64))

    def _run(self, method, U, design, projector, parameters, drive, tol, max_iter, Ud, Udd,
             its) -> int:
        common = (U, design, projector, parameters, *drive, self.u_idx, self.v_idx, float(tol),
                  int(max_iter))
        if method == "galerkin":
            return self._schemes[method](*common, Ud, Udd, its)
        return self._schemes[method](*common, SINGULAR_TOL, Ud, Udd, its)

    def solve(self, setup, parameters, U0, drive, tol, max_iter, method="galerkin"):
        """Coefficients ``U, U̇, Ü`` ``(n_t, n_terms, k)`` and iteration counts of every time
        step from ``U0`` by ``method`` (``"galerkin"`` or ``"projected-newton"``); None when
        some time step could not be finished here."""
        U = np.array(U0, dtype=float, order="C")
        Ud, Udd = np.empty_like(U), np.empty_like(U)
        its = np.zeros(U.shape[0], dtype=np.int64)
        design, projector, parameters, v, vd, vdd = (
            numba_array(a) for a in (setup.design, setup.projector, parameters, *drive))
        failed = self._run(method, U, design, projector, parameters, (v, vd, vdd), tol,
                           max_iter, Ud, Udd, its)
        return None if failed else (U, Ud, Udd, its)


def compiled_galerkin(problem, label: str) -> CompiledGalerkin:
    """The :class:`CompiledGalerkin` of ``problem``, generated and compiled (or loaded from
    the cache) once per problem, and run once on a trivial case so that timed runs exclude
    compiling; says so on stderr when compiling takes over a second.

    Raises
    ------
    MissingDependencyError
        numba is not installed.
    BackendError
        The scheme cannot be generated or compiled.
    """
    def build():
        found = CompiledGalerkin(problem)
        found.compile()
        return found

    return compiled_once(_SCHEMES, problem, label, build)
