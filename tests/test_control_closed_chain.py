"""Computed torque control of a closed chain: the five-bar parallel robot of
examples/fivebar_ctc.toml (cranks theta1, theta4 actuated; distal links theta2, theta3
dependent; the tool point as outputs), on a short motion.

Reference, written here and independent of mbuq (no coordinate partitioning, no Newton, no
Lagrange's equations): the tool point P in closed form (the intersection of the circles of
radius b1 about the left elbow A and b2 about the right elbow B, on the elbow-up side); its
velocity and acceleration from the distance constraints |P - A| = b1, |P - B| = b2
differentiated once and twice (2x2 systems); the distal links' rates from the cross
products of the bars with their relative velocities and accelerations; the driving torques
by Kane's equations, tau_k = sum_i m_i (a_i - g).dc_i/dv_k + I_i alpha_i domega_i/dv_k, the
partial velocities from the same velocity analysis at unit crank rates. The reduced model
of the forward dynamics follows from them: N_r(v, v') = tau(v, v', 0) and
M_r = sum_i m_i J_i^T J_i + I_i j_i^T j_i (J_i, j_i the partial velocities); the closed
loop is integrated here with scipy's solve_ivp. Moments by tensor Gauss-Legendre
quadrature.

The coordinates are declared interleaved (theta1, theta2, theta3, theta4) and the gains
differ per actuator, so that the ordering of actuated and dependent coordinates is checked.
"""

import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mbuq
from mbuq import propagate
from mbuq.dynamics import simulate
from mbuq.errors import AssemblyError, ConvergenceError, OptionError, ProblemFileError
from mbuq.models import KinematicChain
from mbuq.status import Status

FIVEBAR = """
name = "five-bar under computed torque"

[parameters]
d = 0.25
a1 = 0.2
a2 = 0.2
b1 = { distribution = "uniform", low = 0.298, high = 0.302 }
b2 = { distribution = "uniform", low = 0.298, high = 0.302 }
m_crank = 0.5
m_distal = 0.4
mp = { distribution = "uniform", low = 0.3, high = 0.5 }

[coordinates]
theta1 = {}
theta2 = { guess = "46 deg" }
theta3 = { guess = "134 deg" }
theta4 = {}

[constraints]
close_x = "a1*cos(theta1) + b1*cos(theta2) - d - a2*cos(theta4) - b2*cos(theta3)"
close_y = "a1*sin(theta1) + b1*sin(theta2) - a2*sin(theta4) - b2*sin(theta3)"

[outputs]
tool_x = "a1*cos(theta1) + b1*cos(theta2)"
tool_y = "a1*sin(theta1) + b1*sin(theta2)"

[bodies]
crank1  = { mass = "m_crank", com = ["a1/2*cos(theta1)", "a1/2*sin(theta1)"], angle = "theta1", inertia = "m_crank*a1**2/12" }
crank2  = { mass = "m_crank", com = ["d + a2/2*cos(theta4)", "a2/2*sin(theta4)"], angle = "theta4", inertia = "m_crank*a2**2/12" }
distal1 = { mass = "m_distal", com = ["a1*cos(theta1) + b1/2*cos(theta2)", "a1*sin(theta1) + b1/2*sin(theta2)"], angle = "theta2", inertia = "m_distal*b1**2/12" }
distal2 = { mass = "m_distal", com = ["d + a2*cos(theta4) + b2/2*cos(theta3)", "a2*sin(theta4) + b2/2*sin(theta3)"], angle = "theta3", inertia = "m_distal*b2**2/12" }
payload = { mass = "mp", com = ["a1*cos(theta1) + b1*cos(theta2)", "a1*sin(theta1) + b1*sin(theta2)"], angle = 0, inertia = 0 }

[dynamics]
gravity = [0.0, -9.81]

[trajectory]
theta4 = "1.1416 + 0.3*cos(pi*t)"
theta1 = "2.0 + 0.3*sin(pi*t)"

[control]
law = "computed-torque"
kp = [100.0, 64.0]
kd = [20.0, 16.0]
initial_error = ["1 deg", "-0.5 deg"]
controller_model = "nominal"

[time]
start = 0.0
stop = 0.5
steps = 11
"""  # noqa: E501

