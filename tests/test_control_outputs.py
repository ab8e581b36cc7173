"""Outputs of an open-chain control problem: a pendulum's tip height.

In the plant setting the motion is q(t) = q_d(t) - e(t) with e the closed form of
ë + K_d ė + K_p e = 0 (critically damped here), whatever the parameters, so the tip
height -l cos q(t) has mean -E[l] cos q(t) and std std(l) |cos q(t)| exactly; its error
against the nominal pendulum on the desired motion is -l̄ cos q_d + l cos q.
"""

import numpy as np
import pytest

import mbuq

PENDULUM = """
[parameters]
m = { distribution = "uniform", low = 0.9, high = 1.1 }
l = { distribution = "uniform", low = 0.49, high = 0.51 }
[coordinates]
q = {}
[outputs]
tip_y = "-l*cos(q)"
[dynamics]
kinetic = "0.5*m*l**2*q_dot**2"
potential = "-m*9.81*l*cos(q)"
[trajectory]
q = "0.3*sin(2*t)"
[control]
law = "computed-torque"
kp = 25.0
kd = 10.0
initial_error = 0.05
[time]
start = 0.0
stop = 1.0
steps = 21
"""


def exact_motion(t):
    # ë + 10 ė + 25 e = 0: e = (e0 + (5 e0) t) exp(-5 t) with e(0) = 0.05, ė(0) = 0.
    error = 0.05 * (1 + 5 * t) * np.exp(-5 * t)
    return 0.3 * np.sin(2 * t) - error


@pytest.fixture(scope="module")
def pendulum():
    return mbuq.loads(PENDULUM, source="pendulum.toml")


@pytest.mark.parametrize("method, options", [("galerkin", {"order": 2}),
                                             ("nisp", {"order": 2})])
def test_tip_height_in_the_plant_setting(pendulum, method, options):
    result = mbuq.propagate(pendulum, method, controller_model="plant", **options)
    t = result.time
    q = exact_motion(t)
    tip = result["position"]["tip_y"]
    np.testing.assert_allclose(tip.mean, -0.5 * np.cos(q), rtol=1e-9)
    np.testing.assert_allclose(tip.std, 0.02 / np.sqrt(12) * np.abs(np.cos(q)), rtol=1e-7)
    error = result["error"]["tip_y"]
    np.testing.assert_allclose(error.mean, -0.5 * np.cos(0.3 * np.sin(2 * t))
                               + 0.5 * np.cos(q), atol=1e-10)
    assert list(result["force"]) == ["q"] and list(result["position"]) == ["q", "tip_y"]


def test_tip_height_nominal_setting_monte_carlo_agrees_with_galerkin(pendulum):
    galerkin = mbuq.propagate(pendulum, "galerkin", order=3, controller_model="nominal")
    mc = mbuq.propagate(pendulum, "monte-carlo", samples=3000, seed=5,
                        controller_model="nominal")
    g, m = galerkin["position"]["tip_y"], mc["position"]["tip_y"]
    assert np.all(np.abs(g.mean - m.mean) <= 4 * m.stderr_mean)
    assert np.all(np.abs(g.std - m.std) <= 4 * m.stderr_std)


def test_check_prints_the_outputs(pendulum, tmp_path, capsys):
    from mbuq.cli import main

    path = tmp_path / "pendulum.toml"
    path.write_text(PENDULUM)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "tip_y" in out
