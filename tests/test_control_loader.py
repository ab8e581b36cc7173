"""Control problem files: what a valid file becomes, and every validation error."""

import textwrap

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.errors import ProblemFileError
from mbuq.io import loads
from mbuq.pce import Uniform

PENDULUM = """
name = "pendulum"
[parameters]
m = { distribution = "uniform", low = 0.9, high = 1.1 }
l = 0.5
g = 9.81
b = 0.02
[coordinates]
theta = {}
[dynamics]
kinetic = "m*l**2/2*theta_dot**2"
potential = "-m*g*l*cos(theta)"
forces = { theta = "-b*theta_dot" }
[trajectory]
theta = "pi/4*(1 - cos(pi*t))"
[control]
law = "computed-torque"
kp = [16.0]
kd = [8.0]
initial_error = ["1 deg"]
controller_model = "nominal"
[time]
start = 0.0
stop = 1.0
steps = 11
"""


def edit(text, old, new):
    assert old in text, old
    return text.replace(old, new)


def error(text, source="c.toml"):
    with pytest.raises(ProblemFileError) as info:
        loads(textwrap.dedent(text), source=source)
    return str(info.value)


def test_valid_control_problem():
    p = loads(PENDULUM, source="c.toml")
    assert p.is_control and p.coordinate_names == ("theta",)
    assert p.random_variable_names == ("m",) and p.distributions == (Uniform(0.9, 1.1),)
    spec = p.control
    assert spec.law == "computed-torque" and spec.controller_model == "nominal"
    np.testing.assert_array_equal(spec.kp, [16.0])
    np.testing.assert_array_equal(spec.ki, [0.0])
    assert not spec.integral
    np.testing.assert_allclose(spec.initial_error, [np.pi / 180], rtol=1e-15)
    np.testing.assert_allclose(spec.time, np.linspace(0, 1, 11))
    np.testing.assert_allclose(p.time, spec.time)
    assert str(p.dynamics.velocities[0]) == "theta_dot"
    model = p.dynamics_model
    assert str(model.mass_matrix[0, 0]) == "l**2*m"
    # N = m g l sin(theta) + b theta_dot (friction enters N with the opposite sign of Q)
    n = model.bias.numpy([0.3], [2.0], p.nominal_parameters)
    np.testing.assert_allclose(n, [1.0 * 9.81 * 0.5 * np.sin(0.3) + 0.02 * 2.0], rtol=1e-14)


def test_kinematic_files_are_not_control_problems():
    p = mbuq.load(EXAMPLES / "scara_kinematics.toml")
    assert not p.is_control and p.dynamics is None and p.control is None
    with pytest.raises(AttributeError, match="no \\[bodies\\] or \\[dynamics\\]"):
        getattr(p, "dynamics_model")  # noqa: B009 - the access itself must raise


def test_defaults_scalar_gains_and_integral_action():
    text = edit(PENDULUM, 'controller_model = "nominal"\n', "ki = 20.0\n")
    text = edit(text, 'initial_error = ["1 deg"]\n', "")
    spec = loads(text).control
    assert spec.controller_model == "plant" and spec.integral
    np.testing.assert_array_equal(spec.initial_error, [0.0])
    np.testing.assert_array_equal(spec.ki, [20.0])


def test_multiline_energies():
    p = loads(edit(PENDULUM, '"m*l**2/2*theta_dot**2"', '"""\n  m*l**2/2\n  *theta_dot**2\n"""'))
    assert str(p.dynamics_model.mass_matrix[0, 0]) == "l**2*m"