#: The same mechanism as a kinematic problem: the cranks driven along the trajectory.
KINEMATIC = FIVEBAR.split("[trajectory]")[0].replace(
    "theta1 = {}", 'theta1 = { driven = true, value = "2.0 + 0.3*sin(pi*t)" }').replace(
    "theta4 = {}", 'theta4 = { driven = true, value = "1.1416 + 0.3*cos(pi*t)" }') + """
[motion]
t = { start = 0.0, stop = 0.5, steps = 11 }
"""

D, A1, A2, M_CRANK, M_DISTAL, G = 0.25, 0.2, 0.2, 0.5, 0.4, 9.81
NOMINAL = (0.3, 0.3, 0.4)                             # b1, b2, mp
BOUNDS = ((0.298, 0.302), (0.298, 0.302), (0.3, 0.5))
KP, KD = np.array([100.0, 64.0]), np.array([20.0, 16.0])
E0 = np.radians([1.0, -0.5])
ACTUATED, DEPENDENT, OUTPUTS = ("theta1", "theta4"), ("theta2", "theta3"), ("tool_x", "tool_y")
#: Integration tolerances of the tests that compare statistics: they move the moments by
#: ~1e-10 relative (against TIGHT), far below what those tests resolve, and save time.
LOOSE = {"rtol": 1e-8, "atol": 1e-10}
#: Tolerances of the sample-level comparisons (agreement ~1e-12 relative there).
TIGHT = {"rtol": 1e-11, "atol": 1e-13}


def edit(text, old, new):
    assert old in text, old
    return text.replace(old, new)


# --------------------------------------------------------------------------- reference


def desired(t):
    """v_d, v_d', v_d'' of the cranks, each ``(n_t, 2)``."""
    t = np.asarray(t, dtype=float)
    w = np.pi
    return (np.stack([2.0 + 0.3 * np.sin(w * t), 1.1416 + 0.3 * np.cos(w * t)], -1),
            np.stack([0.3 * w * np.cos(w * t), -0.3 * w * np.sin(w * t)], -1),
            np.stack([-0.3 * w**2 * np.sin(w * t), -0.3 * w**2 * np.cos(w * t)], -1))


def cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a, b):
    return np.sum(a * b, axis=-1)


def perp(a):
    """a turned by +90 degrees."""
    return np.stack([-a[..., 1], a[..., 0]], -1)


def solve_rows(r1, r2, c1, c2):
    """x with r1.x = c1 and r2.x = c2 (Cramer's rule)."""
    det = cross(r1, r2)
    return np.stack([(c1 * r2[..., 1] - r1[..., 1] * c2) / det,
                     (r1[..., 0] * c2 - c1 * r2[..., 0]) / det], -1)


def point(centre, length, angle, rate, accel):
    """Position, velocity, acceleration of the point at ``length`` along a bar of
    ``angle`` from the fixed point ``centre``."""
    e = np.stack([np.cos(angle), np.sin(angle)], -1)
    rate, accel = rate[..., None], accel[..., None]
    return (centre + length * e, length * rate * perp(e),
            length * (accel * perp(e) - rate**2 * e))


def kinematics(v, vd, vdd, b1, b2):
    """The five-bar's motion from the cranks' ``v, v', v''`` (``(..., 2)``)."""
    b1, b2 = np.asarray(b1, dtype=float), np.asarray(b2, dtype=float)
    origin = np.zeros(v.shape)
    A = point(origin, A1, v[..., 0], vd[..., 0], vdd[..., 0])
    B = point(origin + [D, 0.0], A2, v[..., 1], vd[..., 1], vdd[..., 1])
    ab = B[0] - A[0]
    dist = np.linalg.norm(ab, axis=-1)
    along = (b1**2 - b2**2 + dist**2) / (2 * dist)
    with np.errstate(invalid="ignore"):
        height = np.sqrt(b1**2 - along**2)      # NaN where the loop cannot close
    P = A[0] + (along[..., None] * ab + height[..., None] * perp(ab)) / dist[..., None]
    ra, rb = P - A[0], P - B[0]
    Pd = solve_rows(ra, rb, dot(ra, A[1]), dot(rb, B[1]))
    Pdd = solve_rows(ra, rb, dot(ra, A[2]) - dot(Pd - A[1], Pd - A[1]),
                     dot(rb, B[2]) - dot(Pd - B[1], Pd - B[1]))
    return {"A": A, "B": B, "P": (P, Pd, Pdd),
            "u": np.stack([np.arctan2(ra[..., 1], ra[..., 0]),
                           np.arctan2(rb[..., 1], rb[..., 0])], -1),
            "ud": np.stack([cross(ra, Pd - A[1]) / b1**2, cross(rb, Pd - B[1]) / b2**2], -1),
            "udd": np.stack([cross(ra, Pdd - A[2]) / b1**2,
                             cross(rb, Pdd - B[2]) / b2**2], -1),
            "crank": (vd, vdd)}


