"""Problem-file loading: what a valid file becomes, and every validation error."""

import math
import textwrap

import numpy as np
import pytest

import mbuq
from mbuq.errors import ProblemFileError, UnsafeExpressionError
from mbuq.io import load, loads
from mbuq.kinematics import solve_samples
from mbuq.pce import Beta, Exponential, Gamma, Normal, Uniform

FOURBAR = """
name = "four-bar"
[parameters]
L0 = 5.0
L1 = { distribution = "uniform", low = 1.8, high = 2.2 }
L2 = 6.0
L3 = 4.0
[coordinates]
theta1 = { driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }
theta2 = { guess = "20 deg" }
theta3 = { guess = "65 deg" }
[constraints]
loop_x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
loop_y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
"""


def edit(text, old, new):
    assert old in text, old
    return text.replace(old, new)


def error(text, source="p.toml"):
    with pytest.raises(ProblemFileError) as info:
        loads(textwrap.dedent(text), source=source)
    return str(info.value)


# -- valid files --------------------------------------------------------------------
def test_valid_four_bar():
    p = loads(FOURBAR, source="p.toml")
    assert p.name == "four-bar" and p.source == "p.toml"
    assert p.parameter_names == ("L0", "L1", "L2", "L3")
    assert p.random_variable_names == ("L1",)
    assert p.distributions == (Uniform(1.8, 2.2),)
    assert p.coordinate_names == ("theta1", "theta2", "theta3")
    assert p.driven_names == ("theta1",) and p.dependent_names == ("theta2", "theta3")
    assert p.constraint_names == ("loop_x", "loop_y")
    assert p.dof == 1 and not p.is_open_chain
    assert p.motion is None and p.time is None and p.analysis == {}
    theta1 = p.coordinates[0]
    assert float(theta1.value) == pytest.approx(math.pi / 3, rel=1e-15)
    assert float(theta1.velocity) == 3.0 and float(theta1.acceleration) == -2.0
    np.testing.assert_array_equal(p.nominal_parameters, [5.0, 2.0, 6.0, 4.0])


def test_load_reads_a_file(tmp_path):
    path = tmp_path / "fourbar.toml"
    path.write_text(FOURBAR)
    assert mbuq.load(path).coordinate_names == ("theta1", "theta2", "theta3")
    assert load(str(path)).source == str(path)


def test_name_defaults_to_file_stem(tmp_path):
    path = tmp_path / "my_mech.toml"
    path.write_text(edit(FOURBAR, 'name = "four-bar"', ""))
    assert load(path).name == "my_mech"


def test_every_distribution_kind_and_unit_strings():
    text = """
    [parameters]
    a = { distribution = "uniform", low = "-0.05 deg", high = "0.05 deg" }
    b = { distribution = "normal", mean = 2.0, std = 0.05 }
    c = { distribution = "beta", alpha = 2.0, beta = 3.0, low = 1.8, high = 2.2 }
    d = { distribution = "exponential", rate = 10.0, shift = 0.0 }
    e = { distribution = "gamma", shape = 3.0, scale = 0.01, shift = 1.9 }
    [coordinates]
    x = { driven = true, value = "a + b + c + d + e" }
    """
    p = loads(textwrap.dedent(text))
    d = math.radians(0.05)
    assert p.distributions == (
        Uniform(-d, d), Normal(2.0, 0.05), Beta(2.0, 3.0, 1.8, 2.2), Exponential(10.0, 0.0),
        Gamma(3.0, 0.01, 1.9))
    assert p.is_open_chain and p.dof == 1


def test_germs_and_expression_parameters_in_any_order():
    text = """
    [germs]
    zeta1 = "uniform"
    zeta2 = "normal"
    zeta3 = { distribution = "beta", alpha = 2.0, beta = 2.0, low = -1.0, high = 1.0 }
    [parameters]
    L3 = "L1 + L2"                 # uses parameters declared after it
    L1 = "2 + 0.2*zeta1"
    L2 = "6 + 0.25*zeta2 + 0*zeta3"
    L0 = 5
    [coordinates]
    x = { driven = true, value = "L3" }
    """
    p = loads(textwrap.dedent(text))
    assert p.random_variable_names == ("zeta1", "zeta2", "zeta3")
    assert p.distributions[:2] == (Uniform(-1, 1), Normal(0, 1))
    kinds = {q.name: q.kind for q in p.parameters}
    assert kinds == {"L3": "expression", "L1": "expression", "L2": "expression", "L0": "number"}
    x = np.array([[0.5, -1.0, 0.3], [-1.0, 2.0, 0.0]])
    # independent: the definitions written out by hand
    L1 = 2 + 0.2 * x[:, 0]
    L2 = 6 + 0.25 * x[:, 1]
    np.testing.assert_allclose(p.parameter_values(x), np.c_[L1 + L2, L1, L2, 5 + 0 * L1],
                               rtol=1e-15)
    np.testing.assert_allclose(p.nominal_parameters, [8.0, 2.0, 6.0, 5.0], rtol=1e-15)


