"""One-dimensional orthogonal polynomials of the Askey scheme.

Polynomials are evaluated by the three-term recurrence of their *orthonormal*
versions, which is stable at high order (no growing leading coefficients, no
cancellation of large terms), and rescaled to the classical standardisation on
request. All weights are probability measures (they integrate to 1), so the
zeroth polynomial is 1 and its norm is 1.

Classical standardisations (the thesis's):

- Legendre ``P_n``: ``P_n(1) = 1``; norm ``1 / (2n + 1)`` under weight 1/2.
- Hermite ``He_n`` (probabilists'): monic; norm ``n!``.
- Laguerre ``L_n``: ``L_n(0) = 1``; norm 1.
- generalized Laguerre ``L_n^(α)``: norm ``Γ(n+α+1) / (n! Γ(α+1))``.
- Jacobi ``P_n^(a,b)``: ``P_n(1) = binom(n+a, n)``; norm
  ``Γ(n+a+1) Γ(n+b+1) / (Γ(n+a+b+1) n! (2n+a+b+1) B(a+1, b+1))`` under the
  normalised weight ``(1-x)^a (1+x)^b / (2^(a+b+1) B(a+1, b+1))``.
- data (the empirical measure of measured samples, :class:`~mbuq.pce.Empirical`): no
  classical form; its classical standardisation is the orthonormal one (norm 1, positive
  leading coefficient). Its recurrence is the one stored in the family; a measure of
  ``n`` distinct points has polynomials up to degree ``n - 1`` and Gauss rules up to
  ``n`` nodes, and asking for more is a :class:`~mbuq.errors.DistributionError`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy import special
from scipy.linalg import eigh_tridiagonal

from ..errors import DistributionError
from .distributions import Family

__all__ = [
    "recurrence",
    "evaluate_orthonormal",
    "evaluate",
    "norms",
    "leading_sign",
    "gauss",
    "max_nodes",
]


@lru_cache(maxsize=256)
def _recurrence(family: Family, n: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n, dtype=float)
    if family.name == "legendre":
        alpha = np.zeros(n)
        beta = np.where(k == 0, 1.0, k**2 / np.maximum(4.0 * k**2 - 1.0, 1.0))
    elif family.name == "hermite":
        alpha = np.zeros(n)
        beta = np.where(k == 0, 1.0, k)
    elif family.name in ("laguerre", "genlaguerre"):
        a = family.a if family.name == "genlaguerre" else 0.0
        alpha = 2.0 * k + a + 1.0
        beta = np.where(k == 0, 1.0, k * (k + a))
    elif family.name == "jacobi":
        a, b = family.a, family.b
        s = 2.0 * k + a + b
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha = (b * b - a * a) / (s * (s + 2.0))
            beta = 4.0 * k * (k + a) * (k + b) * (k + a + b) / (s * s * (s + 1.0) * (s - 1.0))
        # n = 0 and n = 1 terms are written separately: the general formula has
        # removable 0/0 singularities there when a + b is 0 or -1.
        if n > 0:
            alpha[0] = (b - a) / (a + b + 2.0)
            beta[0] = 1.0
        if n > 1:
            beta[1] = 4.0 * (1.0 + a) * (1.0 + b) / ((2.0 + a + b) ** 2 * (3.0 + a + b))
    elif family.name == "data":
        _check_terms(family, n, f"{n} recurrence terms")
        alpha = np.array([c[0] for c in family.recurrence[:n]])
        beta = np.array([c[1] for c in family.recurrence[:n]])
    else:  # pragma: no cover - Family is built only by the distributions
        raise ValueError(f"unknown polynomial family {family.name!r}")
    alpha.setflags(write=False)
    beta.setflags(write=False)
    return alpha, beta


def max_nodes(family: Family) -> int | None:
    """The most Gauss nodes (= highest polynomial degree + 1) ``family`` has: the number of
    distinct points of a data measure (at most the recurrence terms computed for it,
    :data:`~mbuq.pce.distributions.MAX_DATA_TERMS`); ``None`` (no limit) for the Askey
    families."""
    if family.name == "data":
        return len(family.recurrence)
    return None


def _check_terms(family: Family, n: int, what: str) -> None:
    """Refuse ``n`` recurrence terms (``what`` says what needs them) beyond a data
    measure's."""
    available = len(family.recurrence)
    if n <= available:
        return
    if available < family.points:
        raise DistributionError(
            f"{what}: mbuq computes the polynomials of a data measure of {family.points} "
            f"distinct values up to degree {available - 1} (Gauss rules up to {available} "
            "nodes); use a lower order or fewer nodes")
    raise DistributionError(
        f"{what}: needs at least {n} distinct samples, but the data measure has "
        f"{family.points}: its orthogonal polynomials go up to degree {family.points - 1}, "
        f"its Gauss rules up to {family.points} nodes; give more data, or a lower order or "
        "fewer nodes")


