"""The a-posteriori error estimates of the PCE methods' mean and std.

The true error is measured against exact moments from an independent reference:
tensor Gauss quadrature of high order (numpy's Gauss-Legendre and Gauss-Hermite
rules) over the deterministic solver :func:`mbuq.kinematics.solve` at its nodes,
never against mbuq's own expansions. Per quantity and level, the largest estimate
over time is compared with the largest true error over time; both are floored at
``FLOOR`` times the quantity's scale (``max_t max(|mean|, std)``), the rounding
level of the moments, so that errors at rounding level count as equal
(docs/decisions.md, "Error estimates").
"""

import json

import numpy as np
import pytest
from numpy.polynomial.hermite_e import hermegauss
from numpy.polynomial.legendre import leggauss

import mbuq
from conftest import EXAMPLES
from mbuq.cli import main
from mbuq.engine.error_estimate import tail_estimate
from mbuq.engine.result import relative_error_estimate
from mbuq.kinematics import solve
from mbuq.pce import Basis, Uniform
from mbuq.report.tables import format_result

#: Rounding level of a moment, relative to the quantity's scale.
FLOOR = 1e-13
#: Gauss nodes per variable of the exact reference, by number of random variables.
REFERENCE_NODES = {1: 40, 2: 24, 4: 8}
ORDERS = (1, 2, 3, 4)
METHODS = ("galerkin", "projected-newton", "nisp", "regression")
CASES = ("fourbar_2d", "slider_crank", "scara_kinematics")


def _rule(distribution, n):
    """Gauss nodes (physical units) and probability weights of one random variable."""
    kind = type(distribution).__name__
    if kind == "Uniform":
        z, w = leggauss(n)
        low, high = distribution.low, distribution.high
        return (low + high) / 2 + (high - low) / 2 * z, w / 2
    assert kind == "Normal", kind
    z, w = hermegauss(n)
    return distribution.mean + distribution.std * z, w / w.sum()


def exact_moments(problem, n):
    """``{(level, name): (mean, std)}`` by tensor Gauss quadrature over ``solve``."""
    rules = [_rule(d, n) for d in problem.distributions]
    grids = np.meshgrid(*[r[0] for r in rules], indexing="ij")
    x = np.stack([g.ravel() for g in grids], axis=1)
    w = np.ones(())
    for r in rules:
        w = np.multiply.outer(w, r[1])
    w = w.ravel()
    solved = solve(problem, problem.parameter_values(x))
    assert solved.all_ok
    out = {}
    for name in problem.coordinate_names + problem.output_names:
        for level, a in zip(("position", "velocity", "acceleration"), solved[name]):
            mean = np.tensordot(w, a, axes=(0, 0))
            out[level, name] = (mean, np.sqrt(np.tensordot(w, (a - mean) ** 2, axes=(0, 0))))
    return out


@pytest.fixture(scope="module")
def references():
    cache = {}

    def get(case):
        if case not in cache:
            text = (EXAMPLES / f"{case}.toml").read_text()
            # The motions on fewer time steps (slider-crank 21 instead of 101, SCARA 11
            # instead of 41): the estimate is made per time step, and the test runs 4x
            # faster.
            text = text.replace("steps = 101", "steps = 21").replace("steps = 41", "steps = 11")
            problem = mbuq.loads(text, source=f"{case}.toml")
            cache[case] = problem, exact_moments(problem, REFERENCE_NODES[
                len(problem.distributions)])
        return cache[case]
    return get


def ratios(result, exact):
    """``[(level, name, statistic, true relative error, estimate / true)]``."""
    rows = []
    for level in result.levels:
        for name, q in result[level].items():
            mean, std = exact[level, name]
            scale = max(np.max(np.abs(mean)), np.max(std))
            floor = FLOOR * scale
            for statistic, answer, truth, estimate in (
                    ("mean", q.mean, mean, q.error_estimate.mean),
                    ("std", q.std, std, q.error_estimate.std)):
                assert np.shape(estimate) == np.shape(answer)
                assert np.all(np.asarray(estimate) >= 0)
                true = np.max(np.abs(np.asarray(answer) - truth))
                rows.append((level, name, statistic, true / scale,
                             max(np.max(estimate), floor) / max(true, floor)))
    return rows


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("case", CASES)
def test_estimate_is_within_ten_times_the_true_error(references, case, method):
    problem, exact = references(case)
    measured = []
    for order in ORDERS:
        options = {"seed": 7} if method == "regression" else {}
        result = mbuq.propagate(problem, method, order=order, **options)
        rows = ratios(result, exact)
        bad = [row for row in rows if not 0.1 <= row[4] <= 10]
        assert not bad, (order, bad)
        measured.append((order, min(r[4] for r in rows), max(r[4] for r in rows),
                         max(r[3] for r in rows)))
    # Above rounding somewhere (the test measures something): at order 1 every case errs.
    assert measured[0][3] > 100 * FLOOR, measured