def positions(v, b1, b2):
    """:func:`kinematics` at rest (its position entries)."""
    return kinematics(v, np.zeros(v.shape), np.zeros(v.shape), b1, b2)


def bodies(k, b1, b2, mp):
    """``(mass, com (position, velocity, acceleration), inertia, rate, acceleration)``."""
    A, B, P = k["A"], k["B"], k["P"]
    fixed = (np.array([D, 0.0]), 0.0, 0.0)
    (w1, w4), (al1, al4) = (np.moveaxis(x, -1, 0) for x in k["crank"])
    w2, w3 = k["ud"][..., 0], k["ud"][..., 1]
    al2, al3 = k["udd"][..., 0], k["udd"][..., 1]

    def mid(p, q):
        return tuple(0.5 * (x + y) for x, y in zip(p, q))

    return [(M_CRANK, mid((0.0, 0.0, 0.0), A), M_CRANK * A1**2 / 12, w1, al1),
            (M_CRANK, mid(fixed, B), M_CRANK * A2**2 / 12, w4, al4),
            (M_DISTAL, mid(A, P), M_DISTAL * b1**2 / 12, w2, al2),
            (M_DISTAL, mid(B, P), M_DISTAL * b2**2 / 12, w3, al3),
            (mp, P, 0.0, 0.0, 0.0)]


def kane(v, vd, vdd, b1, b2, mp):
    """The cranks' driving torques ``(..., 2)`` by Kane's equations, and the reduced mass
    matrix ``(..., 2, 2)`` from the same partial velocities (sum of m J^T J + I j^T j)."""
    mp = np.asarray(mp, dtype=float)
    gravity = np.array([0.0, -G])
    actual = bodies(kinematics(v, vd, vdd, b1, b2), b1, b2, mp)
    partial = []
    for j in range(2):
        unit = np.zeros(v.shape)
        unit[..., j] = 1.0
        partial.append(bodies(kinematics(v, unit, np.zeros(v.shape), b1, b2), b1, b2, mp))
    tau = np.stack([sum(m * dot(c[2] - gravity, cp[1]) + inertia * alpha * wp
                        for (m, c, inertia, _, alpha), (_, cp, _, wp, _) in zip(actual, p))
                    for p in partial], -1)
    mass = np.stack([np.stack([sum(m * dot(cj[1], ck[1]) + inertia * wj * wk
                                   for (m, cj, inertia, wj, _), (_, ck, _, wk, _) in
                                   zip(pj, pk)) for pk in partial], -1)
                     for pj in partial], -2)
    return tau, mass


def inverse(v, vd, vdd, b1, b2, mp):
    """The cranks' driving torques along ``v, v', v''``, ``(..., 2)``."""
    return kane(v, vd, vdd, b1, b2, mp)[0]


def reduced(v, vd, b1, b2, mp):
    """M_r ``(..., 2, 2)`` and N_r ``(..., 2)``: N_r is the torque at zero crank
    accelerations."""
    bias, mass = kane(v, vd, np.zeros(v.shape), b1, b2, mp)
    return mass, bias


