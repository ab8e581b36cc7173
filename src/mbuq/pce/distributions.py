"""Probability distributions of uncertain parameters and their standard germs.

Every distribution of mbuq is an affine image of a *standard germ* whose
density is the weight of one family of the Askey scheme (thesis ch. 2; docs/theory.md):

=============  ==================================  ================  ==================
distribution   germ ξ                              polynomials       physical value
=============  ==================================  ================  ==================
Uniform        U[-1, 1]                            Legendre          mid + half·ξ
Normal         N(0, 1)                             Hermite (prob.)   mean + std·ξ
Beta           ∝ (1-ξ)^(β-1) (1+ξ)^(α-1) on [-1,1]  Jacobi(β-1, α-1)  mid + half·ξ
Exponential    Exp(1)                              Laguerre          shift + ξ/rate
Gamma          Gamma(shape, 1)                     gen. Laguerre     shift + scale·ξ
=============  ==================================  ================  ==================

A measured input, ``Empirical(samples)`` (``distribution = "data"``), is the empirical
distribution of its samples: germ ``(x - mean) / std`` of the data, and the polynomials
orthogonal for the discrete measure of the standardized samples (arbitrary polynomial
chaos), computed from that measure by the Stieltjes–Lanczos procedure.

``Beta(alpha, beta, low, high)`` uses the statistical shape parameters
(scipy.stats.beta convention): the density on ``[low, high]`` is proportional to
``(x - low)**(alpha - 1) * (high - x)**(beta - 1)``. In the Jacobi weight
``(1 - ξ)**a (1 + ξ)**b`` this is ``a = beta - 1``, ``b = alpha - 1``.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.linalg import eigh_tridiagonal

from ..errors import DistributionError

__all__ = [
    "Distribution",
    "Uniform",
    "Normal",
    "Beta",
    "Exponential",
    "Gamma",
    "Empirical",
    "distribution_from_dict",
]


def _finite(name: str, value, owner: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise DistributionError(
            f"{owner}: parameter '{name}' must be a real number, got {value!r}"
        ) from None
    if not math.isfinite(number):
        raise DistributionError(f"{owner}: parameter '{name}' must be finite, got {value!r}")
    return number


def _positive(name: str, value, owner: str) -> float:
    number = _finite(name, value, owner)
    if number <= 0.0:
        raise DistributionError(f"{owner}: parameter '{name}' must be > 0, got {name}={value!r}")
    return number


@dataclass(frozen=True)
class Family:
    """One family of orthogonal polynomials of the Askey scheme.

    Parameters
    ----------
    name : str
        ``"legendre"``, ``"hermite"``, ``"jacobi"``, ``"laguerre"``,
        ``"genlaguerre"``, or ``"data"`` (the empirical measure of measured samples).
    a, b : float
        Family parameters: ``(a, b)`` of Jacobi's weight ``(1-x)^a (1+x)^b``;
        ``a`` is the ``α`` of the generalized Laguerre weight ``x^α e^{-x}``.
        Unused parameters are 0.
    recurrence : tuple of (float, float)
        ``"data"`` only: the monic recurrence coefficients ``(α_k, β_k)``,
        ``k = 0..K-1``, of the discrete measure (``β_0 = 1``); empty for the Askey
        families, whose coefficients are closed forms.
    points : int
        ``"data"`` only: the number of distinct points of the measure (its orthogonal
        polynomials go up to degree ``points - 1``, its Gauss rules up to ``points``
        nodes); 0 for the Askey families.
    """

    name: str
    a: float = 0.0
    b: float = 0.0
    # Defaults keep the Askey families' equality as before; repr=False keeps a data
    # family's repr short (its coefficients are in .recurrence).
    recurrence: tuple = field(default=(), repr=False)
    points: int = 0

    def __str__(self) -> str:
        if self.name == "jacobi":
            return f"jacobi({self.a:g}, {self.b:g})"
        if self.name == "genlaguerre":
            return f"genlaguerre({self.a:g})"
        if self.name == "data":
            return f"data({self.points} points)"
        return self.name


class Distribution:
    """Base class: an affine image ``loc + scale * ξ`` of a standard germ ``ξ``.

    Subclasses set :attr:`family`, :attr:`loc` and :attr:`scale` and the
    frozen scipy distribution of the germ.
    """

    kind: ClassVar[str] = "distribution"

    family: Family
    loc: float
    scale: float

    # -- germ <-> physical -------------------------------------------------
    def to_physical(self, germ):
        """Map germ values ``ξ`` (dimensionless) to physical values (parameter units)."""
        return self.loc + self.scale * np.asarray(germ, dtype=float)

    def to_germ(self, value):
        """Map physical values (parameter units) to germ values ``ξ``."""
        return (np.asarray(value, dtype=float) - self.loc) / self.scale

    # -- the germ ------------------------------------------------------------
    # Germ moments, support and sampling are closed forms / numpy generators:
    # importing scipy.stats costs most of a second, which every command would pay.
    germ_support: tuple[float, float]
    germ_mean: float
    germ_var: float

    @property
    def germ(self):
        """The standard germ as a frozen ``scipy.stats`` distribution."""
        raise NotImplementedError

    def _draw_germ(self, rng: np.random.Generator, n: int) -> np.ndarray:
        raise NotImplementedError

    # -- statistics in physical units ---------------------------------------
    @property
    def support(self) -> tuple[float, float]:
        """Support of the physical value ``(low, high)``, possibly infinite."""
        low, high = self.germ_support
        return float(self.to_physical(low)), float(self.to_physical(high))

    @property
    def mean(self) -> float:
        """Mean in parameter units."""
        return float(self.to_physical(self.germ_mean))

    @property
    def var(self) -> float:
        """Variance in squared parameter units."""
        return float(self.scale**2 * self.germ_var)

    @property
    def std(self) -> float:
        """Standard deviation in parameter units."""
        return math.sqrt(self.var)

    def pdf(self, x):
        """Probability density at physical values ``x`` (1 / parameter unit)."""
        return self.germ.pdf(self.to_germ(x)) / self.scale

    def cdf(self, x):
        """Cumulative distribution function at physical values ``x``."""
        return self.germ.cdf(self.to_germ(x))

    def ppf(self, p):
        """Inverse CDF: physical value below which a fraction ``p`` lies."""
        return self.to_physical(self.germ.ppf(p))

    def sample_germ(self, n: int, rng=None) -> np.ndarray:
        """Draw ``n`` germ values with generator ``rng`` (seed, Generator or None)."""
        return self._draw_germ(np.random.default_rng(rng), _sample_count(n))

    def sample(self, n: int, rng=None) -> np.ndarray:
        """Draw ``n`` physical values with generator ``rng`` (seed, Generator or None)."""
        return self.to_physical(self.sample_germ(n, rng))

    def to_dict(self) -> dict:
        """Parameters as a JSON-ready dict, readable by :func:`distribution_from_dict`."""
        raise NotImplementedError

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "distribution")
        return f"{type(self).__name__}({args})"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(sorted(self.to_dict().items()))))


def _sample_count(n) -> int:
    if isinstance(n, (bool, np.bool_)) or int(n) != n or n < 0:
        raise DistributionError(f"sample count must be a non-negative integer, got {n!r}")
    return int(n)


class Uniform(Distribution):
    """Uniform distribution on ``[low, high]``; germ U[-1, 1], Legendre polynomials.

    Parameters
    ----------
    low, high : float
        Bounds in parameter units, ``low < high``.
    """

    kind = "uniform"

    def __init__(self, low: float, high: float):
        low = _finite("low", low, "Uniform")
        high = _finite("high", high, "Uniform")
        if not low < high:
            raise DistributionError(
                f"Uniform: bounds must satisfy low < high, got low={low!r}, high={high!r}"
            )
        self.low, self.high = low, high
        self.family = Family("legendre")
        self.loc = 0.5 * (low + high)
        self.scale = 0.5 * (high - low)

    germ_support = (-1.0, 1.0)
    germ_mean = 0.0
    germ_var = 1.0 / 3.0

    @property
    def germ(self):
        from scipy import stats

        return stats.uniform(loc=-1.0, scale=2.0)

    def _draw_germ(self, rng, n):
        return rng.uniform(-1.0, 1.0, n)

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def to_dict(self) -> dict:
        return {"distribution": "uniform", "low": self.low, "high": self.high}


class Normal(Distribution):
    """Normal distribution; germ N(0, 1), probabilists' Hermite polynomials.

    Parameters
    ----------
    mean : float
        Mean in parameter units.
    std : float
        Standard deviation in parameter units, ``> 0``.
    """

    kind = "normal"

    def __init__(self, mean: float, std: float):
        self._mean = _finite("mean", mean, "Normal")
        self._std = _positive("std", std, "Normal")
        self.family = Family("hermite")
        self.loc, self.scale = self._mean, self._std

    germ_support = (-np.inf, np.inf)
    germ_mean = 0.0
    germ_var = 1.0

    @property
    def germ(self):
        from scipy import stats

        return stats.norm()

    def _draw_germ(self, rng, n):
        return rng.standard_normal(n)

    def to_dict(self) -> dict:
        return {"distribution": "normal", "mean": self._mean, "std": self._std}


class Beta(Distribution):
    """Beta distribution on ``[low, high]``; germ on [-1, 1], Jacobi polynomials.

    Parameters
    ----------
    alpha, beta : float
        Statistical shape parameters (> 0): density proportional to
        ``(x - low)**(alpha - 1) * (high - x)**(beta - 1)``.
    low, high : float
        Bounds in parameter units, ``low < high`` (default ``0, 1``).
    """

    kind = "beta"

    def __init__(self, alpha: float, beta: float, low: float = 0.0, high: float = 1.0):
        self.alpha = _positive("alpha", alpha, "Beta")
        self.beta = _positive("beta", beta, "Beta")
        low = _finite("low", low, "Beta")
        high = _finite("high", high, "Beta")
        if not low < high:
            raise DistributionError(
                f"Beta: bounds must satisfy low < high, got low={low!r}, high={high!r}"
            )
        self.low, self.high = low, high
        self.family = Family("jacobi", a=self.beta - 1.0, b=self.alpha - 1.0)
        self.loc = 0.5 * (low + high)
        self.scale = 0.5 * (high - low)

    germ_support = (-1.0, 1.0)

    @property
    def germ_mean(self) -> float:
        return 2.0 * self.alpha / (self.alpha + self.beta) - 1.0

    @property
    def germ_var(self) -> float:
        a, b = self.alpha, self.beta
        return 4.0 * a * b / ((a + b) ** 2 * (a + b + 1.0))

    @property
    def germ(self):
        from scipy import stats

        return stats.beta(self.alpha, self.beta, loc=-1.0, scale=2.0)

    def _draw_germ(self, rng, n):
        return 2.0 * rng.beta(self.alpha, self.beta, n) - 1.0

    @property
    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def to_dict(self) -> dict:
        return {
            "distribution": "beta",
            "alpha": self.alpha,
            "beta": self.beta,
            "low": self.low,
            "high": self.high,
        }


class Exponential(Distribution):
    """Exponential distribution ``shift + Exp(rate)``; germ Exp(1), Laguerre polynomials.

    Parameters
    ----------
    rate : float
        Rate λ > 0 in 1 / parameter unit (mean ``shift + 1/rate``).
    shift : float
        Lower end of the support, in parameter units.
    """

    kind = "exponential"

    def __init__(self, rate: float, shift: float = 0.0):
        self.rate = _positive("rate", rate, "Exponential")
        self.shift = _finite("shift", shift, "Exponential")
        self.family = Family("laguerre")
        self.loc, self.scale = self.shift, 1.0 / self.rate

    germ_support = (0.0, np.inf)
    germ_mean = 1.0
    germ_var = 1.0

    @property
    def germ(self):
        from scipy import stats

        return stats.expon()

    def _draw_germ(self, rng, n):
        return rng.standard_exponential(n)

    def to_dict(self) -> dict:
        return {"distribution": "exponential", "rate": self.rate, "shift": self.shift}


class Gamma(Distribution):
    """Gamma distribution ``shift + scale * Gamma(shape, 1)``; generalized Laguerre.

    Parameters
    ----------
    shape : float
        Shape k > 0; the Laguerre parameter is ``α = shape - 1``.
    scale : float
        Scale θ > 0 in parameter units.
    shift : float
        Lower end of the support, in parameter units.
    """

    kind = "gamma"

    def __init__(self, shape: float, scale: float, shift: float = 0.0):
        self.shape = _positive("shape", shape, "Gamma")
        self._scale = _positive("scale", scale, "Gamma")
        self.shift = _finite("shift", shift, "Gamma")
        self.family = Family("genlaguerre", a=self.shape - 1.0)
        self.loc, self.scale = self.shift, self._scale

    germ_support = (0.0, np.inf)

    @property
    def germ_mean(self) -> float:
        return self.shape

    @property
    def germ_var(self) -> float:
        return self.shape

    @property
    def germ(self):
        from scipy import stats

        return stats.gamma(self.shape)

    def _draw_germ(self, rng, n):
        return rng.standard_gamma(self.shape, n)

    def to_dict(self) -> dict:
        return {
            "distribution": "gamma",
            "shape": self.shape,
            "scale": self._scale,
            "shift": self.shift,
        }


#: Most recurrence terms computed for a data measure of many distinct points: its
#: polynomials up to degree 63 and Gauss rules up to 64 nodes (the default quadrature of
#: order 31), far beyond what a measured input supports statistically.
MAX_DATA_TERMS = 64


#: Points of one block when many points are merged (its Lanczos vectors stay in cache).
_MERGE_BLOCK = 4096


def _stieltjes(points: np.ndarray, weights: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Monic recurrence ``(α_k, β_k)``, ``k = 0..n-1``, of the discrete measure
    ``Σ_i w_i δ(x - x_i)`` (distinct increasing ``points``, ``weights`` summing to 1;
    ``β_0 = 1``).

    The discrete Stieltjes procedure in its Lanczos form (:func:`_lanczos`). Many points
    are first merged: the first ``n`` coefficients depend only on the moments up to degree
    ``2n - 1``, which the ``n``-node Gauss rule of each block of consecutive points keeps
    (to rounding), so blocks are replaced by their rules until few points are left
    (W. Gautschi, *Orthogonal Polynomials: Computation and Approximation*, 2004, ch. 2,
    on discrete measures). That costs the same
    ``O(N n²)`` operations as one Lanczos run on all points but in cache-sized blocks:
    5-8 times faster for 10⁵ points, coefficients equal to ~1e-14.

    Not the raw-moment (Hankel) route of the original arbitrary polynomial chaos: the
    Hankel matrix of the moments ``E[ξ^(i+j)]`` has a condition number growing
    exponentially with the degree (like a Hilbert matrix: ~10¹⁵ near degree 10 even for
    standardized data), so its Cholesky factor, and the polynomials from it, lose every
    digit at the orders a PCE uses; the Lanczos vectors are orthonormal by construction.
    """
    x = np.asarray(points, dtype=float)
    w = np.asarray(weights, dtype=float)
    while x.size > _MERGE_BLOCK:
        nodes, masses = [], []
        for start in range(0, x.size, _MERGE_BLOCK):
            bx, bw = x[start:start + _MERGE_BLOCK], w[start:start + _MERGE_BLOCK]
            if bx.size <= n:  # already no more points than its rule would have
                nodes.append(bx)
                masses.append(bw)
                continue
            mass = float(bw.sum())
            alpha, beta = _lanczos(bx, bw / mass, n)
            rule, vectors = eigh_tridiagonal(alpha, np.sqrt(beta[1:]))
            nodes.append(rule)
            masses.append(mass * vectors[0] ** 2)
        x, w = np.concatenate(nodes), np.concatenate(masses)
    return _lanczos(x, w / w.sum(), n)


