"""Many random parameters: Smolyak grids, hyperbolic truncation, matrix-free Galerkin.

References: the Galerkin and NISP answers on a tensor grid (exact Gauss quadrature of the
Galerkin integrals up to aliasing far below the tolerances), Monte Carlo confidence
intervals at a fixed seed, and the dense block solve for the matrix-free one.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from mbuq import propagate
from mbuq.io import loads
from mbuq.models import kinematic_galerkin as galerkin_module
from mbuq.pce import quadrature

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_many_parameters import chain_problem  # noqa: E402

LEVELS = ("position", "velocity", "acceleration")


@pytest.fixture(scope="module")
def chain6():
    return loads(chain_problem(6))


def assert_close(a, b, rtol):
    for level in LEVELS:
        for name in a.results[level]:
            np.testing.assert_allclose(a[level, name].mean, b[level, name].mean, rtol=rtol)
            np.testing.assert_allclose(a[level, name].std, b[level, name].std, rtol=100 * rtol)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_smolyak_fallback_matches_tensor_grid(chain6, monkeypatch):
    tensor = propagate(chain6, "galerkin", order=2)
    assert tensor.extra["quadrature"] == "tensor" and tensor.nodes == 5**6
    monkeypatch.setattr(quadrature, "MAX_TENSOR_NODES", 100)
    sparse = propagate(chain6, "galerkin", order=2)
    assert sparse.extra["quadrature"] == "smolyak" and sparse.nodes < tensor.nodes / 10
    assert_close(sparse, tensor, rtol=1e-8)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_matrix_free_galerkin_equals_dense(chain6, monkeypatch):
    dense = propagate(chain6, "galerkin", order=2)
    monkeypatch.setattr(galerkin_module, "DENSE_BUDGET", 0)
    matrix_free = propagate(chain6, "galerkin", order=2)
    assert_close(matrix_free, dense, rtol=1e-11)


def test_hyperbolic_truncation_fewer_terms_close_answer(chain6):
    total = propagate(chain6, "galerkin", order=3)
    hyperbolic = propagate(chain6, "galerkin", order=3, truncation="hyperbolic", q=0.75)
    assert hyperbolic.terms < total.terms / 2
    # Interactions of these lengths are weak: dropping them moves the std a little.
    for level in LEVELS:
        q_t, q_h = total[level, "theta3_7"], hyperbolic[level, "theta3_7"]
        np.testing.assert_allclose(q_h.mean, q_t.mean, rtol=1e-7)
        np.testing.assert_allclose(q_h.std, q_t.std, rtol=1e-3)
    nisp = propagate(chain6, "nisp", order=3, truncation="hyperbolic", q=0.75)
    assert nisp.terms == hyperbolic.terms


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_twenty_parameters_galerkin_within_monte_carlo_interval():
    problem = loads(chain_problem(20))
    result = propagate(problem, "galerkin", order=2)
    assert result.terms == 231 and result.extra["quadrature"] == "smolyak"
    mc = propagate(problem, "monte-carlo", samples=20_000, seed=7)
    for level in LEVELS:
        pce, sampled = result[level, "theta3_7"], mc[level, "theta3_7"]
        # 99.9 % intervals of the Monte Carlo estimate (z = 3.29)
        assert abs(pce.mean - sampled.mean) <= 3.29 * sampled.stderr_mean
        assert abs(pce.std - sampled.std) <= 3.29 * sampled.stderr_std
