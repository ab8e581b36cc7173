"""Quantiles and exceedance probabilities (mbuq.engine.quantiles) against exact references.

References, independent of mbuq: the four-bar's closed form (tests/reference/fourbar.py)
with the crank length L1 ~ U[1.8, 2.2]. Each quantity tested is strictly monotone in L1
over its range (checked here on a fine grid), so its quantile of level p is the image of
L1's, q_p = f(1.8 + 0.4 p) when f increases and f(1.8 + 0.4 (1 - p)) when it decreases,
and P(f > v) is 1 - F(L1*) or F(L1*) with f(L1*) = v solved by root finding. Order
statistics against the binomial law summed by hand (math.comb) and numpy's quantile.

Tolerances: Monte Carlo's 95 % order-statistic intervals, widened to about 4 standard
errors (twice their half-width), must hold the exact quantile, and its frequencies must lie
within 4 standard errors. A PCE result's draws estimate the quantile of the *surrogate*,
which differs from the exact one by at most e = max |surrogate - exact| over the support
(measured here on 2001 points against the closed form): the same widened interval plus e,
and 4 standard errors plus the change of the exact probability over ±e.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_OK, EXIT_USAGE, main
from mbuq.engine import budget, quantiles
from mbuq.engine.methods import budget_of
from mbuq.engine.quantiles import interval_ranks, order_statistics
from mbuq.errors import OptionError
from reference.fourbar import CRANK_ANGLE, GROUND, failing_fourbar_text, fourbar

FOURBAR = str(EXAMPLES / "fourbar_1d.toml")
LOW, HIGH = 1.8, 2.2  # L1 ~ U[LOW, HIGH]
PROBABILITIES = (0.01, 0.2, 0.5, 0.9, 0.99)
#: Crank angle over the motion: 40 deg + 40 deg * t, t in [0, 1], 31 steps.
MOTION_STEPS = 31
CRANK_RATE = math.radians(40.0)


def closed_form(L1, level="position", name="theta2", crank=CRANK_ANGLE, rate=3.0,
                accel=-2.0):
    """The four-bar's quantity ``level.name`` at crank lengths ``L1`` (closed form)."""
    (t2, t3), (w2, w3), _ = fourbar(L1, 6.0, t1=crank, w1=rate, a1=accel)
    values = {("position", "theta2"): t2, ("position", "theta3"): t3,
              ("position", "Cx"): L1 * np.cos(crank) + 6.0 * np.cos(t2),
              ("position", "Cy"): L1 * np.sin(crank) + 6.0 * np.sin(t2),
              ("velocity", "theta2"): w2, ("velocity", "theta3"): w3}
    return values[level, name]


def direction(f) -> int:
    """+1 or -1 where ``f`` (of L1) is strictly monotone on [LOW, HIGH]; fails otherwise."""
    step = np.diff(f(np.linspace(LOW, HIGH, 4001)), axis=0)
    increasing, decreasing = np.all(step > 0, axis=0), np.all(step < 0, axis=0)
    assert np.all(increasing | decreasing), "not monotone in L1: no exact reference"
    return np.where(increasing, 1, -1)


def exact_quantile(f, p):
    """q_p of f(L1) for a monotone f: the image of L1's quantile."""
    sign = direction(f)
    return np.where(sign > 0, f(LOW + (HIGH - LOW) * p), f(LOW + (HIGH - LOW) * (1 - p)))


def exact_exceedance(f, above: bool, value: float) -> float:
    """P(f(L1) > value) (or < value) for a monotone f, by the root of f(L1) = value."""
    sign = int(direction(f))
    ends = f(np.array([LOW, HIGH]))
    if not min(ends) < value < max(ends):
        below_all = value <= min(ends)
        return float(below_all == above)
    root = brentq(lambda x: float(f(np.array(x))) - value, LOW, HIGH, xtol=1e-14)
    share_above = (HIGH - root) / (HIGH - LOW) if sign > 0 else (root - LOW) / (HIGH - LOW)
    return share_above if above else 1.0 - share_above


