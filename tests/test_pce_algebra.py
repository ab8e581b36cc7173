"""Intrusive polynomial chaos arithmetic (mbuq.pce.algebra, PolynomialChaos in numpy code).

References:
- linear operations: the same operation on the *values* of the expansions at
  random germ points (an expansion is a function of ζ; (x + y)(ζ) must be
  x(ζ) + y(ζ)), with hypothesis generating coefficients and constants;
- products: the exact pointwise product (inputs of degree ≤ P/2, whose
  product lies in the basis), and the exact projection of the product of two
  expansions by a Gauss rule of enough nodes;
- the triple-product tensor: brute-force dense quadrature with
  scipy.special.roots_* rules;
- smooth functions: the exact function of the inputs, in L2 by a 30-node
  scipy.special.roots_* tensor rule, as the order grows (rate of convergence).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mbuq
from mbuq.errors import BasisMismatchError, RandomCollapseError
from mbuq.pce import Basis, PolynomialChaos, project
from mbuq.pce.triple_product import galerkin_matrix, galerkin_product, triple_product
from reference.scipy_rules import scipy_tensor_rule as scipy_rule

BASIS = Basis([mbuq.Uniform(1.0, 2.0), mbuq.Normal(0.5, 0.2), mbuq.Beta(2.0, 3.0)], 4)
POINTS = BASIS.sample_germ(17, rng=99)
N = BASIS.n_terms

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
nonzero = st.floats(0.1, 10, allow_nan=False) | st.floats(-10, -0.1, allow_nan=False)
shapes = st.sampled_from([(), (3,), (2, 3), (2, 1, 3)])


def coefficient_arrays(shape):
    return arrays(float, (N,) + shape, elements=finite)


def pc_of(shape):
    return coefficient_arrays(shape).map(lambda c: PolynomialChaos(c, BASIS))


def close(a, b, scale=1.0):
    # Rounding only; the floor keeps subnormal results (c² x.var, c ~ 1e-157) comparable.
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale + 1e-300)


def exact(a, b):
    # An evaluation of a reshaped or stacked expansion is the same sum over the basis, but
    # numpy (2.4) may take it in another order for another memory layout: equal to a few
    # ulps of the largest term.
    b = np.asarray(b)
    np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14 * np.abs(b).max(initial=0) + 1e-300)


HYPOTHESIS = settings(max_examples=40, deadline=None)


# -- linear operations: exact ---------------------------------------------------------------
@HYPOTHESIS
@given(data=st.data(), shape=shapes)
def test_addition_subtraction_negation(data, shape):
    x, y = data.draw(pc_of(shape)), data.draw(pc_of(shape))
    scale = np.abs(x(POINTS)).max(initial=1) + np.abs(y(POINTS)).max(initial=1)
    close((x + y)(POINTS), x(POINTS) + y(POINTS), scale)
    close((x - y)(POINTS), x(POINTS) - y(POINTS), scale)
    close((-x)(POINTS), -x(POINTS), scale)
    close((+x)(POINTS), x(POINTS), scale)
    close(np.add(x, y)(POINTS), x(POINTS) + y(POINTS), scale)
    close(np.subtract(y, x)(POINTS), y(POINTS) - x(POINTS), scale)


@HYPOTHESIS
@given(data=st.data(), shape=shapes, c=finite, d=nonzero)
def test_deterministic_constants(data, shape, c, d):
    x = data.draw(pc_of(shape))
    values = x(POINTS)
    scale = (1 + abs(c)) * (np.abs(values).max(initial=1) + 1)
    close((c * x)(POINTS), c * values, scale)
    close((x * c)(POINTS), c * values, scale)
    close((x + c)(POINTS), values + c, scale)
    close((c - x)(POINTS), c - values, scale)
    close((x / d)(POINTS), values / d, scale / abs(d))
    # Constant arrays broadcast like numpy.
    array = data.draw(arrays(float, shape[-1:] if shape else (), elements=finite))
    close((x + array)(POINTS), values + array, scale * 10)
    close((array * x)(POINTS), values * array, scale * 10)
    close((x - np.asarray(array))(POINTS), values - array, scale * 10)
    # The mean moves with the constant; the variance does not.
    close((x + c).mean, x.mean + c, scale)
    close((x + c).var, x.var, np.max(x.var, initial=1))
    close((c * x).var, c**2 * x.var, c**2 * np.max(x.var, initial=1))


@HYPOTHESIS
@given(data=st.data())
def test_stacking_indexing_reshaping(data):
    x, y = data.draw(pc_of((2, 3))), data.draw(pc_of((2, 3)))
    vx, vy = x(POINTS), y(POINTS)  # (n_points, 2, 3)
    # Equal to rounding: numpy may sum the stacked evaluation in another order (1 ulp).
    close(np.stack([x, y])(POINTS), np.stack([vx, vy], axis=1), np.abs(vx).max())
    close(np.stack([x, y], axis=-1)(POINTS), np.stack([vx, vy], axis=-1), np.abs(vx).max())
    close(np.concatenate([x, y], axis=1)(POINTS), np.concatenate([vx, vy], axis=2),
          np.abs(vx).max() + np.abs(vy).max())
    exact(x[1](POINTS), vx[:, 1])
    exact(x[:, 2](POINTS), vx[:, :, 2])
    exact(x[1, ::-1](POINTS), vx[:, 1, ::-1])
    exact(x.reshape(3, 2)(POINTS), vx.reshape(-1, 3, 2))
    exact(np.reshape(x, 6)(POINTS), vx.reshape(-1, 6))
    exact(x.T(POINTS), np.swapaxes(vx, 1, 2))
    exact(np.transpose(x)(POINTS), np.swapaxes(vx, 1, 2))
    exact(np.moveaxis(x, 0, -1)(POINTS), np.moveaxis(vx, 1, -1))
    exact(np.swapaxes(x, 0, 1)(POINTS), np.swapaxes(vx, 1, 2))
    exact(np.expand_dims(x, 1)(POINTS), vx[:, :, None, :])
    exact(np.squeeze(np.expand_dims(x, 0))(POINTS), vx)
    exact(np.broadcast_to(x[0], (4, 3))(POINTS),
                                  np.broadcast_to(vx[:, None, 0], (17, 4, 3)))
    scale = np.abs(vx).max(initial=1) * 6
    close(np.sum(x)(POINTS), vx.sum(axis=(1, 2)), scale)
    close(np.sum(x, axis=0)(POINTS), vx.sum(axis=1), scale)
    close(x.sum(axis=-1)(POINTS), vx.sum(axis=2), scale)
    close(np.mean(x, axis=1)(POINTS), vx.mean(axis=2), scale)
    condition = np.array([True, False, True])
    exact(np.where(condition, x, y)(POINTS), np.where(condition, vx, vy))
    assert len(x) == 2 and x.shape == (2, 3) and x.ndim == 2 and x.size == 6
    exact(np.stack(list(x))(POINTS), vx)


def test_setitem_copy_and_like():
    x = PolynomialChaos(np.arange(N * 3, dtype=float).reshape(N, 3), BASIS)
    y = x.copy()
    y[1] = 5.0  # a deterministic value: constant term only
    np.testing.assert_array_equal(y.coefficients[:, 1], [5.0] + [0.0] * (N - 1))
    np.testing.assert_array_equal(x.coefficients[0, 1], 1.0)  # the copy is independent
    y[2] = x[0]
    np.testing.assert_array_equal(y.coefficients[:, 2], x.coefficients[:, 0])
    np.testing.assert_array_equal(np.zeros_like(x).coefficients, 0.0)
    np.testing.assert_array_equal(np.ones_like(x)(POINTS), 1.0)
    other = Basis([mbuq.Uniform(1.0, 2.0)], 2)
    with pytest.raises(BasisMismatchError):
        y[0] = PolynomialChaos(np.ones(3), other)


# -- products: exact projection of the product ------------------------------------------------
def low_degree(shape, max_degree):
    mask = (BASIS.degrees <= max_degree).reshape((N,) + (1,) * len(shape))
    return coefficient_arrays(shape).map(lambda c: PolynomialChaos(c * mask, BASIS))


@HYPOTHESIS
@given(data=st.data(), shape=shapes)
def test_product_of_low_degree_expansions_is_exact(data, shape):
    # Degree ≤ P/2 each: the product has degree ≤ P and lies in the basis.
    x = data.draw(low_degree(shape, BASIS.order // 2))
    y = data.draw(low_degree(shape, BASIS.order // 2))
    scale = (np.abs(x(POINTS)).max(initial=1) + 1) * (np.abs(y(POINTS)).max(initial=1) + 1)
    close((x * y)(POINTS), x(POINTS) * y(POINTS), scale)
    close(np.multiply(y, x)(POINTS), x(POINTS) * y(POINTS), scale)
    close((x**2)(POINTS), x(POINTS) ** 2, scale * scale)
    close(np.square(x)(POINTS), x(POINTS) ** 2, scale * scale)


def l2_distance(x: PolynomialChaos, y: PolynomialChaos) -> np.ndarray:
    """‖x - y‖ in L2 of the germs' density, per element."""
    return np.sqrt(np.tensordot(BASIS.norms, (x.coefficients - y.coefficients) ** 2, axes=(0, 0)))


