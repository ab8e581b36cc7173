"""Hostile and absurd problem files (issue 11): refused at load, quickly, with the file,
the key and the value, and exit 2 from ``mbuq check``, never a traceback or a hang; and
the non-smooth ``abs`` evaluated and differentiated away from its kink."""

import math
import pickle
import time

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import main
from mbuq.errors import ProblemFileError
from mbuq.kinematics import solve, solve_samples
from mbuq.model.expressions import MAX_EXPONENT, numeric_value

PARAMETER = """
[parameters]
L0 = 2.0
Ia = 2
Lx = {value}
[coordinates]
x = {{ driven = true, value = "Lx" }}
[outputs]
y = "L0*x"
"""


def file_with(value: str) -> str:
    return PARAMETER.format(value=value)


def refused(text: str, tmp_path, *expected, limit_s: float = 1.0) -> str:
    """The message of loading ``text`` (as p.toml), checking it is quick, names the file
    and every ``expected`` part, and that ``mbuq check`` exits 2 on it."""
    start = time.perf_counter()
    with pytest.raises(ProblemFileError) as info:
        mbuq.loads(text, source="p.toml")
    assert time.perf_counter() - start < limit_s
    message = str(info.value)
    assert message.startswith("p.toml: "), message
    for part in expected:
        assert part in message, (part, message)
    path = tmp_path / "p.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ProblemFileError):
        mbuq.load(path)
    assert main(["check", str(path)]) == 2
    return message


# -- abs: evaluated and differentiated ------------------------------------------------
ABS = """
[parameters]
a = { distribution = "uniform", low = 0.9, high = 1.1 }
[coordinates]
x = { driven = true, value = "0.3 + 0.5*t" }
[outputs]
z = "a*abs(x - 0.5)"
[motion]
t = { start = 0.0, stop = 1.0, steps = 11 }
"""


def test_abs_in_outputs_solves_with_sign_velocity_and_zero_acceleration(tmp_path):
    p = mbuq.loads(ABS, source="abs.toml")
    r = solve_samples(p)
    t = p.time
    away = np.abs(0.3 + 0.5 * t - 0.5) > 1e-12  # the kink is at t = 0.4
    assert r.all_ok
    np.testing.assert_allclose(r.z[:, 0], np.abs(0.3 + 0.5 * t - 0.5), atol=1e-15)
    np.testing.assert_allclose(r.zd[away, 0], 0.5 * np.sign(0.3 + 0.5 * t[away] - 0.5))
    np.testing.assert_allclose(r.zdd[away, 0], 0.0)
    path = tmp_path / "abs.toml"
    path.write_text(ABS)
    assert main(["check", str(path)]) == 0
    z = mbuq.propagate(p, "nisp", order=2)
    np.testing.assert_allclose(z["velocity"]["z"].mean[away],
                               0.5 * np.sign(0.3 + 0.5 * t[away] - 0.5), rtol=1e-12)


def test_abs_in_driven_values_and_constraints_against_finite_differences():
    text = """
    [parameters]
    L = { distribution = "uniform", low = 1.9, high = 2.1 }
    [coordinates]
    x = { driven = true, value = "abs(0.5 - t)*log(L) + abs(log(L))*t**2" }
    y = { guess = 1.0 }
    [constraints]
    c = "y**2 - abs(x) - 1"
    [outputs]
    z = "abs(sin(x*y))**3 + abs(x - 0.7)*y"
    [motion]
    t = { start = 0.0, stop = 1.0, steps = 5 }
    """
    p = mbuq.loads(text, source="q.toml")
    assert not p.coordinates[0].acceleration.has(mbuq.model.expressions.sympy.DiracDelta)
    s = p.nominal_parameters
    h = 1e-4
    for t0 in (0.2, 0.8):  # either side of the kink of abs(0.5 - t)
        r = solve(p, s, time=np.array([t0 - h, t0, t0 + h]))
        assert r.all_ok
        for a, ad, add in ((r.q, r.qd, r.qdd), (r.z, r.zd, r.zdd)):
            np.testing.assert_allclose(ad[1], (a[2] - a[0]) / (2 * h), rtol=1e-6, atol=1e-8)
            np.testing.assert_allclose(add[1], (a[2] - 2 * a[1] + a[0]) / h**2,
                                       rtol=1e-5, atol=1e-6)
    assert pickle.loads(pickle.dumps(p)).symbolic.psi_q.shape == (1, 2)