def surrogate_error(result, level, name, f) -> np.ndarray:
    """max over the support of |expansion - exact|, per time (e of the module docstring)."""
    z = np.linspace(-1.0, 1.0, 2001)
    # Legendre germ z in [-1, 1]: L1 = 2 + 0.2 z (examples/fourbar_1d.toml).
    np.testing.assert_allclose(result.basis.to_physical(z[:, None])[:, 0], 2.0 + 0.2 * z)
    coefficients = np.asarray(result[level, name].coefficients)
    surrogate = np.tensordot(result.basis.evaluate(z[:, None]), coefficients, axes=(1, 0))
    return np.max(np.abs(surrogate - f(2.0 + 0.2 * z)), axis=0)


def widened(stats, key):
    """The 95 % interval of quantile ``key`` widened to twice its half-widths (~4σ)."""
    q = stats.quantiles[key]
    interval = stats.quantiles_interval[key]
    return q - 2 * (q - interval["lower"]), q + 2 * (interval["upper"] - q)


def motion_text() -> str:
    """examples/fourbar_1d.toml driven over a motion: theta1 = 40 deg + 40 deg * t."""
    text = (EXAMPLES / "fourbar_1d.toml").read_text()
    old = 'theta1 = { driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }'
    assert old in text, "the example changed: update this test"
    text = text.replace(old, f'theta1 = {{ driven = true, value = "40 deg + {CRANK_RATE!r}*t" }}')
    return text.replace("[analysis]", f"[motion]\nt = {{ start = 0.0, stop = 1.0, steps = "
                                      f"{MOTION_STEPS} }}\n\n[analysis]")


def motion_form(L1, step=None):
    """theta2 (rad) over the motion, shape L1.shape + (n_t,); at time ``step`` only, shape
    L1.shape."""
    crank = np.deg2rad(40.0) + CRANK_RATE * np.linspace(0.0, 1.0, MOTION_STEPS)
    if step is not None:
        return closed_form(np.asarray(L1), crank=crank[step], rate=CRANK_RATE, accel=0.0)
    return closed_form(np.asarray(L1)[..., None], crank=crank, rate=CRANK_RATE, accel=0.0)


# -- fixtures -------------------------------------------------------------------------------
QUANTITIES = [("position", "theta2"), ("position", "theta3"), ("position", "Cx"),
              ("position", "Cy"), ("velocity", "theta2"), ("velocity", "theta3")]
EXCEED = [("theta3>1.14", "position", "theta3", True, 1.14),
          ("Cx<6.6", "position", "Cx", False, 6.6),
          ("velocity.theta3>1.4", "velocity", "theta3", True, 1.4)]


@pytest.fixture(scope="module")
def problem():
    return mbuq.load(FOURBAR)


@pytest.fixture(scope="module")
def pce(problem):
    return mbuq.propagate(problem, "galerkin", order=6, quantiles=PROBABILITIES,
                          exceed=[spec for spec, *_ in EXCEED])


@pytest.fixture(scope="module")
def mc(problem):
    return mbuq.propagate(problem, "monte-carlo", samples=20_000, seed=7,
                          quantiles=PROBABILITIES, exceed=[spec for spec, *_ in EXCEED])


@pytest.fixture(scope="module")
def motion():
    return mbuq.loads(motion_text(), source="fourbar_motion.toml")


@pytest.fixture(scope="module")
def motion_pce(motion):
    return mbuq.propagate(motion, "galerkin", order=5, quantiles=(0.01, 0.05, 0.5, 0.95, 0.99),
                          exceed=["theta2>0.33"], draws=100_000)


@pytest.fixture(scope="module")
def motion_mc(motion):
    return mbuq.propagate(motion, "monte-carlo", samples=4000, seed=11,
                          quantiles=(0.05, 0.5, 0.95), exceed=["theta2>0.33"])


# -- order statistics --------------------------------------------------------------------------
def binomial_cdf(i, n, p):
    return sum(math.comb(n, r) * p**r * (1 - p) ** (n - r) for r in range(0, i + 1))


