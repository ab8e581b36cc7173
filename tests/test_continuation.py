"""Continuation along motions: the output grid never decides the answer, branches are
tracked, angles stay continuous, singular passages are reported (docs/propagation.md,
"What a motion guarantees"). References are closed forms and Gauss quadrature."""

from __future__ import annotations

import numpy as np
import pytest

import mbuq
from mbuq.cli import main
from mbuq.kinematics import Status, solve
from mbuq.kinematics.batch import solve_batch

SLIDER_CRANK = """
name = "slider-crank at 12-27 rad/s"
[parameters]
r = 0.1
l = 0.35
e = 0.02
w = {{ distribution = "uniform", low = 12.0, high = 27.0 }}
[coordinates]
theta = {{ driven = true, value = "w*t" }}
phi = {{ guess = "-3 deg" }}
x = {{ guess = 0.45 }}
[constraints]
loop_x = "r*cos(theta) + l*cos(phi) - x"
loop_y = "r*sin(theta) + l*sin(phi) - e"
[motion]
t = {{ start = 0.0, stop = 0.5, steps = {steps} }}
"""

TOGGLE = """
name = "four-bar through a toggle"
[parameters]
L0 = 5.0
L1 = 2.0
L2 = 7.0
L3 = {L3}
[coordinates]
theta1 = {{ driven = true, value = "pi/2 + 2*pi*t" }}
theta2 = {{ guess = "0.3" }}
theta3 = {{ guess = "1.2" }}
[constraints]
x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
[motion]
t = {{ start = 0.0, stop = 1.0, steps = {steps} }}
"""


def slider_crank_closed_form(w, t, r=0.1, length=0.35, e=0.02):
    """φ and x of the slider-crank on the branch of the guess (slider to the right)."""
    theta = w * t
    phi = np.arcsin((e - r * np.sin(theta)) / length)
    return phi, r * np.cos(theta) + length * np.cos(phi)


def exact_moments(f, low, high, nodes=400):
    """Mean and std of f(w), w ~ U[low, high], by Gauss-Legendre quadrature."""
    z, weights = np.polynomial.legendre.leggauss(nodes)
    w = 0.5 * (low + high) + 0.5 * (high - low) * z
    values = f(w)
    weights = weights / 2
    mean = weights @ values
    return mean, np.sqrt(weights @ (values - mean) ** 2)


def test_coarse_output_grid_gives_the_closed_form_per_sample():
    problem = mbuq.loads(SLIDER_CRANK.format(steps=3))
    w = np.linspace(12.0, 27.0, 31)
    parameters = np.column_stack([np.full(w.size, 0.1), np.full(w.size, 0.35),
                                  np.full(w.size, 0.02), w])
    for solver in (solve, solve_batch):
        result = solver(problem, parameters)
        assert np.all(result.status == Status.OK)
        phi, x = slider_crank_closed_form(w[:, None], problem.time[None, :])
        assert np.allclose(result.q[..., 1], phi, atol=1e-9)  # not wound by 2π
        assert np.allclose(result.q[..., 2], x, atol=1e-9)


@pytest.mark.parametrize("method", ["nisp", "regression", "galerkin"])
def test_pce_statistics_do_not_depend_on_the_output_grid(method):
    options = {"order": 4, **({"seed": 5} if method == "regression" else {})}
    coarse = mbuq.propagate(mbuq.loads(SLIDER_CRANK.format(steps=3)), method, **options)
    fine = mbuq.propagate(mbuq.loads(SLIDER_CRANK.format(steps=201)), method, **options)
    for name in ("phi", "x"):
        for stat in ("mean", "std"):
            a = getattr(coarse["position"][name], stat)
            b = getattr(fine["position"][name], stat)[::100]
            assert np.allclose(a, b, rtol=1e-7, atol=1e-10), (name, stat)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_monte_carlo_on_three_output_times_matches_the_closed_form(backend):
    if backend == "numba":
        pytest.importorskip("numba")
    problem = mbuq.loads(SLIDER_CRANK.format(steps=3))
    result = mbuq.propagate(problem, "monte-carlo", samples=4000, seed=7, backend=backend)
    x = result["position"]["x"]
    for j, t in enumerate(problem.time):
        mean, std = exact_moments(lambda w, t=t: slider_crank_closed_form(w, t)[1], 12, 27)
        assert abs(x.mean[j] - mean) <= 4 * x.stderr_mean[j] + 1e-12, t
        assert abs(x.std[j] - std) <= 4 * x.stderr_std[j] + 1e-12, t


