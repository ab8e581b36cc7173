"""Multivariate polynomial chaos bases: products of 1-D Askey polynomials."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import BasisMismatchError
from . import polynomials
from .distributions import Distribution
from .multi_index import TRUNCATIONS, multi_indices

__all__ = ["Basis", "as_basis"]


class Basis:
    """A polynomial chaos basis ``Λ_i(ζ) = Π_j λ_{β_ij}(ζ_j)`` over independent germs.

    The basis is immutable; expansions on it share it, and caches derived
    from it (triple products, quadrature grids) live on it.

    Parameters
    ----------
    distributions : Distribution or sequence of Distribution
        One independent random variable per germ ``ζ_j``; each chooses its
        polynomial family (Askey scheme).
    order : int
        Truncation order ``P``.
    truncation : {"total", "tensor", "hyperbolic"}
        Multi-index set; total order (default) has ``(N_u + P)! / (N_u! P!)`` terms.
        (:meth:`from_indices` builds a basis on an explicit set, ``"custom"``.)
    q : float, optional
        q-norm of the hyperbolic truncation, ``0 < q ≤ 1``.
    normalized : bool
        Orthonormal polynomials if ``True``; classical ones (Legendre ``P_n``,
        Hermite ``He_n``, ... as in the thesis) if ``False`` (default).
        Means, variances and Sobol indices do not depend on this choice.

    Attributes
    ----------
    multi_indices : ndarray of int, shape (n_terms, n_vars)
        Rows ``β_i`` in graded order; row 0 is the constant term.
    norms : ndarray, shape (n_terms,)
        ``c_i² = ⟨Λ_i, Λ_i⟩`` under the joint probability density of the germs.
    """

    def __init__(
        self,
        distributions,
        order: int,
        truncation: str = "total",
        q: float | None = None,
        normalized: bool = False,
    ):
        if isinstance(distributions, Distribution):
            distributions = (distributions,)
        if not isinstance(distributions, Sequence) or not distributions:
            raise ValueError(
                f"a basis needs a non-empty sequence of distributions, got {distributions!r}"
            )
        for position, dist in enumerate(distributions):
            if not isinstance(dist, Distribution):
                raise TypeError(
                    f"distribution {position} must be an mbuq distribution "
                    f"(Uniform, Normal, ...), got {dist!r}"
                )
        if truncation not in TRUNCATIONS:
            raise ValueError(
                f"unknown truncation {truncation!r}; expected one of {list(TRUNCATIONS)}"
            )
        if q is not None and truncation != "hyperbolic":
            raise ValueError(
                f"q={q!r} is the q-norm of the hyperbolic truncation; it has no meaning for "
                f"truncation={truncation!r} (use truncation='hyperbolic')"
            )
        self.distributions = tuple(distributions)
        self.order = int(order)
        self.truncation = truncation
        self.q = None if q is None else float(q)
        self.normalized = bool(normalized)
        self._set_indices(multi_indices(len(self.distributions), order, truncation, q))

    @classmethod
    def from_indices(cls, distributions, indices, normalized: bool = False) -> Basis:
        """A basis on an explicit multi-index set (a sparse expansion's selected terms).

        Parameters
        ----------
        distributions : Distribution or sequence of Distribution
            One per germ, as for :class:`Basis`.
        indices : array_like of int, shape (n_terms, n_vars)
            Distinct rows of non-negative degrees, the constant term (all zeros) first;
            kept in the order given.
        normalized : bool
            As for :class:`Basis`.

        Returns
        -------
        Basis
            With ``truncation == "custom"``, ``q`` None and ``order`` the highest total
            degree of the set; norms, evaluation, equality and :meth:`to_dict` work as for
            any basis.
        """
        basis = cls(distributions, 0, normalized=normalized)
        rows = np.asarray(indices)
        if rows.ndim != 2 or rows.shape[1] != basis.n_vars or rows.shape[0] == 0 \
                or not np.issubdtype(rows.dtype, np.integer):
            raise ValueError(f"indices must be an integer array of shape (n_terms, "
                             f"{basis.n_vars}), got {rows.dtype} of shape {rows.shape}")
        if np.any(rows < 0):
            raise ValueError("indices must be non-negative degrees")
        if np.any(rows[0] != 0):
            raise ValueError("the first multi-index must be the constant term (all zeros)")
        if np.unique(rows, axis=0).shape[0] != rows.shape[0]:
            raise ValueError("indices must be distinct rows")
        rows = np.array(rows, dtype=np.int64)
        rows.setflags(write=False)
        basis.order = int(rows.sum(axis=1).max())
        basis.truncation = "custom"
        basis._set_indices(rows)
        return basis

    def _set_indices(self, indices: np.ndarray) -> None:
        """Install the multi-index set and the squared norms of its polynomials."""
        self.multi_indices = indices
        self.families = tuple(d.family for d in self.distributions)
        norms = np.ones(self.n_terms)
        for j, family in enumerate(self.families):
            norms *= polynomials.norms(family, self.max_degrees[j], self.normalized)[
                self.multi_indices[:, j]
            ]
        norms.setflags(write=False)
        self.norms = norms
        self._cache: dict = {}

    def derived(self, key: str, build):
        """A value derived from this (immutable) basis, built by ``build()`` on first use
        and kept: triple products, projection grids and operators are computed once."""
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = build()
            return value

    # -- sizes ---------------------------------------------------------------
    @property
    def n_vars(self) -> int:
        """Number of germs ``N_u``."""
        return len(self.distributions)

    @property
    def n_terms(self) -> int:
        """Number of basis polynomials ``N_t + 1``."""
        return self.multi_indices.shape[0]

    @property
    def max_degrees(self) -> np.ndarray:
        """Highest 1-D degree of each variable in the set."""
        return self.multi_indices.max(axis=0)

    @property
    def degrees(self) -> np.ndarray:
        """Total degree of each basis polynomial."""
        return self.multi_indices.sum(axis=1)

    # -- germ <-> physical ---------------------------------------------------
    def as_points(self, points) -> np.ndarray:
        """``points`` as an array ``(n, n_vars)`` (a 1-D array is n points of a one-variable
        basis, or one point of several variables)."""
        points = np.asarray(points, dtype=float)
        if points.ndim == 1 and self.n_vars == 1:
            points = points[:, None]
        elif points.ndim == 0 and self.n_vars == 1:
            points = points.reshape(1, 1)
        if points.ndim != 2 or points.shape[1] != self.n_vars:
            raise ValueError(
                f"points must have shape (n_points, {self.n_vars}), got {points.shape}"
            )
        return points

    def to_physical(self, germ) -> np.ndarray:
        """Map germ points ``(n_points, n_vars)`` to physical values, column by column."""
        germ = self.as_points(germ)
        return np.column_stack([d.to_physical(germ[:, j])
                                for j, d in enumerate(self.distributions)])

    def to_germ(self, values) -> np.ndarray:
        """Map physical points ``(n_points, n_vars)`` to germ values, column by column."""
        values = self.as_points(values)
        return np.column_stack([d.to_germ(values[:, j]) for j, d in enumerate(self.distributions)])

    def sample_germ(self, n: int, rng=None) -> np.ndarray:
        """Draw ``n`` independent germ points, shape ``(n, n_vars)``, from one generator."""
        rng = np.random.default_rng(rng)
        return np.column_stack([d.sample_germ(n, rng) for d in self.distributions])

    # -- evaluation ----------------------------------------------------------
    def evaluate(self, germ) -> np.ndarray:
        """All basis polynomials at germ points.

        Parameters
        ----------
        germ : array_like, shape (n_points, n_vars)
            Germ values ``ζ``; shape ``(n_points,)`` is accepted for one variable.

        Returns
        -------
        ndarray, shape (n_points, n_terms)
            ``Λ_i(ζ_k)`` (the design matrix).
        """
        germ = self.as_points(germ)
        n = germ.shape[0]
        table = np.ones((self.n_vars, int(self.max_degrees.max(initial=0)) + 1, n))
        for j, family in enumerate(self.families):
            top = int(self.max_degrees[j])
            if top:
                table[j, :top + 1] = polynomials.evaluate(family, top, germ[:, j],
                                                          self.normalized)
        values = np.ones((self.n_terms, n))
        # λ_0 = 1 exactly in every standardisation, so each term multiplies only its
        # factors of positive degree (with many variables, a few of them), in the order of
        # the variables: the same products as over every factor, bit for bit.
        for terms, variables, degrees in self.derived("factors", self._factors):
            values[terms] *= table[variables, degrees]
        return values.T

    def _factors(self) -> list:
        """``[(terms, variables, degrees), ...]``: slot ``s`` holds, for every term with more
        than ``s`` variables of positive degree, its ``s``-th such variable and degree."""
        rows, columns = np.nonzero(self.multi_indices)        # row-major: variables ascending
        slot = np.arange(rows.size) - np.searchsorted(rows, rows)
        return [(rows[slot == s], columns[slot == s], self.multi_indices[rows, columns][slot == s])
                for s in range(int(slot.max(initial=-1)) + 1)]

    def evaluate_physical(self, values) -> np.ndarray:
        """All basis polynomials at physical points ``(n_points, n_vars)``; see :meth:`evaluate`."""
        return self.evaluate(self.to_germ(values))

    def labels(self, names: Sequence[str] | None = None) -> list[str]:
        """Readable names of the terms, e.g. ``"P2(z1)·P1(z2)"``."""
        names = list(names) if names is not None else [f"z{j + 1}" for j in range(self.n_vars)]
        out = []
        for row in self.multi_indices:
            factors = [f"{n}^{b}" if b > 1 else n for n, b in zip(names, row) if b > 0]
            out.append("·".join(factors) if factors else "1")
        return out

    # -- identity -------------------------------------------------------------
    def _key(self):
        return (self.distributions, self.multi_indices.tobytes(), self.normalized)

    def __eq__(self, other) -> bool:
        return other is self or (isinstance(other, Basis) and other._key() == self._key())

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        dists = ", ".join(repr(d) for d in self.distributions)
        extra = f", q={self.q}" if self.truncation == "hyperbolic" else ""
        return (
            f"Basis([{dists}], order={self.order}, truncation={self.truncation!r}{extra}, "
            f"normalized={self.normalized}; {self.n_terms} terms)"
        )

    def to_dict(self) -> dict:
        """JSON-ready description of the basis."""
        return {
            "distributions": [d.to_dict() for d in self.distributions],
            "families": [str(f) for f in self.families],
            "order": self.order,
            "truncation": self.truncation,
            "q": self.q,
            "normalized": self.normalized,
            "terms": self.n_terms,
            "multi_indices": self.multi_indices.tolist(),
            "norms": self.norms.tolist(),
        }


def as_basis(distributions_or_basis, order=None, **options) -> Basis:
    """Return ``distributions_or_basis`` if it is a :class:`Basis`, else build one."""
    if isinstance(distributions_or_basis, Basis):
        if order is not None and order != distributions_or_basis.order:
            raise ValueError(
                f"order={order!r} given together with a basis of order "
                f"{distributions_or_basis.order}; give one or the other"
            )
        return distributions_or_basis
    if order is None:
        raise ValueError("an order is needed to build a basis from distributions")
    return Basis(distributions_or_basis, order, **options)


def check_same_basis(first: Basis, second: Basis) -> None:
    """Raise :class:`BasisMismatchError` unless the two bases are the same."""
    if first is not second and first != second:
        raise BasisMismatchError(
            f"cannot combine polynomial chaos quantities on different bases: "
            f"{first!r} and {second!r}"
        )