def test_abs_in_a_control_problem_derives_without_dirac_deltas():
    text = """
    [parameters]
    m = { distribution = "uniform", low = 0.9, high = 1.1 }
    [coordinates]
    x = {}
    [dynamics]
    kinetic = "m/2*x_dot**2"
    potential = "9.81*m*abs(x)"
    [trajectory]
    x = "0.1*sin(t)"
    [control]
    law = "computed-torque"
    kp = 25.0
    kd = 10.0
    [time]
    start = 0.0
    stop = 1.0
    steps = 5
    """
    p = mbuq.loads(text, source="c.toml")
    bias = p.dynamics_model.bias_vector
    assert not bias.has(mbuq.model.expressions.sympy.DiracDelta)
    value = p.dynamics_model.bias.numpy([0.3], [0.0], p.nominal_parameters)
    np.testing.assert_allclose(value, [9.81])


# -- expression blow-ups --------------------------------------------------------------
@pytest.mark.parametrize("expression", [
    "(2*L0)**(10**299)", "sqrt(2)**(10**299)", "Ia**(10**299)", "pi**(10**299)",
    "(3*L0)**100000", "L0**1e300", "L0**-1001", "Ia**(10**299*pi)",
])
def test_huge_exponents_are_refused_quickly(expression, tmp_path):
    message = refused(file_with(f'"{expression}"'), tmp_path, "parameters.Lx",
                      repr(expression), f"exceeds {MAX_EXPONENT}")
    assert len(message) < 600


@pytest.mark.parametrize("expression, why", [
    ("exp(10**299)", "infinite"),
    ("exp(1000)", "infinite"),
    ("acos(2)", "not a finite real number"),
    ("10**299*10**299*10**299", "infinite"),
    ("(3*L0)**1000", "infinite"),        # 3**1000 overflows a float
    ("L0 + acos(2)", "not a finite real number"),
])
def test_non_finite_constants_are_refused(expression, why, tmp_path):
    refused(file_with(f'"{expression}"'), tmp_path, "parameters.Lx", repr(expression), why)


def test_non_finite_constants_elsewhere_name_their_key(tmp_path):
    text = PARAMETER.format(value="1.0").replace('y = "L0*x"', 'y = "L0*x*exp(1000)"')
    refused(text, tmp_path, "outputs.y", "exp(1000)", "infinite")


def test_non_finite_nominal_parameter_values_are_refused(tmp_path):
    refused(file_with('"exp(1000*L0)"'), tmp_path, "parameters.Lx = 'exp(1000*L0)'",
            "nominal value", "L0 = 2", "infinite")


def test_trivial_bases_and_modest_powers_still_work():
    for expression, value in [("(-1)**(10**299 + 1)", -1.0), ("1**(10**299)", 1.0),
                              ("0**(10**299)", 0.0), ("L0**1000 / L0**999", 2.0),
                              ("exp(-10**299) + L0", 2.0)]:
        p = mbuq.loads(file_with(f'"{expression}"'), source="p.toml")
        assert p.nominal_parameters[-1] == pytest.approx(value), expression
    # integers beyond float precision become floats in the generated code (numpy refuses
    # np.sin of a Python integer of 300 digits)
    p = mbuq.loads(file_with('"sin(10**299) + L0"'), source="p.toml")
    assert np.isfinite(p.nominal_parameters[-1])