def test_compiled_and_numpy_monte_carlo_agree_over_internal_steps():
    pytest.importorskip("numba")
    problem = mbuq.loads(SLIDER_CRANK.format(steps=3))
    a = mbuq.propagate(problem, "monte-carlo", samples=2000, seed=3, backend="numpy")
    b = mbuq.propagate(problem, "monte-carlo", samples=2000, seed=3, backend="numba")
    for name in ("phi", "x"):
        assert np.allclose(a["position"][name].mean, b["position"][name].mean, rtol=1e-9,
                           atol=1e-12)


def test_many_turns_between_two_outputs_stay_on_the_branch():
    # A crank-rocker turned five times between its two output times: the rocker and the
    # coupler come back to where they started (no winding, no branch change).
    text = TOGGLE.replace('"pi/2 + 2*pi*t"', '"pi/2 + 10*pi*t"').format(L3="4.5", steps=2)
    problem = mbuq.loads(text)
    for solver in (solve, solve_batch):
        result = solver(problem, problem.nominal_parameters[None])
        assert np.all(result.status == Status.OK)
        assert np.allclose(result.q[0, 1, 1:], result.q[0, 0, 1:], atol=1e-9)


def test_a_drive_that_swings_back_between_outputs_is_followed():
    # θ1 swings out by 2 rad and back between the two output times: a predictor from the
    # outputs alone would see no motion at all; the answer must equal the fine grid's.
    text = TOGGLE.replace('"pi/2 + 2*pi*t"', '"pi/2 + 2*sin(pi*t)**2"')
    coarse = mbuq.loads(text.format(L3="4.5", steps=2))
    fine = mbuq.loads(text.format(L3="4.5", steps=1001))
    a = solve(coarse, coarse.nominal_parameters)
    b = solve(fine, fine.nominal_parameters)
    assert np.allclose(a.q[[0, -1]], b.q[[0, -1]], atol=1e-9)


@pytest.mark.parametrize("solver", [solve, solve_batch])
@pytest.mark.parametrize("steps, index", [(101, 75), (7, 5)])
def test_a_toggle_is_reported_singular_at_the_output_time_of_the_passage(solver, steps,
                                                                         index):
    problem = mbuq.loads(TOGGLE.format(L3="4.0", steps=steps))
    result = solver(problem, problem.nominal_parameters[None])
    status = result.status[0]
    assert status[index] == Status.SINGULAR
    assert np.all(status[:index] == Status.OK)  # the first failure is the passage
    # Away from the toggle the values are the branch's, continuous after the passage.
    assert np.all(np.abs(result.qdd[0][status == Status.OK]) < 1e3)


def test_a_near_toggle_that_is_not_singular_is_solved():
    problem = mbuq.loads(TOGGLE.format(L3="4.02", steps=101))
    result = solve(problem)
    assert result.all_ok


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_check_and_every_method_exit_3_on_a_toggle(tmp_path, capsys):
    path = tmp_path / "toggle.toml"
    path.write_text(TOGGLE.format(L3="4.0", steps=101))
    assert main(["check", str(path)]) == 3
    assert "t=0.75 s" in capsys.readouterr().err
    random = tmp_path / "random.toml"
    random.write_text(TOGGLE.format(
        L3='{ distribution = "uniform", low = 3.9999, high = 4.0001 }', steps=101))
    assert main(["run", str(random), "--method", "nisp"]) == 3
    assert main(["run", str(random), "--method", "monte-carlo", "--samples", "20"]) == 3