@pytest.mark.parametrize("n", [20, 57, 400])
@pytest.mark.parametrize("p", [0.05, 0.3, 0.5, 0.9])
def test_interval_ranks_are_the_binomial_order_statistics(n, p):
    j, k = interval_ranks(n, p)  # 0-based; -1 and n: unbounded
    # Coverage P(X_(j+1) <= xi_p <= X_(k+1)) = P(j + 1 <= B <= k), B ~ Bin(n, p).
    below = binomial_cdf(j, n, p) if j >= 0 else 0.0  # P(B <= j) = P(B < j + 1)
    above = 1.0 - binomial_cdf(k, n, p) if k < n else 0.0
    assert below <= 0.025 + 1e-12 and above <= 0.025 + 1e-12
    assert 1.0 - below - above >= 0.95 - 1e-12
    # ... and the narrowest such ranks: one step inwards breaks a tail.
    if j + 1 < n:
        assert binomial_cdf(j + 1, n, p) > 0.025
    if k - 1 >= 0:
        assert 1.0 - binomial_cdf(k - 1, n, p) > 0.025


def test_order_statistics_are_numpys_quantiles_and_sorted_values():
    rng = np.random.default_rng(3)
    values = rng.standard_normal((6, 300_001))  # long rows take the windowed selection
    values[1] = np.sort(values[1])[::-1]  # ordered: the strided subsample still brackets
    values[2, :200_000] = 0.25  # ties
    values[3] = rng.exponential(size=values.shape[1])
    q, lower, upper = order_statistics(values, PROBABILITIES)
    np.testing.assert_array_equal(q, np.quantile(values, PROBABILITIES, axis=1))
    ordered = np.sort(values, axis=1)
    for i, p in enumerate(PROBABILITIES):
        j, k = interval_ranks(values.shape[1], p)
        np.testing.assert_array_equal(lower[i], ordered[:, j])
        np.testing.assert_array_equal(upper[i], ordered[:, k])
    short = values[:, :50]
    q, lower, upper = order_statistics(short, (0.01, 0.5))
    np.testing.assert_array_equal(q, np.quantile(short, (0.01, 0.5), axis=1))
    assert np.all(lower[0] == -np.inf)  # 50 values cannot bound the 1 % quantile below


# -- quantiles -----------------------------------------------------------------------------------
@pytest.mark.parametrize("level, name", QUANTITIES)
def test_pce_quantiles_are_the_image_of_the_input_quantiles(pce, level, name):
    def f(L1):
        return closed_form(L1, level, name)

    stats = pce[level, name]
    e = surrogate_error(pce, level, name, f)
    assert e < 1e-6  # order 6 of a smooth function: the draws dominate
    scale = float(pce[level, name].std)
    for p in PROBABILITIES:
        key = repr(p)
        exact = exact_quantile(f, p)
        low, high = widened(stats, key)
        assert low - e <= exact <= high + e, (key, exact, stats.quantiles[key])
        # The interval is the draws' sampling error: ~ 4 sqrt(p (1-p) / n) / density wide.
        width = stats.quantiles_interval[key]["upper"] - stats.quantiles_interval[key]["lower"]
        assert 0 < width < 0.02 * scale
    assert pce.extra["answers"]["draws"] == 10**6 and pce.extra["answers"]["seed"] == 0


@pytest.mark.parametrize("level, name", QUANTITIES)
def test_monte_carlo_intervals_hold_the_exact_quantiles(mc, level, name):
    def f(L1):
        return closed_form(L1, level, name)

    stats = mc[level, name]
    for p in PROBABILITIES:
        key = repr(p)
        low, high = widened(stats, key)
        assert low <= exact_quantile(f, p) <= high, key
        # Distribution-free width vs the asymptotic 2 * 1.96 sqrt(p (1 - p) / n) / density;
        # the density of f(L1) at q_p is 2.5 / |f'(L1)| at the input's quantile.
        x = LOW + (HIGH - LOW) * (p if direction(f) > 0 else 1 - p)
        slope = abs(float(f(np.array(x + 1e-6)) - f(np.array(x - 1e-6)))) / 2e-6
        expected = 2 * 1.96 * math.sqrt(p * (1 - p) / 20_000) * slope / 2.5
        width = stats.quantiles_interval[key]["upper"] - stats.quantiles_interval[key]["lower"]
        assert 0.5 * expected < width < 2.0 * expected, key
    kept = mc.sample_values[level][name]
    assert kept.shape == (1, 20_000)
    np.testing.assert_array_equal([stats.quantiles[repr(p)] for p in PROBABILITIES],
                                  np.quantile(kept[0], PROBABILITIES))


