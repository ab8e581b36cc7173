"""Outputs in the coordinate velocities (``ratio = "theta3_dot/theta1_dot"``).

Such an output Z = Ψ(q, q̇; s) is reported at the position level, Ż = Ψ_q q̇ + Ψ_q̇ q̈ at
the velocity level, and not at all at the acceleration level. The references are
independent of the solver: the four-bar's closed form (sympy), finite differences of the
position level over a fine time grid, and Gauss quadrature of the closed form.
"""

import json

import numpy as np
import pytest
import sympy

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_OK, main
from mbuq.compiled.codegen import generate
from mbuq.errors import BackendError, ProblemFileError
from mbuq.kinematics import solve, solve_samples
from mbuq.kinematics.batch import solve_batch
from mbuq.model.quantities import QuantitySet

L0, L2, L3 = 5.0, 6.0, 4.0
RATIO = '\nratio = "theta3_dot/theta1_dot"   # transmission ratio, dimensionless\n'
METHODS = ("galerkin", "projected-newton", "nisp", "regression", "monte-carlo")


def fourbar_text(driven: str, motion: str = "", analysis: str = "") -> str:
    """The thesis four-bar (examples/fourbar_1d.toml) with the ratio among its outputs."""
    text = (EXAMPLES / "fourbar_1d.toml").read_text()
    text = text.replace('theta1 = { driven = true, value = "60 deg", velocity = 3.0, '
                        'acceleration = -2.0 }', f"theta1 = {driven}")
    text = text.replace('Cy = "L1*sin(theta1) + L2*sin(theta2)"',
                        'Cy = "L1*sin(theta1) + L2*sin(theta2)"' + RATIO)
    text = text.replace("[analysis]", motion + "\n[analysis]" + analysis)
    return text


SNAPSHOT = fourbar_text('{ driven = true, value = "60 deg", velocity = 3.0, '
                        'acceleration = -2.0 }')
MOVING = fourbar_text('{ driven = true, value = "60 deg + 2*t + 0.5*t**2" }',
                      "[motion]\nt = { start = 0.0, stop = 1.0, steps = 2001 }\n")


def closed_form():
    """θ3(θ1; L1) of the assembly branch the files choose, and its first two θ1-derivatives,
    as numpy functions of (θ1, L1): the rocker's angle from the triangle of the crank tip,
    the rocker pivot and the coupler."""
    th1, l1 = sympy.symbols("theta1 L1", real=True)
    px, py = l1 * sympy.cos(th1) - L0, l1 * sympy.sin(th1)
    d2 = px**2 + py**2
    theta3 = sympy.atan2(py, px) - sympy.acos((d2 + L3**2 - L2**2) / (2 * L3 * sympy.sqrt(d2)))
    first = sympy.diff(theta3, th1)
    return tuple(sympy.lambdify((th1, l1), e, "numpy")
                 for e in (theta3, first, sympy.diff(first, th1)))


@pytest.fixture(scope="module")
def snapshot():
    return mbuq.loads(SNAPSHOT, source="ratio.toml")


@pytest.fixture(scope="module")
def moving():
    return mbuq.loads(MOVING, source="moving.toml")