def recurrence(family: Family, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Monic recurrence coefficients ``(α_k, β_k)``, ``k = 0..n-1``.

    ``p_{k+1}(x) = (x - α_k) p_k(x) - β_k p_{k-1}(x)`` with ``β_0 = 1`` the
    total mass of the (probability) weight, so ``‖p_k‖² = β_0 β_1 ... β_k``.
    """
    return _recurrence(family, int(n))


def evaluate_orthonormal(family: Family, order: int, x) -> np.ndarray:
    """Orthonormal polynomials ``p̃_0..p̃_order`` at ``x``; shape ``(order + 1, *x.shape)``.

    Each ``p̃_n`` has a positive leading coefficient and unit norm under the
    family's probability weight.
    """
    x = np.asarray(x, dtype=float)
    if family.name == "data":
        _check_terms(family, order + 1, f"polynomials up to degree {order}")
    # Degree ``order`` uses α_0..α_{order-1} and β_1..β_order: order + 1 terms.
    alpha, beta = recurrence(family, order + 1)
    sqrt_beta = np.sqrt(beta)
    out = np.empty((order + 1,) + x.shape)
    out[0] = 1.0
    if order >= 1:
        out[1] = (x - alpha[0]) / sqrt_beta[1]
    for n in range(1, order):
        out[n + 1] = ((x - alpha[n]) * out[n] - sqrt_beta[n] * out[n - 1]) / sqrt_beta[n + 1]
    return out


@lru_cache(maxsize=256)
def _classical_norms(family: Family, order: int) -> np.ndarray:
    n = np.arange(order + 1, dtype=float)
    if family.name == "legendre":
        h = 1.0 / (2.0 * n + 1.0)
    elif family.name == "data":
        h = np.ones_like(n)  # no classical form: the orthonormal polynomials
    elif family.name == "hermite":
        h = special.factorial(n)
    elif family.name == "laguerre":
        h = np.ones_like(n)
    elif family.name == "genlaguerre":
        a = family.a
        h = np.exp(special.gammaln(n + a + 1.0) - special.gammaln(n + 1.0)
                   - special.gammaln(a + 1.0))
    elif family.name == "jacobi":
        a, b = family.a, family.b
        # Norm under the unnormalised weight, divided by the weight's total mass
        # 2^(a+b+1) B(a+1, b+1); the powers of two cancel.
        with np.errstate(divide="ignore", invalid="ignore"):
            log_h = (
                special.gammaln(n + a + 1.0)
                + special.gammaln(n + b + 1.0)
                - special.gammaln(n + a + b + 1.0)
                - special.gammaln(n + 1.0)
                - np.log(2.0 * n + a + b + 1.0)
                - special.betaln(a + 1.0, b + 1.0)
            )
        h = np.exp(log_h)
        h[0] = 1.0
    else:  # pragma: no cover
        raise ValueError(f"unknown polynomial family {family.name!r}")
    h.setflags(write=False)
    return h


def norms(family: Family, order: int, normalized: bool = False) -> np.ndarray:
    """Squared norms ``⟨λ_n, λ_n⟩``, ``n = 0..order``, under the probability weight."""
    if normalized:
        return np.ones(order + 1)
    return _classical_norms(family, int(order)).copy()


def leading_sign(family: Family, order: int) -> np.ndarray:
    """Sign of the leading coefficient of the classical polynomials ``n = 0..order``."""
    n = np.arange(order + 1)
    if family.name in ("laguerre", "genlaguerre"):
        return np.where(n % 2 == 0, 1.0, -1.0)
    return np.ones(order + 1)


def evaluate(family: Family, order: int, x, normalized: bool = False) -> np.ndarray:
    """Polynomials ``λ_0..λ_order`` at ``x``; shape ``(order + 1, *x.shape)``.

    Parameters
    ----------
    family : Family
        The polynomial family (``distribution.family``).
    order : int
        Highest degree.
    x : array_like
        Germ values (dimensionless).
    normalized : bool
        ``True`` for orthonormal polynomials, ``False`` (default) for the
        classical standardisation (Legendre ``P_n``, Hermite ``He_n``, ...).
    """
    values = evaluate_orthonormal(family, order, x)
    if normalized:
        return values
    scale = leading_sign(family, order) * np.sqrt(_classical_norms(family, int(order)))
    return values * scale.reshape((-1,) + (1,) * (values.ndim - 1))


@lru_cache(maxsize=512)
def _gauss(family: Family, n: int) -> tuple[np.ndarray, np.ndarray]:
    alpha, beta = recurrence(family, n)
    # Golub-Welsch: nodes are the eigenvalues of the symmetric Jacobi matrix,
    # weights the squared first components of its eigenvectors.
    off = np.sqrt(beta[1:n])
    nodes, vectors = eigh_tridiagonal(alpha[:n], off)
    weights = vectors[0] ** 2
    # Refine the smallest weights, which lose relative accuracy in the
    # eigenvectors, from the Christoffel function w_k = 1 / Σ p̃_j(x_k)².
    p = evaluate_orthonormal(family, n - 1, nodes)
    weights = 1.0 / np.sum(p * p, axis=0)
    weights = weights / weights.sum()
    nodes.setflags(write=False)
    weights.setflags(write=False)
    return nodes, weights


def gauss(family: Family, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss quadrature with ``n`` nodes for the family's probability weight.

    Exact for polynomials of degree ``2n - 1``; the weights sum to 1.

    Returns
    -------
    nodes, weights : ndarray, shape (n,)
        Germ-space nodes in increasing order and their weights.
    """
    n = int(n)
    if n < 1:
        raise ValueError(f"a Gauss rule needs at least 1 node, got n={n}")
    if family.name == "data":
        _check_terms(family, n, f"a {n}-node Gauss rule")
    return _gauss(family, n)