def test_quantiles_after_the_fact_are_those_of_the_run(pce, mc):
    again = pce.quantiles(PROBABILITIES, interval=True)["position"]["theta2"]
    stored = pce["position", "theta2"]
    for i, p in enumerate(PROBABILITIES):
        key = repr(p)
        np.testing.assert_allclose(again[0][i], stored.quantiles[key], rtol=1e-12)
        np.testing.assert_allclose(again[1][i], stored.quantiles_interval[key]["lower"],
                                   rtol=1e-12)
        np.testing.assert_allclose(again[2][i], stored.quantiles_interval[key]["upper"],
                                   rtol=1e-12)
    # Other levels from the kept Monte Carlo samples; the same draws as result.sample.
    kept = mc.sample_values["velocity"]["Cx"][0]
    np.testing.assert_array_equal(mc.quantiles("0.3,0.7")["velocity"]["Cx"],
                                  np.quantile(kept, [0.3, 0.7]))
    draws = pce.sample(50_000, seed=3)["acceleration"]["theta3"]
    np.testing.assert_allclose(pce.quantiles([0.1, 0.6], draws=50_000, seed=3)
                               ["acceleration"]["theta3"], np.quantile(draws, [0.1, 0.6]),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="draws and seed apply"):
        mc.quantiles([0.5], draws=100)
    # Without kept samples a Monte Carlo result has the quantiles it was asked for, only.
    light = dataclasses.replace(mc, sample_values=None)
    np.testing.assert_array_equal(light.quantiles([0.2, 0.9])["position"]["Cy"],
                                  [mc["Cy"].quantiles["0.2"], mc["Cy"].quantiles["0.9"]])
    with pytest.raises(ValueError, match="keeps no samples"):
        light.quantiles([0.3])
    with pytest.raises(ValueError, match="keeps no samples"):
        light.exceedance("Cy>3.6")


@pytest.mark.slow  # in CI's `pytest -m slow` run
def test_memory_bounded_blocks_give_the_same_answers(pce, monkeypatch):
    whole = pce.quantiles(PROBABILITIES, draws=200_000, interval=True)
    probability = pce.exceedance("theta3>1.14", draws=200_000)
    # Tiny blocks: columns one at a time, the design rebuilt in chunks, short windows.
    monkeypatch.setattr(quantiles, "VALUE_FLOATS", 1000)
    monkeypatch.setattr(quantiles, "DESIGN_FLOATS", 5000)
    monkeypatch.setattr(quantiles, "SUBSAMPLE", 2**10)
    chunked = pce.quantiles(PROBABILITIES, draws=200_000, interval=True)
    for level in whole:
        for name in whole[level]:
            for a, b in zip(whole[level][name], chunked[level][name]):
                np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)
    # Rounding of other block shapes may move a draw across the threshold, no more.
    np.testing.assert_allclose(pce.exceedance("theta3>1.14", draws=200_000), probability,
                               atol=2e-5)


def test_quantiles_over_a_motion_per_time(motion_pce, motion_mc):
    e = surrogate_error(motion_pce, "position", "theta2", motion_form)
    for p in (0.05, 0.5, 0.95):
        key = repr(p)
        exact = exact_quantile(motion_form, p)
        assert exact.shape == (MOTION_STEPS,)
        low, high = widened(motion_pce["theta2"], key)
        assert np.all((low - e <= exact) & (exact <= high + e)), key
        low, high = widened(motion_mc["theta2"], key)
        assert np.all((low <= exact) & (exact <= high)), key


# -- exceedance -----------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, level, name, above, value", EXCEED)
def test_exceedance_of_one_configuration(pce, mc, spec, level, name, above, value):
    def f(L1):
        return closed_form(L1, level, name)

    exact = exact_exceedance(f, above, value)
    assert 0.05 < exact < 0.95  # a threshold inside the range
    for result in (pce, mc):
        found = result[level, name].exceedance[spec]
        p, se = float(found["probability"]), float(found["stderr"])
        n = 10**6 if result is pce else 20_000
        assert se == pytest.approx(math.sqrt(p * (1 - p) / n), rel=1e-12)
        margin = 4 * se
        if result is pce:
            e = float(surrogate_error(pce, level, name, f))
            margin += abs(exact_exceedance(f, above, value - e)
                          - exact_exceedance(f, above, value + e))
        assert abs(p - exact) <= margin, (result.method, p, exact)
        # After the fact: the same draws (PCE), the stored frequency (Monte Carlo).
        again = result.exceedance(spec)
        assert float(again[0]) == pytest.approx(p, abs=1e-5)
    # Attached to the quantity it names only.
    assert all(q.exceedance is None or set(q.exceedance) <= {s for s, *_ in EXCEED}
               for qs in pce.results.values() for q in qs.values())
    assert pce["position", "theta2"].exceedance is None


