"""Inverse dynamics of mechanisms ([bodies], [dynamics]): the force and reaction levels.

Every reference here is written by hand and independent of mbuq:

- the four-bar of examples/fourbar_torque.toml: closed-form positions (circle
  intersection), velocities and accelerations from the differentiated loop closure (2x2
  systems), the crank torque from the power balance tau*w1 = d(T + V)/dt and from the
  Newton-Euler equations of the three bars (the pin forces);
- sympy.physics.mechanics.LagrangesMethod with the loop closure and the drive as holonomic
  constraints;
- an offset slider-crank, crank driven and slider driven, by Newton-Euler and the power
  balance;
- the moments of the four-bar torque by tensor Gauss-Legendre quadrature;
- an open two-link arm by the textbook inverse dynamics, a spatial body by Euler's
  equations.

Sign convention (the spec): M q'' + N - Q = Phi_q^T lambda + [0; f_v]. Where a loop is cut
at a pin and Phi = P_a - P_b (the pin's position reached through body a minus through body
b), the pin force F that b exerts on a (and -F on b) does the virtual work
F.dP_a - F.dP_b = F^T Phi_q dq, so lambda = F: the force of body b on body a at the pin.
"""

import math

import numpy as np
import pytest
import sympy
from sympy.physics.mechanics import LagrangesMethod, dynamicsymbols, msubs

import mbuq
from conftest import EXAMPLES
from mbuq.models import KinematicChain
from mbuq.status import Status

GRAVITY = 9.81


# --------------------------------------------------------------------------- helpers


