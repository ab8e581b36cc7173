"""Intrusive polynomial chaos arithmetic: how each numpy operation acts on expansions.

Operations are grouped in behaviour tables (after pint's ``numpy_func``):

- **linear** (add, subtract, negative, multiply or divide by a deterministic
  value, sums, reshapes, stacking): coefficient by coefficient, *exact*.
- **bilinear** (multiply, matmul, dot, square of random values): the Galerkin
  product with the cached triple-product tensor, i.e. the *exact projection*
  of the product of the two truncated expansions.
- **smooth** (sin, cos, tan, sqrt, exp, log, arctan2, power, division by a
  random value, ...): pseudo-spectral projection — the function is applied at
  the nodes of a quadrature grid and the result projected back onto the
  basis. This is an approximation: it is the projection of ``f(x_P)`` up to
  the quadrature's aliasing error (see :func:`mbuq.pce.quadrature.product_grid`).
- **order-based** (comparisons, maximum, floor, sign, abs, ...): raise
  :class:`~mbuq.errors.RandomCollapseError`; such operations turn a random
  value into a branch, which has no polynomial meaning.

Anything not listed returns ``NotImplemented`` (numpy then raises TypeError).
"""

from __future__ import annotations

import numpy as np

from ..errors import RandomCollapseError
from .basis import Basis, check_same_basis
from .expansion import PolynomialChaos, install_numpy_handlers
from .projection import projection_operator
from .quadrature import MAX_TENSOR_NODES, product_grid, smolyak_grid, tensor_grid
from .triple_product import galerkin_product

__all__ = ["apply_ufunc", "apply_function"]

_LINEAR_UNARY = {"negative", "positive", "conjugate"}
_SMOOTH_UNARY = {
    "sin", "cos", "tan", "arcsin", "arccos", "arctan", "sinh", "cosh", "tanh",
    "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10",
    "log1p", "sqrt", "cbrt", "reciprocal", "deg2rad", "rad2deg", "radians", "degrees",
}
_SMOOTH_BINARY = {"arctan2", "power", "float_power", "hypot"}
_ORDER_BASED = {
    "greater", "greater_equal", "less", "less_equal", "equal", "not_equal",
    "maximum", "minimum", "fmax", "fmin", "floor", "ceil", "trunc", "rint", "sign",
    "absolute", "fabs", "heaviside", "logical_and", "logical_or", "logical_not",
    "logical_xor", "isfinite", "isnan", "isinf", "signbit", "remainder", "fmod",
    "floor_divide", "mod", "divmod",
}


def _common_basis(values) -> Basis:
    basis = None
    for value in values:
        if isinstance(value, PolynomialChaos):
            if basis is None:
                basis = value.basis
            else:
                check_same_basis(basis, value.basis)
    return basis


def _lift(coefficients: np.ndarray, ndim: int) -> np.ndarray:
    """Insert axes after the term axis so the trailing shape has ``ndim`` dimensions."""
    missing = ndim - (coefficients.ndim - 1)
    if missing <= 0:
        return coefficients
    return coefficients.reshape(coefficients.shape[:1] + (1,) * missing + coefficients.shape[1:])


def _coefficients(value, basis: Basis, ndim: int) -> np.ndarray:
    """Coefficients of a random or deterministic value, lifted to ``ndim`` trailing dims."""
    if isinstance(value, PolynomialChaos):
        return _lift(value.coefficients, ndim)
    value = np.asarray(value, dtype=float)
    coefficients = np.zeros((basis.n_terms,) + value.shape)
    coefficients[0] = value
    return _lift(coefficients, ndim)


def _ndim(value) -> int:
    return value.ndim if isinstance(value, PolynomialChaos) else np.ndim(value)


# -- pseudo-spectral projection --------------------------------------------------
def _projection(basis: Basis) -> tuple:
    """``(grid, design, projector)`` of the pseudo-spectral arithmetic on ``basis``, built
    once per basis; ``c_i = Σ_k P[i, k] f(ζ_k)``.

    The grid (:func:`~mbuq.pce.quadrature.product_grid`) has ``2 p_j + 1`` Gauss nodes in
    variable ``j``, exact to degree ``4 p_j + 1``: enough to project exactly any polynomial
    of degree up to three in the expansions (e.g. ``x**3``), which keeps the aliasing error
    of smooth functions far below their truncation error; beyond 20 000 nodes, a Smolyak
    grid of level ``2 P`` (exact to total degree ``4P + 1``).
    """

    def build():
        grid = product_grid(basis, 2 * basis.order)
        return (grid, *projection_operator(basis, grid))

    return basis.derived("projection", build)