def test_exceedance_per_time_over_a_motion(motion_pce, motion_mc):
    e = surrogate_error(motion_pce, "position", "theta2", motion_form)
    for result in (motion_pce, motion_mc):
        found = result["theta2"].exceedance["theta2>0.33"]
        assert found["probability"].shape == (MOTION_STEPS,)
        for i in range(MOTION_STEPS):
            def f(L1, i=i):
                return motion_form(L1, i)

            exact = exact_exceedance(f, True, 0.33)
            margin = 4 * found["stderr"][i]
            if result is motion_pce:
                margin += abs(exact_exceedance(f, True, 0.33 - e[i])
                              - exact_exceedance(f, True, 0.33 + e[i]))
            assert abs(found["probability"][i] - exact) <= margin, (result.method, i)
    # each time has its own probability: they vary by a third over the motion
    p = motion_pce["theta2"].exceedance["theta2>0.33"]["probability"]
    assert p.max() - p.min() > 0.3


def test_exceedance_with_dropped_failures_uses_the_kept_samples():
    problem = mbuq.loads(failing_fourbar_text(), source="failing.toml")
    result = mbuq.propagate(problem, "monte-carlo", samples=6000, seed=4, drop_failed=True,
                            exceed=["theta3>1.7"], quantiles=[0.5])
    kept = result.samples - result.dropped
    assert result.dropped > 1000 and result.extra["answers"]["samples"] == kept
    assert result.sample_values["position"]["theta3"].shape == (1, kept)
    # Exact: L1 ~ U[5.5, 7.5] assembles for L1 <= (5 + sqrt(69)) / 2 (|BD| <= L2 + L3);
    # given that, the share of L1 where theta3 > 1.7 on a fine midpoint grid.
    top = (GROUND + math.sqrt(69.0)) / 2
    grid = 5.5 + (top - 5.5) * (np.arange(400_000) + 0.5) / 400_000
    (_, t3), _, _ = fourbar(grid, 2.0)
    exact = float(np.mean(t3 > 1.7))
    found = result["theta3"].exceedance["theta3>1.7"]
    p = float(found["probability"])
    assert float(found["stderr"]) == pytest.approx(math.sqrt(p * (1 - p) / kept), rel=1e-12)
    assert abs(p - exact) <= 4 * float(found["stderr"])
    assert abs(kept / result.samples - (top - 5.5) / 2.0) < 0.03  # the failures dropped


def test_grid_exceedance_is_the_grids_frequency_with_conservative_errors():
    problem = mbuq.load(EXAMPLES / "fourbar_2d.toml")
    n = 60
    result = mbuq.propagate(problem, "monte-carlo", samples=n, seed=2, grid=True,
                            exceed=["theta3>1.14"], quantiles=[0.25, 0.75])
    assert result.extra["answers"]["effective_samples"] == n
    # Exact: L1 ~ U[1.8, 2.2], L2 ~ U[5.75, 6.25] independent, on a fine midpoint grid.
    m = 1000
    mid = (np.arange(m) + 0.5) / m
    (_, t3), _, _ = fourbar((1.8 + 0.4 * mid)[:, None], (5.75 + 0.5 * mid)[None, :])
    exact = float(np.mean(t3 > 1.14))
    found = result["theta3"].exceedance["theta3>1.14"]
    p, se = float(found["probability"]), float(found["stderr"])
    grid_values = result.sample_values["position"]["theta3"][0]
    assert p == np.mean(grid_values > 1.14)  # the frequency of all n^2 runs
    assert se == pytest.approx(math.sqrt(p * (1 - p) / n), rel=1e-12)  # n, not n^2
    assert abs(p - exact) <= 4 * se
    exact_q = np.quantile(t3.ravel(), [0.25, 0.75])
    for key, value in zip(("0.25", "0.75"), exact_q):
        low, high = widened(result["theta3"], key)
        assert low <= value <= high