def test_random_variables_germs_first_then_distribution_parameters():
    text = """
    [parameters]
    a = { distribution = "normal", mean = 1.0, std = 0.1 }
    b = "2*z"
    [germs]
    z = "uniform"
    [coordinates]
    x = { driven = true, value = "a + b" }
    """
    p = loads(textwrap.dedent(text))
    assert p.random_variable_names == ("z", "a")
    assert [rv.section for rv in p.random_variables] == ["germs", "parameters"]
    np.testing.assert_allclose(p.parameter_values([[0.5, 3.0]]), [[3.0, 1.0]], rtol=1e-15)


def test_motion_defaults_velocity_and_acceleration_to_time_derivatives():
    text = """
    [parameters]
    w = 2.0
    [coordinates]
    x = { driven = true, value = "sin(w*t)" }
    y = { driven = true, value = "t**2", velocity = "3*t" }
    [motion]
    t = { start = 0.0, stop = 1.0, steps = 11 }
    [analysis]
    method = "nisp"
    order = 4
    samples = 100
    """
    p = loads(textwrap.dedent(text))
    np.testing.assert_allclose(p.time, np.linspace(0, 1, 11))
    assert p.analysis == {"method": "nisp", "order": 4, "samples": 100}
    r = solve_samples(p)
    t = p.time
    # by hand: d/dt sin(2t) = 2 cos(2t), d2/dt2 = -4 sin(2t); y' given as 3t, so y'' = 3
    np.testing.assert_allclose(r["x"][1], 2 * np.cos(2 * t), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(r["x"][2], -4 * np.sin(2 * t), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(r["y"][0], t**2, rtol=1e-15)
    np.testing.assert_allclose(r["y"][1], 3 * t, rtol=1e-15)
    np.testing.assert_allclose(r["y"][2], 3.0, rtol=1e-15)


def test_constant_value_without_motion_has_zero_velocity():
    p = loads('[coordinates]\nx = { driven = true, value = "30 deg" }\n')
    r = solve_samples(p)
    assert r.q[0] == pytest.approx(math.pi / 6) and r.qd[0] == 0 and r.qdd[0] == 0


def test_guess_may_depend_on_parameters():
    text = edit(FOURBAR, 'theta2 = { guess = "20 deg" }', 'theta2 = { guess = "L1/10 rad" }')
    p = loads(text)
    # L1/10 rad = 0.2 rad; 65 deg = 1.1344640137963142 rad
    np.testing.assert_allclose(p.kernels.guess.numpy(p.nominal_parameters),
                               [0.2, np.radians(65)], rtol=1e-15)


# -- errors -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "old, new, expected",
    [
        # unknown symbols / undeclared coordinates
        ("- L0\"", "- L9\"", "constraints.loop_x = 'L1*cos(theta1) + L2*cos(theta2) - "
                             "L3*cos(theta3) - L9': unknown symbol 'L9'"),
        ("L3*sin(theta3)\"", "L3*sin(theta4)\"", "unknown symbol 'theta4'"),
        ('L2 = 6.0', 'L2 = "6 + zeta"', "parameters.L2 = '6 + zeta': unknown symbol 'zeta'"),
        ('theta2 = { guess = "20 deg" }', 'theta2 = { guess = "theta3" }',
         "coordinates.theta2.guess = 'theta3': name 'theta3' may not be used here: guesses "
         "may not depend on coordinates"),
        ('value = "60 deg"', 'value = "60 deg + t"', "only defined when the file has a [motion]"),
        # count mismatch / structure
        # (more constraints than dependent coordinates are redundant ones: allowed, and
        # checked by their residual; tests/test_redundant_constraints.py)
        ('theta1 = { driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }',
         'theta1 = { guess = 1.0 }', "2 constraint(s)"),
        # invalid distribution parameters
        ('high = 2.2', 'high = 1.7', "parameters.L1 = {'distribution': 'uniform', 'low': 1.8, "
                                     "'high': 1.7}: Uniform: bounds must satisfy low < high"),
        ('"uniform", low = 1.8, high = 2.2', '"normal", mean = 2.0, std = -0.1',
         "parameters.L1"),
        ('"uniform", low = 1.8, high = 2.2', '"cauchy", loc = 2.0',
         "unknown distribution 'cauchy'"),
        ('low = 1.8, high = 2.2', 'low = 1.8, hi = 2.2', "unexpected key(s) ['hi']"),
        ('low = 1.8, high = 2.2', 'low = 1.8', "missing key(s) ['high']"),
        ('low = 1.8,', 'low = "x",', "parameters.L1.low = 'x': unknown symbol 'x'"),
        # bad units
        ('value = "60 deg"', 'value = "60 degrees"',
         "coordinates.theta1.value = '60 degrees': unknown unit 'degrees'"),
        ('guess = "20 deg"', 'guess = "20 mrad"', "unknown unit 'mrad'"),
        ('L0 = 5.0', 'L0 = "5 mm"', "parameters.L0 = '5 mm': unknown unit 'mm'"),
        # wrong types and keys
        ('L0 = 5.0', 'L0 = true', "parameters.L0 = True: expected a number"),
        ('L0 = 5.0', 'L0 = [5.0]', "expected a number or an expression string, got a list"),
        ('theta2 = { guess = "20 deg" }', 'theta2 = "20 deg"', "coordinates.theta2 = '20 deg': "
                                                               "expected a table"),
        ('theta2 = { guess = "20 deg" }', 'theta2 = { gues = "20 deg" }',
         "coordinates.theta2.gues: unknown key for a dependent coordinate"),
        ('theta2 = { guess = "20 deg" }', 'theta2 = { }', "needs a 'guess'"),
        ('velocity = 3.0,', 'speed = 3.0,', "unknown key for a driven coordinate"),
        ('{ driven = true, value = "60 deg",', '{ driven = "yes", value = "60 deg",',
         "coordinates.theta1.driven = 'yes': expected true or false"),
        ('{ driven = true, value = "60 deg",', '{ driven = true,', "needs a 'value'"),
        ("loop_y = \"L1", "loop_y = 3.0\nloop_z = \"L1", "constraints.loop_y = 3.0: expected "
                                                          "an expression string"),
        ('name = "four-bar"', 'name = 3', "name = 3: expected a string"),
        ('name = "four-bar"', 'nmae = "four-bar"', "nmae: unknown top-level key"),
        ("[constraints]", "[constraint]", "constraint: unknown top-level key"),
        # names
        ('L2 = 6.0', 'theta2 = 6.0', "'theta2' is already declared in [parameters]"),
        ('L2 = 6.0', 'pi = 6.0', "'pi' is reserved"),
        ('L2 = 6.0', 't = 6.0', "'t' is reserved"),
        ('L2 = 6.0', 'sin = 6.0', "'sin' is reserved"),
        ('L2 = 6.0', '"L-2" = 6.0', "'L-2' is not a valid name"),
        ('L2 = 6.0', 'lambda = 6.0', "'lambda' is not a valid name"),
        # expressions
        ("- L0\"", "- L0.real\"", "attribute access"),
        ('L2 = 6.0', 'L2 = "1 +"', "parameters.L2 = '1 +': not a valid expression"),
    ],
)
def test_errors_name_file_key_and_value(old, new, expected):
    message = error(edit(FOURBAR, old, new))
    assert message.startswith("p.toml: ")
    assert expected in message


def test_unsafe_expression_in_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = edit(FOURBAR, "- L0\"", "- __import__('os').system('touch ran')\"")
    with pytest.raises(UnsafeExpressionError, match="p.toml: constraints.loop_x"):
        loads(text, source="p.toml")
    assert not (tmp_path / "ran").exists()


def test_errors_are_value_errors():
    with pytest.raises(ValueError):
        loads("[coordinates]\n", source="p.toml")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("name = \n", "p.toml: not valid TOML"),
        ("[parameters]\nL = 1\n", "[coordinates]: this section is required"),
        ("[coordinates]\n", "declare at least one coordinate"),
        ("coordinates = 3\n", "coordinates = 3: expected a table [coordinates]"),
        ('[coordinates]\nx = { guess = 0.0 }\n',
         "a file without [constraints] is an open chain: every coordinate must be driven"),
        ('[coordinates]\nx = { driven = true, value = 0 }\ny = { guess = 0 }\n'
         '[constraints]\nc = "x"\n', "coordinates.y: this dependent coordinate appears in no "
                                     "constraint"),
        ('[germs]\nz = "cauchy"\n[coordinates]\nx = { driven = true, value = 0 }\n',
         "germs.z = 'cauchy': expected ['normal', 'uniform']"),
        ('[germs]\nz = 1\n[coordinates]\nx = { driven = true, value = 0 }\n',
         "germs.z = 1: expected 'uniform', 'normal' or a distribution table"),
        ('[germs]\nz = "uniform"\n[coordinates]\nx = { driven = true, value = "z" }\n',
         "germs may only appear in [parameters]"),
        ('[parameters]\na = "b"\nb = "c + 1"\nc = "2*a"\n'
         '[coordinates]\nx = { driven = true, value = 0 }\n',
         "parameters.a: circular definition: a -> b -> c -> a"),
        ('[parameters]\na = "a"\n[coordinates]\nx = { driven = true, value = 0 }\n',
         "circular definition: a -> a"),
        ('[parameters]\na = "x"\n[coordinates]\nx = { driven = true, value = 0 }\n',
         "parameters.a = 'x': unknown symbol 'x'"),
        ('[parameters]\na = 1\n[coordinates]\nx = { driven = true, value = 0 }\n'
         '[outputs]\nx = "a"\n', "output name 'x' is already declared in [coordinates]"),
        ('[coordinates]\nx = { driven = true, value = 0 }\ny = { guess = "x" }\n'
         '[constraints]\nc = "y - x"\n', "guesses may not depend on coordinates"),
        ('[coordinates]\nx = { driven = true, value = 0 }\ny = { guess = 0 }\n'
         '[constraints]\nc = "y - t"\n[motion]\nt = { start = 0, stop = 1, steps = 3 }\n',
         "constraints may not depend on the time t"),
        ('[coordinates]\nx = { driven = true, value = "t" }\n[motion]\nt = { start = 0, '
         'stop = 1 }\n', "motion.t = {'start': 0, 'stop': 1}: expected exactly the keys"),
        ('[coordinates]\nx = { driven = true, value = "t" }\n[motion]\nt = { start = 0, '
         'stop = 1, steps = 1 }\n', "motion.t.steps = 1: expected an integer >= 2"),
        # a grid too large to allocate is refused by the loader, not by a MemoryError later
        ('[coordinates]\nx = { driven = true, value = "t" }\n[motion]\nt = { start = 0, '
         'stop = 1, steps = 100000000000 }\n',
         "motion.t.steps = 100000000000: at most 1000000 time points are accepted"),
        ('[coordinates]\nx = { driven = true, value = "t" }\n[motion]\nt = { start = 1, '
         'stop = 0, steps = 5 }\n', "stop must exceed start"),
        ('[coordinates]\nx = { driven = true, value = "t" }\n[motion]\ntime = 1\n',
         "motion.time: unknown key; expected only 't'"),
        ('[coordinates]\nx = { driven = true, value = 0 }\n[analysis]\norder = -1\n',
         "analysis.order = -1: expected a non-negative integer"),
        ('[coordinates]\nx = { driven = true, value = 0 }\n[analysis]\nmethod = 1\n',
         "analysis.method = 1: expected one of ['galerkin', 'projected-newton', 'nisp', "
         "'regression', 'sparse', 'monte-carlo']"),
        ('[coordinates]\nx = { driven = true, value = 0 }\n[analysis]\nnodez = 50\n',
         "analysis.nodez: unknown key for a kinematic problem; expected one of "),
    ],
)
def test_section_errors(text, expected):
    message = error(text)
    assert message.startswith("p.toml")
    assert expected in message


def test_missing_file_is_a_problem_file_error(tmp_path):
    with pytest.raises(ProblemFileError, match="cannot read the problem file"):
        load(tmp_path / "nope.toml")