def l2_size(x: PolynomialChaos) -> np.ndarray:
    return np.sqrt(np.tensordot(BASIS.norms, x.coefficients**2, axes=(0, 0)))


@HYPOTHESIS
@given(data=st.data())
def test_product_is_the_projection_of_the_product(data):
    x, y = data.draw(pc_of((2,))), data.draw(pc_of((2,)))
    # 2P + 1 nodes per variable integrate x·y·Λ_k (degree 3P) exactly.
    rule = mbuq.pce.tensor_grid(BASIS.distributions, 2 * BASIS.order + 1)
    exact = project(lambda z: x(z) * y(z), BASIS, quadrature=rule, space="germ")
    # Rounding only: relative to the size of the result, or of the factors when the
    # projection of the product vanishes (orthogonal factors leave ~1e-16 noise).
    factors = np.abs(x.coefficients).max(axis=0) * np.abs(y.coefficients).max(axis=0)
    np.testing.assert_array_less(l2_distance(x * y, exact),
                                 1e-11 * (l2_size(exact) + factors) + 1e-300)
    # x**2 (pseudo-spectral) and x*x (Galerkin) agree: both exact projections.
    np.testing.assert_array_less(l2_distance(x**2, x * x), 1e-11 * l2_size(x * x) + 1e-300)
    # x**3 is the exact projection of the cube (its rule is exact to degree 4P + 1).
    rule = mbuq.pce.tensor_grid(BASIS.distributions, 2 * BASIS.order + 2)
    cube = project(lambda z: x(z) ** 3, BASIS, quadrature=rule, space="germ")
    np.testing.assert_array_less(l2_distance(x**3, cube), 1e-11 * l2_size(cube) + 1e-300)


