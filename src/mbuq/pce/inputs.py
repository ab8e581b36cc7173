"""The joint law of the random variables: independent marginals, or marginals coupled by
Gaussian copulas.

A Gaussian copula over variables ``x_1..x_k`` with marginal distributions ``F_j`` and a
correlation matrix ``R`` (of the underlying normals) is the law of

    z = L u,    x_j = F_j^{-1}(Φ(z_j)),    L Lᵀ = R (Cholesky), u ~ N(0, I),

the Nataf / Rosenblatt transformation (docs/theory.md, "Correlated inputs"). The
independent standard normals ``u`` are the *germs* of the copula's variables: their
basis is the Hermite one, whatever the marginals, so every method (quadrature, sampling,
Galerkin) works on independent germs and the physical values come from the map above.
For normal marginals ``x_j = μ_j + σ_j z_j`` exactly: the joint law is the multivariate
normal with correlation ``R``. A variable outside every copula keeps its own germ (its
Askey family), exactly as without a copula.

Because ``L`` is lower triangular, germ ``u_1`` carries all of ``x_1``, ``u_2`` the part
of ``x_2`` not explained by ``x_1``, and so on in the order of the variables: Sobol
indices computed on the germs are indices of these independent parts (the first variable
of a group gets its full effect, a later one its effect beyond the earlier ones), not of
the correlated variables themselves; results say so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from ..errors import DistributionError
from .distributions import Distribution, Normal, Uniform
from .expansion import PolynomialChaos
from .polynomials import evaluate
from .quadrature import MAX_TENSOR_NODES, smolyak_grid, tensor_grid

__all__ = ["GaussianCopula", "InputLaw", "check_correlation"]

#: The smallest eigenvalue a correlation matrix may have: below it, the Cholesky factor's
#: condition number (and the germs' amplification of rounding) exceeds ~1e8.
MIN_EIGENVALUE = 1e-8
#: Gauss–Hermite nodes per variable (at least) of the projection of a non-normal coupled
#: input on the basis (:meth:`InputLaw.expansions`).
PROJECTION_NODES = 40
#: How far from exact symmetry, and from a unit diagonal, a correlation matrix may be.
SYMMETRY_TOLERANCE = 1e-12


def check_correlation(matrix, size: int) -> np.ndarray:
    """``matrix`` as a ``(size, size)`` correlation matrix, or a ``ValueError`` saying
    what is wrong: its shape, a non-finite entry, an entry outside [-1, 1], a diagonal
    entry that is not 1, asymmetry, or not being positive definite (its smallest
    eigenvalue)."""
    try:
        array = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"expected a {size}x{size} matrix of numbers (a list of {size} "
                         f"lists of {size} numbers)") from None
    if array.shape != (size, size):
        raise ValueError(f"expected a {size}x{size} matrix (one row and column per "
                         f"variable), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        i, j = np.argwhere(~np.isfinite(array))[0]
        raise ValueError(f"entry [{i}][{j}] is {array[i, j]}: expected a finite number")
    off = np.abs(np.diag(array) - 1.0) > SYMMETRY_TOLERANCE
    if np.any(off):
        i = int(np.flatnonzero(off)[0])
        raise ValueError(f"diagonal entry [{i}][{i}] = {array[i, i]:g}: a correlation "
                         "matrix has ones on its diagonal")
    if np.any(np.abs(array) > 1.0):
        i, j = np.argwhere(np.abs(array) > 1.0)[0]
        raise ValueError(f"entry [{i}][{j}] = {array[i, j]:g} is outside [-1, 1]")
    asymmetric = np.abs(array - array.T) > SYMMETRY_TOLERANCE
    if np.any(asymmetric):
        i, j = np.argwhere(asymmetric)[0]
        raise ValueError(f"not symmetric: entry [{i}][{j}] = {array[i, j]:g} but "
                         f"[{j}][{i}] = {array[j, i]:g}")
    smallest = float(np.linalg.eigvalsh(array)[0])
    if smallest < MIN_EIGENVALUE:
        raise ValueError(f"not positive definite: its smallest eigenvalue is {smallest:.3g} "
                         f"(at least {MIN_EIGENVALUE:g} is needed; a singular matrix makes "
                         "some variable an exact function of the others)")
    return array


@dataclass(frozen=True)
class GaussianCopula:
    """A Gaussian copula over some of the random variables.

    Attributes
    ----------
    variables : tuple of str
        Names of the coupled random variables, in the order of the matrix's rows.
    matrix : tuple of tuple of float
        Correlation of the underlying normals (symmetric positive definite, unit
        diagonal); for normal marginals, the correlation of the variables themselves.
    """

    variables: tuple
    matrix: tuple

    def __post_init__(self):
        if len(set(self.variables)) != len(self.variables):
            raise DistributionError(f"a copula names each variable once, got "
                                    f"{list(self.variables)}")
        try:
            array = check_correlation(self.matrix, len(self.variables))
        except ValueError as exc:
            raise DistributionError(f"correlation matrix of {list(self.variables)}: {exc}") \
                from None
        object.__setattr__(self, "matrix", tuple(tuple(map(float, row)) for row in array))

    @property
    def array(self) -> np.ndarray:
        return np.array(self.matrix, dtype=float)

    def to_dict(self) -> dict:
        return {"variables": list(self.variables), "matrix": [list(r) for r in self.matrix]}


class InputLaw:
    """The joint law of a problem's random variables.

    Parameters
    ----------
    names : sequence of str
        The random variables, in the order of the rows of ``x`` (:meth:`Model.solve`).
    distributions : sequence of Distribution
        Their marginal distributions (physical units).
    copulas : sequence of GaussianCopula
        Groups of variables coupled by a Gaussian copula; each variable in one at most.

    Attributes
    ----------
    germs : tuple of Distribution
        The distributions the polynomial chaos basis is built on, one per variable: the
        marginal itself for an independent variable, the standard normal for a variable
        of a copula. :meth:`transform` maps their values to physical values.
    """

    def __init__(self, names, distributions, copulas=()):
        self.names = tuple(names)
        self.marginals = tuple(distributions)
        self.copulas = tuple(copulas)
        if len(self.names) != len(self.marginals):
            raise ValueError(f"{len(self.names)} names for {len(self.marginals)} distributions")
        position = {name: j for j, name in enumerate(self.names)}
        self.groups = []
        seen: dict = {}
        for copula in self.copulas:
            unknown = [v for v in copula.variables if v not in position]
            if unknown:
                raise DistributionError(f"copula over {list(copula.variables)}: {unknown} "
                                        f"are not random variables; expected names among "
                                        f"{list(self.names)}")
            for v in copula.variables:
                if v in seen:
                    raise DistributionError(f"variable {v!r} is in two copulas "
                                            f"({list(seen[v])} and {list(copula.variables)})")
                seen[v] = copula.variables
            # Rows in the variables' own order, so that the Cholesky ordering (which germ
            # carries which part) is the problem's order of the random variables.
            order = sorted(range(len(copula.variables)),
                           key=lambda i: position[copula.variables[i]])
            index = np.array([position[copula.variables[i]] for i in order])
            matrix = copula.array[np.ix_(order, order)]
            self.groups.append((index, np.linalg.cholesky(matrix)))
        standard = Normal(0.0, 1.0)
        self.germs = tuple(standard if name in seen else d
                           for name, d in zip(self.names, self.marginals))
        self.correlated = tuple(name for name in self.names if name in seen)

    @property
    def independent(self) -> bool:
        """True when no variable is coupled: the germs are the marginals themselves."""
        return not self.groups

    def __len__(self) -> int:
        return len(self.names)

    # -- germ values <-> physical values -----------------------------------------------
    def transform(self, values: np.ndarray) -> np.ndarray:
        """Physical values of germ-distribution values ``values`` ``(n_random, ...)``
        (rows: variables; an independent variable's row is returned as given, a copula's
        rows, standard normal ``u``, become ``F_j^{-1}(Φ((L u)_j))``)."""
        if self.independent:
            return values
        values = np.asarray(values, dtype=float)
        out = values.copy()
        for index, factor in self.groups:
            z = np.tensordot(factor, values[index], axes=(1, 0))
            for row, j in enumerate(index):
                out[j] = _from_normal(self.marginals[j], z[row])
        return out

    def physical(self, basis, germ) -> np.ndarray:
        """Physical values ``(n_random, n)``, variables first (the layout a model solves),
        of germ points ``(n, n_random)`` of ``basis`` (built on :attr:`germs`)."""
        return np.ascontiguousarray(self.transform(basis.to_physical(germ).T))

    def inverse(self, values: np.ndarray) -> np.ndarray:
        """The germ-distribution values ``(n_random, ...)`` of physical values: the inverse
        of :meth:`transform`."""
        if self.independent:
            return values
        values = np.asarray(values, dtype=float)
        out = values.copy()
        for index, factor in self.groups:
            z = np.stack([_to_normal(self.marginals[j], values[j]) for j in index])
            shape = z.shape
            u = np.linalg.solve(factor, z.reshape(len(index), -1))
            out[index] = u.reshape(shape)
        return out

    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` physical samples ``(n_random, n)`` from one generator."""
        rng = np.random.default_rng(rng)
        return self.transform(np.array([d.sample(n, rng=rng) for d in self.germs]))

    # -- expansions of the inputs -------------------------------------------------------
    def expansions(self, basis) -> list:
        """The polynomial chaos expansion of every physical input on ``basis`` (built on
        :attr:`germs`), in order, for the intrusive schemes that compute with them.

        Independent variables and normal marginals of a copula are affine in the germs:
        their expansions are exact at order 1. A non-normal marginal of a copula is a
        nonlinear function of its group's germs, projected by a Gauss–Hermite rule over
        that group alone (``2P + 2`` nodes per variable; a Smolyak grid for large groups).
        """
        germs = PolynomialChaos.inputs(basis, physical=True)
        if self.independent or basis.order < 1:
            if basis.order < 1:
                return [PolynomialChaos.constant(d.mean, basis) for d in self.marginals]
            return germs
        out = list(germs)
        for index, factor in self.groups:
            for row, j in enumerate(index):
                marginal = self.marginals[j]
                if isinstance(marginal, Normal):
                    z = sum(factor[row, k] * germs[index[k]] for k in range(row + 1))
                    out[j] = marginal.mean + marginal.std * z
                else:
                    out[j] = _project_group(basis, index, factor, row, marginal)
        return out

    def to_dict(self) -> dict:
        """JSON-ready: the copulas (empty for independent variables)."""
        return {"copulas": [c.to_dict() for c in self.copulas]}


