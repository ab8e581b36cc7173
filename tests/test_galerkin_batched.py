"""The intrusive schemes of a kinematic chain solve all time steps together (#15): the
batched solve equals the per-time-step reference (``kinematic_galerkin._PER_STEP``, the
scheme before the batching) to 1e-12 of each quantity's scale, with the same Newton
iteration count at every time step.

Cases: every kinematic example in examples/ at order 1 or 2 (one configuration and
motions, with bodies: forces and reactions), a redundant closure (least squares per time
step), the five-bar with bodies of the benchmark, the matrix-free GMRES path
(``DENSE_BUDGET = 0``) and the chunked formation of the block Jacobians.
"""

from pathlib import Path

import numpy as np
import pytest

import mbuq
from mbuq import propagate
from mbuq.models import kinematic_galerkin

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
METHODS = ("galerkin", "projected-newton")

#: Examples that take a few seconds per pair of runs (long motions at order 2).
SLOW = {"watt_sixbar.toml", "slider_crank_torque.toml", "fourbar_torque.toml"}

REDUNDANT = """
name = "four-bar with a redundant closure"
[parameters]
L0 = 5.0
L1 = { distribution = "uniform", low = 1.8, high = 2.2 }
L2 = 6.0
L3 = 4.0
[coordinates]
theta1 = { driven = true, value = "60 deg + 2*pi*t" }
theta2 = { guess = "20 deg" }
theta3 = { guess = "65 deg" }
[constraints]
x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
d = "(L1*cos(theta1) + L2*cos(theta2) - L0)**2 + (L1*sin(theta1) + L2*sin(theta2))**2 - L3**2"
[outputs]
Cx = "L1*cos(theta1) + L2*cos(theta2)"
[motion]
t = { start = 0.0, stop = 1.0, steps = 11 }
"""

FIVEBAR = """
name = "five-bar, driven cranks"
[parameters]
d = 0.25
a1 = 0.2
a2 = 0.2
b1 = { distribution = "uniform", low = 0.298, high = 0.302 }
b2 = { distribution = "uniform", low = 0.298, high = 0.302 }
m = { distribution = "uniform", low = 0.3, high = 0.5 }
[coordinates]
theta1 = { driven = true, value = "2.0 + 0.3*sin(pi*t)" }
theta2 = { guess = "46 deg" }
theta3 = { guess = "134 deg" }
theta4 = { driven = true, value = "1.1416 + 0.3*cos(pi*t)" }
[constraints]
close_x = "a1*cos(theta1) + b1*cos(theta2) - d - a2*cos(theta4) - b2*cos(theta3)"
close_y = "a1*sin(theta1) + b1*sin(theta2) - a2*sin(theta4) - b2*sin(theta3)"
[outputs]
tool_x = "a1*cos(theta1) + b1*cos(theta2)"
[bodies]
distal1 = { mass = "m", com = ["a1*cos(theta1) + b1/2*cos(theta2)", "a1*sin(theta1) + b1/2*sin(theta2)"], angle = "theta2", inertia = "m*b1**2/12" }
distal2 = { mass = 0.4, com = ["d + a2*cos(theta4) + b2/2*cos(theta3)", "a2*sin(theta4) + b2/2*sin(theta3)"], angle = "theta3", inertia = "0.4*b2**2/12" }
[dynamics]
gravity = [0.0, -9.81]
[motion]
t = { start = 0.0, stop = 0.5, steps = 7 }
"""  # noqa: E501


def kinematic_examples():
    """(file name, problem) of every kinematic example."""
    found = []
    for path in sorted(EXAMPLES.glob("*.toml")):
        problem = mbuq.load(path)
        if problem.kind == "kinematic":
            found.append((path.name, problem))
    return found


EXAMPLE_PROBLEMS = kinematic_examples()


def both(problem, method, order, monkeypatch):
    """The per-step reference (numpy kernels, the scheme before #15) and the batched result
    of one scheme (compiled kernels when numba is installed)."""
    monkeypatch.setattr(kinematic_galerkin, "_PER_STEP", True)
    reference = propagate(problem, method, order=order, backend="numpy")
    monkeypatch.setattr(kinematic_galerkin, "_PER_STEP", False)
    return reference, propagate(problem, method, order=order)


def assert_same(reference, batched):
    """Every coefficient within 1e-12 of its quantity's largest; same Newton counts."""
    assert batched.extra["newton_iterations"] == reference.extra["newton_iterations"]
    assert set(batched.results) == set(reference.results)
    for level, quantities in reference.results.items():
        assert set(batched.results[level]) == set(quantities)
        for name, want in quantities.items():
            got = batched.results[level][name].coefficients
            scale = np.max(np.abs(want.coefficients), initial=0.0)
            np.testing.assert_allclose(got, want.coefficients, rtol=0, atol=1e-12 * scale,
                                       err_msg=f"{level} {name}")


def test_the_examples_are_found():
    names = {name for name, _ in EXAMPLE_PROBLEMS}
    assert {"fourbar_2d.toml", "slider_crank.toml", "scara_kinematics.toml"} <= names


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "name, problem",
    [pytest.param(name, problem, id=name,
                  marks=[pytest.mark.slow] if name in SLOW else [])
     for name, problem in EXAMPLE_PROBLEMS])
def test_examples_match_the_per_step_scheme(name, problem, method, monkeypatch):
    order = 1 if problem.time is not None else 2
    assert_same(*both(problem, method, order, monkeypatch))


@pytest.mark.parametrize("method", METHODS)
def test_five_bar_with_bodies(method, monkeypatch):
    """Forces and reactions over a motion, three random variables, order 2."""
    problem = mbuq.loads(FIVEBAR, source="fivebar.toml")
    reference, batched = both(problem, method, 2, monkeypatch)
    assert "force" in batched.results and "reaction" in batched.results
    assert_same(reference, batched)


@pytest.mark.parametrize("method", METHODS)
def test_redundant_constraints(method, monkeypatch):
    """Tall block systems: least squares, per time step."""
    assert_same(*both(mbuq.loads(REDUNDANT), method, 2, monkeypatch))


def test_gmres_path(monkeypatch):
    """Above the dense budget the block systems are solved matrix-free per time step."""
    monkeypatch.setattr(kinematic_galerkin, "DENSE_BUDGET", 0)
    problem = mbuq.load(EXAMPLES / "slider_crank.toml")
    assert_same(*both(problem, "galerkin", 2, monkeypatch))


def test_chunked_block_jacobians(monkeypatch):
    """A small chunk: one time step per matrix product, without the pair weights."""
    problem = mbuq.loads(FIVEBAR, source="fivebar.toml")
    reference, _ = both(problem, "galerkin", 2, monkeypatch)
    monkeypatch.setattr(kinematic_galerkin, "DENSE_CHUNK", 64)
    assert_same(reference, propagate(problem, "galerkin", order=2))


def test_varying_iteration_counts(monkeypatch):
    """Time steps that converge at different iterations keep their own sequences."""
    problem = mbuq.load(EXAMPLES / "slider_crank_torque.toml")
    reference, batched = both(problem, "galerkin", 1, monkeypatch)
    assert len(set(reference.extra["newton_iterations"])) > 1
    assert_same(reference, batched)