def closed_loop(plant, controller, times):
    """The five-bar under the computed-torque law, integrated here: ``(v, v')``, each
    ``(B, n_t, 2)``, of plants ``(B, 3)`` (b1, b2, mp) and a controller ``(3,)``."""
    plant = np.atleast_2d(plant)
    batch = plant.shape[0]

    def rhs(t, y):
        v, vd = y.reshape(batch, 2, 2).transpose(1, 0, 2)
        qd, qdd_d = (x[0] for x in desired([t])[1:])
        e, ed = desired([t])[0][0] - v, qd - vd
        accel = qdd_d + KD * ed + KP * e                 # q_d'' - w
        m_c, n_c = reduced(v, vd, *controller)
        force = np.einsum("bij,bj->bi", m_c, accel) + n_c
        m_p, n_p = reduced(v, vd, *plant.T)
        vdd = np.linalg.solve(m_p, (force - n_p)[..., None])[..., 0]
        return np.stack([vd, vdd], 1).reshape(-1)

    q0, qd0 = (x[0] for x in desired([times[0]])[:2])
    y0 = np.tile(np.concatenate([q0 - E0, qd0]), batch)
    sol = solve_ivp(rhs, (times[0], times[-1]), y0, t_eval=times, method="DOP853",
                    rtol=1e-11, atol=1e-13)
    assert sol.success
    y = sol.y.reshape(batch, 2, 2, times.size).transpose(1, 0, 3, 2)
    return y[0], y[1]


