"""Multi-index sets and multivariate bases of mbuq.pce.

References:
- the thesis's two-variable, order-2 basis (thesis ch. 2; docs/theory.md), written out by hand;
- term counts (N_u + P)! / (N_u! P!) from math.comb;
- total, tensor and hyperbolic sets by brute-force enumeration of
  itertools.product, sorted into the graded order of the thesis, ch. 2 (by total
  degree, then by decreasing power of the first variable, then the second...);
- norms c_i² as products of the classical 1-D closed forms, and the Gram matrix
  by a tensor rule built from scipy.special.roots_* (independent of mbuq's).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import mbuq
from mbuq.pce import (
    Basis,
    Beta,
    Gamma,
    Normal,
    Uniform,
    as_basis,
    hyperbolic,
    multi_indices,
    n_terms_total,
    polynomials,
    project,
    tensor,
    total_order,
)
from reference.scipy_rules import scipy_tensor_rule


def graded(rows):
    """Sort multi-indices in the thesis's graded order (thesis ch. 2; docs/theory.md)."""
    return sorted((tuple(r) for r in rows), key=lambda r: (sum(r), tuple(-b for b in r)))


# -- the thesis's basis --------------------------------------------------------------
def test_thesis_two_variable_order_two_multi_indices():
    expected = [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    np.testing.assert_array_equal(total_order(2, 2), expected)
    basis = Basis([mbuq.Uniform(1.8, 2.2), mbuq.Uniform(5.75, 6.25)], 2)
    np.testing.assert_array_equal(basis.multi_indices, expected)
    assert basis.n_terms == 6 and basis.n_vars == 2


def test_thesis_two_variable_order_two_polynomials():
    basis = Basis([mbuq.Uniform(1.8, 2.2), mbuq.Uniform(5.75, 6.25)], 2)
    z = np.random.default_rng(2016).uniform(-1, 1, size=(40, 2))
    z1, z2 = z[:, 0], z[:, 1]
    expected = np.stack(
        [np.ones_like(z1), z1, z2, (3 * z1**2 - 1) / 2, z1 * z2, (3 * z2**2 - 1) / 2], axis=1
    )
    np.testing.assert_allclose(basis.evaluate(z), expected, rtol=1e-14, atol=1e-15)
    # Physical points map to germs first: x = mid + half·ζ.
    x = np.column_stack([2.0 + 0.2 * z1, 6.0 + 0.25 * z2])
    np.testing.assert_allclose(basis.evaluate_physical(x), expected, rtol=1e-13, atol=1e-14)
    # Norms 1, 1/3, 1/3, 1/5, 1/9, 1/5 (Legendre under the weight 1/2).
    np.testing.assert_allclose(basis.norms, [1, 1 / 3, 1 / 3, 1 / 5, 1 / 9, 1 / 5], rtol=1e-15)
    assert basis.labels(["L1", "L2"]) == ["1", "L1", "L2", "L1^2", "L1·L2", "L2^2"]


# -- sizes -------------------------------------------------------------------------------
def test_number_of_total_order_terms():
    for n_vars in range(1, 11):
        for order in range(11):
            expected = math.comb(n_vars + order, order)  # (N_u+P)!/(N_u! P!)
            assert n_terms_total(n_vars, order) == expected
            assert total_order(n_vars, order).shape == (expected, n_vars)
    assert Basis([mbuq.Normal(0, 1)] * 10, 3).n_terms == math.comb(13, 3)


# -- sets against brute force ----------------------------------------------------------------
SMALL = [(1, 0), (1, 6), (2, 4), (3, 3), (4, 2), (3, 5)]


@pytest.mark.parametrize("n_vars, order", SMALL)
def test_total_order_against_brute_force(n_vars, order):
    brute = [r for r in itertools.product(range(order + 1), repeat=n_vars) if sum(r) <= order]
    np.testing.assert_array_equal(total_order(n_vars, order),
                                  np.array(graded(brute)).reshape(-1, n_vars))


@pytest.mark.parametrize("n_vars, order", SMALL)
def test_tensor_against_brute_force(n_vars, order):
    brute = list(itertools.product(range(order + 1), repeat=n_vars))
    result = tensor(n_vars, order)
    assert result.shape == ((order + 1) ** n_vars, n_vars)
    np.testing.assert_array_equal(result, np.array(graded(brute)).reshape(-1, n_vars))


@pytest.mark.parametrize("q", [0.3, 0.5, 0.75, 0.9])
@pytest.mark.parametrize("n_vars, order", [(2, 4), (2, 8), (3, 5), (4, 4), (5, 6)])
def test_hyperbolic_against_brute_force(n_vars, order, q):
    # (Σ β_j^q)^(1/q) ≤ P; the rounding slack only matters on the boundary,
    # e.g. q = 0.5, β = (1, 1): (1 + 1)^2 = 4 = P.
    brute = [
        r
        for r in itertools.product(range(order + 1), repeat=n_vars)
        if sum(b**q for b in r) ** (1 / q) <= order * (1 + 1e-12)
    ]
    result = hyperbolic(n_vars, order, q)
    np.testing.assert_array_equal(result, np.array(graded(brute)).reshape(-1, n_vars))
    # Every pure (one-variable) term up to P survives; the set is downward closed.
    rows = {tuple(r) for r in result}
    for j in range(n_vars):
        for p in range(order + 1):
            assert tuple(p if i == j else 0 for i in range(n_vars)) in rows
    for r in rows:
        for j in range(n_vars):
            if r[j] > 0:
                assert r[:j] + (r[j] - 1,) + r[j + 1 :] in rows


def test_hyperbolic_boundary_and_q_one():
    assert (1, 1) in {tuple(r) for r in hyperbolic(2, 4, 0.5)}  # (1 + 1)^2 = 4 exactly
    assert (1, 1) not in {tuple(r) for r in hyperbolic(2, 3, 0.5)}
    np.testing.assert_array_equal(hyperbolic(3, 4, 1.0), total_order(3, 4))
    assert hyperbolic(3, 6, 0.4).shape[0] < total_order(3, 6).shape[0]


def test_multi_indices_by_name_and_errors():
    np.testing.assert_array_equal(multi_indices(3, 2), total_order(3, 2))
    np.testing.assert_array_equal(multi_indices(3, 2, "tensor"), tensor(3, 2))
    np.testing.assert_array_equal(multi_indices(3, 4, "hyperbolic", q=0.5), hyperbolic(3, 4, 0.5))
    with pytest.raises(ValueError, match="'sparse'"):
        multi_indices(2, 2, "sparse")
    with pytest.raises(ValueError, match="q"):
        multi_indices(2, 2, "hyperbolic")
    for q in (0.0, 1.5, -1):
        with pytest.raises(ValueError, match=str(q)):
            hyperbolic(2, 3, q)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match=str(bad)):
            total_order(2, bad)
        with pytest.raises(ValueError, match=str(bad)):
            total_order(bad, 2)
    with pytest.raises(ValueError, match="0"):
        total_order(0, 2)