def test_a_one_by_one_singular_passage_is_reported():
    # u³ = t - 1/2: Φ_u = 3u² vanishes at t = 1/2 without changing sign; its 1×1 Hadamard
    # ratio would always be 1, the conditioning scaled to Φ_q goes to 0.
    problem = mbuq.loads("""
[parameters]
a = 1.0
[coordinates]
v = { driven = true, value = "a*(t - 0.5)" }
u = { guess = -0.8 }
[constraints]
cubic = "u**3 - v"
[motion]
t = { start = 0.0, stop = 1.0, steps = 11 }
""")
    for solver in (solve, solve_batch):
        result = solver(problem, problem.nominal_parameters[None])
        status = result.status[0]
        assert status[5] == Status.SINGULAR
        assert np.all(status[np.arange(11) != 5] == Status.OK)
        assert np.allclose(result.q[0, 6:, 1], np.cbrt(problem.time[6:] - 0.5), atol=1e-9)


def test_a_jump_that_halving_does_not_remove_is_reported_not_taken():
    # A corrector that always lands 2π away from the predictor (a winding) or on the other
    # branch: continuation halves the step to the end, then reports BRANCH_LOST.
    from mbuq.kinematics.continuation import MAX_SUBSTEPS, StepState, advance_rows

    calls = []

    def jumping(rows, t, start):
        calls.append(t)
        u = start + 2 * np.pi
        ones = np.ones(rows.size)
        return (np.full(rows.size, Status.OK, dtype=np.int8), u, np.zeros_like(u),
                np.zeros_like(u), ones.astype(np.int8), 0 * ones, ones)

    state = StepState(np.zeros((3, 2)), np.ones((3, 2)), np.zeros((3, 2)),
                      np.ones(3, dtype=np.int8))
    status, _ = advance_rows(jumping, np.arange(3), 0.0, 0.1, state)
    assert np.all(status == Status.BRANCH_LOST)
    assert len(calls) <= MAX_SUBSTEPS + 1  # bounded work


def test_a_smooth_step_is_taken_in_one_solve():
    from mbuq.kinematics.continuation import StepState, advance_rows

    def exact(rows, t, start):  # u(t) = sin(t): the solve returns the path itself
        u = np.full((rows.size, 1), np.sin(t))
        ones = np.ones(rows.size)
        return (np.full(rows.size, Status.OK, dtype=np.int8), u, np.cos(t) + 0 * u,
                -np.sin(t) + 0 * u, ones.astype(np.int8), 0 * ones, ones)

    state = StepState(np.zeros((2, 1)), np.ones((2, 1)), np.zeros((2, 1)),
                      np.ones(2, dtype=np.int8))
    status, end = advance_rows(exact, np.arange(2), 0.0, 0.05, state)
    assert np.all(status == Status.OK)
    assert np.allclose(end.u, np.sin(0.05))


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_a_sample_does_not_depend_on_the_samples_solved_with_it():
    # Samples at the edge of assembly (L3 < 4 cannot turn the crank) need many sub-steps;
    # they must not use up the budget of valid samples in the same batch.
    problem = mbuq.loads(TOGGLE.format(L3="4.0", steps=2))
    valid = np.tile(problem.nominal_parameters, (60, 1))
    valid[:, 3] = 4.0005
    failing = np.tile(problem.nominal_parameters, (40, 1))
    failing[:, 3] = np.linspace(3.9999, 3.99999, 40)
    for solver in (solve, solve_batch):
        alone = solver(problem, valid)
        mixed = solver(problem, np.vstack([valid, failing]))
        assert np.all(alone.status == Status.OK)
        assert np.all(mixed.status[:60] == Status.OK)
        assert np.all(mixed.status[60:, -1] != Status.OK)
        assert np.allclose(mixed.q[:60], alone.q, atol=1e-12)