def solve2(a11, a12, a21, a22, b1, b2):
    """The solution of [a11 a12; a21 a22] [x1; x2] = [b1; b2] (Cramer's rule)."""
    det = a11 * a22 - a12 * a21
    return (b1 * a22 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det


def along(p, v, a, length, th, w, al):
    """Position, velocity, acceleration (last axis x, y) of the point at ``length`` along a
    bar of angle ``th`` (rate ``w``, ``al``) from a point moving with ``p, v, a``."""
    e = np.stack([np.cos(th), np.sin(th)], -1)
    n = np.stack([-np.sin(th), np.cos(th)], -1)
    length, w, al = (np.asarray(z)[..., None] for z in (length, w, al))
    return p + length * e, v + length * w * n, a + length * (al * n - w**2 * e)


def moment(A, row, col, r, sign=1.0):
    """Add sign * (r x F) to A[..., row, :], F the unknowns col, col+1 (planar cross)."""
    A[..., row, col] += -sign * r[..., 1]
    A[..., row, col + 1] += sign * r[..., 0]


def dot(u, v):
    return np.sum(u * v, axis=-1)


def wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def deterministic(problem, x):
    """``(model, {level: {name: (n_t, B)}})`` of mbuq's per-sample solve."""
    model = KinematicChain(problem)
    model.prepare()
    sol = model.solve(np.asarray(x, dtype=float))
    assert np.all(sol.status == Status.OK), np.unique(sol.status)
    names = list(model.quantities)
    out = {level: {name: values[i] for i, name in enumerate(names)}
           for level, values in sol.values.items()}
    return model, out


def close(got, expected, rtol=1e-8):
    """Relative agreement, scaled by the largest magnitude of the reference (signals that
    cross zero)."""
    expected = np.asarray(expected)
    np.testing.assert_allclose(got, expected, rtol=rtol, atol=rtol * np.max(np.abs(expected)))


# --------------------------------------------------------------------------- four-bar

L0, L2, L3, M1 = 5.0, 6.0, 4.0, 2.0          # examples/fourbar_torque.toml
TH1_0, W1 = math.radians(60.0), 2 * math.pi  # theta1 = 60 deg + 2 pi t
L1_RANGE, M2_RANGE, M3_RANGE = (1.9, 2.1), (5.4, 6.6), (3.6, 4.4)


def fourbar(L1, m2, m3, t, newton_euler=True):
    """Kinematics and inverse dynamics of the four-bar, arrays ``(n_t, B)``.

    Positions: C is on the circle of radius L2 about the crank pin B = L1 e(theta1) and on
    the circle of radius L3 about D = (L0, 0), on the side left of B -> D (theta3 ~ 65 deg
    at the start, the example's guesses). Velocities and accelerations: the loop closure
    L1 e1 + L2 e2 - L3 e3 - (L0, 0) = 0 differentiated once and twice.
    """
    t = np.asarray(t, dtype=float)[:, None]
    L1, m2, m3 = (np.atleast_1d(np.asarray(z, dtype=float))[None, :] for z in (L1, m2, m3))
    t, L1, m2, m3 = np.broadcast_arrays(t, L1, m2, m3)
    th1 = TH1_0 + W1 * t
    w1 = np.full_like(th1, W1)
    al1 = np.zeros_like(th1)
    bx, by = L1 * np.cos(th1), L1 * np.sin(th1)
    dx, dy = L0 - bx, -by
    d = np.hypot(dx, dy)
    a = (L2**2 - L3**2 + d**2) / (2 * d)
    h = np.sqrt(L2**2 - a**2)
    cx, cy = bx + (a * dx - h * dy) / d, by + (a * dy + h * dx) / d
    th2, th3 = np.arctan2(cy - by, cx - bx), np.arctan2(cy, cx - L0)
    c1, s1, c2, s2, c3, s3 = (f(z) for z in (th1, th2, th3) for f in (np.cos, np.sin))
    # [-L2 s2, L3 s3; L2 c2, -L3 c3] [w2; w3] = [L1 s1 w1; -L1 c1 w1]
    jac = (-L2 * s2, L3 * s3, L2 * c2, -L3 * c3)
    w2, w3 = solve2(*jac, L1 * s1 * w1, -L1 * c1 * w1)
    al2, al3 = solve2(*jac,
                      L1 * (c1 * w1**2 + s1 * al1) + L2 * c2 * w2**2 - L3 * c3 * w3**2,
                      L1 * (s1 * w1**2 - c1 * al1) + L2 * s2 * w2**2 - L3 * s3 * w3**2)
    zero = np.zeros(th1.shape + (2,))
    D = zero + [L0, 0.0]
    g = np.array([0.0, -GRAVITY])
    G1 = along(zero, zero, zero, L1 / 2, th1, w1, al1)
    B = along(zero, zero, zero, L1, th1, w1, al1)
    G2 = along(*B, L2 / 2, th2, w2, al2)
    C = along(*B, L2, th2, w2, al2)
    G3 = along(D, zero, zero, L3 / 2, th3, w3, al3)
    masses = (np.full_like(L1, M1), m2, m3)
    inertias = (M1 * L1**2 / 12, m2 * L2**2 / 12, m3 * L3**2 / 12)
    # power balance: tau w1 = d(T + V)/dt = sum m a.v + I al w - m g.v
    power = sum(m * dot(G[2], G[1]) + inertia * al * w - m * dot(g, G[1])
                for m, G, inertia, w, al in zip(masses, (G1, G2, G3), inertias,
                                                (w1, w2, w3), (al1, al2, al3)))
    out = {"theta1": th1, "theta2": th2, "theta3": th3, "w2": w2, "w3": w3,
           "al2": al2, "al3": al3, "tau_power": power / w1,
           "C_error": np.hypot(*np.moveaxis(C[0] - along(D, zero, zero, L3, th3, w3, al3)[0],
                                             -1, 0))}
    if not newton_euler:
        return out
    # Newton-Euler of the three bars. Unknowns: F_A (ground on crank at A = origin), F_B
    # (crank on coupler at B), F_C (rocker on coupler at C), F_D (ground on rocker at D),
    # tau (ground on crank, about z).
    A = np.zeros(th1.shape + (9, 9))
    rhs = np.zeros(th1.shape + (9,))
    for row, (m, G, inertia, al) in enumerate(zip(masses, (G1, G2, G3), inertias,
                                                  (al1, al2, al3))):
        rhs[..., 3 * row:3 * row + 2] = m[..., None] * (G[2] - g)
        rhs[..., 3 * row + 2] = inertia * al
    # crank: F_A - F_B ; tau + (A - G1) x F_A - (B - G1) x F_B
    A[..., 0, 0] = A[..., 1, 1] = 1.0
    A[..., 0, 2] = A[..., 1, 3] = -1.0
    A[..., 2, 8] = 1.0
    moment(A, 2, 0, zero - G1[0])
    moment(A, 2, 2, B[0] - G1[0], -1.0)
    # coupler: F_B + F_C ; (B - G2) x F_B + (C - G2) x F_C
    A[..., 3, 2] = A[..., 4, 3] = A[..., 3, 4] = A[..., 4, 5] = 1.0
    moment(A, 5, 2, B[0] - G2[0])
    moment(A, 5, 4, C[0] - G2[0])
    # rocker: -F_C + F_D ; -(C - G3) x F_C + (D - G3) x F_D
    A[..., 6, 4] = A[..., 7, 5] = -1.0
    A[..., 6, 6] = A[..., 7, 7] = 1.0
    moment(A, 8, 4, C[0] - G3[0], -1.0)
    moment(A, 8, 6, D - G3[0])
    forces = np.linalg.solve(A, rhs[..., None])[..., 0]
    out["tau_ne"] = forces[..., 8]
    out["F_C"] = forces[..., 4:6]
    return out


def fourbar_samples():
    """The corners of the support of (L1, m2, m3) and the mean: shape (3, 9)."""
    corners = np.array(np.meshgrid(L1_RANGE, M2_RANGE, M3_RANGE, indexing="ij")).reshape(3, -1)
    mean = np.array([[np.mean(L1_RANGE)], [np.mean(M2_RANGE)], [np.mean(M3_RANGE)]])
    return np.concatenate([mean, corners], axis=1)


@pytest.fixture(scope="module")
def fourbar_problem():
    return mbuq.load(EXAMPLES / "fourbar_torque.toml")


@pytest.fixture(scope="module")
def fourbar_coarse():
    """The example on a coarser time grid (21 steps), for the propagations' moments."""
    text = (EXAMPLES / "fourbar_torque.toml").read_text()
    assert "steps = 101" in text
    return mbuq.loads(text.replace("steps = 101", "steps = 21"), source="fourbar_torque.toml")


def test_fourbar_reference_is_self_consistent():
    """The hand reference itself: kinematics vs finite differences of its closed form, the
    branch of the example's guesses, power balance vs Newton-Euler."""
    x = fourbar_samples()
    t = np.linspace(0.0, 1.0, 41)
    ref = fourbar(*x, t)
    assert np.max(ref["C_error"]) < 1e-12
    np.testing.assert_allclose(np.degrees(ref["theta2"][0, 0]), 20, atol=5)
    np.testing.assert_allclose(np.degrees(ref["theta3"][0, 0]), 65, atol=5)
    step = 1e-4
    minus, plus = fourbar(*x, t - step, False), fourbar(*x, t + step, False)
    for angle, rate, accel in (("theta2", "w2", "al2"), ("theta3", "w3", "al3")):
        fd = wrapped(plus[angle] - minus[angle]) / (2 * step)
        np.testing.assert_allclose(fd, ref[rate], rtol=1e-6, atol=1e-6)
        fd2 = (plus[rate] - minus[rate]) / (2 * step)
        np.testing.assert_allclose(fd2, ref[accel], rtol=1e-5, atol=1e-4)
    close(ref["tau_ne"], ref["tau_power"], rtol=1e-11)


def test_fourbar_torque_and_reactions(fourbar_problem):
    """Crank torque (power balance and Newton-Euler) and lambda = force of the rocker on the
    coupler at C (loop = crank + coupler path minus the rocker path, see the docstring)."""
    p = fourbar_problem
    assert p.random_variable_names == ("L1", "m2", "m3")
    x = fourbar_samples()
    model, got = deterministic(p, x)
    ref = fourbar(*x, p.time)
    np.testing.assert_allclose(wrapped(got["position"]["theta2"] - ref["theta2"]), 0, atol=1e-9)
    np.testing.assert_allclose(wrapped(got["position"]["theta3"] - ref["theta3"]), 0, atol=1e-9)
    close(got["acceleration"]["theta3"], ref["al3"], rtol=1e-8)
    close(got["force"]["theta1"], ref["tau_power"], rtol=1e-8)
    close(got["force"]["theta1"], ref["tau_ne"], rtol=1e-8)
    close(got["reaction"]["loop_x"], ref["F_C"][..., 0], rtol=1e-8)
    close(got["reaction"]["loop_y"], ref["F_C"][..., 1], rtol=1e-8)


def test_fourbar_result_levels(fourbar_problem):
    result = mbuq.propagate(fourbar_problem, "nisp", order=2)
    assert {"position", "velocity", "acceleration", "force", "reaction"} <= set(result.levels)
    assert set(result["force"]) == {"theta1"}
    assert set(result["reaction"]) == {"loop_x", "loop_y"}
    assert result["force"]["theta1"].mean.shape == result.time.shape == (101,)


# --------------------------------------------------------------------------- LagrangesMethod


@pytest.fixture(scope="module")
def lagrange():
    """The four-bar's Lagrange equations by sympy.physics.mechanics.LagrangesMethod, with the
    loop closure and the drive theta1 = 60 deg + 2 pi t as holonomic constraints.

    LagrangesMethod's equations lm.eom read d/dt dL/dq' - dL/dq - Q - lam_coeffs^T lam_s = 0
    with lam_coeffs = -Phi_q (the sympy source), i.e. M q'' + N - Q = -Phi_q^T lam_s: its
    multipliers lam_s are minus ours, lambda = -lam_s[:2], and the drive's multiplier is minus
    the driving torque, f_v = -lam_s[2]. (Its mass_matrix_full and forcing_full, solved here
    for q'' and the multipliers, carry +lam_coeffs^T and so give -lam_s: the sign is checked
    by evaluating lm.eom at the solution.)

    Returns a function (L1, m2, m3, q (3, ...), qd (3, ...), t) -> (qdd (3, ...), lam_s).
    """
    t = dynamicsymbols._t
    qs = dynamicsymbols("q1 q2 q3")
    sL1, sm2, sm3 = sympy.symbols("L1 m2 m3", positive=True)

    def e(q):
        return sympy.Matrix([sympy.cos(q), sympy.sin(q)])

    coms = (sL1 / 2 * e(qs[0]), sL1 * e(qs[0]) + L2 / 2 * e(qs[1]),
            sympy.Matrix([L0, 0]) + L3 / 2 * e(qs[2]))
    masses = (M1, sm2, sm3)
    inertias = (M1 * sL1**2 / 12, sm2 * L2**2 / 12, sm3 * L3**2 / 12)
    kinetic = sum(m * c.diff(t).dot(c.diff(t)) / 2 + inertia * q.diff(t)**2 / 2
                  for m, c, inertia, q in zip(masses, coms, inertias, qs))
    potential = sum(m * GRAVITY * c[1] for m, c in zip(masses, coms))
    loop = sL1 * e(qs[0]) + L2 * e(qs[1]) - L3 * e(qs[2]) - sympy.Matrix([L0, 0])
    lm = LagrangesMethod(kinetic - potential, qs,
                         hol_coneqs=[loop[0], loop[1], qs[0] - (TH1_0 + W1 * t)])
    lm.form_lagranges_equations()
    q_sym = sympy.symbols("x1:4")
    qd_sym = sympy.symbols("v1:4")
    plain = {**{q.diff(t): v for q, v in zip(qs, qd_sym)}, **dict(zip(qs, q_sym))}
    args = (sL1, sm2, sm3, *q_sym, *qd_sym, t)
    mass = msubs(lm.mass_matrix_full, plain)
    forcing = msubs(lm.forcing_full, plain)
    mass_f = [[sympy.lambdify(args, entry, "numpy") for entry in row]
              for row in mass.tolist()]
    forcing_f = [sympy.lambdify(args, entry, "numpy") for entry in forcing]
    qdd_sym, lam_sym = sympy.symbols("a1:4"), sympy.symbols("lam1:4")
    eom = msubs(lm.eom, {**{q.diff(t, 2): a for q, a in zip(qs, qdd_sym)},
                         **dict(zip(lm.lam_vec, lam_sym))}, plain)
    eom_f = [sympy.lambdify(args + qdd_sym + lam_sym, entry, "numpy") for entry in eom]

    def evaluate(L1, m2, m3, q, qd, time):
        values = np.broadcast_arrays(L1, m2, m3, *q, *qd, time)
        shape = values[0].shape
        A = np.stack([np.stack([np.broadcast_to(f(*values), shape) for f in row], -1)
                      for row in mass_f], -2)
        b = np.stack([np.broadcast_to(f(*values), shape) for f in forcing_f], -1)
        y = np.linalg.solve(A, b[..., None])[..., 0]  # [q'; q''; -lam_s]
        qdd, lam_s = np.moveaxis(y[..., 3:6], -1, 0), -np.moveaxis(y[..., 6:9], -1, 0)
        residual = np.array([f(*values, *qdd, *lam_s) for f in eom_f])
        scale = np.max(np.abs(lam_s))
        np.testing.assert_allclose(residual, 0.0, atol=1e-9 * scale)
        return qdd, lam_s

    return evaluate


def lagrange_at(lagrange, x, t):
    ref = fourbar(*x, t)
    qd = (np.full_like(ref["theta1"], W1), ref["w2"], ref["w3"])
    qdd, lam = lagrange(*(z[None, :] for z in x),
                        (ref["theta1"], ref["theta2"], ref["theta3"]), qd, t[:, None])
    return ref, qdd, lam


def test_lagranges_method_agrees_with_the_hand_reference(lagrange):
    x = fourbar_samples()[:, :4]
    t = np.linspace(0.0, 1.0, 21)
    ref, qdd, lam = lagrange_at(lagrange, x, t)
    np.testing.assert_allclose(qdd[0], 0.0, atol=1e-9)  # the drive: theta1'' = 0
    close(qdd[1], ref["al2"], rtol=1e-9)
    close(qdd[2], ref["al3"], rtol=1e-9)
    close(-lam[2], ref["tau_ne"], rtol=1e-9)
    close(-lam[0], ref["F_C"][..., 0], rtol=1e-9)
    close(-lam[1], ref["F_C"][..., 1], rtol=1e-9)


def test_fourbar_against_lagranges_method(fourbar_problem, lagrange):
    """mbuq's force and reactions vs LagrangesMethod's multipliers (lambda = -lam_s)."""
    x = fourbar_samples()[:, [0, 1, 8]]
    _, got = deterministic(fourbar_problem, x)
    _, _, lam = lagrange_at(lagrange, x, fourbar_problem.time)
    close(got["force"]["theta1"], -lam[2], rtol=1e-8)
    close(got["reaction"]["loop_x"], -lam[0], rtol=1e-8)
    close(got["reaction"]["loop_y"], -lam[1], rtol=1e-8)


# --------------------------------------------------------------------------- slider-crank

SLIDER_CRANK = """
name = "slider-crank with bodies"
[parameters]
r = 0.1
l = { distribution = "normal", mean = 0.35, std = 0.002 }
e = 0.02
mc = 1.5
mr = { distribution = "uniform", low = 1.8, high = 2.2 }
ms = 0.8
F = 40.0
c = 3.0

[coordinates]
theta = { driven = true, value = "45 deg + 10*t" }
phi = { guess = "-10 deg" }
x = { guess = 0.4 }

[constraints]
loop_x = "r*cos(theta) + l*cos(phi) - x"
loop_y = "r*sin(theta) + l*sin(phi) - e"

[bodies.crank]
mass = "mc"
com = ["r/2*cos(theta)", "r/2*sin(theta)"]
angle = "theta"
inertia = "mc*r**2/12"

[bodies.rod]
mass = "mr"
com = ["r*cos(theta) + l/2*cos(phi)", "r*sin(theta) + l/2*sin(phi)"]
angle = "phi"
inertia = "mr*l**2/12"

[bodies.slider]
mass = "ms"
com = ["x", "e"]
angle = "0"
inertia = 0

[dynamics]
gravity = [0.0, -9.81]
forces = { x = "-F - c*x_dot" }

[motion]
t = { start = 0.0, stop = 0.6283185307179586, steps = 61 }
"""

#: The slider driven by a prismatic actuator, the crank free, away from the dead centres
#: (theta - phi stays within about 60..140 deg).
SLIDER_DRIVEN = SLIDER_CRANK.replace("""theta = { driven = true, value = "45 deg + 10*t" }
phi = { guess = "-10 deg" }
x = { guess = 0.4 }""", """theta = { guess = "85 deg" }
phi = { guess = "-13 deg" }
x = { driven = true, value = "0.35 + 0.06*sin(5*t)" }""").replace(
    "stop = 0.6283185307179586, steps = 61", "stop = 1.5, steps = 61")

R_, E_, MC, MS, F_, C_ = 0.1, 0.02, 1.5, 0.8, 40.0, 3.0


def slider_dynamics(l, mr, th, wt, at, ph, wp, ap, x, vx, ax, driven):
    """Newton-Euler and power balance of the slider-crank, given its motion.

    Unknowns: F_A (ground on crank at O), F_B (crank on rod at B), F_C (slider on rod at
    C = (x, e)), N (guide on slider, along y) and the actuator: tau (ground on crank) when
    ``driven == "theta"``, f (along x on the slider) when ``driven == "x"``. The applied
    force on the slider is Q_x = -F - c x'.
    """
    zero = np.zeros(th.shape + (2,))
    g = np.array([0.0, -GRAVITY])
    G1 = along(zero, zero, zero, R_ / 2, th, wt, at)
    B = along(zero, zero, zero, R_, th, wt, at)
    G2 = along(*B, l / 2, ph, wp, ap)
    C = np.stack([x, np.full_like(x, E_)], -1)
    G3 = (C, np.stack([vx, 0 * vx], -1), np.stack([ax, 0 * ax], -1))
    i1, i2 = MC * R_**2 / 12, mr * l**2 / 12
    qx = -F_ - C_ * vx
    A = np.zeros(th.shape + (8, 8))
    rhs = np.zeros(th.shape + (8,))
    rhs[..., 0:2] = MC * (G1[2] - g)
    rhs[..., 2] = i1 * at
    rhs[..., 3:5] = mr[..., None] * (G2[2] - g)
    rhs[..., 5] = i2 * ap
    rhs[..., 6:8] = MS * (G3[2] - g)
    rhs[..., 6] -= qx
    # crank: F_A - F_B ; [tau] + (O - G1) x F_A - (B - G1) x F_B
    A[..., 0, 0] = A[..., 1, 1] = 1.0
    A[..., 0, 2] = A[..., 1, 3] = -1.0
    moment(A, 2, 0, zero - G1[0])
    moment(A, 2, 2, B[0] - G1[0], -1.0)
    # rod: F_B + F_C ; (B - G2) x F_B + (C - G2) x F_C
    A[..., 3, 2] = A[..., 4, 3] = A[..., 3, 4] = A[..., 4, 5] = 1.0
    moment(A, 5, 2, B[0] - G2[0])
    moment(A, 5, 4, C - G2[0])
    # slider: -F_C + Q_x [+ f] along x; -F_Cy + N along y
    A[..., 6, 4] = A[..., 7, 5] = -1.0
    A[..., 7, 6] = 1.0
    A[..., 2 if driven == "theta" else 6, 7] = 1.0
    forces = np.linalg.solve(A, rhs[..., None])[..., 0]
    power = (MC * dot(G1[2], G1[1]) + i1 * at * wt - MC * dot(g, G1[1])
             + mr * dot(G2[2], G2[1]) + i2 * ap * wp - mr * dot(g, G2[1])
             + MS * dot(G3[2], G3[1]) - MS * dot(g, G3[1]))
    actuator_power = power - qx * vx  # = tau theta' (crank driven) or f x' (slider driven)
    return {"actuator": forces[..., 7], "F_C": forces[..., 4:6],
            "actuator_power": actuator_power, "phi": ph, "x": x, "theta": th}


def crank_driven(l, mr, t):
    """Closed form with the crank driven: sin(phi) = (e - r sin(theta))/l, cos(phi) > 0."""
    t, l, mr = np.broadcast_arrays(np.asarray(t, float)[:, None], l[None, :], mr[None, :])
    th = math.radians(45) + 10 * t
    wt, at = np.full_like(th, 10.0), np.zeros_like(th)
    ph = np.arcsin((E_ - R_ * np.sin(th)) / l)
    x = R_ * np.cos(th) + l * np.cos(ph)
    # loop_y': r c_th wt + l c_ph wp = 0 ; loop_x': -r s_th wt - l s_ph wp - vx = 0
    wp = -R_ * np.cos(th) * wt / (l * np.cos(ph))
    vx = -R_ * np.sin(th) * wt - l * np.sin(ph) * wp
    ap = (R_ * np.sin(th) * wt**2 - R_ * np.cos(th) * at + l * np.sin(ph) * wp**2) / (
        l * np.cos(ph))
    ax = -R_ * (np.sin(th) * at + np.cos(th) * wt**2) - l * (np.sin(ph) * ap
                                                             + np.cos(ph) * wp**2)
    return slider_dynamics(l, mr, th, wt, at, ph, wp, ap, x, vx, ax, "theta"), wt


def slider_driven(l, mr, t):
    """Closed form with the slider driven: B = r e(theta) on the circle of radius l about
    C = (x, e), on the side left of O -> C (the guesses' branch)."""
    t, l, mr = np.broadcast_arrays(np.asarray(t, float)[:, None], l[None, :], mr[None, :])
    x = 0.35 + 0.06 * np.sin(5 * t)
    vx, ax = 0.3 * np.cos(5 * t), -1.5 * np.sin(5 * t)
    d = np.hypot(x, E_)
    a = (R_**2 - l**2 + d**2) / (2 * d)
    h = np.sqrt(R_**2 - a**2)
    bx, by = (a * x - h * E_) / d, (a * E_ + h * x) / d
    th, ph = np.arctan2(by, bx), np.arctan2(E_ - by, x - bx)
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    # [-r s_th, -l s_ph; r c_th, l c_ph] [wt; wp] = [vx; 0]
    jac = (-R_ * st, -l * sp, R_ * ct, l * cp)
    wt, wp = solve2(*jac, vx, 0 * vx)
    at, ap = solve2(*jac, ax + R_ * ct * wt**2 + l * cp * wp**2,
                    R_ * st * wt**2 + l * sp * wp**2)
    return slider_dynamics(l, mr, th, wt, at, ph, wp, ap, x, vx, ax, "x"), vx


def slider_samples():
    return np.array([[0.35, 0.35 - 3 * 0.002, 0.35 + 3 * 0.002, 0.35 + 3 * 0.002],
                     [2.0, 1.8, 2.2, 1.8]])


def test_slider_crank_reference_is_self_consistent():
    x = slider_samples()
    t = np.linspace(0.0, 0.6, 31)
    for solution in (crank_driven, slider_driven):
        ref, rate = solution(*x, t)
        close(ref["actuator"] * rate, ref["actuator_power"], rtol=1e-11)
    ref, _ = slider_driven(*x, np.linspace(0, 1.5, 61))
    gap = wrapped(ref["theta"] - ref["phi"])
    assert np.min(np.abs(gap)) > math.radians(50) and np.max(np.abs(gap)) < math.radians(150)


def test_slider_crank_crank_torque_and_reactions():
    """Crank driven, applied force -F - c x' on the slider: torque (N m) and lambda = force of
    the slider on the rod at the pin C (loop = rod end minus slider position)."""
    p = mbuq.loads(SLIDER_CRANK, source="slider_bodies.toml")
    assert p.random_variable_names == ("l", "mr")
    x = slider_samples()
    _, got = deterministic(p, x)
    ref, w = crank_driven(*x, p.time)
    close(got["position"]["x"], ref["x"], rtol=1e-10)
    close(got["force"]["theta"], ref["actuator"], rtol=1e-8)
    close(got["force"]["theta"] * w, ref["actuator_power"], rtol=1e-8)
    close(got["reaction"]["loop_x"], ref["F_C"][..., 0], rtol=1e-8)
    close(got["reaction"]["loop_y"], ref["F_C"][..., 1], rtol=1e-8)


def test_slider_crank_prismatic_actuator():
    """The slider driven: the actuator force in N (Newton-Euler; its power f x' by the power
    balance) and the reactions."""
    p = mbuq.loads(SLIDER_DRIVEN, source="slider_driven.toml")
    x = slider_samples()
    _, got = deterministic(p, x)
    ref, vx = slider_driven(*x, p.time)
    np.testing.assert_allclose(wrapped(got["position"]["theta"] - ref["theta"]), 0, atol=1e-9)
    assert set(mbuq.propagate(p, "nisp", order=1)["force"]) == {"x"}
    close(got["force"]["x"], ref["actuator"], rtol=1e-8)
    close(got["force"]["x"] * vx, ref["actuator_power"], rtol=1e-8)
    close(got["reaction"]["loop_x"], ref["F_C"][..., 0], rtol=1e-8)
    close(got["reaction"]["loop_y"], ref["F_C"][..., 1], rtol=1e-8)


# --------------------------------------------------------------------------- moments


def gauss_legendre_moments(t, n=12, quantity="tau"):
    """Mean, std and first-order Sobol indices (by variable) of a four-bar quantity over the
    motion: tensor Gauss-Legendre with n nodes in each of (L1, m2, m3). ``quantity``:
    "tau" (the torque by the power balance), "loop_x" or "loop_y" (F_C, Newton-Euler)."""
    nodes, weights = np.polynomial.legendre.leggauss(n)
    axes = [(lo + hi) / 2 + (hi - lo) / 2 * nodes for lo, hi in (L1_RANGE, M2_RANGE, M3_RANGE)]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1)
    w = (np.multiply.outer(np.multiply.outer(weights, weights), weights) / 8).ravel()
    if quantity == "tau":
        values = fourbar(*grid, t, newton_euler=False)["tau_power"]  # (n_t, n^3)
    else:
        values = fourbar(*grid, t)["F_C"][..., ["loop_x", "loop_y"].index(quantity)]
    mean = values @ w
    var = (values - mean[:, None]) ** 2 @ w
    cube = (values * w).reshape(-1, n, n, n)
    sobol = {}
    for axis, name in enumerate(("L1", "m2", "m3")):
        others = tuple(a + 1 for a in range(3) if a != axis)
        conditional = cube.sum(axis=others) / weights * 2  # E[value | variable = node]
        sobol[name] = ((conditional - mean[:, None]) ** 2 @ (weights / 2)) / var
    return mean, np.sqrt(var), sobol