def test_multi_index_arrays_are_read_only():
    rows = total_order(2, 3)
    with pytest.raises(ValueError):
        rows[0, 0] = 5


# -- norms -------------------------------------------------------------------------------------
MIXED = [mbuq.Uniform(0, 1), mbuq.Normal(0, 2), mbuq.Beta(2.0, 3.0), mbuq.Exponential(1.5),
         mbuq.Gamma(2.5, 1.0)]


def closed_form_norm(dist, n: int) -> float:
    """Classical 1-D norms under the germ's probability density (A&S 22.2)."""
    if isinstance(dist, mbuq.Uniform):
        return 1 / (2 * n + 1)
    if isinstance(dist, mbuq.Normal):
        return float(math.factorial(n))
    if isinstance(dist, mbuq.Exponential):
        return 1.0
    if isinstance(dist, mbuq.Gamma):
        a = dist.shape - 1
        return math.gamma(n + a + 1) / (math.factorial(n) * math.gamma(a + 1))
    a, b = dist.beta - 1, dist.alpha - 1  # Jacobi (a, b) of Beta(α, β)
    if n == 0:
        return 1.0
    mass = math.gamma(a + 1) * math.gamma(b + 1) / math.gamma(a + b + 2)
    return (
        math.gamma(n + a + 1) * math.gamma(n + b + 1)
        / ((2 * n + a + b + 1) * math.factorial(n) * math.gamma(n + a + b + 1))
        / mass
    )