def test_executors_and_chunks_give_the_serial_answers(problem):
    options = dict(samples=3000, seed=5, block=1000, quantiles=[0.1, 0.9],
                   exceed=["theta3>1.14"])
    serial = mbuq.propagate(problem, "monte-carlo", **options)
    others = [mbuq.propagate(problem, "monte-carlo", workers=2, chunk=256, **options)]
    for other in others:
        for level, qs in serial.results.items():
            for name, q in qs.items():
                np.testing.assert_array_equal(other.sample_values[level][name],
                                              serial.sample_values[level][name])
                for key in q.quantiles:
                    assert other[level, name].quantiles[key] == q.quantiles[key]
        for key, value in serial["theta3"].exceedance["theta3>1.14"].items():
            assert other["theta3"].exceedance["theta3>1.14"][key] == value
    # The compiled kernel keeps no values: refused, not silently wrong; auto says so.
    with pytest.raises(OptionError, match="keeps no values"):
        mbuq.propagate(problem, "monte-carlo", backend="numba", **options)
    assert serial.extra["backend"] == "numpy" and "numpy path" in serial.extra["backend_note"]


@pytest.mark.slow  # in CI's `pytest -m slow` run: a local cluster takes seconds to start
def test_a_dask_cluster_gives_the_serial_answers(problem):
    pytest.importorskip("dask.distributed")
    options = dict(samples=3000, seed=5, block=1000, quantiles=[0.1, 0.9],
                   exceed=["theta3>1.14"])
    serial = mbuq.propagate(problem, "monte-carlo", **options)
    cluster = mbuq.propagate(problem, "monte-carlo", executor="dask", workers=2, **options)
    np.testing.assert_array_equal(cluster.sample_values["velocity"]["Cx"],
                                  serial.sample_values["velocity"]["Cx"])
    assert cluster["theta3"].quantiles == serial["theta3"].quantiles
    assert cluster["theta3"].exceedance["theta3>1.14"]["probability"] == \
        serial["theta3"].exceedance["theta3>1.14"]["probability"]


# -- options, errors, budget ----------------------------------------------------------------------
@pytest.mark.parametrize("options, words", [
    (dict(exceed=["theta3=1"]), ["'theta3=1'", "only > and <"]),
    (dict(exceed=["theta3>abc"]), ["'theta3>abc'", "not a number"]),
    (dict(exceed="theta3"), ["'theta3'", "QUANTITY>VALUE"]),
    (dict(exceed=["theta9>1"]), ["'theta9>1'", "theta2, theta3, Cx, Cy"]),
    (dict(exceed=["velocity.Cz<2"]), ["'velocity.Cz<2'", "at level 'velocity'"]),
    (dict(quantiles=[0.0, 0.5]), ["0.0", "(0, 1)"]),
    (dict(quantiles="0.1,x"), ["'x'", "not a probability"]),
    (dict(quantiles=[]), ["at least one"]),
    (dict(draws=0), ["draws=0"]),
])
def test_bad_requests_are_option_errors_naming_them(problem, options, words):
    with pytest.raises(OptionError) as info:
        mbuq.propagate(problem, "galerkin", order=1, **options)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def test_thresholds_take_constant_expressions_and_levels(pce):
    p, _ = pce.exceedance("theta3 > 65 deg")  # 65 deg = 1.1345 rad
    exact = exact_exceedance(lambda L1: closed_form(L1, "position", "theta3"), True,
                             np.deg2rad(65.0))
    assert abs(float(p) - exact) < 0.01
    with pytest.raises(OptionError, match="no quantity 'omega'"):
        pce.exceedance("velocity.omega>1")
    with pytest.raises(OptionError, match="'theta3>>1'"):
        pce.exceedance("theta3>>1")


def test_draws_are_an_option_of_the_pce_methods_only(problem):
    with pytest.raises(OptionError, match="unknown option draws for method 'monte-carlo'"):
        mbuq.propagate(problem, "monte-carlo", samples=100, draws=10)