def test_quadrature_reference_has_converged():
    t = np.linspace(0.0, 1.0, 11)
    for quantity in ("tau", "loop_x"):
        mean, std, sobol = gauss_legendre_moments(t, 12, quantity)
        mean2, std2, sobol2 = gauss_legendre_moments(t, 16, quantity)
        np.testing.assert_allclose(mean, mean2, rtol=1e-12)
        np.testing.assert_allclose(std, std2, rtol=1e-10)
        for name in sobol:
            np.testing.assert_allclose(sobol[name], sobol2[name], rtol=1e-10, atol=1e-14)
        assert np.all(sum(sobol.values()) <= 1 + 1e-12)


#: Tolerances on (mean, relative to its largest magnitude; std, relative; Sobol, absolute).
#: An order-4 projection of the torque is exact to 6.5e-10 in std (the quadrature says);
#: regression fits random points, so it is looser.
PCE_TOLERANCES = {"galerkin": (1e-9, 1e-7, 1e-7), "projected-newton": (1e-9, 1e-7, 1e-7),
                  "nisp": (1e-9, 1e-7, 1e-7), "regression": (1e-6, 1e-4, 1e-4)}


@pytest.mark.parametrize("method", sorted(PCE_TOLERANCES))
def test_pce_moments_of_the_torque_and_reactions(fourbar_coarse, method):
    """Every PCE method at order 4 against tensor Gauss-Legendre quadrature (12^3 nodes) of
    the hand reference: the torque at every time, the reactions at every 4th time."""
    seed = {"seed": 7} if method == "regression" else {}
    result = mbuq.propagate(fourbar_coarse, method, order=4, **seed)
    assert result.time.shape == (21,)
    rtol_mean, rtol_std, atol_sobol = PCE_TOLERANCES[method]
    for level, name, every in (("force", "theta1", 1), ("reaction", "loop_x", 4),
                               ("reaction", "loop_y", 4)):
        got = result[level][name]
        times = result.time[::every]
        mean, std, sobol = gauss_legendre_moments(times, 12, "tau" if level == "force" else name)
        close(got.mean[::every], mean, rtol=rtol_mean)
        np.testing.assert_allclose(got.std[::every], std, rtol=rtol_std)
        for variable, index in sobol.items():
            np.testing.assert_allclose(got.sobol_first[variable][::every], index,
                                       atol=atol_sobol)