def _active_projection(basis: Basis, active: np.ndarray) -> tuple:
    """``(terms, design, projector)`` of the pseudo-spectral arithmetic restricted to the
    variables ``active`` (bool per variable): the terms of degree 0 in every other
    variable, a grid over the active variables only (the same rule, per variable, as
    :func:`_projection`), and its design and projector for those terms. Built once per
    basis and subset."""

    def build():
        terms = np.flatnonzero(np.all(basis.multi_indices[:, ~active] == 0, axis=1))
        if not np.any(active):  # a constant: its one term, at one node
            return terms, np.ones((1, 1)), np.ones((1, 1))
        sub = [d for d, a in zip(basis.distributions, active) if a]
        counts = 2 * basis.max_degrees[active] + 1
        if np.prod(counts.astype(float)) <= MAX_TENSOR_NODES:
            grid = tensor_grid(sub, counts)
        else:
            grid = smolyak_grid(sub, 2 * basis.order)
        # Degree-0 factors are 1 whatever the inactive germs are: evaluate there at 0.
        points = np.zeros((grid.nodes.shape[0], basis.n_vars))
        points[:, active] = grid.nodes
        design = basis.evaluate(points)[:, terms]
        projector = (design * grid.weights[:, None]).T / basis.norms[terms, None]
        return terms, design, projector

    return basis.derived(("projection", active.tobytes()), build)


def _active_variables(inputs, basis: Basis) -> np.ndarray:
    """Which variables the random inputs depend on (a term with a non-zero coefficient
    of positive degree in them), bool per variable."""
    used = np.zeros(basis.n_terms, dtype=bool)
    for value in inputs:
        if isinstance(value, PolynomialChaos):
            c = value.coefficients
            used |= np.any(c.reshape(c.shape[0], -1) != 0, axis=1)
    return np.any(basis.multi_indices[used] > 0, axis=0)


def _pseudo_spectral(func, inputs, basis: Basis) -> PolynomialChaos:
    ndim = max(_ndim(v) for v in inputs)
    active = _active_variables(inputs, basis)
    # A function of some variables only is projected on a grid over those: sin(q2) of an
    # encoder offset is a one-dimensional projection, not one over every variable.
    terms, design, operator = (_active_projection(basis, active) if not np.all(active)
                               else (None, *_projection(basis)[1:]))
    values = []
    for v in inputs:
        if isinstance(v, PolynomialChaos):
            c = v.coefficients if terms is None else v.coefficients[terms]
            values.append(_lift(np.tensordot(design, c, axes=(1, 0)), ndim))
        else:
            values.append(np.asarray(v, dtype=float))
    with np.errstate(all="ignore"):
        result = func(*values)
    if not np.all(np.isfinite(result)):
        name = getattr(func, "__name__", str(func))
        raise FloatingPointError(
            f"{name} of a random quantity is not finite at some quadrature nodes "
            "(argument outside the function's domain somewhere in the parameter support)"
        )
    projected = np.tensordot(operator, result, axes=(1, 0))
    if terms is None:
        return PolynomialChaos(projected, basis)
    coefficients = np.zeros((basis.n_terms,) + projected.shape[1:])
    coefficients[terms] = projected
    return PolynomialChaos(coefficients, basis)