def gauss_moments(f, nodes=5):
    """Mean and std of ``f(b1, b2, mp)`` (arrays of one axis, samples first) under the
    uniform distributions, by the tensor Gauss-Legendre rule."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    points = [lo + (hi - lo) * (x + 1) / 2 for lo, hi in BOUNDS]
    grid = np.stack([g.ravel() for g in np.meshgrid(*points, indexing="ij")], -1)
    weights = np.prod(np.stack([g.ravel() for g in np.meshgrid(*[w / 2] * 3,
                                                                indexing="ij")], -1), -1)
    values = f(grid)
    mean = np.tensordot(weights, values, axes=(0, 0))
    std = np.sqrt(np.tensordot(weights, (values - mean) ** 2, axes=(0, 0)))
    return mean, std


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def nominal():
    return mbuq.loads(FIVEBAR, source="fivebar.toml")


@pytest.fixture(scope="module")
def plant():
    text = edit(FIVEBAR, 'initial_error = ["1 deg", "-0.5 deg"]', "initial_error = [0.0, 0.0]")
    return mbuq.loads(edit(text, 'controller_model = "nominal"', 'controller_model = "plant"'),
                      source="fivebar_plant.toml")


def close(got, want, rtol):
    """Agreement relative to the largest magnitude of the reference."""
    want = np.asarray(want)
    np.testing.assert_allclose(got, want, rtol=0, atol=rtol * np.abs(want).max())


def samples():
    """Parameter sets (b1, b2, mp): two corners of the support and an interior point."""
    return np.array([[0.298, 0.302, 0.3], [0.302, 0.298, 0.5], [0.3013, 0.2991, 0.37]])


# --------------------------------------------------------------------------- plant setting


def test_problem_partitions_the_coordinates(nominal):
    assert nominal.kind == "control"
    assert nominal.driven_names == ACTUATED
    assert nominal.dependent_names == DEPENDENT
    assert nominal.output_names == OUTPUTS
    assert nominal.random_variable_names == ("b1", "b2", "mp")


def test_plant_motion_tracks_and_forces_equal_inverse_dynamics(plant):
    """Zero initial error, controller = plant: the cranks follow v_d exactly for every
    plant, and the forces are the plant's inverse dynamics along v_d."""
    x = samples()
    loop = simulate(plant, plant.parameter_values(x), solver=TIGHT)
    v, vd, vdd = desired(loop.time)
    shape = loop.q.shape
    assert shape == (3, 11, 2) and loop.force.shape == (3, 11, 2)
    np.testing.assert_allclose(loop.q, np.broadcast_to(v, shape), rtol=0, atol=1e-10)
    np.testing.assert_allclose(loop.qd, np.broadcast_to(vd, shape), rtol=0, atol=1e-9)
    np.testing.assert_allclose(loop.error, 0.0, atol=1e-10)
    nominal_chain = kinematics(v, vd, vdd, *NOMINAL[:2])
    for k in range(len(x)):
        chain = kinematics(v, vd, vdd, *x[k, :2])
        close(loop.force[k], inverse(v, vd, vdd, *x[k]), 1e-9)
        np.testing.assert_allclose(loop.dependent["u"][k], chain["u"], rtol=0, atol=1e-10)
        np.testing.assert_allclose(loop.dependent["ud"][k], chain["ud"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(loop.dependent["z"][k], chain["P"][0], rtol=0, atol=1e-11)
        np.testing.assert_allclose(loop.dependent["zd"][k], chain["P"][1], rtol=0, atol=1e-10)
        # Dependent coordinates and outputs: errors against the nominal chain on v_d.
        np.testing.assert_allclose(loop.dependent["error_u"][k],
                                   nominal_chain["u"] - chain["u"], rtol=0, atol=1e-10)
        np.testing.assert_allclose(loop.dependent["error_z"][k],
                                   nominal_chain["P"][0] - chain["P"][0], rtol=0, atol=1e-11)
    # The plants' tool points differ by millimetres although the cranks move alike.
    assert np.abs(loop.dependent["error_z"]).max() > 1e-3
    levels = loop.levels()
    assert levels["position"].shape == (3, 11, 6)
    assert np.all(np.isnan(levels["force"][..., 2:]))


def test_plant_galerkin_against_quadrature(plant):
    """Forces, and the random dependent coordinates and tool point, against the
    Gauss-Legendre moments of the reference (5 nodes per variable; 4 or 6 change them by
    1e-15). Order 2 is within 2e-9 in std (order 1: 2e-5, order 3: 2e-10)."""
    result = propagate(plant, "galerkin", order=2, solver=LOOSE)
    assert result.extra["controller_model"] == "plant"
    assert set(result.results) == {"position", "velocity", "error", "force"}
    assert list(result.results["position"]) == list(ACTUATED + DEPENDENT + OUTPUTS)
    assert list(result.results["force"]) == list(ACTUATED)
    t = plant.control.time
    v, vd, vdd = desired(t)

    def forces(grid):
        return inverse(v, vd, vdd, *(grid[:, None, j] for j in range(3)))

    def tool(grid):
        return kinematics(v, vd, vdd, grid[:, None, 0], grid[:, None, 1])["P"][0]

    def angles(grid):
        return kinematics(v, vd, vdd, grid[:, None, 0], grid[:, None, 1])["u"]

    for f, names, level in ((forces, ACTUATED, "force"), (tool, OUTPUTS, "position"),
                            (angles, DEPENDENT, "position")):
        mean, std = gauss_moments(f)
        for j, name in enumerate(names):
            q = result.results[level][name]
            close(q.mean, mean[:, j], 1e-8)
            close(q.std, std[:, j], 1e-7)
    # The actuated motion is deterministic.
    for j, name in enumerate(ACTUATED):
        q = result.results["position"][name]
        np.testing.assert_allclose(q.mean, v[:, j], rtol=0, atol=1e-8)
        assert q.std.max() < 1e-8


def test_kinematic_file_gives_the_same_forces(plant):
    """The same mechanism read as a kinematic problem with bodies: the inverse dynamics
    along the driven motion (a second path through mbuq) equals the reference."""
    kinematic = mbuq.loads(KINEMATIC, source="fivebar_kinematic.toml")
    assert kinematic.kind != "control"
    model = KinematicChain(kinematic)
    model.prepare()
    x = samples()
    solution = model.solve(x.T)
    assert np.all(solution.status == Status.OK)
    names = list(model.quantities)
    t = kinematic.time
    v, vd, vdd = desired(t)
    for k in range(len(x)):
        want = inverse(v, vd, vdd, *x[k])
        for j, name in enumerate(ACTUATED):
            close(solution.values["force"][names.index(name), :, k], want[:, j], 1e-9)
    # ... and equals the control problem's plant forces, sample by sample.
    loop = simulate(plant, plant.parameter_values(x), solver=TIGHT)
    for j, name in enumerate(ACTUATED):
        close(solution.values["force"][names.index(name)].T, loop.force[..., j], 1e-9)


# --------------------------------------------------------------------------- nominal setting


def test_nominal_sample_against_independent_closed_loop(nominal):
    """Plants of given parameters under the nominal controller, integrated here."""
    x = samples()[:2]
    loop = simulate(nominal, nominal.parameter_values(x), nominal.nominal_parameters,
                    solver=TIGHT)
    v, vd = closed_loop(x, NOMINAL, loop.time)
    np.testing.assert_allclose(loop.q, v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(loop.qd, vd, rtol=0, atol=1e-8)
    v_d, vd_d, vdd_d = desired(loop.time)
    np.testing.assert_allclose(loop.error, v_d - v, rtol=0, atol=1e-9)
    # The controller's torques: its nominal model at the measured state.
    accel = vdd_d + KD * (vd_d - vd) + KP * (v_d - v)
    m_c, n_c = reduced(v, vd, *NOMINAL)
    close(loop.force, np.einsum("btij,btj->bti", m_c, accel) + n_c, 1e-8)
    # The plants' dependent coordinates and tool points, and their errors.
    nominal_chain = kinematics(v_d, vd_d, vdd_d, *NOMINAL[:2])
    for k in range(len(x)):
        chain = kinematics(v[k], vd[k], np.zeros(v[k].shape), *x[k, :2])
        np.testing.assert_allclose(loop.dependent["u"][k], chain["u"], rtol=0, atol=1e-8)
        np.testing.assert_allclose(loop.dependent["z"][k], chain["P"][0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(loop.dependent["zd"][k], chain["P"][1], rtol=0, atol=1e-8)
        np.testing.assert_allclose(loop.dependent["error_z"][k],
                                   nominal_chain["P"][0] - chain["P"][0], rtol=0, atol=1e-9)
    # The mismatch matters: the plants' cranks part by more than the solver's error.
    assert np.abs(loop.q[0] - loop.q[1]).max() > 1e-4


@pytest.fixture(scope="module")
def nominal_galerkin(nominal):
    return propagate(nominal, "galerkin", order=2, solver=LOOSE)


def nominal_moments(problem, nodes):
    """Mean and std over the Gauss-Legendre grid of the closed loops integrated here:
    ``(n_t, 6)``: the cranks, the tool point, the torques."""
    t = problem.control.time
    v_d, vd_d, vdd_d = desired(t)

    def motion(grid):
        v, vd = closed_loop(grid, NOMINAL, t)
        tool = positions(v, grid[:, None, 0], grid[:, None, 1])["P"][0]
        m_c, n_c = reduced(v, vd, *NOMINAL)
        accel = vdd_d + KD * (vd_d - vd) + KP * (v_d - v)
        return np.concatenate([v, tool, np.einsum("btij,btj->bti", m_c, accel) + n_c], -1)

    return gauss_moments(motion, nodes)


NOMINAL_QUANTITIES = tuple(("position", n) for n in ACTUATED + OUTPUTS) + \
    tuple(("force", n) for n in ACTUATED)


@pytest.mark.slow  # seconds: the independent closed loop at 4³ points
def test_nominal_galerkin_against_independent_quadrature(nominal, nominal_galerkin):
    """galerkin's moments against the 4-node-per-variable Gauss-Legendre moments of the
    closed loops integrated here (converged: 5 nodes change the std by 5e-10 relative).
    Order 2 is within ~1e-6 in std (order 3: 1e-9, below); the solver (1e-8) costs ~1e-10."""
    mean, std = nominal_moments(nominal, 4)
    for j, (level, name) in enumerate(NOMINAL_QUANTITIES):
        q = nominal_galerkin.results[level][name]
        close(q.mean, mean[:, j], 1e-8)
        close(q.std, std[:, j], 1e-5)


@pytest.mark.slow  # seconds: order 3 at tight tolerances
def test_nominal_galerkin_order_3_against_independent_quadrature(nominal):
    result = propagate(nominal, "galerkin", order=3, solver=TIGHT)
    mean, std = nominal_moments(nominal, 4)
    for j, (level, name) in enumerate(NOMINAL_QUANTITIES):
        q = result.results[level][name]
        close(q.mean, mean[:, j], 1e-10)
        close(q.std, std[:, j], 1e-8)


def test_nominal_galerkin_agrees_with_monte_carlo(nominal, nominal_galerkin):
    galerkin = nominal_galerkin
    mc = propagate(nominal, "monte-carlo", samples=400, seed=7, solver=LOOSE)
    assert galerkin.extra["controller_model"] == "nominal" and mc.failed == 0
    z = 4.0  # 3 times x 4 quantities x 2 moments at a fixed seed (largest here: 1.3)
    times = [3, 6, 10]  # not t = 0, where the force is deterministic
    for level, name in (("error", "tool_x"), ("error", "tool_y"), ("force", "theta1"),
                        ("force", "theta4")):
        g, m = galerkin.results[level][name], mc.results[level][name]
        assert np.all(np.abs(g.mean - m.mean)[times] <= z * m.stderr_mean[times]), (level, name)
        assert np.all(np.abs(g.std - m.std)[times] <= z * m.stderr_std[times]), (level, name)
    # The motion is random: the nominal controller does not cancel the plant's dynamics.
    assert galerkin.results["position"]["theta1"].std[-1] > 1e-3
    assert galerkin.results["error"]["tool_x"].std[-1] > 1e-3


# --------------------------------------------------------------------------- loader errors


@pytest.mark.parametrize("old, new, match", [
    ('theta1 = "2.0 + 0.3*sin(pi*t)"', 'theta1 = "2.0 + 0.3*sin(pi*t)"\ntheta2 = "0.8"',
     r"trajectory\.theta2: unknown or dependent coordinate; expected one of the actuated "
     r"\['theta1', 'theta4'\]"),
    ("[outputs]", 'extra = "theta2 - theta3 + 1.5"\n\n[outputs]',
     r"\[constraints\]: 3 constraints for 2 dependent coordinates"),
    ('tool_y = "a1*sin(theta1) + b1*sin(theta2)"',
     'tool_y = "a1*sin(theta1) + b1*sin(theta2)"\nspeed = "a1*theta1_dot"',
     r"outputs\.speed: outputs of a control problem are functions of the coordinates only"),
    ("kp = [100.0, 64.0]", "kp = [100.0, 64.0, 64.0, 64.0]",
     r"control\.kp = .*expected a list of 2 numbers .*got 4"),
    ("kd = [20.0, 16.0]", "kd = [20.0]", r"control\.kd = .*expected a list of 2 numbers .*got 1"),
    ('initial_error = ["1 deg", "-0.5 deg"]', "initial_error = [0.0, 0.0, 0.0, 0.0]",
     r"control\.initial_error = .*expected a list of 2 numbers .*got 4"),
    ('theta4 = "1.1416 + 0.3*cos(pi*t)"\n', "",
     r"\[trajectory\]: no desired trajectory for coordinate\(s\) \['theta4'\]"),
], ids=["dependent-trajectory", "extra-constraint", "velocity-output", "kp-length",
        "kd-length", "initial-error-length", "missing-trajectory"])
def test_loader_errors(old, new, match):
    with pytest.raises(ProblemFileError, match=r"^c\.toml: " + match):
        mbuq.loads(edit(FIVEBAR, old, new), source="c.toml")


def test_closed_form_motion_is_refused(nominal, plant):
    with pytest.raises(OptionError, match="closed-form' is for open chains"):
        propagate(plant, "galerkin", motion="closed-form")
    with pytest.raises(OptionError, match="closed-form' is for open chains"):
        propagate(plant, "monte-carlo", samples=4, motion="closed-form")
    with pytest.raises(OptionError, match="closed-form' holds only for controller_model='plant'"):
        propagate(nominal, "galerkin", motion="closed-form")


# --------------------------------------------------------------------------- failures

#: A left distal link so short for some samples that the loop cannot close along the
#: desired motion: |AB| grows from 0.359 m at t = 0 to 0.468 m at t = 0.5 s, so with
#: b2 = 0.3 m the chain assembles at t = 0 for every b1 > 0.06 m and along the whole motion
#: only for b1 >= |AB|(0.5) - b2 = 0.1676 m (a third of U[0.1, 0.3]).
SHORT = edit(edit(edit(FIVEBAR, 'b1 = { distribution = "uniform", low = 0.298, high = 0.302 }',
                       'b1 = { distribution = "uniform", low = 0.1, high = 0.3 }'),
                  'b2 = { distribution = "uniform", low = 0.298, high = 0.302 }', "b2 = 0.3"),
             'theta2 = { guess = "46 deg" }', 'theta2 = { guess = "40 deg" }')


def assembles(b1, t):
    """Whether the chain with b2 = 0.3 m closes on the desired motion at the times ``t``."""
    v = desired(np.asarray(t, dtype=float))[0]
    u = positions(v, np.asarray(b1, dtype=float)[..., None], 0.3)["u"]
    return np.all(np.isfinite(u), axis=-1)


def shortest_b1():
    """The shortest b1 with which the chain assembles at every output time."""
    v = desired(np.linspace(0.0, 0.5, 11))[0]
    k = positions(v, 0.3, 0.3)
    return np.linalg.norm(k["B"][0] - k["A"][0], axis=-1).max() - 0.3


@pytest.fixture(scope="module")
def short():
    return mbuq.loads(SHORT, source="short.toml")


@pytest.fixture(scope="module")
def short_failure(short):
    """The error of a Monte Carlo run of ``short`` without drop_failed."""
    with pytest.raises(AssemblyError) as caught:
        propagate(short, "monte-carlo", samples=40, seed=3, solver=LOOSE)
    return str(caught.value)


def named_samples(message):
    """``[(b1, t)]`` of the failing samples an error message lists."""
    return [(float(b), float(t)) for b, t in
            re.findall(r"\bb1=([0-9.]+),.* at t=([0-9.e+-]+) s:", message)]


def test_reference_assembly_limit():
    limit = shortest_b1()
    assert abs(limit - 0.16763) < 1e-5
    assert np.array_equal(assembles([limit - 1e-6, limit + 1e-6], [0.0, 0.5]),
                          [[True, False], [True, True]])


@pytest.mark.slow  # seconds: Monte Carlo of chains that stop assembling
def test_unassembled_samples_fail_monte_carlo(short, short_failure):
    limit = shortest_b1()
    assert re.match(r"Monte Carlo: \d+ of the first 40 samples failed", short_failure)
    named = named_samples(short_failure)
    assert named and all(b1 < limit for b1, _ in named), named
    result = propagate(short, "monte-carlo", samples=40, seed=3, drop_failed=True,
                       solver=LOOSE)
    # Binomial(40, 0.338): mean 13.5, sd 3.0 (19 at this seed).
    assert 3 <= result.failed <= 25 and result.dropped == result.failed
    for level in ("position", "force"):
        for q in result.results[level].values():
            assert np.all(np.isfinite(q.mean)) and np.all(np.isfinite(q.std))


@pytest.mark.slow  # seconds: the chain's failure is found by integrating
def test_failing_samples_are_reported_where_they_fail(short_failure):
    for b1, t in named_samples(short_failure):
        assert not assembles(b1, [t])[0], (b1, t)


@pytest.mark.slow  # near the workspace's edge the integrator takes small steps
def test_unassembled_samples_stop_galerkin(short):
    """A PCE needs the model on the whole support: galerkin refuses, naming the range."""
    with pytest.raises(ConvergenceError, match=r"b1 in \[0\.1, 0\.1676\) \(33\.8 % of its "
                                               r"support"):
        propagate(short, "galerkin", order=1, solver=LOOSE)


@pytest.mark.slow  # seconds: the chain's failure is found by integrating
def test_simulate_refuses_a_chain_that_cannot_assemble(short):
    s = short.parameter_values(np.array([[0.1, 0.4]]))
    with pytest.raises(ConvergenceError, match=r"the closed chain of 1 of 1 sample\(s\) cannot "
                                               r"be assembled along its motion \(the first at t="):
        simulate(short, s, short.nominal_parameters, solver=LOOSE)


@pytest.mark.slow  # near the workspace's edge the integrator takes small steps
def test_samples_failing_during_integration_are_dropped():
    """b1 >= 0.168 m assembles along the desired motion, but the nominal controller's
    plants with b1 below ~0.185 m stray to where their loop cannot close (t ~ 0.41 s)."""
    problem = mbuq.loads(edit(SHORT, "low = 0.1, high = 0.3", "low = 0.168, high = 0.3"),
                         source="short.toml")
    result = propagate(problem, "monte-carlo", samples=20, seed=3, drop_failed=True,
                       solver=LOOSE)
    assert result.failed > 0 and result.dropped == result.failed
    # They reach the edge of the workspace, where the distal links align: a singular
    # configuration before the loop stops closing.
    assert set(result.extra["failures"]) <= {"SINGULAR", "NO_ASSEMBLY"}
    with pytest.raises(ConvergenceError, match="quadrature nodes of the Galerkin system"):
        propagate(problem, "galerkin", order=1, solver=LOOSE)