@pytest.mark.parametrize("samples", [5000, pytest.param(20_000, marks=pytest.mark.slow)])
def test_monte_carlo_moments_of_the_torque(fourbar_coarse, samples):
    """Within 4 standard errors at every time (the torque) and every 4th (a reaction)."""
    result = mbuq.propagate(fourbar_coarse, "monte-carlo", samples=samples, seed=2024)
    mean, std, _ = gauss_legendre_moments(result.time)
    torque = result["force"]["theta1"]
    assert np.all(np.abs(torque.mean - mean) <= 4 * torque.stderr_mean)
    assert np.all(np.abs(torque.std - std) <= 4 * torque.stderr_std)
    reaction = result["reaction"]["loop_y"]
    mean, std, _ = gauss_legendre_moments(result.time[::4], 12, "loop_y")
    assert np.all(np.abs(reaction.mean[::4] - mean) <= 4 * reaction.stderr_mean[::4])
    assert np.all(np.abs(reaction.std[::4] - std) <= 4 * reaction.stderr_std[::4])


# --------------------------------------------------------------------------- open chain

TWO_LINK = """
[parameters]
m1 = 2.0
l1 = 0.5
m2 = { distribution = "uniform", low = 1.8, high = 2.2 }
l2 = { distribution = "uniform", low = 0.38, high = 0.42 }
b = 0.1

[coordinates]                  # theta1 from the horizontal, theta2 relative to link 1
theta1 = { driven = true, value = "0.3 + 0.8*sin(2*t)" }
theta2 = { driven = true, value = "1.0 - 0.5*cos(3*t)" }

[bodies.upper]
mass = "m1"
com = ["l1/2*cos(theta1)", "l1/2*sin(theta1)"]
angle = "theta1"
inertia = "m1*l1**2/12"

[bodies.fore]
mass = "m2"
com = ["l1*cos(theta1) + l2/2*cos(theta1 + theta2)", "l1*sin(theta1) + l2/2*sin(theta1 + theta2)"]
angle = "theta1 + theta2"
inertia = "m2*l2**2/12"

[dynamics]
gravity = [0.0, -9.81]
forces = { theta1 = "-b*theta1_dot" }

[motion]
t = { start = 0.0, stop = 2.0, steps = 41 }
"""