# -- deterministic kinematics ----------------------------------------------------------
def test_closed_form_picks_the_files_branch(snapshot):
    theta3, _, _ = closed_form()
    q = solve(snapshot).q
    assert theta3(np.pi / 3, 2.0) == pytest.approx(q[2], abs=1e-10)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_ratio_over_a_motion_against_closed_form_and_finite_differences(moving):
    result = solve(moving)
    assert result.all_ok
    t = result.time
    z, zd, zdd = result["ratio"]
    th1 = np.pi / 3 + 2 * t + 0.5 * t**2
    th1d = 2 + t
    _, first, second = closed_form()
    # ratio = θ̇3/θ̇1 = dθ3/dθ1, its time derivative d²θ3/dθ1² θ̇1
    np.testing.assert_allclose(z, first(th1, 2.0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(zd, second(th1, 2.0) * th1d, rtol=1e-8, atol=1e-10)
    # the velocity level is the time derivative of the position level
    fd = np.gradient(z, t, edge_order=2)
    np.testing.assert_allclose(zd[1:-1], fd[1:-1], rtol=0, atol=1e-5 * np.max(np.abs(zd)))
    assert np.all(np.isnan(zdd))
    # ordinary outputs keep all three levels
    assert np.all(np.isfinite(result["Cx"][2]))


def test_snapshot_rate_uses_the_given_velocity_and_acceleration(snapshot):
    # θ̇1 = 3, θ̈1 = -2 as given: d/dt (θ̇3/θ̇1) = (θ̈3 θ̇1 - θ̇3 θ̈1)/θ̇1² = θ3'' θ̇1
    _, first, second = closed_form()
    r = solve(snapshot)
    z, zd, zdd = r["ratio"]
    assert z == pytest.approx(first(np.pi / 3, 2.0), rel=1e-10)
    assert zd == pytest.approx(second(np.pi / 3, 2.0) * 3.0, rel=1e-9)
    theta3d, theta3dd, theta1d, theta1dd = r.qd[2], r.qdd[2], r.qd[0], r.qdd[0]
    assert zd == pytest.approx((theta3dd * theta1d - theta3d * theta1dd) / theta1d**2,
                               rel=1e-12)
    assert np.isnan(zdd)


def test_lean_batch_solver_agrees_with_the_general_one(moving):
    x = np.array([[1.85], [2.0], [2.15]])
    S = moving.parameter_values(x)
    times = moving.time[::100]
    lean, general = solve_batch(moving, S, time=times), solve(moving, S, time=times)
    for a, b in ((lean.z, general.z), (lean.zd, general.zd)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert np.all(np.isnan(lean.zdd[..., 2])) and np.all(np.isnan(general.zdd[..., 2]))
    np.testing.assert_allclose(lean.zdd[..., :2], general.zdd[..., :2], rtol=1e-12)


def test_open_chain_velocity_output():
    p = mbuq.loads("""
[parameters]
a = { distribution = "uniform", low = 0.9, high = 1.1 }
[coordinates]
th = { driven = true, value = "2*t + 0.1*t**2" }
x = { driven = true, value = "a*t" }
[outputs]
speed = "a*th_dot*cos(th) + x_dot"
[motion]
t = { start = 0.0, stop = 1.0, steps = 5 }
""")
    t = p.time
    th, thd = 2 * t + 0.1 * t**2, 2 + 0.2 * t
    z, zd, zdd = solve(p)["speed"]
    np.testing.assert_allclose(z, thd * np.cos(th) + 1.0, rtol=1e-13)
    np.testing.assert_allclose(zd, 0.2 * np.cos(th) - thd**2 * np.sin(th), rtol=1e-12,
                               atol=1e-14)
    assert np.all(np.isnan(zdd))
    result = mbuq.propagate(p, "galerkin", order=2)
    assert "speed" not in result["acceleration"]
    # speed is linear in a; its mean is the nominal value
    np.testing.assert_allclose(result["position"]["speed"].mean, z, rtol=1e-12)


def test_kernels(snapshot):
    k = snapshot.kernels
    assert snapshot.symbolic.velocity_outputs == (2,)
    assert snapshot.symbolic.velocity_output_names == ("ratio",)
    with pytest.raises(ValueError, match=r"outputs \['ratio'\] use coordinate velocities"):
        _ = k.psi
    r = solve(snapshot)
    z = k.outputs.numpy(r.q, r.qd, snapshot.nominal_parameters)
    np.testing.assert_allclose(z, r.z, rtol=1e-15)
    assert k.outputs_qd.numpy(r.q, r.qd, snapshot.nominal_parameters).shape == (3, 3)
    k.generate()  # skips the (q, s) forms
    quantities = QuantitySet.of(snapshot)
    assert quantities.omitted == {"acceleration": ("ratio",)}
    assert quantities.at("acceleration") == ("theta2", "theta3", "Cx", "Cy")
    assert quantities.at("velocity") == quantities.names


# -- propagation ------------------------------------------------------------------------
def gauss_reference(problem, n=40):
    """Mean and std of the ratio at the position and velocity levels, by Gauss-Legendre
    quadrature of the closed form over L1 ~ U[1.8, 2.2]."""
    _, first, second = closed_form()
    xi, w = np.polynomial.legendre.leggauss(n)
    l1, w = 2.0 + 0.2 * xi, w / 2
    out = {}
    for level, values in (("position", first(np.pi / 3, l1)),
                          ("velocity", second(np.pi / 3, l1) * 3.0)):
        mean = w @ values
        out[level] = mean, np.sqrt(w @ (values - mean) ** 2)
    # the deterministic solve at the nodes gives the same numbers
    z = solve_samples(problem, l1[:, None]).z[:, 2]
    assert w @ z == pytest.approx(out["position"][0], rel=1e-12)
    return out


@pytest.mark.parametrize("method", METHODS)
def test_every_method(snapshot, method):
    reference = gauss_reference(snapshot)
    options = {"samples": 20000, "seed": 3} if method == "monte-carlo" else {"order": 6}
    result = mbuq.propagate(snapshot, method, **options)
    assert "ratio" not in result["acceleration"]
    assert {"theta2", "theta3", "Cx", "Cy"} <= set(result["acceleration"])
    assert result.extra["omitted"] == {"acceleration": ["ratio"]}
    for level, (mean, std) in reference.items():
        q = result[level]["ratio"]
        if method == "monte-carlo":
            assert abs(q.mean - mean) < 5 * q.stderr_mean
            assert abs(q.std - std) < 5 * q.stderr_std
        else:
            rtol = 1e-6 if method == "regression" else 1e-9
            assert q.mean == pytest.approx(mean, rel=rtol)
            assert q.std == pytest.approx(std, rel=100 * rtol)
    with pytest.raises(KeyError, match="no quantity 'ratio' at level 'acceleration'"):
        _ = result["acceleration", "ratio"]
    rows = {(r["level"], r["quantity"]) for r in result.records()}
    assert ("acceleration", "ratio") not in rows and ("velocity", "ratio") in rows
    assert ("acceleration", "Cx") in rows
    document = result.to_dict()["results"]
    assert "ratio" not in document["acceleration"] and "ratio" in document["velocity"]
    with pytest.raises(KeyError, match="no quantity 'ratio'"):
        result.plot("ratio", level="acceleration")


def test_monte_carlo_auto_falls_back_to_numpy(snapshot):
    result = mbuq.propagate(snapshot, "monte-carlo", samples=1000, seed=1, backend="auto")
    assert result.extra["backend"] == "numpy"
    assert result.extra.get("backend_note")


def test_compiled_kernel_refuses_velocity_outputs(snapshot):
    with pytest.raises(BackendError, match=r"outputs \['ratio'\] use coordinate velocities"):
        generate(snapshot)


def test_mean_over_a_motion_against_quadrature():
    p = mbuq.loads(MOVING.replace("steps = 2001", "steps = 21"))
    result = mbuq.propagate(p, "galerkin", order=6)
    _, first, second = closed_form()
    t = p.time
    th1, th1d = np.pi / 3 + 2 * t + 0.5 * t**2, 2 + t
    xi, w = np.polynomial.legendre.leggauss(40)
    l1, w = 2.0 + 0.2 * xi, w / 2
    mean = w @ first(th1[None, :], l1[:, None])
    rate = w @ (second(th1[None, :], l1[:, None]) * th1d)
    np.testing.assert_allclose(result["position"]["ratio"].mean, mean, rtol=1e-8)
    np.testing.assert_allclose(result["velocity"]["ratio"].mean, rate, rtol=1e-7,
                               atol=1e-9)


# -- the command line -------------------------------------------------------------------
def test_cli_check_and_run(tmp_path, capsys):
    path = tmp_path / "ratio.toml"
    path.write_text(SNAPSHOT)
    assert main(["check", str(path)]) == EXIT_OK
    assert "ratio = theta3_dot/theta1_dot" in capsys.readouterr().out
    for extra in ([], ["--method", "monte-carlo", "--samples", "2000", "--seed", "1"]):
        assert main(["run", str(path), *extra, "--json", "-"]) == EXIT_OK
        document = json.loads(capsys.readouterr().out)
        results = document["results"]
        assert "ratio" in results["position"] and "ratio" in results["velocity"]
        assert "ratio" not in results["acceleration"]
        assert "Cx" in results["acceleration"]
        assert document["extra"]["omitted"] == {"acceleration": ["ratio"]}
    assert main(["run", str(path)]) == EXIT_OK
    table = capsys.readouterr().out
    rows = [line.split()[0] for line in table[table.index("\nacceleration "):].splitlines()
            if line.startswith("  ")]
    assert "Cx" in rows and "ratio" not in rows
    assert "  ratio " in table[:table.index("\nacceleration ")]


# -- the file format --------------------------------------------------------------------
def refused(text, match):
    with pytest.raises(ProblemFileError, match=match):
        mbuq.loads(text, source="f.toml")


def test_unknown_velocity_names_the_key_and_the_valid_names():
    refused(SNAPSHOT.replace("theta3_dot/theta1_dot", "theta4_dot/theta1_dot"),
            r"f.toml: outputs.ratio = 'theta4_dot/theta1_dot': unknown symbol 'theta4_dot': "
            r"'theta4' is not a coordinate.*velocities usable here: \['theta1_dot', "
            r"'theta2_dot', 'theta3_dot'\]")
    refused(SNAPSHOT.replace("theta3_dot/theta1_dot", "L1_dot"),
            r"unknown symbol 'L1_dot': 'L1' is not a coordinate")


def test_velocity_names_collide_with_no_declared_name():
    refused(SNAPSHOT.replace("L3 = 4.0", "L3 = 4.0\ntheta1_dot = 3.0"),
            r"f.toml: parameters.theta1_dot: 'theta1_dot' is the velocity of coordinate "
            r"'theta1'")
    refused(SNAPSHOT.replace("[parameters]", "[germs]\ntheta2_dot = 'uniform'\n[parameters]"),
            r"germs.theta2_dot: 'theta2_dot' is the velocity of coordinate 'theta2'")
    refused(SNAPSHOT.replace('theta3 = { guess = "65 deg" }',
                             'theta3 = { guess = "65 deg" }\n'
                             'theta3_dot = { driven = true, value = 0.0 }'),
            r"coordinates.theta3_dot: 'theta3_dot' is the velocity of coordinate 'theta3'")
    refused(SNAPSHOT.replace("ratio = ", "theta2_dot = "),
            r"outputs.theta2_dot: output name 'theta2_dot' is the velocity of coordinate "
            r"'theta2'")


def test_velocities_only_in_outputs():
    refused(SNAPSHOT.replace('- L0"', '- L0 + 0*theta2_dot"', 1),
            r"constraints.loop_x .*'theta2_dot' may not be used here: constraints may not "
            r"depend on velocities")
    refused(SNAPSHOT.replace("acceleration = -2.0", 'acceleration = "theta1_dot"'),
            r"coordinates.theta1.acceleration .*unknown symbol 'theta1_dot'")


def test_an_output_undefined_at_rest_is_a_failure_not_a_traceback(tmp_path, capsys):
    # The crank does not move (θ̇1 = 0): the ratio θ̇3/θ̇1 is undefined there.
    from mbuq.cli import main

    path = tmp_path / "rest.toml"
    path.write_text("""
[parameters]
L0 = 5.0
L1 = { distribution = "uniform", low = 1.8, high = 2.2 }
L2 = 6.0
L3 = 4.0
[coordinates]
theta1 = { driven = true, value = "60 deg" }
theta2 = { guess = "20 deg" }
theta3 = { guess = "65 deg" }
[constraints]
loop_x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
loop_y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
[outputs]
ratio = "theta3_dot/theta1_dot"
""")
    assert main(["check", str(path)]) == 3
    assert main(["run", str(path)]) == 3
    assert main(["run", str(path), "--method", "monte-carlo", "--samples", "50"]) == 3
    assert "an output are not finite" in capsys.readouterr().err