@pytest.mark.parametrize("truncation, q", [("total", None), ("tensor", None), ("hyperbolic", 0.6)])
def test_norms_are_closed_form_products(truncation, q):
    basis = Basis(MIXED, 3 if truncation != "tensor" else 2, truncation=truncation, q=q)
    expected = [math.prod(closed_form_norm(d, b) for d, b in zip(MIXED, row))
                for row in basis.multi_indices]
    np.testing.assert_allclose(basis.norms, expected, rtol=1e-13)
    assert basis.norms[0] == 1.0
    normalized = Basis(MIXED, basis.order, truncation=truncation, q=q, normalized=True)
    np.testing.assert_array_equal(normalized.norms, 1.0)


@pytest.mark.parametrize("normalized", [False, True])
def test_gram_matrix_is_diagonal_with_the_norms(normalized):
    dists = MIXED[:4]
    basis = Basis(dists, 3, normalized=normalized)
    nodes, weights = scipy_tensor_rule(dists, 5)  # exact to degree 9 per variable
    values = basis.evaluate(nodes)
    assert values.shape == (nodes.shape[0], basis.n_terms)
    gram = values.T @ (values * weights[:, None])
    scale = np.sqrt(np.outer(basis.norms, basis.norms))
    np.testing.assert_allclose(gram / scale, np.eye(basis.n_terms), atol=1e-12)
    np.testing.assert_allclose(np.diag(gram), basis.norms, rtol=1e-12)