#: The same arm by its energies (textbook expressions) instead of [bodies].
TWO_LINK_ENERGIES = TWO_LINK.split("[bodies.upper]")[0] + """
[dynamics]
kinetic = '''
  m1*l1**2/6*theta1_dot**2
  + m2/2*(l1**2*theta1_dot**2 + l2**2/4*(theta1_dot + theta2_dot)**2
          + l1*l2*cos(theta2)*theta1_dot*(theta1_dot + theta2_dot))
  + m2*l2**2/24*(theta1_dot + theta2_dot)**2
'''
potential = "9.81*(m1*l1/2*sin(theta1) + m2*(l1*sin(theta1) + l2/2*sin(theta1 + theta2)))"
forces = { theta1 = "-b*theta1_dot" }

[motion]
t = { start = 0.0, stop = 2.0, steps = 41 }
"""


def two_link_torques(m2, l2, t, m1=2.0, l1=0.5, b=0.1):
    """Textbook inverse dynamics of the planar 2R arm (uniform links, relative theta2)."""
    t, m2, l2 = np.broadcast_arrays(np.asarray(t, float)[:, None], m2[None, :], l2[None, :])
    q1, w1, a1 = 0.3 + 0.8 * np.sin(2 * t), 1.6 * np.cos(2 * t), -3.2 * np.sin(2 * t)
    q2, w2, a2 = 1.0 - 0.5 * np.cos(3 * t), 1.5 * np.sin(3 * t), 4.5 * np.cos(3 * t)
    lc1, lc2 = l1 / 2, l2 / 2
    i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    c2, s2 = np.cos(q2), np.sin(q2)
    m11 = i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    m12 = i2 + m2 * (lc2**2 + l1 * lc2 * c2)
    m22 = i2 + m2 * lc2**2
    h = m2 * l1 * lc2 * s2
    g1 = (m1 * lc1 + m2 * l1) * GRAVITY * np.cos(q1) + m2 * lc2 * GRAVITY * np.cos(q1 + q2)
    g2 = m2 * lc2 * GRAVITY * np.cos(q1 + q2)
    tau1 = m11 * a1 + m12 * a2 - h * (2 * w1 * w2 + w2**2) + g1 + b * w1
    tau2 = m12 * a1 + m22 * a2 + h * w1**2 + g2
    return tau1, tau2


