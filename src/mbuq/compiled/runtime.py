"""numba helpers of the generated kernels: tracked-angle rotation, small LU solves, and
streaming moments accumulated inside the compiled loop.

Streaming moments
-----------------
A kernel never stores its samples. Each accepted sample's values (one per
quantity, level and time step, ``vals``) are added, as deviations from a
*shift* ``K``, to power sums ``S_p = Σ (x - K)^p`` (``p = 1..4``) of a
sub-block; every :data:`SUB_BLOCK` samples the sub-block's central moments are
formed from its power sums and merged into the running moments with the same
pairwise formulas (Chan, Golub & LeVeque; Pébay) as
:class:`mbuq.moments.RunningMoments`, and the shift moves to the new
running mean. With the shift at (or, for the first sub-block, near: the first
sample) the mean, the power sums hardly cancel, so the result agrees with the
two-pass numpy moments to rounding. Nothing is allocated per sample.

State arrays (owned by the caller, carried across calls within one block):
``counts`` int64 ``[merged, in sub-block]``, ``shift`` ``(n,)``, ``sums``
``(4, n)``, ``mom`` ``(4, n)`` = mean, M2, M3, M4.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["SUB_BLOCK", "rotate", "lu_factor", "lu_solve", "accumulate", "flush"]

#: Samples per sub-block of power sums between two exact merges.
SUB_BLOCK = 512

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# Taylor coefficients of sin(d)/d and cos(d) in d². The degree used depends on |d|,
# each tier exact to rounding (omitted terms below 1e-21 absolute):
# |d| <= 1e-4: through d^3 / d^4; <= 1e-2: d^7 / d^8; <= 0.1: d^11 / d^12.
_S1, _S2, _S3, _S4, _S5 = -1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800
_C1, _C2, _C3, _C4, _C5, _C6 = -1 / 2, 1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600


@njit(**_JIT)
def rotate(s, c, d):
    """``(sin(a + d), cos(a + d))`` from ``s = sin a``, ``c = cos a`` and ``|d| <= 0.1`` (rad).

    Newton's updates shrink quadratically, so most calls take the short polynomials.
    """
    d2 = d * d
    if abs(d) <= 1e-4:
        sd = d * (1.0 + d2 * _S1)
        cd = 1.0 + d2 * (_C1 + d2 * _C2)
    elif abs(d) <= 1e-2:
        sd = d * (1.0 + d2 * (_S1 + d2 * (_S2 + d2 * _S3)))
        cd = 1.0 + d2 * (_C1 + d2 * (_C2 + d2 * (_C3 + d2 * _C4)))
    else:
        sd = d * (1.0 + d2 * (_S1 + d2 * (_S2 + d2 * (_S3 + d2 * (_S4 + d2 * _S5)))))
        cd = 1.0 + d2 * (_C1 + d2 * (_C2 + d2 * (_C3 + d2 * (_C4 + d2 * (_C5 + d2 * _C6)))))
    return s * cd + c * sd, c * cd - s * sd


@njit(**_JIT)
def lu_factor(a, piv):
    """LU with partial pivoting of the square ``a``, in place; returns the signed Hadamard
    ratio ``det a / Π_i ||a_i||`` (rows of the original matrix; NaN-safe: NaN compares
    false). Its absolute value measures conditioning, its sign is that of det a."""
    k = a.shape[0]
    rows = 1.0
    for i in range(k):
        total = 0.0
        for j in range(k):
            total += a[i, j] * a[i, j]
        rows *= math.sqrt(total)
    det = 1.0
    for col in range(k):
        best, p = abs(a[col, col]), col
        for i in range(col + 1, k):
            if abs(a[i, col]) > best:
                best, p = abs(a[i, col]), i
        piv[col] = p
        if p != col:
            for j in range(k):
                a[col, j], a[p, j] = a[p, j], a[col, j]
            det = -det
        pivot = a[col, col]
        det *= pivot
        if pivot == 0.0:
            continue
        for i in range(col + 1, k):
            factor = a[i, col] / pivot
            a[i, col] = factor
            for j in range(col + 1, k):
                a[i, j] -= factor * a[col, j]
    return det / rows


@njit(**_JIT)
def lu_solve(a, piv, b):
    """Solve in place with the factors of :func:`lu_factor` (``b`` becomes x)."""
    k = a.shape[0]
    for col in range(k):
        p = piv[col]
        if p != col:
            b[col], b[p] = b[p], b[col]
    for i in range(k):
        total = b[i]
        for j in range(i):
            total -= a[i, j] * b[j]
        b[i] = total
    for i in range(k - 1, -1, -1):
        total = b[i]
        for j in range(i + 1, k):
            total -= a[i, j] * b[j]
        b[i] = total / a[i, i]


@njit(**_JIT)
def accumulate(vals, shift, sums, counts, mom):
    """Add one sample's values; returns False (adding nothing) if any is not finite."""
    n = vals.shape[0]
    for q in range(n):
        if not math.isfinite(vals[q]):
            return False
    if counts[0] == 0 and counts[1] == 0:
        for q in range(n):
            shift[q] = vals[q]
    for q in range(n):
        d = vals[q] - shift[q]
        d2 = d * d
        sums[0, q] += d
        sums[1, q] += d2
        sums[2, q] += d2 * d
        sums[3, q] += d2 * d2
    counts[1] += 1
    if counts[1] >= SUB_BLOCK:
        flush(shift, sums, counts, mom)
    return True


@njit(**_JIT)
def flush(shift, sums, counts, mom):
    """Merge the sub-block's power sums into the running moments (exact pairwise update)."""
    nb = counts[1]
    if nb == 0:
        return
    na = counts[0]
    n = na + nb
    fa, fb = float(na), float(nb)
    fn = fa + fb
    for q in range(shift.shape[0]):
        d = sums[0, q] / fb
        mean_b = shift[q] + d
        m2b = sums[1, q] - fb * d * d
        m3b = sums[2, q] - 3.0 * d * sums[1, q] + 2.0 * fb * d * d * d
        m4b = sums[3, q] - 4.0 * d * sums[2, q] + 6.0 * d * d * sums[1, q] - 3.0 * fb * d**4
        if na == 0:
            mean, m2, m3, m4 = mean_b, m2b, m3b, m4b
        else:
            mean_a, m2a, m3a, m4a = mom[0, q], mom[1, q], mom[2, q], mom[3, q]
            delta = mean_b - mean_a
            mean = mean_a + delta * (fb / fn)
            m2 = m2a + m2b + delta * delta * fa * fb / fn
            m3 = (m3a + m3b + delta**3 * fa * fb * (fa - fb) / (fn * fn)
                  + 3.0 * delta * (fa * m2b - fb * m2a) / fn)
            m4 = (m4a + m4b + delta**4 * fa * fb * (fa * fa - fa * fb + fb * fb) / fn**3
                  + 6.0 * delta * delta * (fa * fa * m2b + fb * fb * m2a) / (fn * fn)
                  + 4.0 * delta * (fa * m3b - fb * m3a) / fn)
        mom[0, q], mom[1, q], mom[2, q], mom[3, q] = mean, m2, m3, m4
        shift[q] = mean
        for p in range(4):
            sums[p, q] = 0.0
    counts[0] = n
    counts[1] = 0


def new_state(n: int):
    """Fresh state arrays for ``n`` accumulated values: ``(shift, sums, counts, mom)``."""
    return np.zeros(n), np.zeros((4, n)), np.zeros(2, dtype=np.int64), np.zeros((4, n))