def test_mean_and_variance_of_a_product_of_independent_variables():
    # x1 x2 with independent inputs: E = μ1 μ2, Var = σ1²σ2² + μ1²σ2² + μ2²σ1².
    x1 = PolynomialChaos.variable(BASIS, 0)
    x2 = PolynomialChaos.variable(BASIS, 1)
    (m1, v1), (m2, v2) = [(d.mean, d.var) for d in BASIS.distributions[:2]]
    np.testing.assert_allclose((x1 * x2).mean, m1 * m2, rtol=1e-14)
    np.testing.assert_allclose((x1 * x2).var, v1 * v2 + m1**2 * v2 + m2**2 * v1, rtol=1e-13)


@HYPOTHESIS
@given(data=st.data())
def test_matmul_exact(data):
    a = data.draw(low_degree((2, 3), BASIS.order // 2))
    v = data.draw(low_degree((3,), BASIS.order // 2))
    m = data.draw(arrays(float, (4, 2), elements=finite))
    va, vv = a(POINTS), v(POINTS)
    scale = (np.abs(va).max(initial=1) + 1) * (np.abs(vv).max(initial=1) + 1) * 3
    close((a @ v)(POINTS), np.einsum("nij,nj->ni", va, vv), scale)
    close(np.matmul(a, v)(POINTS), np.einsum("nij,nj->ni", va, vv), scale)
    close(np.dot(a, v)(POINTS), np.einsum("nij,nj->ni", va, vv), scale)
    close((v @ v)(POINTS), np.einsum("nj,nj->n", vv, vv), scale * scale)
    # Deterministic matrices: linear, exact for any degree.
    b = data.draw(pc_of((2, 3)))
    vb = b(POINTS)
    big = (np.abs(m).max(initial=1) + 1) * (np.abs(vb).max(initial=1) + 1) * 3
    close((m @ b)(POINTS), np.einsum("ki,nij->nkj", m, vb), big)
    close((b @ np.ones(3))(POINTS), vb.sum(axis=2), big)
    assert (a @ v).shape == (2,) and (m @ b).shape == (4, 3)


# -- the triple-product tensor ---------------------------------------------------------------------


@pytest.mark.parametrize("normalized", [False, True])
@pytest.mark.parametrize(
    "dists, order",
    [
        ([mbuq.Uniform(0, 1), mbuq.Normal(0, 1)], 4),
        ([mbuq.Beta(2.0, 5.0), mbuq.Exponential(1.0), mbuq.Gamma(2.5, 1.0)], 3),
        ([mbuq.Beta(0.5, 0.5)], 6),
    ],
)
def test_triple_product_against_dense_quadrature(dists, order, normalized):
    basis = Basis(dists, order, normalized=normalized)
    nodes, weights = scipy_rule(dists, (3 * order) // 2 + 2)  # exact to degree ≥ 3P
    values = basis.evaluate(nodes)  # (n_nodes, n_terms)
    brute = np.einsum("ni,nj,nk,n->ijk", values, values, values, weights)
    tensor = triple_product(basis)
    root = np.sqrt(basis.norms)
    size = root[:, None, None] * root[None, :, None] * root[None, None, :]
    np.testing.assert_allclose(tensor.dense() / size, brute / size, atol=1e-12)
    # Symmetric in its three indices; ⟨Λ_0 Λ_j Λ_k⟩ = δ_jk c_k².
    dense = tensor.dense()
    for axes in itertools.permutations(range(3)):
        np.testing.assert_allclose(dense / size, (dense / size).transpose(axes), atol=1e-13)
    np.testing.assert_allclose(dense[0], np.diag(basis.norms), rtol=1e-12, atol=1e-14)
    # Sparse: only the entries that are not zero by the degree rule are stored.
    assert tensor.nnz < basis.n_terms**3
    assert tensor.nnz == np.count_nonzero(np.abs(brute / size) > 1e-10)
    assert triple_product(basis) is tensor  # cached on the basis


def test_galerkin_matrix_matches_product():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(N, 2)), rng.normal(size=(N,))
    matrices = galerkin_matrix(BASIS, a)
    assert matrices.shape == (2, N, N)
    for m in range(2):
        np.testing.assert_allclose(matrices[m] @ b, galerkin_product(BASIS, a[:, m], b),
                                   rtol=1e-12, atol=1e-12)


# -- smooth functions: convergence with order ------------------------------------------------------
SMOOTH_DISTS = [mbuq.Uniform(0.3, 0.7), mbuq.Normal(1.0, 0.1), mbuq.Beta(2.0, 3.0, 2.0, 3.0)]


def _matrix_vector(x1, x2, x3):
    a = np.stack([np.stack([x1, x2]), np.stack([x3, x1])])
    return (a @ np.stack([np.sin(x1), np.exp(x3)]))[0]


# name: (intrusive expression, exact function of physical points, analytic in the
# whole complex plane)
SMOOTH = {
    "sin": (lambda x1, x2, x3: np.sin(x1 + x2), lambda x: np.sin(x[:, 0] + x[:, 1]), True),
    "cos": (lambda x1, x2, x3: np.cos(x1 * x2), lambda x: np.cos(x[:, 0] * x[:, 1]), True),
    "exp": (lambda x1, x2, x3: np.exp(x1 * x2), lambda x: np.exp(x[:, 0] * x[:, 1]), True),
    "product": (lambda x1, x2, x3: np.sin(x1) * np.cos(x3),
                lambda x: np.sin(x[:, 0]) * np.cos(x[:, 2]), True),
    "matmul": (_matrix_vector,
               lambda x: x[:, 0] * np.sin(x[:, 0]) + x[:, 1] * np.exp(x[:, 2]), True),
    "tan": (lambda x1, x2, x3: np.tan(x1), lambda x: np.tan(x[:, 0]), False),
    "sqrt": (lambda x1, x2, x3: np.sqrt(x3), lambda x: np.sqrt(x[:, 2]), False),
    "log": (lambda x1, x2, x3: np.log(x3), lambda x: np.log(x[:, 2]), False),
    "arctan2": (lambda x1, x2, x3: np.arctan2(x1, x3),
                lambda x: np.arctan2(x[:, 0], x[:, 2]), False),
    "power": (lambda x1, x2, x3: x3**x1, lambda x: x[:, 2] ** x[:, 0], False),
    "power_constant": (lambda x1, x2, x3: x1**2.5, lambda x: x[:, 0] ** 2.5, False),
    "divide": (lambda x1, x2, x3: x2 / x3, lambda x: x[:, 1] / x[:, 2], False),
}
ORDERS = np.arange(1, 9)


@pytest.fixture(scope="module")
def smooth_errors():
    """Relative L2 errors (to the std of the exact function) per operation and order."""
    nodes, weights = scipy_rule(SMOOTH_DISTS, 30)
    physical = np.column_stack([d.to_physical(nodes[:, j]) for j, d in enumerate(SMOOTH_DISTS)])
    errors = {name: ([], []) for name in SMOOTH}
    for order in ORDERS:
        basis = Basis(SMOOTH_DISTS, int(order))
        inputs = [PolynomialChaos.variable(basis, j) for j in range(3)]
        design = basis.evaluate(nodes)
        for name, (expression, exact, _) in SMOOTH.items():
            truth = exact(physical)
            std = math.sqrt(weights @ (truth - weights @ truth) ** 2)
            intrusive = expression(*inputs)
            projection = project(exact, basis, nodes=int(order) + 8)
            errors[name][0].append(
                math.sqrt(weights @ (design @ intrusive.coefficients - truth) ** 2) / std)
            errors[name][1].append(
                math.sqrt(weights @ (design @ projection.coefficients - truth) ** 2) / std)
    return {name: (np.array(a), np.array(b)) for name, (a, b) in errors.items()}


@pytest.mark.parametrize("name", list(SMOOTH))
def test_smooth_functions_converge_geometrically(smooth_errors, name):
    intrusive, projection = smooth_errors[name]
    slope = np.polyfit(ORDERS, np.log10(intrusive), 1)[0]
    # About a decade per order for these inputs (nearest singularity of the
    # non-entire functions several half-widths away from the support).
    assert slope < -0.9, (slope, intrusive)
    limit = 1e-8 if SMOOTH[name][2] else 1e-7
    assert intrusive[-1] < limit, intrusive
    # The projection is the best L2 approximation on the basis; the intrusive
    # result approaches it (its excess error vanishes with the truncation error).
    assert np.all(intrusive >= projection * (1 - 1e-6))
    assert intrusive[-1] < 10 * projection[-1] + 1e-12


def test_smooth_function_statistics_at_order_8():
    # exp(x2), x2 ~ N(1, 0.1²): mean e^{μ + σ²/2}, variance (e^{σ²} - 1) e^{2μ + σ²}.
    basis = Basis(SMOOTH_DISTS, 8)
    x2 = PolynomialChaos.variable(basis, 1)
    y = np.exp(x2)
    mu, sigma = 1.0, 0.1
    np.testing.assert_allclose(y.mean, math.exp(mu + sigma**2 / 2), rtol=1e-12)
    np.testing.assert_allclose(y.var, (math.exp(sigma**2) - 1) * math.exp(2 * mu + sigma**2),
                               rtol=1e-9)
    # sin(x1), x1 ~ U(0.3, 0.7): mean (cos 0.3 - cos 0.7) / 0.4.
    x1 = PolynomialChaos.variable(basis, 0)
    np.testing.assert_allclose(np.sin(x1).mean, (math.cos(0.3) - math.cos(0.7)) / 0.4, rtol=1e-13)


def test_smooth_function_outside_its_domain_raises():
    basis = Basis([mbuq.Uniform(-1.0, 1.0)], 3)
    x = PolynomialChaos.variable(basis, 0)
    with pytest.raises(FloatingPointError, match="log"):
        np.log(x)
    with pytest.raises(FloatingPointError, match="sqrt"):
        np.sqrt(x - 2)


# -- refusals -------------------------------------------------------------------------------------
X = PolynomialChaos.variable(BASIS, 0)


@pytest.mark.parametrize("collapse", [float, int, bool, complex])
def test_no_silent_collapse(collapse):
    with pytest.raises(RandomCollapseError) as info:
        collapse(X)
    assert isinstance(info.value, TypeError)
    assert ".mean" in str(info.value)
    if collapse is not bool:
        assert "use .mean" in str(info.value)


def test_if_on_a_random_value_raises():
    with pytest.raises(RandomCollapseError):
        if X:  # noqa: SIM108
            pass
    with pytest.raises(RandomCollapseError):
        if X > 0:
            pass
    with pytest.raises(TypeError):
        range(10)[X]  # __index__


@pytest.mark.parametrize(
    "operation",
    [
        lambda x: x > 0,
        lambda x: x <= x,
        lambda x: x == 1.5,
        lambda x: x != x,
        lambda x: np.maximum(x, 0.0),
        lambda x: np.minimum(x, x),
        lambda x: np.floor(x),
        lambda x: np.ceil(x),
        lambda x: np.sign(x),
        lambda x: abs(x),
        lambda x: np.abs(x),
        lambda x: x % 2,
        lambda x: x // 2,
        lambda x: np.isnan(x),
        lambda x: np.where(x, 1.0, 0.0),
        lambda x: np.ones(3)[x],
        lambda x: x[x],
    ],
)
def test_order_based_operations_raise(operation):
    with pytest.raises(RandomCollapseError):
        operation(X)


def test_no_plain_array():
    with pytest.raises(RandomCollapseError):
        np.asarray(X)
    with pytest.raises(TypeError):
        np.array([X, X])
    with pytest.raises(TypeError):
        math.sin(X)  # math.* needs a float: refused, never silently the mean


def test_unsupported_operations_return_not_implemented():
    with pytest.raises(TypeError):
        np.add(X, X, out=np.zeros(1))
    with pytest.raises(TypeError):
        hash(X)
    with pytest.raises(TypeError, match="no implementation found"):
        np.linalg.inv(np.stack([np.stack([X, X]), np.stack([X, X])]))


@pytest.mark.parametrize(
    "operation",
    [np.max, np.min, np.amax, np.sort, np.argsort, np.argmax, np.median, np.round,
     lambda v: np.clip(v, 0.0, 1.0), lambda v: np.percentile(v, 50),
     lambda v: np.isclose(v, 1.0), np.any, np.unique],
)
def test_order_based_array_functions_raise(operation):
    with pytest.raises(RandomCollapseError, match="order-based"):
        operation(np.stack([X, X]))


def test_in_place_operators_rebind_and_never_write_into_shared_coefficients():
    v = np.stack([X, PolynomialChaos.variable(BASIS, 1)])
    before = v.coefficients.copy()
    values = v(POINTS)
    a = v[0]  # a view of v's coefficients
    a += 1.0
    a *= v[1]
    a -= 2.0
    a /= 4.0
    a **= 2
    np.testing.assert_array_equal(v.coefficients, before)  # v untouched
    expected = ((values[:, 0] + 1.0) * values[:, 1] - 2.0) / 4.0
    # a*v[1] is a product of degree-1 terms, exact on the order-4 basis; **2 of
    # degree 2 is exact too (pseudo-spectral rule exact to 4p + 1).
    close(a(POINTS), expected**2, np.abs(expected).max() ** 2)
    m = np.ones((2, 2))
    w = v
    w @= m
    close(w(POINTS), values @ m, np.abs(values).max() * 2)
    # An element of a random array can be updated through indexing (get, add, set).
    v[0] += 1.0
    close(v(POINTS)[:, 0], values[:, 0] + 1.0, np.abs(values).max() + 1)


def test_out_arguments_are_refused_with_a_message():
    with pytest.raises(RandomCollapseError, match="plain ndarray"):
        a = np.zeros(2)
        a += X
    with pytest.raises(TypeError, match="out= is not supported"):
        np.add(X, 1.0, out=X)


def test_mixing_bases_raises_naming_both():
    other = Basis([mbuq.Uniform(1.0, 2.0), mbuq.Normal(0.5, 0.2), mbuq.Beta(2.0, 3.0)], 3)
    y = PolynomialChaos.variable(other, 0)
    for combine in (
        lambda a, b: a + b,
        lambda a, b: a * b,
        lambda a, b: np.arctan2(a, b),
        lambda a, b: np.stack([a, b]),
        lambda a, b: a / b,
    ):
        with pytest.raises(BasisMismatchError) as info:
            combine(X, y)
        assert isinstance(info.value, ValueError)
        assert repr(BASIS) in str(info.value) and repr(other) in str(info.value)
    # Equal bases built separately mix fine.
    twin = Basis([mbuq.Uniform(1.0, 2.0), mbuq.Normal(0.5, 0.2), mbuq.Beta(2.0, 3.0)], 4)
    np.testing.assert_allclose((X + PolynomialChaos.variable(twin, 0)).mean, 3.0, rtol=1e-15)