@pytest.mark.parametrize("text", [TWO_LINK, TWO_LINK_ENERGIES], ids=["bodies", "energies"])
def test_open_chain_inverse_dynamics(text):
    p = mbuq.loads(text, source="two_link.toml")
    assert p.random_variable_names == ("m2", "l2")
    x = np.array([[2.0, 1.8, 2.2, 1.8, 2.2], [0.4, 0.38, 0.38, 0.42, 0.42]])
    _, got = deterministic(p, x)
    tau1, tau2 = two_link_torques(*x, p.time)
    close(got["force"]["theta1"], tau1, rtol=1e-9)
    close(got["force"]["theta2"], tau2, rtol=1e-9)
    assert "reaction" not in got


def test_open_chain_moments_and_no_reaction_level():
    """The torques are polynomials of degree <= 3 in (m2, l2): an order-3 expansion is exact;
    the reference moments by Gauss-Legendre quadrature of the textbook torques."""
    p = mbuq.loads(TWO_LINK, source="two_link.toml")
    result = mbuq.propagate(p, "nisp", order=3)
    assert "reaction" not in result.levels and "force" in result.levels
    nodes, weights = np.polynomial.legendre.leggauss(6)
    m2, l2 = np.meshgrid(2.0 + 0.2 * nodes, 0.4 + 0.02 * nodes, indexing="ij")
    w = np.outer(weights, weights).ravel() / 4
    for name, tau in zip(("theta1", "theta2"), two_link_torques(m2.ravel(), l2.ravel(),
                                                                 result.time)):
        mean = tau @ w
        std = np.sqrt((tau - mean[:, None]) ** 2 @ w)
        close(result["force"][name].mean, mean, rtol=1e-9)
        np.testing.assert_allclose(result["force"][name].std, std, rtol=1e-7)