def chain(links: int) -> str:
    lines = ["[parameters]", 'z = { distribution = "uniform", low = 0.9, high = 1.1 }',
             'p0 = "z"']
    lines += [f'p{i} = "p{i - 1} + sin(p{i - 1})/1000"' for i in range(1, links + 1)]
    lines += ["[coordinates]", f'x = {{ driven = true, value = "p{links}" }}',
              "[outputs]", f'y = "p{links}*x"']
    return "\n".join(lines) + "\n"


def test_a_chain_of_twenty_parameters_loads_checks_and_propagates_in_linear_time(tmp_path):
    path = tmp_path / "chain.toml"
    path.write_text(chain(20))
    start = time.perf_counter()
    assert main(["check", str(path)]) == 0
    problem = mbuq.load(path)
    result = mbuq.propagate(problem, "nisp", order=2)
    assert time.perf_counter() - start < 2.0
    def p20(z):
        for _ in range(20):
            z = z + np.sin(z) / 1000
        return z

    assert problem.nominal_parameters[-1] == pytest.approx(p20(1.0), rel=1e-14)
    nodes, weights = np.polynomial.legendre.leggauss(20)
    mean = np.sum(weights * p20(1.0 + 0.1 * nodes) ** 2) / 2  # y = p20**2, z ~ U[0.9, 1.1]
    assert float(result["position"]["y"].mean) == pytest.approx(mean, rel=1e-9)
    assert problem.symbolic.parameter_randomness[problem.symbols["p20"]] == {
        problem.symbols["z"]}


def test_a_chain_costs_linear_time():
    def seconds(links):
        start = time.perf_counter()
        p = mbuq.loads(chain(links), source="chain.toml")
        assert np.isfinite(p.nominal_parameters).all()
        solve_samples(p)
        return time.perf_counter() - start

    seconds(5)  # warm up
    assert seconds(200) < 3.0


def test_monte_carlo_of_a_long_chain_does_not_substitute_it():
    from mbuq import compiled
    from mbuq.errors import BackendError

    problem = mbuq.loads(chain(20), source="chain.toml")
    start = time.perf_counter()
    y = mbuq.propagate(problem, "monte-carlo", samples=200, seed=1)["position"]["y"]
    assert time.perf_counter() - start < 5.0 and np.isfinite(float(y.mean))
    if compiled.available():  # the compiled kernels would substitute 2**20-node trees
        with pytest.raises(BackendError, match="parameter_assignments"):
            mbuq.propagate(problem, "monte-carlo", samples=200, seed=1, backend="numba")


def test_parameters_named_like_numpy_functions_do_not_shadow_them():
    text = """
    [parameters]
    arctan = 2.0
    numpy = "arctan + atan(1)"
    [coordinates]
    x = { driven = true, value = "numpy" }
    """
    p = mbuq.loads(text, source="p.toml")
    np.testing.assert_allclose(p.nominal_parameters, [2.0, 2.0 + math.pi / 4])


# -- units ----------------------------------------------------------------------------
@pytest.mark.parametrize("expression, suggestion", [
    ("120/2 deg", "write 60 deg, or (120/2)*pi/180"),
    ("2*3 deg", "write 6 deg, or (2*3)*pi/180"),
    ("L0 - 2*-3 deg", "write -6 deg, or (2*-3)*pi/180"),
    ("2**3 deg", "write 8 deg, or (2**3)*pi/180"),
    ("L0 deg", "multiply explicitly"),
    ("(120/2) deg", "multiply explicitly"),
    ("60 deg**2", "(60 deg)**"),
])
def test_a_unit_must_bind_to_a_plain_number(expression, suggestion, tmp_path):
    refused(file_with(f'"{expression}"'), tmp_path, "parameters.Lx", repr(expression),
            suggestion)