@pytest.mark.parametrize("old, new, expected", [
    ("kp = [16.0]", "kp = [16.0, 16.0]", "c.toml: control.kp = [16.0, 16.0]: expected a list of 1"),
    ("kd = [8.0]", "kd = [-8.0]", "c.toml: control.kd = [-8.0]: expected positive gains"),
    ('law = "computed-torque"', 'law = "pid"', "c.toml: control.law = 'pid': unknown control law"),
    ('law = "computed-torque"\n', "", "control law 'law' is required"),
    ("kd = [8.0]\n", "", "the gains 'kd' are required"),
    ('controller_model = "nominal"', 'controller_model = "exact"',
     "c.toml: control.controller_model = 'exact': unknown controller model; expected one of "
     "['plant', 'nominal']"),
    ('controller_model = "nominal"', "gain = 3", "c.toml: control.gain: unknown key"),
    ('controller_model = "nominal"', "ki = [200.0]",
     "control.ki = [200.0]: coordinate 0: the error dynamics"),
    ('initial_error = ["1 deg"]', 'initial_error = ["1 degree"]', "unknown unit 'degree'"),
    ('theta = "pi/4*(1 - cos(pi*t))"', 'theta = "pi/4*l*t"',
     "c.toml: trajectory.theta = 'pi/4*l*t': name 'l' may not be used here: desired "
     "trajectories may not depend on parameters"),
    ('theta = "pi/4*(1 - cos(pi*t))"', 'phi = "t"',
     "c.toml: trajectory.phi: unknown or dependent coordinate"),
    ("theta = {}", "theta = { driven = false }",
     "c.toml: coordinates.theta = {'driven': False}: unexpected keys ['driven']"),
    ("theta = {}", 'theta = { guess = 0.1 }',
     "c.toml: coordinates.theta = {'guess': 0.1}: unexpected keys ['guess']"),
    ("theta = {}", 'theta = "x"', "coordinates.theta = 'x': expected {}"),
    ('kinetic = "m*l**2/2*theta_dot**2"', 'kinetic = "m*l**2/2*theta_dot**2*t"',
     "c.toml: dynamics.kinetic = 'm*l**2/2*theta_dot**2*t': name 't' may not be used here"),
    ('potential = "-m*g*l*cos(theta)"', 'potential = "theta_dot"',
     "dynamics.potential = 'theta_dot': name 'theta_dot' may not be used here: the potential "
     "energy may not depend on velocities"),
    ('kinetic = "m*l**2/2*theta_dot**2"', 'kinetic = "m*l**2/2*theta_dot**4"',
     "c.toml: dynamics.kinetic = 'l**2*m*theta_dot**4/2': the mass matrix ∂²T/∂q̇² depends on "
     "['theta_dot']"),
    ('kinetic = "m*l**2/2*theta_dot**2"', 'kinetic = "0*theta_dot"',
     "c.toml: dynamics.kinetic: the mass matrix is not positive definite"),
    ('kinetic = "m*l**2/2*theta_dot**2"\n', "", "the kinetic energy 'kinetic' is required"),
    ('forces = { theta = "-b*theta_dot" }', 'forces = { phi = "-b*phi_dot" }',
     "c.toml: dynamics.forces.phi: unknown coordinate; expected one of ['theta']"),
    ('forces = { theta = "-b*theta_dot" }', 'damping = 1', "c.toml: dynamics.damping: unknown key"),
    ("b = 0.02", "theta_dot = 0.02", "parameters.theta_dot: 'theta_dot' is the velocity of "
                                      "coordinate 'theta'"),
    ("steps = 11", "steps = 1", "c.toml: time.steps = 1: expected an integer >= 2"),
    ("steps = 11", "steps = 100000000000",
     "c.toml: time.steps = 100000000000: at most 1000000 time points are accepted"),
    ("stop = 1.0", "stop = -1.0", "stop must exceed start"),
    ("[time]", "[motion]\nt = { start = 0.0, stop = 1.0, steps = 3 }\n[time]",
     "c.toml: [motion]: a control problem takes its time grid from [time]"),
    ("[time]", "[constraints]\nc = \"theta\"\n[time]", "c.toml: [constraints]: 1 constraints "
                                                      "for 0 dependent coordinates"),
    ("[time]", "[outputs]\nx = \"l*theta_dot\"\n[time]",
     "c.toml: outputs.x: outputs of a control problem are functions of the coordinates only"),
])
def test_errors_name_file_key_and_value(old, new, expected):
    assert expected in error(edit(PENDULUM, old, new))


def test_missing_sections():
    assert "c.toml: [trajectory]: no desired trajectory for coordinate(s) ['phi']" in error(
        edit(edit(PENDULUM, "theta = {}", "theta = {}\nphi = {}"),
             "kinetic = \"m*l**2/2*theta_dot**2\"",
             "kinetic = \"m*l**2/2*(theta_dot**2 + phi_dot**2)\"").replace(
            "kp = [16.0]", "kp = 16.0").replace("kd = [8.0]", "kd = 8.0").replace(
            'initial_error = ["1 deg"]', ""))
    no_control = PENDULUM.split("[control]")[0] + "[time]" + PENDULUM.split("[time]")[1]
    assert "c.toml: [control]: this section is required" in error(no_control)


def test_control_sections_need_dynamics():
    kinematic = """
    [coordinates]
    x = { driven = true, value = 1.0 }
    [trajectory]
    x = "t"
    """
    assert "c.toml: [dynamics]: a control problem needs its dynamics: a [bodies] section or " \
           "[dynamics] kinetic" in error(kinematic)


def test_examples_load():
    for name in ("scara_ctc", "two_link_ctc"):
        p = mbuq.load(EXAMPLES / f"{name}.toml")
        assert p.is_control and len(p.random_variables) >= 3
    scara = mbuq.load(EXAMPLES / "scara_ctc.toml")
    assert scara.coordinate_names == ("theta1", "theta2", "d3", "theta4")
    assert scara.control.controller_model == "plant" and scara.control.steps == 201