def test_monte_carlo_quantiles_are_refused_beyond_the_memory(problem, monkeypatch):
    monkeypatch.setattr(budget, "MEMORY_LIMIT", 200 * 2**20)
    monkeypatch.delenv(budget.MEMORY_ENV, raising=False)
    budget_of(problem, "monte-carlo", samples=10**7, exceed=["theta3>1"])  # counted: fits
    with pytest.raises(budget.BudgetError) as info:
        budget_of(problem, "monte-carlo", samples=10**7, quantiles=[0.5])
    message = str(info.value)
    assert "10 000 000 samples x 4 quantities x 1 times x 3 levels" in message
    assert "210 MB" in message and "no quantiles" in message  # the limit, the way out


# -- JSON, records, the command line -----------------------------------------------------------
def test_json_keys_and_records(pce, problem):
    document = json.loads(json.dumps(pce.to_dict(), allow_nan=False))
    theta3 = document["results"]["position"]["theta3"]
    keys = ["0.01", "0.2", "0.5", "0.9", "0.99"]
    assert list(theta3["quantiles"]) == keys
    assert theta3["quantiles"]["0.5"] == pytest.approx(float(pce["theta3"].quantiles["0.5"]))
    assert set(theta3["quantiles_interval"]["0.01"]) == {"lower", "upper"}
    assert list(theta3["exceedance"]) == ["theta3>1.14"]
    assert set(theta3["exceedance"]["theta3>1.14"]) == {"probability", "stderr"}
    assert "exceedance" not in document["results"]["position"]["theta2"]
    assert set(document["extra"]["answers"]) == {"from", "draws", "seed", "confidence",
                                                 "time_s"}
    rows = [r for r in pce.records() if r["level"] == "position" and r["quantity"] == "theta3"]
    assert {"q0.01", "q0.01_lower", "q0.01_upper", "P(theta3>1.14)",
            "P(theta3>1.14)_stderr"} <= set(rows[0])
    # Without the options: the document of before, no new key anywhere.
    plain = mbuq.propagate(problem, "galerkin", order=2).to_dict()
    assert set(plain["results"]["position"]["theta3"]) == {
        "mean", "std", "error_estimate", "coefficients", "sobol_first", "sobol_total"}
    assert "answers" not in plain["extra"]