def test_the_suggested_spellings_are_accepted():
    for expression, value in [("60 deg", math.pi / 3), ("(120/2)*pi/180", math.pi / 3),
                              ("-60 deg", -math.pi / 3), ("L0 - 30 deg", 2 - math.pi / 6),
                              ("2*(60 deg)", 2 * math.pi / 3), ("(60 deg)**2", (math.pi / 3)**2),
                              ("10 deg*L0", math.pi / 9), ("atan2(1, 30 deg)", None),
                              ("L0/10 rad", 0.2), ("-1.5e-3 deg", -1.5e-3 * math.pi / 180)]:
        p = mbuq.loads(file_with(f'"{expression}"'), source="p.toml")
        if value is not None:
            assert p.nominal_parameters[-1] == pytest.approx(value, rel=1e-15), expression


# -- distributions ----------------------------------------------------------------------
@pytest.mark.parametrize("table, key, why", [
    ('{ distribution = "uniform", low = 0, high = "acos(2)" }', "parameters.Lx.high",
     "not a finite real number"),
    ('{ distribution = "uniform", low = 0, high = "exp(1000)" }', "parameters.Lx.high",
     "infinite"),
    ('{ distribution = "beta", alpha = 1e300, beta = 1e300 }', "parameters.Lx.alpha",
     "shape parameter above"),
    ('{ distribution = "gamma", shape = 1e300, scale = 1 }', "parameters.Lx.shape",
     "shape parameter above"),
    ('{ distribution = "beta", alpha = 1e-300, beta = 1e-300 }', "parameters.Lx",
     "cannot be computed in floating point"),
    ('{ distribution = "normal", mean = 0, std = 1e300 }', "parameters.Lx",
     "cannot be computed in floating point"),
    ('{ distribution = "uniform", low = -1e308, high = 1e308 }', "parameters.Lx",
     "must be finite"),
])
def test_absurd_distributions_are_refused(table, key, why, tmp_path):
    refused(file_with(table), tmp_path, key, why)


def test_large_but_usable_shapes_are_accepted():
    p = mbuq.loads(file_with('{ distribution = "beta", alpha = 1e6, beta = 1e6 }'),
                   source="p.toml")
    y = mbuq.propagate(p, "nisp", order=2)["position"]["y"]
    assert float(y.std) == pytest.approx(2 * p.distributions[0].std, rel=1e-6)


# -- text the Python parser would change ------------------------------------------------
def test_a_hash_inside_an_expression_is_refused(tmp_path):
    refused(file_with('"L0 # the rest would vanish"'), tmp_path, "parameters.Lx",
            "'#'", "TOML comment")
    text = PARAMETER.format(value="1.0").replace('y = "L0*x"', 'y = "L0*x  # m"')
    refused(text, tmp_path, "outputs.y", "'#'")


@pytest.mark.parametrize("expression, character, reading", [
    ("ｃｏｓ(L0)", "'ｃ'", "'c'"),
    ("Ｌ0", "'Ｌ'", "'L'"),
    ("L0 + x²", "'²'", "'2'"),
])
def test_names_changed_by_unicode_normalisation_are_refused(expression, character, reading,
                                                            tmp_path):
    refused(file_with(f'"{expression}"'), tmp_path, "parameters.Lx", character,
            f"read it as {reading}")


def test_other_non_ascii_characters_are_refused(tmp_path):
    refused(file_with('"L0 − 1"'), tmp_path, "parameters.Lx", "MINUS SIGN", "ASCII")


# -- the float64 evaluator ----------------------------------------------------------------
def test_numeric_value_mirrors_the_kernels():
    sympy = mbuq.model.expressions.sympy
    x = sympy.Symbol("x", real=True)
    assert numeric_value(sympy.acos(sympy.Integer(2))) != numeric_value(sympy.pi)  # nan
    assert math.isnan(numeric_value(sympy.acos(sympy.Integer(2))))
    assert numeric_value(sympy.exp(sympy.Integer(1000))) == math.inf
    assert numeric_value(sympy.Integer(10)**400) == math.inf
    assert numeric_value(x**2 + sympy.sin(x), {x: 0.5}) == pytest.approx(0.25 + math.sin(0.5))
    assert math.isnan(numeric_value(x))  # a symbol without a value


