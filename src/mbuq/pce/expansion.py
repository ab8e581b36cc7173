"""The polynomial chaos expansion: a random array that works inside numpy code."""

from __future__ import annotations

import numpy as np
from numpy.lib.mixins import NDArrayOperatorsMixin

from ..errors import RandomCollapseError
from . import polynomials
from .basis import Basis, check_same_basis

__all__ = ["PolynomialChaos"]


class PolynomialChaos(NDArrayOperatorsMixin):
    """A random array ``R(ζ) = Σ_i r_i Λ_i(ζ)`` on a polynomial chaos basis.

    Arithmetic follows numpy: ``x + y``, ``x * y``, ``np.sin(x)``, ``x @ A``,
    ``np.stack([...])`` all return expansions on the same basis (see
    :mod:`mbuq.pce.algebra` for how each operation is computed and which are
    exact). A random value never collapses to a number silently: ``float(x)``,
    ``bool(x)`` and comparisons raise :class:`~mbuq.errors.RandomCollapseError`.

    Parameters
    ----------
    coefficients : array_like, shape ``(n_terms, *shape)``
        ``r_i``; the leading axis runs over the basis.
    basis : Basis
        The basis, shared (not copied).
    """

    __array_priority__ = 100.0

    def __init__(self, coefficients, basis: Basis):
        if not isinstance(basis, Basis):
            raise TypeError(f"basis must be an mbuq.pce.Basis, got {type(basis).__name__}")
        coefficients = np.asarray(coefficients, dtype=float)
        if coefficients.ndim == 0 or coefficients.shape[0] != basis.n_terms:
            raise ValueError(
                f"coefficients must have shape (n_terms={basis.n_terms}, ...), "
                f"got {coefficients.shape}"
            )
        self.coefficients = coefficients
        self.basis = basis

    # -- construction ---------------------------------------------------------
    @classmethod
    def constant(cls, value, basis: Basis) -> PolynomialChaos:
        """A deterministic value (array) as an expansion: only ``r_0`` is non-zero."""
        value = np.asarray(value, dtype=float)
        coefficients = np.zeros((basis.n_terms,) + value.shape)
        coefficients[0] = value
        return cls(coefficients, basis)

    @classmethod
    def variable(cls, basis: Basis, index: int = 0, physical: bool = True) -> PolynomialChaos:
        """The expansion of one random input: germ ``ζ_index`` or its physical value.

        Every distribution is affine in its germ, so the expansion is exact at
        order 1.
        """
        if not 0 <= index < basis.n_vars:
            raise IndexError(f"variable index {index} out of range for {basis.n_vars} variables")
        if basis.order < 1:
            raise ValueError("a random variable needs a basis of order >= 1, got order 0")
        dist = basis.distributions[index]
        family = dist.family
        lam1 = polynomials.evaluate(family, 1, np.array([0.0, 1.0]), basis.normalized)[1]
        slope = lam1[1] - lam1[0]
        # ζ = mean(ζ) + (λ_1(ζ) - λ_1(mean)) / slope, and λ_1 has zero mean.
        unit = np.zeros(basis.n_vars, dtype=int)
        unit[index] = 1
        row = int(np.flatnonzero((basis.multi_indices == unit).all(axis=1))[0])
        coefficients = np.zeros(basis.n_terms)
        germ_mean = float(dist.germ_mean)
        coefficients[0] = germ_mean
        coefficients[row] = 1.0 / slope
        if physical:
            coefficients *= dist.scale
            coefficients[0] += dist.loc
        return cls(coefficients, basis)

    @classmethod
    def inputs(cls, basis: Basis, physical: bool = True) -> list:
        """The expansions of every random input, in order (:meth:`variable`); on a basis
        of order 0 each is its projection on the constants, its mean (the Galerkin
        arithmetic of order 0 then evaluates a function at the means)."""
        if basis.order < 1:
            return [cls.constant(d.mean if physical else d.germ_mean, basis)
                    for d in basis.distributions]
        return [cls.variable(basis, j, physical) for j in range(basis.n_vars)]

    # -- numpy-like attributes ----------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.coefficients.shape[1:]

    @property
    def ndim(self) -> int:
        return self.coefficients.ndim - 1

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def dtype(self):
        return self.coefficients.dtype

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("len() of a scalar random quantity")
        return self.shape[0]

    def __iter__(self):
        if self.ndim == 0:
            raise TypeError("iteration over a scalar random quantity")
        for index in range(self.shape[0]):
            yield self[index]

    def __getitem__(self, key) -> PolynomialChaos:
        if isinstance(key, PolynomialChaos):
            raise RandomCollapseError("cannot index with a random quantity")
        key = key if isinstance(key, tuple) else (key,)
        return PolynomialChaos(self.coefficients[(slice(None),) + key], self.basis)

    def __setitem__(self, key, value) -> None:
        key = key if isinstance(key, tuple) else (key,)
        if isinstance(value, PolynomialChaos):
            check_same_basis(self.basis, value.basis)
            self.coefficients[(slice(None),) + key] = value.coefficients
        else:
            self.coefficients[(slice(None),) + key] = 0.0
            self.coefficients[(0,) + key] = value

    def reshape(self, *shape) -> PolynomialChaos:
        if len(shape) == 1 and isinstance(shape[0], (tuple, list)):
            shape = tuple(shape[0])
        return PolynomialChaos(self.coefficients.reshape((self.basis.n_terms,) + shape), self.basis)

    def transpose(self, *axes) -> PolynomialChaos:
        axes = tuple(axes[0]) if len(axes) == 1 and isinstance(axes[0], (tuple, list)) else axes
        axes = axes or tuple(range(self.ndim))[::-1]
        return PolynomialChaos(
            self.coefficients.transpose((0,) + tuple(a % self.ndim + 1 for a in axes)), self.basis
        )

    @property
    def T(self) -> PolynomialChaos:
        return self.transpose()

    def sum(self, axis=None) -> PolynomialChaos:
        return np.sum(self, axis=axis)

    def copy(self) -> PolynomialChaos:
        return PolynomialChaos(self.coefficients.copy(), self.basis)

    # -- statistics -----------------------------------------------------------
    @property
    def mean(self) -> np.ndarray:
        """Mean ``E[R] = r_0`` (the constant term), shape ``self.shape``."""
        return self.coefficients[0]

    @property
    def var(self) -> np.ndarray:
        """Variance ``Σ_{i≥1} r_i² c_i²``, shape ``self.shape``."""
        return np.tensordot(self.basis.norms[1:], self.coefficients[1:] ** 2, axes=(0, 0))

    @property
    def std(self) -> np.ndarray:
        """Standard deviation, shape ``self.shape``."""
        return np.sqrt(self.var)

    def _partial_variance(self, rows: np.ndarray) -> np.ndarray:
        weights = np.where(rows, self.basis.norms, 0.0)
        return np.tensordot(weights, self.coefficients**2, axes=(0, 0))

    def _sobol(self, select) -> np.ndarray:
        beta = self.basis.multi_indices
        var = self.var
        out = np.empty((self.basis.n_vars,) + self.shape)
        for j in range(self.basis.n_vars):
            partial = self._partial_variance(select(beta, j))
            with np.errstate(divide="ignore", invalid="ignore"):
                out[j] = np.where(var > 0.0, partial / np.where(var > 0.0, var, 1.0), 0.0)
        return out

    def sobol_first(self) -> np.ndarray:
        """First-order Sobol indices ``S_j``; shape ``(n_vars, *shape)``.

        The share of the variance explained by ``ζ_j`` alone (terms that
        depend on ``ζ_j`` only). A deterministic quantity gets 0.
        """
        def others(beta, j):
            return (beta[:, j] > 0) & (np.delete(beta, j, axis=1).sum(axis=1) == 0)

        return self._sobol(others)

    def sobol_total(self) -> np.ndarray:
        """Total Sobol indices ``S_Tj``; shape ``(n_vars, *shape)``.

        The share of the variance of all terms that involve ``ζ_j``. A
        deterministic quantity gets 0.
        """
        return self._sobol(lambda beta, j: beta[:, j] > 0)

    # -- evaluation -----------------------------------------------------------
    def __call__(self, germ) -> np.ndarray:
        """Values at germ points ``ζ``, shape ``(n_points, *shape)``.

        ``germ`` has shape ``(n_points, n_vars)`` (or ``(n_points,)`` for one variable).
        """
        return np.tensordot(self.basis.evaluate(germ), self.coefficients, axes=(1, 0))

    def evaluate_physical(self, values) -> np.ndarray:
        """Values at physical points ``(n_points, n_vars)`` of the random inputs."""
        return self(self.basis.to_germ(values))

    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` random draws of the quantity, shape ``(n, *shape)``."""
        return self(self.basis.sample_germ(n, rng))

    def to_dict(self, basis: bool = False) -> dict:
        """JSON-ready dict: mean, std, var, coefficients (nested lists), optionally the basis."""
        out = {
            "mean": np.asarray(self.mean).tolist(),
            "std": np.asarray(self.std).tolist(),
            "var": np.asarray(self.var).tolist(),
            "coefficients": self.coefficients.tolist(),
        }
        if basis:
            out["basis"] = self.basis.to_dict()
        return out

    # -- no silent collapse ---------------------------------------------------
    def _collapse(self, what: str):
        raise RandomCollapseError(
            f"{what}() of a random quantity is undefined; use .mean (or .std, .sample()) "
            "to get numbers"
        )

    def __float__(self):
        self._collapse("float")

    def __int__(self):
        self._collapse("int")

    def __complex__(self):
        self._collapse("complex")

    def __index__(self):
        self._collapse("index")

    def __bool__(self):
        raise RandomCollapseError(
            "the truth value of a random quantity is undefined: a branch on it would "
            "take one side for every sample; choose branches from static configuration, "
            "or compare .mean explicitly"
        )

    def __array__(self, dtype=None, copy=None):
        raise RandomCollapseError(
            "a random quantity cannot become a plain ndarray; use .mean, .coefficients, "
            "or np.stack([...]) to build random arrays"
        )

    __hash__ = None

    # -- in-place operators rebind -----------------------------------------------
    # ``x += y`` makes a new expansion and binds it to ``x``; it never writes into
    # coefficients that other expansions may share (an indexed element ``v[0]`` is a
    # view of ``v``, unlike numpy's scalar copy, so writing would change ``v`` too).
    def __iadd__(self, other):
        return self + other

    def __isub__(self, other):
        return self - other

    def __imul__(self, other):
        return self * other

    def __itruediv__(self, other):
        return self / other

    def __ipow__(self, other):
        return self**other

    def __imatmul__(self, other):
        return self @ other

    # -- numpy protocols ------------------------------------------------------
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        return _NUMPY_HANDLERS["ufunc"](ufunc, method, inputs, kwargs)

    def __array_function__(self, func, types, args, kwargs):
        return _NUMPY_HANDLERS["function"](func, types, args, kwargs)

    def __repr__(self) -> str:
        mean = np.array2string(np.asarray(self.mean), precision=6)
        std = np.array2string(np.asarray(self.std), precision=6)
        return (
            f"PolynomialChaos(shape={self.shape}, terms={self.basis.n_terms}, "
            f"mean={mean}, std={std})"
        )


#: The behaviour tables of numpy's protocols (:mod:`mbuq.pce.algebra`, which builds on
#: this module and installs them when ``mbuq.pce`` is imported).
_NUMPY_HANDLERS = {"ufunc": None, "function": None}


def install_numpy_handlers(ufunc_handler, function_handler) -> None:
    """Set the functions behind ``PolynomialChaos.__array_ufunc__`` and
    ``__array_function__`` (called once, by :mod:`mbuq.pce.algebra`)."""
    _NUMPY_HANDLERS["ufunc"], _NUMPY_HANDLERS["function"] = ufunc_handler, function_handler
