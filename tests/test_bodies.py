"""[bodies]: the energies they give, their physical checks, and control files with bodies.

The reference for the energies is examples/two_link_ctc.toml, whose kinetic and
potential energies are written out by hand: the same arm written as bodies must give the
same M and N (a separately derived path through the loader and mbuq.model.bodies).
"""

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.errors import BackendError, NonPhysicalParameterError, ProblemFileError
from mbuq.status import Status

FOURBAR = (EXAMPLES / "fourbar_torque.toml").read_text()
COUPLER_MASS = 'm2 = { distribution = "uniform", low = 5.4, high = 6.6 }'

#: examples/two_link_ctc.toml with its energies replaced by bodies: uniform rods (centre of
#: mass at mid-length, m l²/12) and a point payload at the tip.
TWO_LINK_BODIES = (EXAMPLES / "two_link_ctc.toml").read_text().split("[dynamics]")[0] + """
[bodies.upper]
mass = "m1"
com = ["l1/2*cos(theta1)", "l1/2*sin(theta1)"]
angle = "theta1"
inertia = "m1*l1**2/12"
[bodies.fore]
mass = "m2"
com = ["l1*cos(theta1) + l2/2*cos(theta1 + theta2)",
       "l1*sin(theta1) + l2/2*sin(theta1 + theta2)"]
angle = "theta1 + theta2"
inertia = "m2*l2**2/12"
[bodies.payload]
mass = "mp"
com = ["l1*cos(theta1) + l2*cos(theta1 + theta2)", "l1*sin(theta1) + l2*sin(theta1 + theta2)"]
angle = 0
inertia = 0

[dynamics]
gravity = [0.0, -9.81]
forces = { theta1 = "-b1*theta1_dot" }
""" + "[trajectory]" + (EXAMPLES / "two_link_ctc.toml").read_text().split("[trajectory]")[1]


def test_bodies_give_the_hand_written_energies_of_the_two_link_arm():
    energies = mbuq.load(EXAMPLES / "two_link_ctc.toml")
    bodies = mbuq.loads(TWO_LINK_BODIES, source="two_link_bodies.toml")
    assert bodies.is_control and len(bodies.dynamics.bodies) == 3
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-2, 2, (50, 2)), rng.uniform(-3, 3, (50, 2))
    s = energies.parameter_values(np.array([[2.1, 0.395, 0.45]]))[0]
    for kernel in ("mass", "bias"):
        args = (q, s) if kernel == "mass" else (q, qd, s)
        want = getattr(energies.dynamics_model, kernel).numpy(*args)
        got = getattr(bodies.dynamics_model, kernel).numpy(*args)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_negative_nominal_mass_is_refused_when_loading():
    text = FOURBAR.replace(COUPLER_MASS, "m2 = -3.0")
    with pytest.raises(ProblemFileError, match="bodies: unphysical at the nominal parameters: "
                                               "body coupler: mass -3 kg is negative"):
        mbuq.loads(text, source="f.toml")


def test_mass_that_depends_on_coordinates_is_refused():
    text = FOURBAR.replace('mass = "m2"', 'mass = "m2*cos(theta2)"')
    with pytest.raises(ProblemFileError, match="bodies.coupler.mass.*theta2"):
        mbuq.loads(text, source="f.toml")


def test_samples_with_a_negative_mass_are_non_physical():
    problem = mbuq.loads(FOURBAR.replace(COUPLER_MASS, 'm2 = { distribution = "uniform", '
                                                      'low = -1.0, high = 6.6 }'),
                         source="f.toml")
    result = mbuq.propagate(problem, "monte-carlo", samples=400, seed=3, drop_failed=True)
    # P(m2 < 0) = 1/7.6: the failed count is binomial around 400/7.6 = 52.6 (std 6.8).
    assert abs(result.failed - 400 / 7.6) < 4 * 6.8
    assert result.extra["failures"] == {Status.NON_PHYSICAL.name: result.failed}
    with pytest.raises(NonPhysicalParameterError, match="body coupler: mass .* is negative"):
        mbuq.propagate(problem, "galerkin", order=2)


def test_unbounded_mass_reaching_negative_values_is_refused():
    problem = mbuq.loads(FOURBAR.replace(COUPLER_MASS, 'm2 = { distribution = "normal", '
                                                      'mean = 6.0, std = 1.5 }'),
                         source="f.toml")
    with pytest.raises(NonPhysicalParameterError, match="m2 ~ Normal.*probability above 1e-06"):
        mbuq.propagate(problem, "nisp", order=2)


def test_spatial_inertia_breaking_the_triangle_inequality_is_refused():
    text = """
    [parameters]
    m = 1.0
    [coordinates]
    psi = { driven = true, value = "t" }
    [bodies.disc]
    mass = "m"
    com = ["0", "0", "0"]
    rotation = [["z", "psi"]]
    inertia = [1.0, 1.0, 3.0]
    [motion]
    t = { start = 0.0, stop = 1.0, steps = 3 }
    """
    with pytest.raises(ProblemFileError, match="break the triangle inequality"):
        mbuq.loads(text, source="d.toml")
    fine = mbuq.loads(text.replace("[1.0, 1.0, 3.0]", "[1.0, 1.0, 2.0]"), source="d.toml")
    assert fine.has_dynamics


def test_numba_backend_is_refused_with_dynamics_and_auto_falls_back():
    pytest.importorskip("numba")
    problem = mbuq.load(EXAMPLES / "fourbar_torque.toml")
    with pytest.raises(BackendError, match="kinematics only"):
        mbuq.propagate(problem, "monte-carlo", samples=100, seed=1, backend="numba")
    result = mbuq.propagate(problem, "monte-carlo", samples=100, seed=1)
    assert result.extra["backend"] == "numpy" and "kinematics only" in result.extra[
        "backend_note"]
    assert "force" in result.levels
