"""Consistent redundant constraints (more equations than dependent coordinates) are
solved by rank-revealing least squares and checked by their residual; fewer equations
than unknowns stay an error. Reference: the closed form of the four-bar integrated by
Gauss-Legendre quadrature."""

from __future__ import annotations

import numpy as np
import pytest

import mbuq
from mbuq.cli import main
from mbuq.errors import AssemblyError, ProblemFileError
from mbuq.kinematics import Status, solve
from mbuq.kinematics.batch import solve_batch

FOURBAR = """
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
"""
# The distance C-D equals L3: implied by the loop closure (consistent, redundant).
DISTANCE = ('d = "(L1*cos(theta1) + L2*cos(theta2) - L0)**2 + (L1*sin(theta1) + '
            'L2*sin(theta2))**2 - L3**2"\n')
MOTION = """
[outputs]
Cx = "L1*cos(theta1) + L2*cos(theta2)"
[motion]
t = { start = 0.0, stop = 1.0, steps = 21 }
"""


def closed_form_theta2(L1, theta1, L0=5.0, L2=6.0, L3=4.0):
    """The coupler angle of the four-bar on the branch of the guess (open assembly)."""
    bx, by = L1 * np.cos(theta1) - L0, L1 * np.sin(theta1)  # B relative to D
    d = np.hypot(bx, by)
    # Angle at B of the triangle B-C-D, then the coupler's direction.
    gamma = np.arccos((L2**2 + d**2 - L3**2) / (2 * L2 * d))
    return np.arctan2(-by, -bx) + gamma


@pytest.fixture(scope="module")
def redundant():
    return mbuq.loads(FOURBAR + DISTANCE + MOTION)


@pytest.fixture(scope="module")
def square():
    return mbuq.loads(FOURBAR + MOTION)


def test_the_deterministic_solve_matches_the_closed_form(redundant):
    L1 = np.linspace(1.8, 2.2, 9)
    parameters = np.column_stack([np.full(9, 5.0), L1, np.full(9, 6.0), np.full(9, 4.0)])
    theta1 = np.radians(60) + 2 * np.pi * redundant.time
    for solver in (solve, solve_batch):
        result = solver(redundant, parameters)
        assert np.all(result.status == Status.OK)
        exact = closed_form_theta2(L1[:, None], theta1[None, :])
        wrapped = np.angle(np.exp(1j * (result.q[..., 1] - exact)))
        assert np.max(np.abs(wrapped)) < 1e-9


@pytest.mark.parametrize("method", ["galerkin", "projected-newton", "nisp"])
def test_pce_of_a_redundant_system_equals_the_square_one(redundant, square, method):
    # NISP projects the same deterministic solutions; the intrusive schemes project other
    # equations, so they agree to the truncation error (here ~1e-8).
    rtol = 1e-9 if method == "nisp" else 1e-5
    a = mbuq.propagate(redundant, method, order=3)
    b = mbuq.propagate(square, method, order=3)
    for level in ("position", "velocity", "acceleration"):
        for name in ("theta2", "theta3", "Cx"):
            assert np.allclose(a[level][name].mean, b[level][name].mean, rtol=rtol,
                               atol=1e-9)
            assert np.allclose(a[level][name].std, b[level][name].std, rtol=rtol, atol=1e-9)


def test_mean_against_gauss_quadrature_of_the_closed_form(redundant):
    result = mbuq.propagate(redundant, "nisp", order=8)
    z, w = np.polynomial.legendre.leggauss(40)
    L1 = 2.0 + 0.2 * z
    theta1 = np.radians(60) + 2 * np.pi * redundant.time
    exact = (w / 2) @ closed_form_theta2(L1[:, None], theta1[None, :])
    mean = result["position"]["theta2"].mean
    assert np.max(np.abs(np.angle(np.exp(1j * (mean - exact))))) < 1e-8


def test_inconsistent_redundant_constraints_do_not_assemble(tmp_path, capsys):
    text = FOURBAR + DISTANCE.replace("- L3**2", "- (L3 + 0.01)**2") + MOTION
    problem = mbuq.loads(text)
    result = solve(problem)
    assert np.all(result.status == Status.NO_ASSEMBLY)
    with pytest.raises(AssemblyError):
        mbuq.propagate(problem, "nisp", order=2)
    path = tmp_path / "inconsistent.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 3
    assert "cannot be assembled" in capsys.readouterr().err


def test_fewer_equations_than_unknowns_stay_an_error():
    y = 'y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"\n'
    text = (FOURBAR + MOTION).replace(y, "")
    with pytest.raises(ProblemFileError, match="fewer equations than unknowns"):
        mbuq.loads(text)


def test_check_reports_the_redundancy(tmp_path, capsys):
    path = tmp_path / "redundant.toml"
    path.write_text(FOURBAR + DISTANCE + MOTION)
    assert main(["check", str(path)]) == 0
    assert "1 redundant" in capsys.readouterr().out