# --------------------------------------------------------------------------- spatial body

#: Body-frame centre of mass and inertia (about the COM) of the spatial body.
COM_B = (0.1, -0.05, -0.4)
INERTIA_K = np.array([[0.05, 0.004, -0.003], [0.004, 0.06, 0.002], [-0.003, 0.002, 0.03]])
SPATIAL_GRAVITY = np.array([0.5, -1.0, -9.81])


def rotation_matrix_strings():
    """R = Rz(psi) Rx(alpha), written out."""
    return [["cos(psi)", "-sin(psi)*cos(alpha)", "sin(psi)*sin(alpha)"],
            ["sin(psi)", "cos(psi)*cos(alpha)", "-cos(psi)*sin(alpha)"],
            ["0", "sin(alpha)", "cos(alpha)"]]


def spatial_text(variant):
    R = rotation_matrix_strings()
    com = [" + ".join(f"({R[i][j]})*({v})" for j, v in enumerate(COM_B)) for i in range(3)]
    if variant == "matrix":
        rotation = "[" + ", ".join("[" + ", ".join(f'"{e}"' for e in row) + "]"
                                   for row in R) + "]"
        inertia = "[" + ", ".join("[" + ", ".join(f'"m*{float(v) / 2.0!r}"' for v in row) + "]"
                                  for row in INERTIA_K) + "]"
    else:
        rotation = '[["z", "psi"], ["x", "alpha"]]'
        inertia = ("[" + ", ".join(repr(float(v)) for v in np.diag(INERTIA_K)) + "]"
                   if variant == "diagonal" else
                   "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]"
                                   for row in INERTIA_K) + "]")
    com_toml = "[" + ", ".join(f'"{e}"' for e in com) + "]"
    gravity = "[" + ", ".join(repr(float(v)) for v in SPATIAL_GRAVITY) + "]"
    return f"""
[parameters]
m = {{ distribution = "uniform", low = 1.5, high = 2.5 }}
[coordinates]
psi = {{ driven = true, value = "0.3 + 1.2*t + 0.4*sin(2*t)" }}
alpha = {{ driven = true, value = "0.5 + 0.3*cos(3*t)" }}
[bodies.bob]
mass = "m"
com = {com_toml}
rotation = {rotation}
inertia = {inertia}
[dynamics]
gravity = {gravity}
[motion]
t = {{ start = 0.0, stop = 1.5, steps = 31 }}
"""