def test_fourbar_1d_nisp_mean_needs_the_quadrature_refinement(references):
    # NISP's mean is the quadrature mean, whose error (order 1: 3 Gauss nodes) the
    # refinement along the centre line estimates; without it the estimate would be 0.
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    exact = exact_moments(problem, REFERENCE_NODES[1])
    result = mbuq.propagate(problem, "nisp", order=1)
    assert result.extra["error_estimate"]["estimator"] == "reference+quadrature"
    assert result.extra["error_estimate"]["solves"] == 4  # the 4-node rule on the line
    rows = [r for r in ratios(result, exact) if r[2] == "mean"]
    assert max(r[3] for r in rows) > 1e-8
    assert all(0.5 <= r[4] <= 2 for r in rows), rows


def test_json_carries_the_estimate_beside_mean_and_std(capsys):
    assert main(["run", str(EXAMPLES / "slider_crank.toml"), "--method", "nisp", "--order",
                 "2", "--json", "-"]) == 0
    document = json.loads(capsys.readouterr().out)
    phi = document["results"]["velocity"]["phi"]
    assert list(phi)[:3] == ["mean", "std", "error_estimate"]
    assert set(phi["error_estimate"]) == {"mean", "std"}
    assert len(phi["error_estimate"]["mean"]) == len(phi["mean"]) == len(document["time"])
    assert len(phi["error_estimate"]["std"]) == len(phi["std"])
    info = document["extra"]["error_estimate"]
    assert info["estimator"] == "reference+quadrature" and info["solves"] == 6
    assert info["time_s"] > 0


def test_monte_carlo_has_no_estimate():
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    result = mbuq.propagate(problem, "monte-carlo", samples=100, seed=1, backend="numpy")
    assert "error_estimate" not in result.to_dict()["results"]["position"]["theta2"]
    assert "error_estimate" not in result.extra


def test_table_flags_estimates_above_1e_3():
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    rough = mbuq.propagate(problem, "regression", order=1, seed=1)
    table = format_result(rough)
    assert "est.err(mean)" in table and "est.err(std)" in table
    flagged = [line for line in table.splitlines() if line.rstrip().endswith("!")]
    assert flagged
    for line in flagged:
        name = line.split()[0]
        level = next(lv for lv in rough.levels if name in rough[lv])
        assert max(relative_error_estimate(rough[level][name])) > 1e-3
    converged = format_result(mbuq.propagate(problem, "galerkin", order=4))
    rows = [line for line in converged.splitlines() if line.startswith("  ")]
    assert rows and not any(line.rstrip().endswith("!") for line in rows)


def test_relative_scale_of_a_deterministic_quantity():
    # std 0 and an estimate at rounding level: not flagged; the mean crossing zero is
    # measured against the spread.
    from mbuq.engine.result import ErrorEstimate, QuantityResult

    q = QuantityResult(mean=np.array([0.0, 2.0]), std=np.zeros(2),
                       error_estimate=ErrorEstimate(np.array([1e-16, 2e-16]), np.zeros(2)))
    assert relative_error_estimate(q) == (1e-16, 0.0)
    q = QuantityResult(mean=np.array([0.0, 0.0]), std=np.array([1.0, 2.0]),
                       error_estimate=ErrorEstimate(np.array([1e-3, 4e-3]), np.zeros(2)))
    assert relative_error_estimate(q)[0] == pytest.approx(2e-3)


def test_closed_loops_carry_an_estimate():
    # No node solves to compare with: the intrusive scheme falls back to the
    # coefficients' tail, regression to the jackknife (docs/decisions.md).
    problem = mbuq.load(EXAMPLES / "scara_ctc.toml")
    galerkin = mbuq.propagate(problem, "galerkin", order=1)
    assert galerkin.extra["error_estimate"]["estimator"] == "tail"
    regression = mbuq.propagate(problem, "regression", order=1, seed=1)
    assert regression.extra["error_estimate"]["estimator"] == "jackknife"
    for result in (galerkin, regression):
        for level in result.levels:
            for q in result[level].values():
                assert q.error_estimate.mean.shape == q.mean.shape
                assert np.all(np.isfinite(q.error_estimate.std))
    # The closed-form motion of the plant setting is exact: no error there.
    assert np.max(galerkin["position"][galerkin.quantities[0]].error_estimate.std) == 0


def test_tail_estimate_never_exceeds_the_std():
    # A rate just below 1 would extrapolate a tail many times the variance seen; the
    # estimate is capped at the std, its value when no convergence is seen at all.
    basis = Basis([Uniform(-1.0, 1.0)], 4, normalized=True)
    std = {}
    for rate in (0.5, 0.99, 0.999999, 1.5):
        c = np.array([1.0] + [rate ** (k / 2) for k in range(1, 5)])[:, None, None]
        estimate = tail_estimate({"position": c}, basis)
        std[rate] = np.sqrt(np.sum(c[1:] ** 2))
        err = estimate.levels["position"][1][0, 0]
        assert 0 < err <= std[rate] * (1 + 1e-15), rate
    # A fast decay gives an estimate well below the std (the cap does not bite there).
    fast = tail_estimate({"position": np.array([1.0, 1.0, 0.5, 0.25, 0.125])[:, None, None]},
                         basis).levels["position"][1][0, 0]
    assert fast < 0.1 * np.sqrt(1 + 0.25 + 0.0625 + 0.015625)