def run_cli(capsys, *argv):
    code = main(["run", FOURBAR, *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_cli_table_and_json(capsys, tmp_path):
    target = tmp_path / "r.json"
    code, out, _ = run_cli(capsys, "--quantiles", "0.05,0.5,0.95", "--exceed", "theta3>1.14",
                           "--exceed", "velocity.theta2<-0.1", "--draws", "1e5", "--json",
                           str(target))
    assert code == EXIT_OK
    document = json.loads(target.read_text())
    header = next(line for line in out.splitlines() if line.startswith("position "))
    assert header.split()[-3:] == ["q0.05", "q0.5", "q0.95"]
    row = next(line for line in out.splitlines() if line.startswith("  theta3 "))
    quantiles_json = document["results"]["position"]["theta3"]["quantiles"]
    np.testing.assert_allclose([float(v) for v in row.split()[-3:]],
                               [quantiles_json[k] for k in ("0.05", "0.5", "0.95")], rtol=1e-8)
    assert document["extra"]["answers"]["draws"] == 100_000
    p = document["results"]["position"]["theta3"]["exceedance"]["theta3>1.14"]["probability"]
    line = next(line for line in out.splitlines() if "theta3>1.14 (position)" in line)
    assert f"P = {p:.9g} ±" in line
    assert "velocity.theta2<-0.1 (velocity)" in out
    assert "velocity.theta2<-0.1" in document["results"]["velocity"]["theta2"]["exceedance"]


@pytest.mark.parametrize("argv, spec", [
    (["--exceed", "theta3=1"], "theta3=1"),
    (["--exceed", "theta3>1", "--exceed", "theta3>abc"], "theta3>abc"),
    (["--exceed", "phi>1"], "phi>1"),
    (["--quantiles", "0.5,1.5"], "1.5"),
    (["--method", "monte-carlo", "--samples", "100", "--draws", "10"], "draws"),
])
def test_cli_bad_requests_exit_2_with_one_line(capsys, argv, spec):
    code, out, err = run_cli(capsys, *argv)
    assert code == EXIT_USAGE and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mbuq: error:") and spec in lines[0]


def test_cli_over_a_motion_reports_the_largest_probability_and_when(capsys, tmp_path,
                                                                     motion_mc):
    path = tmp_path / "motion.toml"
    path.write_text(motion_text())
    code = main(["run", str(path), "--method", "monte-carlo", "--samples", "4000", "--seed",
                 "11", "--exceed", "theta2>0.33", "--report", str(tmp_path / "figs")])
    captured = capsys.readouterr()
    out = captured.out
    assert code == EXIT_OK
    assert "keeps its samples only with --quantiles" in captured.err
    p = motion_mc["theta2"].exceedance["theta2>0.33"]["probability"]
    i = int(np.argmax(p))
    line = next(line for line in out.splitlines() if "theta2>0.33 (position)" in line)
    assert f"max P = {p[i]:.9g} ±" in line and f"at t = {motion_mc.time[i]:g} s" in line
    assert f"final P = {p[-1]:.9g} ±" in line
    assert (tmp_path / "figs" / "bands_position.png").read_bytes()[:4] == b"\x89PNG"


# -- figures --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def figure_module():
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from mbuq.engine import plotting

    return Figure, plotting


def band_ranges(ax):
    from matplotlib.collections import PolyCollection

    return {c.get_label(): (c.get_paths()[0].vertices[:, 1].min(),
                            c.get_paths()[0].vertices[:, 1].max())
            for c in ax.collections if isinstance(c, PolyCollection)}


def test_plot_one_configuration_draws_the_density(figure_module, pce, mc):
    Figure, plotting = figure_module
    fig = pce.plot(reference=mc)
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    ax = fig.axes[0]  # theta2
    (kde,) = [line for line in ax.get_lines() if "KDE" in line.get_label()]
    x, y = kde.get_xdata(), kde.get_ydata()
    assert np.sum(y) * (x[1] - x[0]) == pytest.approx(1.0, abs=1e-3)
    # The exact density of theta2 at its median: 2.5 / |theta2'(L1)| at L1 = 2.
    slope = abs(float(closed_form(np.array(2.0 + 1e-6)) - closed_form(np.array(2.0 - 1e-6))))
    exact = 2.5 / (slope / 2e-6)
    median = float(exact_quantile(closed_form, 0.5))
    assert np.interp(median, x, y) == pytest.approx(exact, rel=0.05)
    assert len(ax.patches) == plotting.HISTOGRAM_BINS  # the Monte Carlo histogram beside it
    own = Figure()
    axes = own.subplots(1, 2)
    assert mc.plot(["theta2", "Cx"], ax=axes) is own and own._suptitle is None
    assert len(axes[0].patches) == plotting.HISTOGRAM_BINS


def test_plot_over_a_motion_draws_quantile_bands(figure_module, motion_pce, motion_mc):
    Figure, plotting = figure_module
    fig = motion_pce.plot("theta2")
    ranges = band_ranges(fig.axes[0])
    assert list(ranges) == ["1–99 %", "5–95 %"]
    q = motion_pce["theta2"].quantiles
    assert ranges["1–99 %"] == pytest.approx((q["0.01"].min(), q["0.99"].max()))
    (median,) = [line for line in fig.axes[0].get_lines() if line.get_label() == "median"]
    np.testing.assert_array_equal(median.get_ydata(), q["0.5"])
    # The Monte Carlo quantiles asked for (5-95 %); ±σ on request, and for a run without.
    assert list(band_ranges(motion_mc.plot("theta2").axes[0])) == ["5–95 %"]
    assert list(band_ranges(motion_pce.plot("theta2", bands="sigma").axes[0])) == ["±2σ", "±1σ"]
    plain = mbuq.propagate(mbuq.loads(motion_text(), source="m.toml"), "monte-carlo",
                           samples=200, seed=1)
    assert list(band_ranges(plain.plot("theta2").axes[0])) == ["±2σ", "±1σ"]
    with pytest.raises(ValueError, match="propagate with quantiles"):
        plain.plot("theta2", bands="quantiles")
    own = Figure()
    axes = own.subplots(2, 1)
    assert motion_pce.plot(["theta2", "theta3"], ax=axes, reference=motion_mc) is own
    labels = [line.get_label() for line in axes[1].get_lines()]
    assert "reference mean (monte-carlo)" in labels and "reference 5–95 %" in labels
