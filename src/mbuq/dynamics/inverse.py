"""Inverse dynamics along a given motion, and the physical admissibility of parameters."""

from __future__ import annotations

import numpy as np

__all__ = ["inverse_dynamics", "mass_positive_definite"]


def inverse_dynamics(problem, parameters: np.ndarray, motion: dict) -> np.ndarray:
    """f = M(q; s) q̈ + N(q, q̇; s) along one motion for a batch of parameter sets.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    parameters : ndarray, shape (B, m)
        Parameter values (SI units, ``problem.parameter_names`` order).
    motion : dict
        ``q``, ``qd``, ``qdd`` of shape ``(n_t, n)`` (rad or m, per s, per s²).

    Returns
    -------
    ndarray, shape (B, n_t, n)
        Driving forces (N·m or N, conjugate to each coordinate).
    """
    model = problem.dynamics_model
    s = parameters[:, None, :]
    mass = model.mass.numpy(motion["q"], s)
    return (np.einsum("btij,tj->bti", mass, motion["qdd"])
            + model.bias.numpy(motion["q"], motion["qd"], s))


def mass_positive_definite(problem, parameters: np.ndarray) -> np.ndarray:
    """Whether M(q_d(t); s) is positive definite at every time of the desired motion.

    Parameter sets of an unbounded distribution (a normal mass) can lie where the
    parameter is unphysical; a closed loop there describes no mechanism.

    Parameters
    ----------
    parameters : ndarray, shape (B, m)

    Returns
    -------
    ndarray of bool, shape (n_t, B)
    """
    model = problem.dynamics_model
    times = problem.control.time
    # A robot's mass matrix is positive definite everywhere when its bodies' inertias are:
    # only the other parameter sets need M along the motion.
    certain = model.mass_certainly_positive_definite(parameters)
    out = np.ones((times.size, parameters.shape[0]), dtype=bool)
    if not np.all(certain):
        out[:, ~certain] = _evaluated(model, times, parameters[~certain])
    return out


def _evaluated(model, times, parameters: np.ndarray) -> np.ndarray:
    """M(q_d(t); s) positive definite, by evaluating it: ``(n_t, B)``."""
    q_d = model.desired(times)[:, 0]                                         # (T, n)
    mass = model.mass.numpy(q_d[None, :, :], parameters[:, None, :])        # (B, T, n, n)
    # M is symmetric by construction (the Hessian of the kinetic energy in q̇); both
    # factorizations below read its lower triangle only.
    if np.all(np.isfinite(mass)):
        try:
            # One batched Cholesky factorization (5x faster than eigenvalues) settles the
            # usual case, where every matrix is positive definite.
            np.linalg.cholesky(mass)
            return np.ones(mass.shape[1::-1], dtype=bool)
        except np.linalg.LinAlgError:
            pass
    eig = np.linalg.eigvalsh(np.where(np.isfinite(mass), mass, 0.0))
    return (eig.min(axis=-1) > 0.0).T