# -- issue 12: every listed input exits 2 from the command line, naming what it refuses --
_BOUND = """
[parameters]
L0 = 2.0
Lx = {table}
[coordinates]
x = {{ driven = true, value = "Lx" }}
[outputs]
y = "L0*x"
"""


@pytest.mark.parametrize("case, argv, named", [
    ("bound acos(2)", _BOUND.format(table='{ distribution = "uniform", low = "acos(2)", '
                                    'high = 2 }'), "parameters.Lx.low = 'acos(2)'"),
    ("beta 1e300", _BOUND.format(table='{ distribution = "beta", alpha = 1e300, beta = 1e300 }'),
     "parameters.Lx.alpha = 1e+300"),
    ("pi**(10**299)", file_with('"pi**(10**299)"'), "parameters.Lx = 'pi**(10**299)'"),
    ("exp(10**299)", file_with('"exp(10**299)"'), "parameters.Lx = 'exp(10**299)'"),
    ("(3*L0)**100000", file_with('"(3*L0)**100000"'), "parameters.Lx = '(3*L0)**100000'"),
    ("demo --order -1", ["demo", "--order", "-1"], "demo --order"),
    ("study --samples 1", ["study", "FILE", "--samples", "1", "--no-figures"], "--samples"),
    ("check /dev/zero", ["check", "/dev/zero"], "/dev/zero"),
])
def test_listed_inputs_exit_2_without_a_traceback(case, argv, named, tmp_path, capsys):
    if isinstance(argv, str):
        path = tmp_path / "p.toml"
        path.write_text(argv, encoding="utf-8")
        argv, named = ["check", str(path)], f"{path}: {named}"
    argv = [str(EXAMPLES / "fourbar_1d.toml") if a == "FILE" else a for a in argv]
    if argv[0] == "study":
        argv += ["--out", str(tmp_path / "study")]
    start = time.perf_counter()
    assert main(argv) == 2, case
    assert time.perf_counter() - start < 2.0, case
    err = capsys.readouterr().err
    assert err.startswith("mbuq: error: ") and named in err, (case, err)
    assert "Traceback" not in err


def test_a_power_of_a_sum_in_a_constraint_derives_quickly(tmp_path):
    # The acceleration term (Phi_q q')_q q' keeps (x + y + L0)**98 a power: expanded
    # multinomially it took 36 s and held ~5000 terms.
    text = """
[parameters]
L0 = { distribution = "uniform", low = 0.99, high = 1.01 }
[coordinates]
t1 = { driven = true, value = "0.1", velocity = 0.3, acceleration = 0.1 }
x = { guess = 1.0 }
y = { guess = 1.0 }
[constraints]
c1 = "x - y"
c2 = "((x + y + L0)/3)**100 - 1 - t1"
"""
    start = time.perf_counter()
    problem = mbuq.loads(text, source="power.toml")
    gamma = problem.symbolic.gamma
    result = solve_samples(problem)
    assert time.perf_counter() - start < 5.0
    assert len(str(gamma)) < 1000 and result.all_ok
    # x = y = (3 (1 + t1)^(1/100) - 1) / 2, so its derivatives follow from t1's.
    t1, t1d, t1dd = 0.1, 0.3, 0.1
    x = (3 * (1 + t1) ** 0.01 - 1) / 2
    xd = 1.5 * 0.01 * (1 + t1) ** -0.99 * t1d
    xdd = 1.5 * 0.01 * ((1 + t1) ** -0.99 * t1dd - 0.99 * (1 + t1) ** -1.99 * t1d**2)
    i = problem.coordinate_names.index("x")
    np.testing.assert_allclose([result.q[i], result.qd[i], result.qdd[i]], [x, xd, xdd],
                               rtol=1e-9)
    path = tmp_path / "power.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 0