def _lanczos(x: np.ndarray, w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The recurrence of :func:`_stieltjes` by Lanczos: ``q_k = √w · p̃_k(x)`` are the
    orthonormal polynomials on the points as unit vectors, ``α_k = Σ x q_k²`` and
    ``√β_{k+1} q_{k+1} = (x - α_k) q_k - √β_k q_{k-1}``, each new vector orthogonalized
    twice more against all previous ones ("twice is enough"): the plain recurrence
    loses orthogonality as soon as a Ritz value converges (an isolated extreme sample,
    skewed data: coefficients then wrong in the first digit), this does not."""
    q = np.sqrt(w)
    basis = np.empty((n, x.size))
    alpha, beta = np.empty(n), np.empty(n)
    beta[0] = 1.0
    previous, root = np.zeros_like(x), 0.0
    for k in range(n):
        basis[k] = q
        alpha[k] = float(np.dot(x * q, q))
        if k == n - 1:
            break
        r = (x - alpha[k]) * q - root * previous
        for _ in range(2):
            r -= basis[:k + 1].T @ (basis[:k + 1] @ r)
        beta[k + 1] = float(np.dot(r, r))
        root = math.sqrt(beta[k + 1])
        previous, q = q, r / root
    return alpha, beta


class EmpiricalGerm:
    """The standardized empirical distribution of a data input, scipy-like: ``pdf``,
    ``cdf``, ``ppf``, ``mean``, ``var``, ``std``, ``support``, all in germ units.

    ``cdf`` is the empirical CDF (the fraction of samples ``≤ z``) and ``ppf`` its
    inverse (the smallest sample whose ``cdf`` reaches ``p``: always a measured value),
    both exact for the measure the polynomials are orthogonal for. ``pdf`` has no exact
    counterpart (the measure is discrete): it is a Gaussian kernel density of the samples
    with Silverman's bandwidth ``0.9 min(1, IQR/1.34) N^(-1/5)`` (germ units), a
    smoothing for plots only; no method of mbuq integrates or samples with it.

    Parameters
    ----------
    points : ndarray
        Distinct standardized sample values, increasing.
    counts : ndarray of int
        How many samples each point stands for.
    """

    def __init__(self, points: np.ndarray, counts: np.ndarray):
        self.points = points
        self.weights = counts / counts.sum()
        self.n_samples = int(counts.sum())
        # Integer cumulative counts divided once: cdf(points[i]) is exactly
        # cumulative[i], so ppf(cdf(x)) returns x for every measured x.
        self.cumulative = np.cumsum(counts) / self.n_samples
        quartiles = self.ppf(np.array([0.25, 0.75]))
        spread = min(1.0, float(quartiles[1] - quartiles[0]) / 1.34) or 1.0
        self.bandwidth = 0.9 * spread * self.n_samples ** -0.2

    def cdf(self, z):
        """Fraction of the samples ``≤ z`` (germ units)."""
        z = np.asarray(z, dtype=float)
        index = np.searchsorted(self.points, z, side="right")
        out = np.concatenate([[0.0], self.cumulative])[index]
        return np.where(np.isnan(z), np.nan, out)

    def ppf(self, p):
        """The smallest standardized sample whose :meth:`cdf` is ``≥ p``; NaN outside
        ``[0, 1]`` (``p = 0`` gives the smallest sample)."""
        p = np.asarray(p, dtype=float)
        index = np.minimum(np.searchsorted(self.cumulative, p, side="left"),
                           self.points.size - 1)
        out = self.points[index]
        return np.where((p >= 0.0) & (p <= 1.0), out, np.nan)

    def sf(self, z):
        """Fraction of the samples ``> z``: ``1 - cdf(z)``."""
        z = np.asarray(z, dtype=float)
        index = np.searchsorted(self.points, z, side="right")
        above = np.concatenate([[1.0], 1.0 - self.cumulative])[index]
        return np.where(np.isnan(z), np.nan, above)

    def isf(self, q):
        """Inverse of :meth:`sf`: ``ppf(1 - q)``."""
        return self.ppf(1.0 - np.asarray(q, dtype=float))

    def pdf(self, z):
        """Gaussian kernel density estimate at ``z`` (1 / germ unit); for plots only."""
        z = np.asarray(z, dtype=float)
        flat = z.reshape(-1)
        out = np.empty(flat.size)
        h = self.bandwidth
        # Blocks of evaluation points keep the (block, points) array near 4e6 entries.
        step = max(1, 4_000_000 // self.points.size)
        for start in range(0, flat.size, step):
            u = (flat[start:start + step, None] - self.points[None, :]) / h
            out[start:start + step] = np.exp(-0.5 * u * u) @ self.weights
        return (out / (h * math.sqrt(2.0 * math.pi))).reshape(z.shape)

    def mean(self) -> float:
        return float(self.points @ self.weights)

    def var(self) -> float:
        return float((self.points - self.mean()) ** 2 @ self.weights)

    def std(self) -> float:
        return math.sqrt(self.var())

    def support(self) -> tuple[float, float]:
        return float(self.points[0]), float(self.points[-1])


class Empirical(Distribution):
    """A measured input: the empirical distribution of ``samples`` (arbitrary PC).

    The germ is the standardized value ``ξ = (x - mean) / std`` with the mean and the
    population standard deviation of the samples (so ``loc = mean``, ``scale = std``,
    germ mean 0 and variance 1). Its polynomials (family ``"data"``) are orthonormal for
    the discrete measure with weight ``1/N`` at each standardized sample (coincident
    samples merged, their weights added), from the recurrence that
    :func:`_stieltjes` computes; a measure of ``n`` distinct values has them up to degree
    ``n - 1`` and Gauss rules up to ``n`` nodes (the ``n``-node rule is the measure
    itself). The classical standardisation of this family is the orthonormal one.

    Sampling (:meth:`sample`, and so Monte Carlo) resamples the data with replacement,
    i.e. draws from the empirical distribution: the very measure the basis is orthogonal
    for and the Gauss rules integrate, so Monte Carlo and the PCE methods estimate the
    same moments and converge to the same values. A kernel density would smooth the
    data into a continuous law, but one that differs from the measure of the basis
    (its variance exceeds the data's by the squared bandwidth) and depends on a
    bandwidth chosen by a rule of thumb; the Monte Carlo baseline would then estimate
    other moments than the expansion it checks. :attr:`germ`'s ``pdf`` is such a kernel
    density, for plots only.

    Parameters
    ----------
    samples : array_like, shape (N,)
        Measured values in parameter units; finite, at least 2 distinct.
    source : str, optional
        Where the samples come from (e.g. ``"lengths.csv, column L1"``), for messages and
        :meth:`to_dict`.

    Raises
    ------
    DistributionError
        For samples that are not a 1-D sequence of finite numbers, or with fewer than
        2 distinct values.

    Examples
    --------
    >>> from mbuq.pce import Empirical, polynomials
    >>> d = Empirical([1.0, 2.0, 2.0, 3.0])
    >>> d.mean, d.var, d.family
    (2.0, 0.5, Family(name='data', a=0.0, b=0.0, points=3))
    >>> nodes, weights = polynomials.gauss(d.family, 3)   # the measure itself
    >>> d.to_physical(nodes).round(12).tolist(), weights.round(12).tolist()
    ([1.0, 2.0, 3.0], [0.25, 0.5, 0.25])
    """

    kind = "data"

    def __init__(self, samples, source: str | None = None):
        if source is not None and not isinstance(source, str):
            raise DistributionError(f"data distribution: source must be a string, got "
                                    f"{source!r}")
        self.source = source
        owner = "data distribution" + (f" ({source})" if source else "")
        try:
            raw = np.asarray(samples)
            values = np.array(raw, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise DistributionError(f"{owner}: samples must be a sequence of real numbers, "
                                    f"got {_shorten(samples)}") from None
        # Text ("1.5") would convert; booleans too: neither is a measured number.
        if raw.dtype.kind in "USb" or values.ndim != 1:
            raise DistributionError(f"{owner}: samples must be a 1-D sequence of real "
                                    f"numbers, got {_shorten(samples)}")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise DistributionError(f"{owner}: sample {int(bad[0])} is {float(values[bad[0]])}: "
                                    f"measured values must be finite ({bad.size} are not)")
        distinct = np.unique(values).size
        if distinct < 2:
            raise DistributionError(f"{owner}: {values.size} sample(s) with {distinct} "
                                    "distinct value(s); a data distribution needs at least 2 "
                                    "distinct values (a constant is a number, not a "
                                    "distribution)")
        with np.errstate(all="ignore"):
            mean = float(np.mean(values))
            variance = float(np.var(values))
            std = math.sqrt(variance) if math.isfinite(variance) else math.inf
            germ = (values - mean) / std
        if not (math.isfinite(mean) and math.isfinite(std) and std > 0.0
                and np.all(np.isfinite(germ))):
            raise DistributionError(f"{owner}: the mean and standard deviation of the "
                                    f"samples are not finite and positive in floating point "
                                    f"(mean {mean:g}, std {std:g}); rescale the data (e.g. "
                                    "other units)")
        values.setflags(write=False)
        germ.setflags(write=False)
        self.samples = values
        self._germ_samples = germ
        self.loc, self.scale, self._var = mean, std, variance
        # Distinct points in germ space (the recurrence's points), with their weights.
        points, counts = np.unique(germ, return_counts=True)
        points.setflags(write=False)
        self._points, self._counts = points, counts
        alpha, beta = _stieltjes(points, counts / values.size,
                                 min(points.size, MAX_DATA_TERMS))
        self.family = Family("data", recurrence=tuple(zip(alpha.tolist(), beta.tolist())),
                             points=int(points.size))
        self._hash = self._germ = None

    germ_mean = 0.0
    germ_var = 1.0

    @property
    def n_samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.samples.size)

    @property
    def n_distinct(self) -> int:
        """Number of distinct values: the most Gauss nodes (and polynomial degree + 1)."""
        return int(self._points.size)

    @property
    def germ_support(self) -> tuple[float, float]:
        return float(self._points[0]), float(self._points[-1])

    @property
    def support(self) -> tuple[float, float]:
        """Smallest and largest measured value (parameter units)."""
        return float(self.samples.min()), float(self.samples.max())

    @property
    def mean(self) -> float:
        """Mean of the samples (parameter units)."""
        return self.loc

    @property
    def var(self) -> float:
        """Population variance of the samples (squared parameter units)."""
        return self._var

    @property
    def germ(self) -> EmpiricalGerm:
        """The standardized empirical distribution (:class:`EmpiricalGerm`)."""
        if self._germ is None:
            self._germ = EmpiricalGerm(self._points, self._counts)
        return self._germ

    def _draw_germ(self, rng, n):
        return self._germ_samples[rng.integers(0, self.samples.size, n)]

    def sample(self, n: int, rng=None) -> np.ndarray:
        """Resample ``n`` measured values with replacement (parameter units): the same
        draws as :meth:`sample_germ` with the same generator, as measured (not mapped
        back from the germ, which could differ in the last bit)."""
        rng = np.random.default_rng(rng)
        return self.samples[rng.integers(0, self.samples.size, _sample_count(n))]

    def to_dict(self) -> dict:
        out = {"distribution": "data", "samples": self.samples.tolist()}
        if self.source is not None:
            out["source"] = self.source
        return out

    def __repr__(self) -> str:
        low, high = self.support
        source = f", source={self.source!r}" if self.source is not None else ""
        return (f"Empirical(samples=<{self.n_samples} values in [{low:.6g}, {high:.6g}], "
                f"{self.n_distinct} distinct>{source})")

    # Equal when the samples are the same multiset (the measure): the source is a label.
    def __eq__(self, other) -> bool:
        return type(other) is type(self) and (
            other is self or np.array_equal(np.sort(other.samples), np.sort(self.samples)))

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(("Empirical", np.sort(self.samples).tobytes()))
        return self._hash


def _shorten(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."

_BY_KIND = {cls.kind: cls for cls in (Uniform, Normal, Beta, Exponential, Gamma, Empirical)}


def distribution_from_dict(spec: dict) -> Distribution:
    """Build a distribution from a dict such as
    ``{"distribution": "uniform", "low": 1, "high": 2}``.

    Raises
    ------
    DistributionError
        For an unknown distribution name, missing or unexpected keys, or
        invalid values; the message names the offending key and value.
    """
    if not isinstance(spec, dict) or "distribution" not in spec:
        raise DistributionError(
            f"a distribution must be a table with a 'distribution' key, got {spec!r}"
        )
    kind = spec["distribution"]
    cls = _BY_KIND.get(str(kind).lower()) if isinstance(kind, str) else None
    if cls is None:
        raise DistributionError(
            f"unknown distribution {kind!r}; expected one of {sorted(_BY_KIND)}"
        )
    signature = inspect.signature(cls.__init__)
    names = [p for p in signature.parameters if p != "self"]
    required = [p for p in names if signature.parameters[p].default is inspect.Parameter.empty]
    given = {k: v for k, v in spec.items() if k != "distribution"}
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise DistributionError(
            f"{kind} distribution: unexpected key(s) {unknown}; expected {names}"
        )
    missing = [p for p in required if p not in given]
    if missing:
        raise DistributionError(f"{kind} distribution: missing key(s) {missing}; expected {names}")
    return cls(**given)