def _from_normal(marginal: Distribution, z: np.ndarray) -> np.ndarray:
    """``F^{-1}(Φ(z))``, exact (affine) for a normal marginal and, for others, through the
    upper tail's survival function where ``Φ(z)`` rounds to 1."""
    if isinstance(marginal, Normal):
        return marginal.mean + marginal.std * z
    z = np.asarray(z, dtype=float)
    if isinstance(marginal, Uniform):
        # Its germ's quantile is affine: 2p - 1 (scipy's generic ppf is 10x slower).
        p = np.where(z <= 0.0, ndtr(z), 1.0 - ndtr(-z))
        return marginal.to_physical(2.0 * p - 1.0)
    germ = marginal.germ
    lower = germ.ppf(ndtr(np.minimum(z, 0.0)))
    upper = germ.isf(ndtr(-np.maximum(z, 0.0))) if hasattr(germ, "isf") \
        else germ.ppf(1.0 - ndtr(-np.maximum(z, 0.0)))
    return marginal.to_physical(np.where(z <= 0.0, lower, upper))


def _to_normal(marginal: Distribution, x: np.ndarray) -> np.ndarray:
    """``Φ^{-1}(F(x))``, the inverse of :func:`_from_normal`."""
    if isinstance(marginal, Normal):
        return (np.asarray(x, dtype=float) - marginal.mean) / marginal.std
    if isinstance(marginal, Uniform):
        xi = marginal.to_germ(x)
        return np.where(xi <= 0.0, ndtri(0.5 * (1.0 + xi)), -ndtri(0.5 * (1.0 - xi)))
    germ = marginal.germ
    xi = marginal.to_germ(x)
    # The ends of a bounded or measured support (F = 0 or 1 there) map to the last
    # finite normal scores, not to infinities.
    tiny = np.finfo(float).tiny
    p = np.maximum(germ.cdf(xi), tiny)
    q = np.maximum(germ.sf(xi) if hasattr(germ, "sf") else 1.0 - p, tiny)
    return np.where(p <= 0.5, ndtri(p), -ndtri(q))


