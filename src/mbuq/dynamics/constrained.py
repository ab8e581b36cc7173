"""Inverse dynamics of a constrained chain along a known motion (docs/theory.md, "Driving
forces and reactions").

With q = (u, v) (dependent u, driven v), M q̈ + N = d/dt ∂L/∂q̇ - ∂L/∂q - Q (the
:class:`~mbuq.model.dynamics.DynamicsModel`'s N includes the non-conservative forces
Q) and the constraints Φ(q; s) = 0, the equations of motion are

    M q̈ + N = Φ_qᵀ λ + [0; f_v]:

the constraints act on the coordinates with the generalized forces Φ_qᵀ λ, the drives
with f_v on the driven coordinates. Along a motion that satisfies the constraints
(q, q̇, q̈ from the kinematics) both unknowns follow from linear algebra, sample by
sample:

    Φ_uᵀ λ = (M q̈ + N)_u,        f_v = (M q̈ + N)_v - Φ_vᵀ λ.

λ_k is in the units of force per unit of constraint k (a loop closure written in
metres: newtons). With redundant constraints (more than dependent coordinates, of rank
k) λ is the least-norm solution (the redundant reactions are statically indeterminate);
f_v is unique either way. f_v is also R̃ᵀ(M q̈ + N) with R̃ = [-Φ_u⁻¹Φ_v; I], the reduced
(coordinate-partitioned) form that the closed-chain control uses
(:mod:`mbuq.dynamics.reduced`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["constrained_inverse_dynamics", "effort"]


def effort(problem, q, qd, qdd, parameters) -> np.ndarray:
    """M(q; s) q̈ + N(q, q̇; s), component first.

    Parameters
    ----------
    problem : mbuq.model.Problem
        With dynamics (:attr:`~mbuq.model.Problem.has_dynamics`).
    q, qd, qdd : ndarray, shape (n, ...)
        All coordinates (declaration order), their velocities and accelerations.
    parameters : sequence of ndarray
        The m parameters, each broadcastable against ``q[0]``.

    Returns
    -------
    ndarray, shape (n, ...)
        N·m for angles, N for lengths (conjugate to each coordinate).
    """
    model = problem.dynamics_model
    q, qd, qdd = list(q), list(qd), list(qdd)
    mass = model.mass(q, list(parameters))
    bias = model.bias(q, qd, list(parameters))
    shape = np.broadcast_shapes(*(np.shape(a) for a in q + qd + qdd))
    out = np.empty((len(q),) + shape)
    for i, row in enumerate(mass):
        total = bias[i]
        for j, entry in enumerate(row):
            total = total + entry * qdd[j]
        out[i] = total
    return out


def constrained_inverse_dynamics(problem, q, qd, qdd, parameters) -> tuple:
    """Driving forces f_v and constraint reactions λ along a motion; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
        With dynamics.
    q, qd, qdd : ndarray, shape (n, ...)
        A motion that satisfies the constraints (all coordinates, declaration order).
    parameters : sequence of ndarray
        The m parameters, each broadcastable against ``q[0]``.

    Returns
    -------
    (ndarray, ndarray)
        f_v, shape ``(r, ...)`` (driven coordinates in declaration order), and λ, shape
        ``(n_c, ...)`` (constraints in declaration order). NaN where the motion is NaN.
    """
    sm = problem.symbolic
    total = effort(problem, q, qd, qdd, parameters)
    u, v = sm.u_index, sm.v_index
    if not problem.constraints:
        return total[v], np.zeros((0,) + total.shape[1:])
    jacobian = problem.kernels.phi_q(list(q), list(parameters))       # n_c rows of n entries
    shape = total.shape[1:]
    jac = np.empty(shape + (len(jacobian), total.shape[0]))
    for c, row in enumerate(jacobian):
        for i, entry in enumerate(row):
            jac[..., c, i] = entry
    jac_u_t = np.swapaxes(jac[..., u], -1, -2)                             # (..., k, n_c)
    rhs = np.moveaxis(total[u], 0, -1)[..., None]                          # (..., k, 1)
    reaction = _solve(jac_u_t, rhs)[..., 0]                                # (..., n_c)
    force = np.moveaxis(total[v], 0, -1) - np.einsum("...ci,...c->...i", jac[..., v], reaction)
    return np.moveaxis(force, -1, 0), np.moveaxis(reaction, -1, 0)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b for stacks; least-norm for tall/wide or singular ``a`` (NaN stays NaN)."""
    if a.shape[-1] == a.shape[-2]:
        with np.errstate(all="ignore"):
            try:
                return np.linalg.solve(a, b)
            except np.linalg.LinAlgError:
                pass  # an exactly singular matrix somewhere: least-norm for the batch
    finite = np.all(np.isfinite(a), axis=(-1, -2)) & np.all(np.isfinite(b), axis=(-1, -2))
    out = np.full(a.shape[:-2] + (a.shape[-1], b.shape[-1]), np.nan)
    if np.any(finite):
        out[finite] = np.linalg.pinv(a[finite]) @ b[finite]
    return out