# -- normalised and classical bases give the same results ------------------------------------------
def test_results_do_not_depend_on_normalization():
    dists = [mbuq.Uniform(-1, 2), mbuq.Normal(0.5, 0.3), mbuq.Gamma(2.5, 0.5)]
    def f(x):
        return np.stack(
            [np.exp(0.3 * x[:, 0]) * np.sin(x[:, 1]) + x[:, 2], x[:, 0] * x[:, 2] ** 2], axis=1
        )

    classical = project(f, dists, 4, nodes=8)
    orthonormal = project(f, dists, 4, nodes=8, normalized=True)
    assert classical.basis != orthonormal.basis
    np.testing.assert_allclose(orthonormal.mean, classical.mean, rtol=1e-13)
    np.testing.assert_allclose(orthonormal.var, classical.var, rtol=1e-12)
    np.testing.assert_allclose(orthonormal.sobol_first(), classical.sobol_first(),
                               rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(orthonormal.sobol_total(), classical.sobol_total(),
                               rtol=1e-11, atol=1e-15)
    z = classical.basis.sample_germ(25, rng=8)
    np.testing.assert_allclose(orthonormal(z), classical(z), rtol=1e-12)
    # Intrusive products agree too.
    np.testing.assert_allclose((orthonormal * orthonormal).mean, (classical * classical).mean,
                               rtol=1e-12)
    np.testing.assert_allclose(np.sin(orthonormal).var, np.sin(classical).var, rtol=1e-11)


# -- the Basis object ----------------------------------------------------------------------
def test_basis_germ_maps_and_sampling():
    dists = [mbuq.Uniform(1, 3), mbuq.Exponential(2.0, shift=1.0)]
    basis = Basis(dists, 2)
    z = np.array([[-1.0, 0.0], [1.0, 2.0], [0.0, 0.5]])
    x = basis.to_physical(z)
    np.testing.assert_allclose(x, [[1.0, 1.0], [3.0, 2.0], [2.0, 1.25]], rtol=1e-15)
    np.testing.assert_allclose(basis.to_germ(x), z, atol=1e-15)
    sample = basis.sample_germ(1000, rng=3)
    assert sample.shape == (1000, 2)
    assert np.all(np.abs(sample[:, 0]) <= 1) and np.all(sample[:, 1] >= 0)
    np.testing.assert_array_equal(basis.sample_germ(5, rng=3), basis.sample_germ(5, rng=3))
    # One variable: a flat batch of points is accepted.
    one = Basis(mbuq.Normal(0, 1), 3)
    assert one.evaluate(np.array([0.0, 1.0])).shape == (2, 4)
    # He_n(2)
    np.testing.assert_allclose(one.evaluate(np.array([2.0]))[0], [1, 2, 3, 2], rtol=1e-15)
    with pytest.raises(ValueError, match=r"\(n_points, 2\)"):
        basis.evaluate(np.zeros((4, 3)))


def test_basis_identity_and_dict():
    a = Basis([mbuq.Uniform(0, 1), mbuq.Normal(0, 1)], 3)
    b = Basis([mbuq.Uniform(0, 1), mbuq.Normal(0, 1)], 3)
    assert a == b and hash(a) == hash(b)
    assert a != Basis([mbuq.Uniform(0, 1), mbuq.Normal(0, 1)], 2)
    assert a != Basis([mbuq.Uniform(0, 1), mbuq.Normal(0, 2)], 3)
    assert a != Basis([mbuq.Uniform(0, 1), mbuq.Normal(0, 1)], 3, normalized=True)
    spec = a.to_dict()
    assert spec["terms"] == 10 and spec["families"] == ["legendre", "hermite"]
    assert spec["multi_indices"] == total_order(2, 3).tolist()
    assert "10 terms" in repr(a)
    np.testing.assert_array_equal(a.degrees, total_order(2, 3).sum(axis=1))
    hyperbolic_basis = Basis([mbuq.Uniform(0, 1)] * 2, 3, truncation="hyperbolic", q=0.5)
    np.testing.assert_array_equal(hyperbolic_basis.max_degrees, [3, 3])


def test_basis_construction_errors():
    with pytest.raises(ValueError, match="non-empty"):
        Basis([], 2)
    with pytest.raises(TypeError, match="distribution 1"):
        Basis([mbuq.Uniform(0, 1), "normal"], 2)
    with pytest.raises(ValueError, match="'full'"):
        Basis([mbuq.Uniform(0, 1)], 2, truncation="full")
    with pytest.raises(ValueError, match="order"):
        Basis([mbuq.Uniform(0, 1)], -1)
    basis = Basis([mbuq.Uniform(0, 1)], 2)
    assert as_basis(basis) is basis
    with pytest.raises(ValueError, match="order=3"):
        as_basis(basis, 3)
    with pytest.raises(ValueError, match="order"):
        as_basis([mbuq.Uniform(0, 1)])
    assert as_basis([mbuq.Uniform(0, 1)], 2) == basis


def test_q_norm_only_with_hyperbolic_truncation():
    with pytest.raises(ValueError, match="q=0.5 is the q-norm of the hyperbolic truncation"):
        Basis([mbuq.Uniform(0, 1)] * 2, 2, q=0.5)


@pytest.mark.parametrize("truncation, q", [("total", None), ("tensor", None),
                                           ("hyperbolic", 0.6)])
def test_evaluate_multiplies_only_positive_degrees_bit_for_bit(truncation, q):
    # λ_0 = 1 exactly, so skipping those factors gives the product over every factor.
    dists = [Uniform(0.0, 1.0), Normal(1.0, 2.0), Beta(2.0, 3.0), Gamma(2.5, 1.0)] * 2
    basis = Basis(dists, 3, truncation=truncation, q=q)
    germ = basis.sample_germ(500, 3)
    full = np.ones((basis.n_terms, 500))
    for j, family in enumerate(basis.families):
        full *= polynomials.evaluate(family, basis.max_degrees[j], germ[:, j])[
            basis.multi_indices[:, j]]
    np.testing.assert_array_equal(basis.evaluate(germ), full.T)
