"""controller_model = "plant" (the thesis's setting): deterministic motion, random forces.

Reference: tests/reference/arms.py — textbook inverse dynamics along the closed-form
motion, moments by 6-node-per-variable Gauss–Legendre quadrature (exact: the forces are
polynomials of degree ≤ 3 in a1, a2, m2, mp).
"""

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq import propagate
from reference import arms

NAMES = ("theta1", "theta2", "d3", "theta4")


@pytest.fixture(scope="module")
def scara():
    return mbuq.load(EXAMPLES / "scara_ctc.toml")


@pytest.fixture(scope="module")
def reference(scara):
    return arms.scara_force_moments(scara.control.time)


def stacked(result, level, what):
    return np.stack([getattr(result.results[level][c], what) for c in NAMES], axis=-1)


def relative(got, want):
    """Per coordinate: max over time of |got - want| / max over time of |want|."""
    return (np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)).max()


def test_galerkin_forces_exact_at_order_3(scara, reference):
    result = propagate(scara, "galerkin", order=3)
    assert result.method == "galerkin" and result.terms == 35
    assert relative(stacked(result, "force", "mean"), reference[0]) <= 1e-9
    assert relative(stacked(result, "force", "std"), reference[1]) <= 1e-9
    # The motion is deterministic: zero variance, the closed form as mean.
    q, _, _ = arms.scara_motion(scara.control.time)
    np.testing.assert_allclose(stacked(result, "position", "mean"), q, atol=1e-13)
    assert np.all(stacked(result, "position", "std") == 0.0)
    assert set(result.results) == {"position", "velocity", "error", "force"}


def test_galerkin_order_1_is_not_exact(scara, reference):
    result = propagate(scara, "galerkin", order=1)
    assert relative(stacked(result, "force", "std"), reference[1]) > 1e-6


def test_nisp_forces_and_zero_motion_variance(scara, reference):
    result = propagate(scara, "nisp", order=3, nodes=4)
    assert result.nodes == 4**4
    assert relative(stacked(result, "force", "mean"), reference[0]) <= 1e-9
    assert relative(stacked(result, "force", "std"), reference[1]) <= 1e-9
    # Each node integrates the random plant: the spread of q is solver noise only.
    q_std = stacked(result, "position", "std")
    q_mean = stacked(result, "position", "mean")
    assert q_std.max() <= 1e-12 * np.abs(q_mean).max()


def test_galerkin_state_system_in_plant_setting():
    """motion='integrate' integrates the stochastic Galerkin system; variance stays zero."""
    p = mbuq.load(EXAMPLES / "two_link_ctc.toml")
    closed = propagate(p, "galerkin", order=2, controller_model="plant")
    system = propagate(p, "galerkin", order=2, controller_model="plant", motion="integrate")
    assert system.extra["motion"] == "integrate" and system.extra["unknowns"] == 10 * 4
    for c in ("theta1", "theta2"):
        assert system.results["position"][c].std.max() < 1e-12
        np.testing.assert_allclose(system.results["position"][c].mean,
                                   closed.results["position"][c].mean, atol=1e-9)
        f_scale = np.abs(closed.results["force"][c].mean).max()
        np.testing.assert_allclose(system.results["force"][c].mean,
                                   closed.results["force"][c].mean, atol=1e-8 * f_scale)
        np.testing.assert_allclose(system.results["force"][c].std,
                                   closed.results["force"][c].std, atol=1e-8 * f_scale)


@pytest.mark.parametrize("motion, samples", [("closed-form", 5_000), ("integrate", 1_000)])
def test_monte_carlo_within_confidence_intervals(scara, reference, motion, samples):
    result = propagate(scara, "monte-carlo", samples=samples, seed=11, motion=motion)
    assert result.samples == samples and result.seed == 11
    z = 4.5  # 201 × 4 correlated checks at a fixed seed; the tail beyond 4.5σ is 7e-6
    for j, c in enumerate(NAMES):
        force = result.results["force"][c]
        assert np.all(np.abs(force.mean - reference[0][:, j]) <= z * force.stderr_mean + 1e-12)
        assert np.all(np.abs(force.std - reference[1][:, j]) <= z * force.stderr_std + 1e-12)
    assert stacked(result, "position", "std").max() < 1e-12


def test_unknown_method_lists_the_control_methods(scara):
    methods = r"\['galerkin', 'monte-carlo', 'nisp', 'regression', 'sparse'\]"
    with pytest.raises(ValueError, match=methods):
        propagate(scara, "projected-newton")
    with pytest.raises(ValueError, match="closed-form"):
        propagate(scara, "galerkin", controller_model="nominal", motion="closed-form")


def test_grid_standard_errors_follow_the_values_per_variable(scara):
    """The n^N grid runs reuse n values per variable: the grid mean's spread over seeds
    (the independent reference) is about sigma / sqrt(n), ~sqrt(n^(N-1)) times the
    standard error that n^N independent samples would have."""
    n, seeds = 4, 16
    runs = [propagate(scara, "monte-carlo", samples=n, grid=True, seed=seed,
                      motion="closed-form")["force"]["theta1"] for seed in range(seeds)]
    spread = np.std([r.mean[-1] for r in runs], ddof=1)
    reported = np.mean([r.stderr_mean[-1] for r in runs])
    independent = reported / np.sqrt(n ** 3)
    # 16 seeds estimate a standard deviation to about +-18 %; the rule is an upper bound
    # (equality for additive functions), the forces are nearly additive here.
    assert 0.6 < spread / reported < 1.4
    assert spread / independent > 4


def test_regression_reproduces_the_exact_plant_forces(scara):
    # The plant-setting forces are polynomials of degree <= 3 in the random lengths and
    # masses, so least squares on random design points at order 3 is exact to rounding:
    # it must match galerkin's PC arithmetic (exact, checked against sympy elsewhere).
    exact = propagate(scara, "galerkin", order=3)
    fitted = propagate(scara, "regression", order=3, seed=4, motion="closed-form")
    assert fitted.method == "regression" and fitted.samples == 3 * exact.terms
    for joint in scara.coordinate_names:
        f, g = fitted["force"][joint], exact["force"][joint]
        scale = np.abs(g.mean).max()
        np.testing.assert_allclose(f.mean, g.mean, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(f.std, g.std, rtol=0, atol=1e-9 * scale)
