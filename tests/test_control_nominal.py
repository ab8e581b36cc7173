"""controller_model = "nominal": the controller uses the parameters' means; the motion is random.

Reference: the converged statistics of the closed loop — the deterministic loop integrated
with tight tolerances (rtol 1e-12, atol 1e-14) at every node of an 8-node-per-variable
Gauss–Legendre tensor grid (512 nodes), mean and std by that quadrature (no expansion;
agrees with a 10-node grid to 5e-13 relative in every mean and std).
Metric: per coordinate, max over time of |x - x_ref| / max over time of |x_ref|.
"""

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq import propagate
from mbuq.dynamics import simulate
from mbuq.pce import Basis, tensor_grid

NAMES = ("theta1", "theta2")
LEVELS = ("position", "error", "force")


@pytest.fixture(scope="module")
def arm():
    return mbuq.load(EXAMPLES / "two_link_ctc.toml")


@pytest.fixture(scope="module")
def reference(arm):
    grid = tensor_grid(arm.distributions, 8)
    physical = Basis(list(arm.distributions), 1).to_physical(grid.nodes)
    loop = simulate(arm, arm.parameter_values(physical), arm.nominal_parameters,
                    solver={"rtol": 1e-12, "atol": 1e-14})
    out = {}
    for level, values in loop.levels().items():
        mean = np.tensordot(grid.weights, values, axes=(0, 0))
        std = np.sqrt(np.tensordot(grid.weights, (values - mean) ** 2, axes=(0, 0)))
        out[level] = (mean, std)
    return out


def stacked(result, level, what):
    return np.stack([getattr(result.results[level][c], what) for c in NAMES], axis=-1)


def relative(got, want):
    return (np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)).max()


def errors(result, reference):
    return {level: (relative(stacked(result, level, "mean"), reference[level][0]),
                    relative(stacked(result, level, "std"), reference[level][1]))
            for level in LEVELS}


@pytest.mark.parametrize("method", ["galerkin", "nisp"])
def test_order_3_against_converged_reference(arm, reference, method):
    result = propagate(arm, method, order=3)
    assert result.extra["controller_model"] == "nominal"
    err = errors(result, reference)
    for level in ("position", "force"):
        mean_error, std_error = err[level]
        assert mean_error <= 1e-7, (level, err)
        assert std_error <= 1e-5, (level, err)
    # The motion really is random: the controller's model is wrong.
    assert reference["position"][1].max() > 1e-2


def test_galerkin_converges_with_order(arm, reference):
    """The std error falls by well over an order of magnitude per order (order 3: above)."""
    std_errors = [errors(propagate(arm, "galerkin", order=p), reference)["position"][1]
                  for p in (1, 2)]
    assert std_errors[1] < std_errors[0] / 10 and std_errors[1] > 1e-5


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_monte_carlo_within_confidence_intervals(arm, reference):
    result = propagate(arm, "monte-carlo", samples=800, seed=4, chunk=400)
    assert result.extra["chunk"] == 400
    z = 4.5
    for level in LEVELS:
        for j, c in enumerate(NAMES):
            q = result.results[level][c]
            mean, std = reference[level][0][:, j], reference[level][1][:, j]
            assert np.all(np.abs(q.mean - mean) <= z * q.stderr_mean + 1e-12), (level, c)
            assert np.all(np.abs(q.std - std) <= z * q.stderr_std + 1e-12), (level, c)
