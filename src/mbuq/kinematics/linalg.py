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

__all__ = ["solve_stacked", "solve_least_squares", "hadamard_ratio", "scaled_conditioning",
           "SINGULAR_TOL"]

#: Default threshold on the Hadamard ratio below which a matrix counts as singular.
SINGULAR_TOL = 1e-10


def hadamard_ratio(a: np.ndarray) -> np.ndarray:
    """|det a| / Π_i ||a_i|| for a stack of square matrices, shape (batch, k, k) -> (batch,).

    1 for orthogonal rows, 0 for linearly dependent ones; NaN for a zero row. For a tall
    stack (more rows than columns) the rank-revealing ratio σ_k / σ_1 instead.
    """
    a = np.asarray(a, dtype=float)
    if a.shape[-2] != a.shape[-1]:
        s = np.linalg.svd(a, compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            return s[..., -1] / s[..., 0]
    rownorm = np.prod(np.sqrt(np.einsum("...ij,...ij->...i", a, a)), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(np.linalg.det(a)) / rownorm


def scaled_conditioning(jac_u: np.ndarray, jac_v: np.ndarray) -> np.ndarray:
    """The conditioning of Φ_u scaled to the problem, ``(B, k, k)``, ``(B, k, r)`` -> ``(B,)``.

    ``σ_min(Φ_u) / σ_max(Φ_q)`` with ``Φ_q = (Φ_u, Φ_v)``: the smallest singular value
    of Φ_u against the largest of the whole constraint gradient. It lies in [0, 1], does
    not change when the constraints are multiplied by a common factor (other units), and
    is small when the dependent coordinates are poorly determined relative to how
    strongly the constraints depend on all coordinates. Unlike a Hadamard ratio it sees
    a constraint whose whole gradient vanishes (a flattened four-bar) and it means
    something for a single constraint (1×1 Φ_u). NaN where an entry is not finite.
    """
    jac_u = np.asarray(jac_u, dtype=float)
    full = np.concatenate([jac_u, np.asarray(jac_v, dtype=float)], axis=-1)
    out = np.full(jac_u.shape[:-2], np.nan)
    if jac_u.shape[-1] == 0:
        return np.ones(jac_u.shape[:-2])
    finite = np.all(np.isfinite(full.reshape(full.shape[:-2] + (-1,))), axis=-1)
    if np.any(finite):
        smallest = np.linalg.svd(jac_u[finite], compute_uv=False)[..., -1]
        largest = np.linalg.svd(full[finite], compute_uv=False)[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            out[finite] = np.where(largest > 0, smallest / largest, 0.0)
    return out


def solve_least_squares(a: np.ndarray, b: np.ndarray, singular_tol: float = SINGULAR_TOL):
    """Least-squares solutions of ``a[i] x[i] ≈ b[i]`` for a stack of tall systems
    ``(batch, m, k)``, m > k (redundant constraints), by the singular value decomposition:
    rank revealing, a sample is singular where ``σ_k / σ_1 < singular_tol``.

    Returns ``(x, singular)`` as :func:`solve_stacked`.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    vec = b.ndim == a.ndim - 1
    bb = b[..., None] if vec else b
    x = np.full(a.shape[:-2] + (a.shape[-1], bb.shape[-1]), np.nan)
    finite = np.all(np.isfinite(a.reshape(a.shape[:-2] + (-1,))), axis=-1)
    singular = ~finite
    if np.any(finite):
        u, s, vt = np.linalg.svd(a[finite], full_matrices=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            bad = ~(s[..., -1] >= singular_tol * s[..., 0])
            coefficients = np.einsum("...ji,...jp->...ip", u, bb[finite]) / s[..., None]
            x[finite] = np.einsum("...ji,...jp->...ip", vt, coefficients)
        singular[finite] = bad
    x[singular] = np.nan
    return (x[..., 0] if vec else x), singular


def solve_stacked(a: np.ndarray, b: np.ndarray, singular_tol: float = SINGULAR_TOL):
    """Solve ``a[i] x[i] = b[i]`` for a stack of square systems (tall ones, more
    equations than unknowns, by :func:`solve_least_squares`).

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
    if a.shape[-2] != a.shape[-1]:
        return solve_least_squares(a, b, singular_tol)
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
