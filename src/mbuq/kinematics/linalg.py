"""Batched small linear solves with per-sample singularity flags.

``np.linalg.solve`` on a stack raises for the whole batch if one matrix is
exactly singular, and says nothing about nearly singular ones. Here every
sample gets a flag instead, from a scale-free measure of conditioning, the
Hadamard ratio |det A| / Π_i ||A_i|| (rows A_i), which lies in [0, 1]: 1 for
orthogonal rows, 0 for dependent ones (for 2×2 it is |sin| of the angle
between the rows). Sizes 1 and 2 — most planar loops — use explicit formulas,
much faster than a LAPACK call per matrix.
"""

from __future__ import annotations

import numpy as np

__all__ = ["solve_stacked", "hadamard_ratio", "SINGULAR_TOL"]

#: Default threshold on the Hadamard ratio below which a matrix counts as singular.
SINGULAR_TOL = 1e-10


def hadamard_ratio(a: np.ndarray) -> np.ndarray:
    """|det a| / Π_i ||a_i|| for a stack of square matrices, shape (batch, k, k) -> (batch,).

    1 for orthogonal rows, 0 for linearly dependent ones; NaN for a zero row.
    """
    a = np.asarray(a, dtype=float)
    rownorm = np.prod(np.sqrt(np.einsum("...ij,...ij->...i", a, a)), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(np.linalg.det(a)) / rownorm


def solve_stacked(a: np.ndarray, b: np.ndarray, singular_tol: float = SINGULAR_TOL):
    """Solve ``a[i] x[i] = b[i]`` for a stack of square systems.

    Parameters
    ----------
    a : ndarray, shape (batch, k, k)
    b : ndarray, shape (batch, k) or (batch, k, p)
    singular_tol : float
        Matrices whose Hadamard ratio is below this are flagged singular.

    Returns
    -------
    x : ndarray, shape of ``b``
        Solutions; NaN for singular samples.
    singular : ndarray of bool, shape (batch,)
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    k = a.shape[-1]
    vec = b.ndim == a.ndim - 1
    bb = b[..., None] if vec else b
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if k == 1:
            det = a[..., 0, 0]
            rownorm = np.abs(det)
            x = bb / det[..., None, None]
        elif k == 2:
            a00, a01, a10, a11 = a[..., 0, 0], a[..., 0, 1], a[..., 1, 0], a[..., 1, 1]
            det = a00 * a11 - a01 * a10
            rownorm = np.hypot(a00, a01) * np.hypot(a10, a11)
            inv = (1.0 / det)[..., None]
            x0 = (a11[..., None] * bb[..., 0, :] - a01[..., None] * bb[..., 1, :]) * inv
            x1 = (a00[..., None] * bb[..., 1, :] - a10[..., None] * bb[..., 0, :]) * inv
            x = np.stack([x0, x1], axis=-2)
        else:
            rownorm = np.prod(np.sqrt(np.einsum("...ij,...ij->...i", a, a)), axis=-1)
            sign, logdet = np.linalg.slogdet(a)
            det = sign * np.exp(logdet)
            x = np.full(bb.shape, np.nan)
            good = (sign != 0) & np.isfinite(logdet)
            if np.any(good):
                x[good] = np.linalg.solve(a[good], bb[good])
        ratio = np.abs(det) / rownorm
    singular = ~(ratio >= singular_tol)  # NaN ratios (zero rows, NaN entries) count as singular
    if np.any(singular):
        x[singular] = np.nan
    return (x[..., 0] if vec else x), singular