def _project_group(basis, index, factor, row, marginal) -> PolynomialChaos:
    """The expansion of ``F^{-1}(Φ((L u)_row))`` over the germs ``u`` of one group: a
    quadrature projection on the terms of ``basis`` that involve the group's variables
    only (the function does not depend on the others)."""
    indices = basis.multi_indices
    others = np.setdiff1d(np.arange(basis.n_vars), index)
    rows = np.flatnonzero(np.all(indices[:, others] == 0, axis=1))
    sub = indices[rows][:, index]
    degree = int(sub.max(initial=0))
    standard = [Normal(0.0, 1.0)] * len(index)
    # The map is not a polynomial: a rule well beyond the basis's degree keeps the
    # projection's quadrature error far below its truncation error.
    nodes = max(2 * degree + 2, PROJECTION_NODES)
    if nodes ** len(index) <= MAX_TENSOR_NODES:
        grid = tensor_grid(standard, nodes)
    else:
        grid = smolyak_grid(standard, degree + 2)
    u = grid.nodes.T  # (k, n_nodes), germs in the group's order
    values = _from_normal(marginal, np.tensordot(factor[row, :row + 1], u[:row + 1],
                                                 axes=(0, 0)))
    design = np.ones((rows.size, grid.n_nodes))
    family = standard[0].family
    for k in range(len(index)):
        one_d = evaluate(family, degree, u[k], basis.normalized)
        design *= one_d[sub[:, k]]
    coefficients = np.zeros(basis.n_terms)
    coefficients[rows] = design @ (grid.weights * values) / basis.norms[rows]
    return PolynomialChaos(coefficients, basis)