def spatial_reference(m, t, inertia):
    """Generalized forces (f_psi, f_alpha) of a body turned by R = Rz(psi) Rx(alpha) about a
    fixed point, by Euler's equations: with H_O' = r_G x m a_G + R (I w_b' + w_b x I w_b),
    the joint moment is M = H_O' - r_G x m g, and f_psi = z.M, f_alpha = x'.M (the joint
    axes z and x' = Rz(psi) x; the bearings' moments do no work along them)."""
    t, m = np.broadcast_arrays(np.asarray(t, float)[:, None], m[None, :])
    psi = 0.3 + 1.2 * t + 0.4 * np.sin(2 * t)
    wpsi, apsi = 1.2 + 0.8 * np.cos(2 * t), -1.6 * np.sin(2 * t)
    alpha, wal, aal = 0.5 + 0.3 * np.cos(3 * t), -0.9 * np.sin(3 * t), -2.7 * np.cos(3 * t)
    cp, sp, ca, sa = np.cos(psi), np.sin(psi), np.cos(alpha), np.sin(alpha)
    one, zero = np.ones_like(cp), np.zeros_like(cp)
    rz = np.stack([np.stack([cp, -sp, zero], -1), np.stack([sp, cp, zero], -1),
                   np.stack([zero, zero, one], -1)], -2)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, ca, -sa], -1),
                   np.stack([zero, sa, ca], -1)], -2)
    R = rz @ rx
    w_b = np.stack([wal, wpsi * sa, wpsi * ca], -1)  # R^T (psi' z + alpha' x')
    dw_b = np.stack([aal, apsi * sa + wpsi * wal * ca, apsi * ca - wpsi * wal * sa], -1)
    w = (R @ w_b[..., None])[..., 0]
    dw = (R @ dw_b[..., None])[..., 0]
    r = (R @ np.asarray(COM_B))
    a = np.cross(dw, r) + np.cross(w, np.cross(w, r))
    inertia = np.broadcast_to(inertia(m), m.shape + (3, 3))
    iw = (inertia @ w_b[..., None])[..., 0]
    euler = (R @ ((inertia @ dw_b[..., None])[..., 0] + np.cross(w_b, iw))[..., None])[..., 0]
    M = np.cross(r, m[..., None] * (a - SPATIAL_GRAVITY)) + euler
    axis_x = np.stack([cp, sp, zero], -1)
    f_psi, f_alpha = M[..., 2], dot(M, axis_x)
    # power balance, for the reference itself: f.q' = m a.v + w_b.I w_b' - m g.v
    v = np.cross(w, r)
    power = (m * dot(a, v) + dot(w_b, (inertia @ dw_b[..., None])[..., 0])
             - m * dot(SPATIAL_GRAVITY, v))
    return f_psi, f_alpha, power, (wpsi, wal)


INERTIAS = {"full": lambda m: INERTIA_K,
            "matrix": lambda m: m[..., None, None] * INERTIA_K / 2.0,
            "diagonal": lambda m: np.diag(np.diag(INERTIA_K))}


def test_spatial_reference_power_balance():
    m = np.array([1.5, 2.5])
    for inertia in INERTIAS.values():
        f_psi, f_alpha, power, (wpsi, wal) = spatial_reference(m, np.linspace(0, 1.5, 31),
                                                               inertia)
        close(f_psi * wpsi + f_alpha * wal, power, rtol=1e-12)


@pytest.mark.parametrize("variant", [pytest.param(v, marks=pytest.mark.slow) if v != "full"
                                     else v for v in sorted(INERTIAS)])
def test_spatial_body_against_euler_equations(variant):
    p = mbuq.loads(spatial_text(variant), source=f"spatial_{variant}.toml")
    m = np.array([2.0, 1.5, 2.5])
    _, got = deterministic(p, m[None, :])
    f_psi, f_alpha, _, _ = spatial_reference(m, p.time, INERTIAS[variant])
    close(got["force"]["psi"], f_psi, rtol=1e-9)
    close(got["force"]["alpha"], f_alpha, rtol=1e-9)


# --------------------------------------------------------------------------- loader errors

PENDULUM = """
[parameters]
m = { distribution = "uniform", low = 0.9, high = 1.1 }
L = 0.5
[coordinates]
theta = { driven = true, value = "0.2*t" }
[bodies.crank]
mass = "m"
com = ["L/2*cos(theta)", "L/2*sin(theta)"]
angle = "theta"
inertia = "m*L**2/12"
[dynamics]
gravity = [0.0, -9.81]
[motion]
t = { start = 0.0, stop = 1.0, steps = 5 }
"""

SPATIAL_BODY = """
[bodies.bob]
mass = "m"
com = ["L*cos(theta)", "L*sin(theta)", "0"]
rotation = [["z", "theta"]]
inertia = [0.1, 0.1, 0.1]
"""


def test_the_pendulum_loads():
    p = mbuq.loads(PENDULUM, source="pendulum.toml")
    _, got = deterministic(p, np.array([[1.0]]))
    t = p.time
    # tau = (m L^2/4 + m L^2/12) theta'' + m g L/2 cos(theta), theta'' = 0
    close(got["force"]["theta"][:, 0], 1.0 * GRAVITY * 0.25 * np.cos(0.2 * t), rtol=1e-10)


@pytest.mark.parametrize("edit, pattern", [
    (lambda s: s.replace('gravity = [0.0, -9.81]',
                         'gravity = [0.0, -9.81]\nkinetic = "m*theta_dot**2"\npotential = "0"'),
     r"(?s)(?=.*bodies)(?=.*kinetic)"),
    (lambda s: s.replace('mass = "m"\n', ""), r"(?s)bodies\.crank.*mass"),
    (lambda s: s.replace('com = ["L/2*cos(theta)", "L/2*sin(theta)"]', 'com = ["L/2"]'),
     r"bodies\.crank\.com"),
    (lambda s: s.replace("gravity = [0.0, -9.81]", "gravity = [-9.81]"),
     r"dynamics\.gravity"),
    (lambda s: s.replace("[dynamics]", SPATIAL_BODY + "[dynamics]"), r"bodies\.(crank|bob)"),
    (lambda s: s.replace('angle = "theta"', 'angle = "theta"\ncolour = "red"'),
     r"(?s)bodies\.crank.*colour"),
], ids=["bodies-and-kinetic", "missing-mass", "com-length", "gravity-length",
        "planar-and-spatial", "unknown-key"])
def test_loader_errors(edit, pattern):
    mbuq.loads(PENDULUM, source="pendulum.toml")  # the unedited file is fine
    text = edit(PENDULUM)
    assert text != PENDULUM
    with pytest.raises(mbuq.errors.ProblemFileError, match=pattern):
        mbuq.loads(text, source="pendulum.toml")