# -- ufuncs ----------------------------------------------------------------------
def apply_ufunc(ufunc, method, inputs, kwargs):
    """``__array_ufunc__`` of :class:`PolynomialChaos`, dispatched by behaviour table."""
    name = ufunc.__name__
    if name in _ORDER_BASED:
        raise RandomCollapseError(
            f"np.{name} is order-based and undefined for random quantities; "
            "apply it to .mean or to samples instead"
        )
    if kwargs.get("out") is not None:
        _refuse_out(name, kwargs["out"])
    if method != "__call__" or kwargs.get("where", True) is not True:
        return NotImplemented
    if any(not isinstance(v, (PolynomialChaos, np.ndarray, float, int, np.number, list, tuple))
           for v in inputs):
        return NotImplemented
    basis = _common_basis(inputs)
    ndim = max(_ndim(v) for v in inputs)

    if name in _LINEAR_UNARY:
        return PolynomialChaos(ufunc(inputs[0].coefficients), basis)
    if name in ("add", "subtract"):
        a, b = (_coefficients(v, basis, ndim) for v in inputs)
        return PolynomialChaos(ufunc(a, b), basis)
    if name == "multiply":
        a, b = inputs
        if isinstance(a, PolynomialChaos) and isinstance(b, PolynomialChaos):
            return PolynomialChaos(
                galerkin_product(basis, _lift(a.coefficients, ndim), _lift(b.coefficients, ndim)),
                basis,
            )
        random, constant = (a, b) if isinstance(a, PolynomialChaos) else (b, a)
        return PolynomialChaos(_lift(random.coefficients, ndim) * np.asarray(constant, float),
                               basis)
    if name == "square":
        x = inputs[0]
        return PolynomialChaos(galerkin_product(basis, x.coefficients, x.coefficients), basis)
    if name in ("divide", "true_divide"):
        a, b = inputs
        if not isinstance(b, PolynomialChaos):
            return PolynomialChaos(_lift(a.coefficients, ndim) / np.asarray(b, float), basis)
        return _pseudo_spectral(np.divide, inputs, basis)
    if name == "matmul":
        return _matmul(*inputs)
    if name in _SMOOTH_UNARY or name in _SMOOTH_BINARY:
        return _pseudo_spectral(ufunc, inputs, basis)
    return NotImplemented


def _refuse_out(name: str, out) -> None:
    """``out=`` (and so ``a += x`` on an ndarray): a random result has nowhere to go."""
    targets = out if isinstance(out, tuple) else (out,)
    if any(not isinstance(t, PolynomialChaos) for t in targets):
        raise RandomCollapseError(
            f"np.{name}: a random result cannot be stored in a plain ndarray (out=, or "
            "'a += x' with an ndarray a); write 'a = a + x', or build the array with np.stack"
        )
    raise TypeError(
        f"np.{name}: out= is not supported for polynomial chaos quantities; assign the "
        "result instead (in-place operators such as 'x += y' rebind x to a new expansion)"
    )


def _matmul(a, b):
    # Through elementwise products and a sum: the sum is linear, so this equals
    # the Galerkin matmul, and vectors follow numpy's promotion rules.
    a_vector, b_vector = _ndim(a) == 1, _ndim(b) == 1
    if _ndim(a) == 0 or _ndim(b) == 0:
        raise ValueError("matmul: input operand does not have enough dimensions")
    a = a[None, :] if a_vector else a
    b = b[:, None] if b_vector else b
    a_expanded = _expand(a, -1)
    b_expanded = _expand(b, -3)
    product = np.multiply(a_expanded, b_expanded)
    out = np.sum(product, axis=-2)
    if a_vector:
        out = out[..., 0, :]
    if b_vector:
        out = out[..., 0]
    return out


def _expand(value, axis):
    if isinstance(value, PolynomialChaos):
        return np.expand_dims(value, axis)
    return np.expand_dims(np.asarray(value, dtype=float), axis)


# -- array functions --------------------------------------------------------------
def _axis_on_coefficients(axis, ndim):
    if axis is None:
        return tuple(range(1, ndim + 1))
    if isinstance(axis, tuple):
        return tuple(a % ndim + 1 for a in axis)
    return axis % ndim + 1


def _sum(a, axis=None, keepdims=False, **unused):
    return PolynomialChaos(
        np.sum(a.coefficients, axis=_axis_on_coefficients(axis, a.ndim), keepdims=keepdims), a.basis
    )


def _mean(a, axis=None, keepdims=False, **unused):
    return PolynomialChaos(
        np.mean(a.coefficients, axis=_axis_on_coefficients(axis, a.ndim), keepdims=keepdims),
        a.basis,
    )


def _join(func, arrays, axis=0, **unused):
    arrays = list(arrays)
    basis = _common_basis(arrays)
    ndim = max(_ndim(v) for v in arrays)
    coefficient_arrays = [_coefficients(v, basis, _ndim(v)) for v in arrays]
    out_ndim = ndim + (1 if func is np.stack else 0)
    return PolynomialChaos(func(coefficient_arrays, axis=axis % out_ndim + 1), basis)


def _stack(arrays, axis=0, **unused):
    return _join(np.stack, arrays, axis)


def _concatenate(arrays, axis=0, **unused):
    return _join(np.concatenate, arrays, axis)


def _reshape(a, *args, **kwargs):
    shape = kwargs.get("newshape", kwargs.get("shape", args[0] if args else None))
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    return a.reshape(shape)


def _transpose(a, axes=None):
    return a.transpose(axes) if axes is not None else a.transpose()


def _moveaxis(a, source, destination):
    src = np.atleast_1d(source) % a.ndim + 1
    dst = np.atleast_1d(destination) % a.ndim + 1
    return PolynomialChaos(np.moveaxis(a.coefficients, tuple(src), tuple(dst)), a.basis)


def _swapaxes(a, axis1, axis2):
    return PolynomialChaos(
        np.swapaxes(a.coefficients, axis1 % a.ndim + 1, axis2 % a.ndim + 1), a.basis
    )


def _expand_dims(a, axis):
    return PolynomialChaos(np.expand_dims(a.coefficients, axis % (a.ndim + 1) + 1), a.basis)


def _squeeze(a, axis=None):
    axis = tuple(range(1, a.ndim + 1)) if axis is None else _axis_on_coefficients(axis, a.ndim)
    axis = tuple(ax for ax in np.atleast_1d(axis) if a.coefficients.shape[ax] == 1)
    return PolynomialChaos(np.squeeze(a.coefficients, axis=axis), a.basis)


def _broadcast_to(a, shape, **unused):
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    # Align the trailing shape with numpy's rules before broadcasting: the term
    # axis must not take part (coefficients (n, 3) -> (n, 1, 3) for shape (4, 3)).
    coefficients = _lift(a.coefficients, len(shape))
    return PolynomialChaos(
        np.broadcast_to(coefficients, (a.basis.n_terms,) + shape).copy(), a.basis
    )


def _dot(a, b, out=None):
    if _ndim(a) == 0 or _ndim(b) == 0:
        return np.multiply(a, b)
    return _matmul(a, b)


def _where(condition, x, y):
    if isinstance(condition, PolynomialChaos):
        raise RandomCollapseError("np.where with a random condition is order-based and undefined")
    basis = _common_basis([x, y])
    ndim = max(_ndim(x), _ndim(y), np.ndim(condition))
    a, b = _coefficients(x, basis, ndim), _coefficients(y, basis, ndim)
    return PolynomialChaos(np.where(np.asarray(condition, bool), a, b), basis)


def _zeros_like(a, *args, **kwargs):
    return PolynomialChaos(np.zeros_like(a.coefficients), a.basis)


def _ones_like(a, *args, **kwargs):
    return PolynomialChaos.constant(np.ones(a.shape), a.basis)


_FUNCTIONS = {
    np.sum: _sum,
    np.mean: _mean,
    np.stack: _stack,
    np.concatenate: _concatenate,
    np.reshape: _reshape,
    np.transpose: _transpose,
    np.moveaxis: _moveaxis,
    np.swapaxes: _swapaxes,
    np.expand_dims: _expand_dims,
    np.squeeze: _squeeze,
    np.broadcast_to: _broadcast_to,
    np.dot: _dot,
    np.where: _where,
    np.zeros_like: _zeros_like,
    np.ones_like: _ones_like,
}


# Array functions that order, select or compare values: undefined for random values.
_ORDER_BASED_FUNCTIONS = {
    getattr(np, name) for name in (
        "max", "min", "amax", "amin", "nanmax", "nanmin", "ptp", "sort", "argsort",
        "argmax", "argmin", "nanargmax", "nanargmin", "clip", "median", "nanmedian",
        "percentile", "nanpercentile", "quantile", "nanquantile", "partition", "argpartition",
        "round", "around", "fix", "unique", "searchsorted", "isclose", "allclose",
        "array_equal", "array_equiv", "any", "all", "nonzero", "count_nonzero",
        "argwhere", "flatnonzero", "lexsort", "piecewise", "select",
    ) if hasattr(np, name)
}


def apply_function(func, types, args, kwargs):
    """``__array_function__`` of :class:`PolynomialChaos`: the table above, else NotImplemented."""
    handler = _FUNCTIONS.get(func)
    if handler is None:
        if func in _ORDER_BASED_FUNCTIONS:
            raise RandomCollapseError(
                f"np.{func.__name__} is order-based and undefined for random quantities; "
                "apply it to .mean or to samples instead"
            )
        return NotImplemented
    return handler(*args, **kwargs)


install_numpy_handlers(apply_ufunc, apply_function)
