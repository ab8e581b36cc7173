"""Robot problem files: the [robot] sections, their errors, and propagated moments against
tensor Gauss quadrature over Pinocchio on the modified URDF (an independent reference)."""

import itertools
import shutil

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import main
from mbuq.errors import NonPhysicalParameterError, ProblemFileError
from robot_reference import gauss_rule, modified_urdf, nominal_value

ROBOTS = EXAMPLES / "robots"
UR5 = ROBOTS / "ur5.urdf"
PANDA = ROBOTS / "panda.urdf"
UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
              "wrist_2_joint", "wrist_3_joint")
#: Joint motions of the UR5 kinematic tests (t in s); dq3 is an encoder offset.
UR5_MOTION = ("0.3*sin(t)", "-1.1 + 0.2*t", "1.3 - 0.3*t + dq3", "-1.7 + 0.1*t", "-pi/2",
              "0.4*t")


def ur5_kinematic(tmp_path, uncertain: str = "", extra: str = "", frames='["tool0"]',
                  motion: str = "[motion]\nt = { start = 0.0, stop = 1.0, steps = 5 }\n",
                  coordinates=None, parameters: str = ""):
    shutil.copy(UR5, tmp_path / "ur5.urdf")
    lines = [f'{j} = {{ driven = true, value = "{v}" }}'
             for j, v in zip(UR5_JOINTS, UR5_MOTION)]
    text = (f'[robot]\nurdf = "ur5.urdf"\nframes = {frames}\n{extra}\n'
            '[parameters]\ndq3 = { distribution = "normal", mean = 0.0, std = 0.001 }\n'
            f"{parameters}\n[robot.uncertain]\n{uncertain}\n"
            f"[coordinates]\n{coordinates if coordinates is not None else chr(10).join(lines)}"
            f"\n{motion}")
    path = tmp_path / "ur5.toml"
    path.write_text(text)
    return path


def test_the_ur5_example_loads_as_a_robot_problem():
    problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    assert problem.kind == "robot"
    assert problem.random_variable_names == ("dq2", "dq3", "elbow_joint.origin.z",
                                             "wrist_1_joint.origin.z")
    elbow = problem.distributions[2]
    assert elbow.mean == pytest.approx(0.425) and elbow.std == pytest.approx(0.00025)
    wrist = problem.distributions[3]
    assert (wrist.low, wrist.high) == pytest.approx((0.39175, 0.39275))
    model = mbuq.engine.model_for(problem)
    assert model.quantities == ("shoulder_lift_joint", "elbow_joint", "tool0_x", "tool0_y",
                                "tool0_z")


@pytest.mark.parametrize("uncertain, expected", [
    ('"elbow_jont.origin.z" = 0.4', "'elbow_jont' is neither a link nor a joint"),
    ('"elbow_joint.origin.w" = 0.4', "joint 'elbow_joint' has the uncertain quantities"),
    ('"forearm_link.colour" = 1', "link 'forearm_link' has the uncertain quantities"),
    ('"elbow_joint.origin.z" = "nominal + t"', "may not depend on the time t"),
    ('"elbow_joint.origin.z" = "nominal*q"', "unknown symbol 'q'"),
    ('"forearm_link.mass" = 2.0', "belong to a robot control problem"),
])
def test_unknown_uncertain_keys_are_named(tmp_path, uncertain, expected):
    path = ur5_kinematic(tmp_path, uncertain)
    with pytest.raises(ProblemFileError, match="robot.uncertain") as info:
        mbuq.load(path)
    assert expected in str(info.value)
    assert main(["check", str(path)]) == 2


def test_an_unknown_key_lists_the_links_and_joints(tmp_path):
    with pytest.raises(ProblemFileError) as info:
        mbuq.load(ur5_kinematic(tmp_path, '"elbow.origin.z" = 0.4'))
    assert "forearm_link" in str(info.value) and "elbow_joint" in str(info.value)


@pytest.mark.parametrize("coordinates, expected", [
    ('shoulder_pan_joint = { driven = true, value = "0" }', "no motion for joint(s)"),
    ('\n'.join([f'{j} = {{ driven = true, value = "0" }}' for j in UR5_JOINTS[:-1]])
     + '\nwrist_3_joint = { guess = 0.0 }', "every joint of a kinematic robot problem is driven"),
    ('\n'.join([f'{j} = {{ driven = true, value = "0" }}' for j in UR5_JOINTS])
     + '\nextra_joint = { driven = true, value = "0" }', "not a movable joint"),
])
def test_coordinates_must_be_every_movable_joint_driven(tmp_path, coordinates, expected):
    with pytest.raises(ProblemFileError, match="coordinates") as info:
        mbuq.load(ur5_kinematic(tmp_path, coordinates=coordinates))
    assert expected in str(info.value)


@pytest.mark.parametrize("extra, expected", [
    ('orientation = "yes"', "expected true or false"),
    ('colour = 1', "unknown key"),
])
def test_robot_section_values_are_checked(tmp_path, extra, expected):
    with pytest.raises(ProblemFileError, match="robot") as info:
        mbuq.load(ur5_kinematic(tmp_path, extra=extra))
    assert expected in str(info.value)


@pytest.mark.parametrize("extra, expected", [
    ('gravity = [0, 0]', "robot.gravity = [0, 0]: expected 3 numbers"),
    ('frames = ["tool0"]', "robot.frames"),
    ('[robot.payload]\nlink = "tool9"\nmass = 1.0', "robot.payload.link = 'tool9'"),
    ('[robot.payload]\nlink = "tool0"', "the payload's 'mass' is required"),
])
def test_control_robot_sections_are_checked(tmp_path, extra, expected):
    text = (EXAMPLES / "ur5_nominal_ctc.toml").read_text()
    head, payload = text.split("[robot.payload]")
    tail = payload[payload.index("[coordinates]"):]
    shutil.copy(UR5, tmp_path / "ur5.urdf")
    robot = head.replace('urdf = "robots/ur5.urdf"', f'urdf = "ur5.urdf"\n{extra}'
                         if not extra.startswith("[") else 'urdf = "ur5.urdf"')
    path = tmp_path / "c.toml"
    path.write_text(robot + (extra + "\n" if extra.startswith("[") else "") + tail)
    with pytest.raises(ProblemFileError) as info:
        mbuq.load(path)
    assert expected in str(info.value)


def test_frames_must_be_links(tmp_path):
    with pytest.raises(ProblemFileError, match="robot.frames") as info:
        mbuq.load(ur5_kinematic(tmp_path, frames='["tool9"]'))
    assert "'tool9' is not a link" in str(info.value) and "tool0" in str(info.value)


def test_nominal_is_reserved_in_robot_problems(tmp_path):
    with pytest.raises(ProblemFileError, match="'nominal' is reserved"):
        mbuq.load(ur5_kinematic(tmp_path, parameters="nominal = 1.0"))


@pytest.mark.parametrize("urdf, expected", [
    ("<robot name='r'><link name='a'/></robot", "not well-formed XML"),
    ("<!DOCTYPE robot [<!ENTITY x 'y'>]><robot name='r'/>", "document type declarations"),
    ("<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='floating'>"
     "<parent link='a'/><child link='b'/></joint></robot>", "floating bases"),
    ("<robot name='r'><link name='a'/><link name='b'/><link name='c'/>"
     "<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint>"
     "<joint name='k' type='revolute'><parent link='b'/><child link='c'/>"
     "<mimic joint='j'/></joint></robot>", "mimic joints are not supported"),
    ("<robot name='r'><link name='a'/><link name='b'/><link name='c'/>"
     "<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint>"
     "<joint name='k' type='revolute'><parent link='a'/><child link='c'/></joint></robot>",
     "not a serial chain"),
    ("<robot name='r'><link name='a'/><link name='b'/>"
     "<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
     "<axis xyz='0 0 0'/></joint></robot>", "the axis is zero"),
    ("<robot name='r'><link name='a'/><link name='b'/>"
     "<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
     "<origin xyz='0 nan 0'/></joint></robot>", "expected finite numbers"),
    ("<robot name='r'><link name='a'/><link name='b'/>"
     "<joint name='j' type='revolute'><parent link='a'/><child link='z'/></joint></robot>",
     "child link 'z' is not a <link>"),
])
def test_hostile_urdf_files_are_refused_by_name(tmp_path, urdf, expected):
    (tmp_path / "r.urdf").write_text(urdf)
    path = tmp_path / "p.toml"
    path.write_text('[robot]\nurdf = "r.urdf"\nframes = ["b"]\n[coordinates]\n'
                    'j = { driven = true, value = "0" }\n')
    with pytest.raises(ProblemFileError) as info:
        mbuq.load(path)
    assert "r.urdf" in str(info.value) and expected in str(info.value)
    assert main(["check", str(path)]) == 2


def test_a_missing_urdf_is_named(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[robot]\nurdf = "none.urdf"\nframes = ["b"]\n[coordinates]\n')
    with pytest.raises(ProblemFileError, match="none.urdf: cannot read the URDF file"):
        mbuq.load(path)


def test_robot_control_problems_refuse_energies(tmp_path):
    path = ur5_control(tmp_path, extra='\n[dynamics]\nkinetic = "0"\n')
    with pytest.raises(ProblemFileError, match="dynamics.kinetic: a robot's kinetic and "
                                               "potential energies come from its URDF"):
        mbuq.load(path)


def ur5_control(tmp_path, uncertain: str = "", extra: str = ""):
    shutil.copy(UR5, tmp_path / "ur5.urdf")
    text = (EXAMPLES / "ur5_nominal_ctc.toml").read_text().replace(
        "robots/ur5.urdf", "ur5.urdf").replace("[robot.uncertain]\n",
                                                 f"[robot.uncertain]\n{uncertain}\n")
    path = tmp_path / "c.toml"
    path.write_text(text + extra)
    return path


def test_a_massless_link_cannot_scale_its_inertia(tmp_path):
    with pytest.raises(ProblemFileError, match="has no mass in the URDF"):
        mbuq.load(ur5_control(tmp_path, '"tool0.mass" = 1.0'))


@pytest.mark.parametrize("extra", ['gravity = [0.0, 0.0, -9.81]',
                                   '[robot.payload]\nlink = "tool0"\nmass = 1.0'])
def test_kinematic_problems_refuse_what_acts_on_the_dynamics(tmp_path, extra):
    with pytest.raises(ProblemFileError, match="belongs to a robot control problem"):
        mbuq.load(ur5_kinematic(tmp_path, extra=extra))


# -- moments against tensor quadrature over Pinocchio ------------------------------------
@pytest.fixture
def pinocchio():
    """Pinocchio (the test extra installs it); the tests that need it skip without."""
    return pytest.importorskip("pinocchio")


def pinocchio_tool_points(pinocchio, text: str, q: np.ndarray, frame: str) -> np.ndarray:
    model = pinocchio.buildModelFromXML(text)
    data = model.createData()
    fid = model.getFrameId(frame)
    out = []
    for row in q:
        pinocchio.framesForwardKinematics(model, data, row)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


def test_ur5_tool_point_moments_match_quadrature_over_pinocchio(tmp_path, pinocchio):
    uncertain = ('"elbow_joint.origin.z" = { distribution = "normal", mean = "nominal", '
                 'std = 0.001 }\n'
                 '"wrist_1_joint.origin.y" = { distribution = "uniform", low = "nominal - 0.002",'
                 ' high = "nominal + 0.002" }\n')
    problem = mbuq.load(ur5_kinematic(tmp_path, uncertain))
    times = problem.time
    rules = [gauss_rule(d, 7) for d in problem.distributions]
    keys = ("elbow_joint.origin.z", "wrist_1_joint.origin.y")
    samples, weights = [], []
    for index in itertools.product(range(7), repeat=3):
        x = [rules[j][0][i] for j, i in enumerate(index)]
        w = np.prod([rules[j][1][i] for j, i in enumerate(index)])
        t = times[:, None]
        q = np.hstack([0.3 * np.sin(t), -1.1 + 0.2 * t, 1.3 - 0.3 * t + x[0], -1.7 + 0.1 * t,
                       np.full_like(t, -np.pi / 2), 0.4 * t])
        text = modified_urdf(UR5, dict(zip(keys, x[1:])))
        samples.append(pinocchio_tool_points(pinocchio, text, q, "tool0"))
        weights.append(w)
    samples, weights = np.array(samples), np.array(weights)
    mean = np.tensordot(weights, samples, axes=1)                       # (T, 3)
    std = np.sqrt(np.tensordot(weights, (samples - mean) ** 2, axes=1))
    for method in ("galerkin", "nisp"):
        result = mbuq.propagate(problem, method, order=4)
        for k, axis in enumerate("xyz"):
            got = result["position"][f"tool0_{axis}"]
            np.testing.assert_allclose(got.mean, mean[:, k], rtol=0, atol=1e-11)
            np.testing.assert_allclose(got.std, std[:, k], rtol=1e-7, atol=1e-13)
    mc = mbuq.propagate(problem, "monte-carlo", samples=4000, seed=3)
    x = mc["position"]["tool0_z"]
    assert np.all(np.abs(np.asarray(x.mean) - mean[:, 2]) < 5 * np.asarray(x.stderr_mean))


def test_panda_plant_torques_match_quadrature_over_pinocchio(tmp_path, pinocchio):
    shutil.copy(PANDA, tmp_path / "panda.urdf")
    text = (EXAMPLES / "panda_payload_ctc.toml").read_text().replace(
        "robots/panda.urdf", "panda.urdf")
    # Two random inertials (the payload and link 4's mass), zero initial error: the plant
    # setting's motion is then the desired one and the forces are inverse dynamics on it.
    start = text.index('"panda_link1.mass"')
    stop = text.index("[robot.payload]")
    text = (text[:start] + '"panda_link4.mass" = { distribution = "uniform", low = '
            '"0.9*nominal", high = "1.1*nominal" }\n\n' + text[stop:])
    text = text.replace('cz = { distribution = "uniform", low = 0.08, high = 0.12 }',
                        "cz = 0.1")
    text = text.replace("initial_error = [0.01, -0.01, 0.01, 0.02, 0.0, -0.01, 0.0]",
                        "initial_error = 0.0")
    text = text.replace("steps = 201", "steps = 9")
    path = tmp_path / "p.toml"
    path.write_text(text)
    problem = mbuq.load(path)
    assert problem.random_variable_names == ("mp", "panda_link4.mass")
    desired = problem.dynamics_model.desired(problem.control.time)            # (T, 3, n)
    nominal = nominal_value(PANDA, "panda_link4.mass")
    inertia = {k: nominal_value(PANDA, f"panda_link4.inertia.{k}")
               for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    rules = [gauss_rule(d, 3) for d in problem.distributions]
    samples, weights = [], []
    for i, j in itertools.product(range(3), repeat=2):
        mp, m4 = rules[0][0][i], rules[1][0][j]
        values = {"panda_link4.mass": m4}
        values.update({f"panda_link4.inertia.{k}": v * m4 / nominal for k, v in inertia.items()})
        model = pinocchio.buildModelFromXML(
            modified_urdf(PANDA, values, payload=("panda_hand", mp, (0.0, 0.0, 0.1))))
        data = model.createData()
        samples.append([pinocchio.rnea(model, data, *desired[k]) for k in range(len(desired))])
        weights.append(rules[0][1][i] * rules[1][1][j])
    samples, weights = np.array(samples), np.array(weights)
    mean = np.tensordot(weights, samples, axes=1)
    std = np.sqrt(np.tensordot(weights, (samples - mean) ** 2, axes=1))
    result = mbuq.propagate(problem, "galerkin", order=2)
    for k, joint in enumerate(problem.coordinate_names):
        force = result["force"][joint]
        np.testing.assert_allclose(force.mean, mean[:, k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(force.std, std[:, k], rtol=1e-8, atol=1e-10)


def test_unphysical_link_masses_stop_the_run_naming_the_link(tmp_path):
    shutil.copy(PANDA, tmp_path / "panda.urdf")
    text = (EXAMPLES / "panda_payload_ctc.toml").read_text().replace(
        "robots/panda.urdf", "panda.urdf").replace("steps = 201", "steps = 11")
    text += 'motion = "closed-form"\n'  # the plant's exact motion: no integration needed
    text = text.replace('"panda_link3.mass" = { distribution = "uniform", low = "0.95*nominal", '
                        'high = "1.05*nominal" }',
                        '"panda_link3.mass" = { distribution = "normal", mean = "nominal", '
                        'std = "nominal" }')
    path = tmp_path / "p.toml"
    path.write_text(text)
    problem = mbuq.load(path)
    with pytest.raises(NonPhysicalParameterError) as info:
        mbuq.propagate(problem, "monte-carlo", samples=200, seed=1)
    assert "link panda_link3: mass -" in str(info.value)
    assert main(["run", str(path), "--method", "monte-carlo", "--samples", "200",
                 "--seed", "1"]) == 3


def ur5_example_motion(times, dq2, dq3) -> np.ndarray:
    """The joint motion of examples/ur5_tolerances.toml, ``(len(times), 6)``."""
    s = np.sin(np.pi * times / 2)
    return np.stack([-0.6 + 1.2 * (1 - np.cos(np.pi * times / 2)) / 2, -1.2 + 0.3 * s + dq2,
                     1.4 - 0.4 * s + dq3, -1.77 + 0.1 * s, np.full_like(times, -np.pi / 2),
                     0.5 * times], axis=1)


def pinocchio_ur5_tool(pinocchio, times, x) -> tuple:
    """Pinocchio's tool0 position ``(T, 3)`` and roll, pitch, yaw ``(T, 3)`` for the UR5
    example at random-variable values ``x = (dq2, dq3, elbow z, wrist_1 z)``."""
    model = pinocchio.buildModelFromUrdf(str(UR5))
    data = model.createData()
    model.jointPlacements[model.getJointId("elbow_joint")].translation[2] = x[2]
    model.jointPlacements[model.getJointId("wrist_1_joint")].translation[2] = x[3]
    frame = model.getFrameId("tool0")
    position, angles = [], []
    for q in ur5_example_motion(times, x[0], x[1]):
        pinocchio.framesForwardKinematics(model, data, q)
        position.append(data.oMf[frame].translation.copy())
        angles.append(pinocchio.rpy.matrixToRpy(data.oMf[frame].rotation))
    return np.array(position), np.array(angles)


def test_roll_near_pi_stays_on_one_branch(pinocchio):
    # The UR5 example's tool roll is 3.1408 rad: samples cross atan2's cut at ±π. Each is
    # reported within π of the nominal roll (so the spread is the encoder offsets', about
    # 1e-3 rad): Pinocchio's angles of the same samples, unwrapped towards its nominal one.
    text = (EXAMPLES / "ur5_tolerances.toml").read_text().replace(
        'frames = ["tool0"]', 'frames = ["tool0"]\norientation = true').replace(
        "steps = 101", "steps = 5")
    problem = mbuq.loads(text, source=str(EXAMPLES / "ur5_tolerances.toml"))
    model = mbuq.engine.model_for(problem)
    x = np.array([d.sample(40, rng=np.random.default_rng(5)) for d in problem.distributions])
    solved = model.solve(x).values["position"]
    roll = solved[model.quantities.index("tool0_roll")]                       # (T, B)
    _, nominal = pinocchio_ur5_tool(pinocchio, problem.time, problem.nominal_random)
    for b in range(x.shape[1]):
        angles = pinocchio_ur5_tool(pinocchio, problem.time, x[:, b])[1][:, 0]
        unwrapped = nominal[:, 0] + np.mod(angles - nominal[:, 0] + np.pi, 2 * np.pi) - np.pi
        np.testing.assert_allclose(roll[:, b], unwrapped, rtol=0, atol=1e-12)
    assert np.any(np.abs(np.abs(roll) - np.pi) < 0.01) and np.ptp(roll) < 0.05
    # Every method expands the same smooth function.
    nisp = mbuq.propagate(problem, "nisp", order=3)["position"]["tool0_roll"]
    for method, options in (("galerkin", {}), ("regression", {"seed": 1})):
        other = mbuq.propagate(problem, method, order=3, **options)["position"]["tool0_roll"]
        np.testing.assert_allclose(other.mean, nisp.mean, rtol=0, atol=1e-12)
        np.testing.assert_allclose(other.std, nisp.std, rtol=1e-8)


# -- found by a new user's trial ----------------------------------------------------------
ONE_JOINT = ("<robot name='r'><link name='base'/><joint name='{joint}' type='revolute'>"
             "<parent link='base'/><child link='{link}'/><origin xyz='0 0 0.1' rpy='{rpy}'/>"
             "<axis xyz='1 0 0'/></joint><link name='{link}'>{inertial}</link></robot>")
INERTIAL = ("<inertial><mass value='{mass}'/><inertia ixx='0.01' iyy='0.01' izz='0.01' "
            "ixy='0' ixz='0' iyz='0'/></inertial>")


def one_joint(tmp_path, body: str, joint="j1", link="l1", rpy="0 0 0", mass=1.0):
    (tmp_path / "r.urdf").write_text(ONE_JOINT.format(
        joint=joint, link=link, rpy=rpy, inertial=INERTIAL.format(mass=mass)))
    path = tmp_path / "p.toml"
    path.write_text('[robot]\nurdf = "r.urdf"\n' + body)
    return path


def test_a_frame_at_gimbal_lock_for_every_q_is_a_failed_sample_not_a_crash(tmp_path):
    path = one_joint(tmp_path, 'frames = ["l1"]\norientation = true\n[parameters]\n'
                     'd = { distribution = "uniform", low = -0.01, high = 0.01 }\n'
                     '[coordinates]\nj1 = { driven = true, value = "0.3 + d" }\n',
                     rpy="0 1.5707963267948966 0")
    assert main(["check", str(path)]) == 3
    assert main(["run", str(path)]) == 3


def test_an_output_may_not_take_a_joints_name(tmp_path):
    path = one_joint(tmp_path, 'frames = ["a"]\n[coordinates]\n'
                     'a_x = { driven = true, value = "0.5" }\n', joint="a_x", link="a")
    with pytest.raises(ProblemFileError, match="the output 'a_x' of frame 'a' has the name of a "
                                               "joint"):
        mbuq.load(path)


def test_order_zero_galerkin_is_the_nominal_robot(pinocchio):
    problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    result = mbuq.propagate(problem, "galerkin", order=0)
    position, _ = pinocchio_ur5_tool(pinocchio, problem.time, problem.nominal_random)
    for k, axis in enumerate("xyz"):
        np.testing.assert_allclose(result["position"][f"tool0_{axis}"].mean, position[:, k],
                                   rtol=0, atol=1e-14)
        assert np.all(np.asarray(result["position"][f"tool0_{axis}"].std) == 0)


@pytest.mark.parametrize("uncertain, expected", [
    ('"upper_arm_link.mass" = 1e300', "describes no robot"),
    ('"upper_arm_link.mass" = { distribution = "normal", mean = 1e300, std = 1.0 }',
     "describes no robot"),
    ('"elbow_joint.origin.z" = "wrist_1_joint.origin.z"',
     "define a parameter in [parameters] and use it in both"),
])
def test_uncertain_values_that_describe_no_robot_are_refused(tmp_path, uncertain, expected):
    with pytest.raises(ProblemFileError, match="robot.uncertain") as info:
        mbuq.load(ur5_control(tmp_path, uncertain))
    assert expected in str(info.value)


def test_an_unquoted_key_gets_a_hint(tmp_path):
    path = ur5_control(tmp_path, 'upper_arm_link.mass = { distribution = "uniform", '
                                 'low = 1.0, high = 2.0 }')
    with pytest.raises(ProblemFileError, match="quote keys with dots"):
        mbuq.load(path)


def test_the_urdfs_own_unphysical_inertials_are_refused_by_link(tmp_path):
    body = ('[coordinates]\nj1 = {}\n[trajectory]\nj1 = "sin(t)"\n[control]\n'
            'law = "computed-torque"\nkp = 100.0\nkd = 20.0\n[time]\nstart = 0.0\n'
            'stop = 1.0\nsteps = 11\n')
    with pytest.raises(ProblemFileError, match="link l1: mass -0.1 kg is negative in the URDF"):
        mbuq.load(one_joint(tmp_path, body, mass=-0.1))
    with pytest.raises(ProblemFileError, match="robot.payload.mass: unphysical at the nominal"):
        mbuq.load(one_joint(tmp_path, body + '[robot.payload]\nlink = "l1"\nmass = -1.0\n'))


def test_a_link_and_a_joint_may_share_a_name(tmp_path):
    body = ('[parameters]\nm = { distribution = "uniform", low = 0.9, high = 1.1 }\n'
            '[robot.uncertain]\n"l1.mass" = "m"\n"l1.origin.z" = 0.2\n'
            '[coordinates]\nl1 = {}\n[trajectory]\nl1 = "sin(t)"\n[control]\n'
            'law = "computed-torque"\nkp = 100.0\nkd = 20.0\n[time]\nstart = 0.0\n'
            'stop = 1.0\nsteps = 11\n')
    problem = mbuq.load(one_joint(tmp_path, body, joint="l1", link="l1"))
    assert problem.parameter_names == ("m", "l1.mass", "l1.origin.z")


def test_a_normal_mass_that_goes_negative_is_refused_at_every_order(tmp_path):
    path = ur5_control(tmp_path, '"forearm_link.mass" = { distribution = "normal", mean = '
                                 '"nominal", std = 1.0 }').read_text()
    text = path.replace('"forearm_link.mass" = { distribution = "uniform", low = "0.95*nominal",'
                        ' high = "1.05*nominal" }\n', "").replace("steps = 101", "steps = 11")
    problem = mbuq.loads(text, source=str(tmp_path / "c.toml"))
    for order in (1, 2):
        with pytest.raises(NonPhysicalParameterError, match="link forearm_link: mass -"):
            mbuq.propagate(problem, "nisp", order=order)


def test_the_numba_backend_is_an_invalid_option_for_robots():
    problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    with pytest.raises(mbuq.errors.OptionError, match="has no compiled kernel"):
        mbuq.propagate(problem, "monte-carlo", samples=10, seed=1, backend="numba")


def _reversed_coordinates(text: str) -> str:
    """The file with its [coordinates] entries listed in the reverse order."""
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("[coordinates]")) + 1
    end = next(i for i in range(start, len(lines))
               if not lines[i].strip() or lines[i].startswith("["))
    return "\n".join(lines[:start] + lines[start:end][::-1] + lines[end:])


def test_coordinates_in_any_order_give_the_same_robot(pinocchio):
    # Kinematics: the same frames whatever order [coordinates] lists the joints in.
    path = EXAMPLES / "ur5_tolerances.toml"
    text = path.read_text()
    upside = mbuq.loads(_reversed_coordinates(text), source=str(path))
    assert upside.coordinate_names[0] == "wrist_3_joint"
    straight = mbuq.load(path)
    x = straight.nominal_random[:, None]
    a = mbuq.engine.model_for(straight).solve(x).values
    b = mbuq.engine.model_for(upside).solve(x).values
    names_a = mbuq.engine.model_for(straight).quantities
    names_b = mbuq.engine.model_for(upside).quantities
    for level in a:
        for name in ("tool0_x", "tool0_y", "tool0_z"):
            np.testing.assert_array_equal(a[level][names_a.index(name)],
                                          b[level][names_b.index(name)])
    # Dynamics: M and N permuted with the coordinates, against Pinocchio's order.
    path = EXAMPLES / "ur5_nominal_ctc.toml"
    control = mbuq.loads(_reversed_coordinates(path.read_text()), source=str(path))
    model = pinocchio.buildModelFromUrdf(str(UR5))
    data = model.createData()
    rng = np.random.default_rng(2)
    q, v = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    order = [model.getJointId(name) - 1 for name in control.coordinate_names]
    dynamics = control.dynamics_model
    s = control.nominal_parameters
    mass = pinocchio.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    payload = pinocchio.buildModelFromXML(modified_urdf(UR5, {}, payload=(
        "tool0", s[control.parameter_names.index("payload.mass")], (0.0, 0.0, 0.05))))
    payload_data = payload.createData()
    mass = pinocchio.crba(payload, payload_data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pinocchio.nonLinearEffects(payload, payload_data, q, v)
    np.testing.assert_allclose(dynamics.mass.numpy(q[order], s), mass[np.ix_(order, order)],
                               rtol=0, atol=1e-10 * np.abs(mass).max())
    np.testing.assert_allclose(dynamics.bias.numpy(q[order], v[order], s), bias[order],
                               rtol=0, atol=1e-10 * np.abs(bias).max())


def test_malformed_robot_tables_are_named(tmp_path):
    path = ur5_kinematic(tmp_path)
    path.write_text(path.read_text().replace("[robot.uncertain]\n", "").replace(
        'frames = ["tool0"]', 'frames = ["tool0"]\nuncertain = 5'))
    with pytest.raises(ProblemFileError, match="robot.uncertain = 5: expected a table"):
        mbuq.load(path)
    text = (EXAMPLES / "ur5_nominal_ctc.toml").read_text().replace(
        'link = "tool0"', 'link = ["tool0"]').replace("robots/ur5.urdf", "ur5.urdf")
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ProblemFileError, match=r"robot.payload.link = \['tool0'\]: not a link"):
        mbuq.load(path)


def test_urdf_names_with_dots_are_reachable(tmp_path):
    body = ('[parameters]\nm = { distribution = "uniform", low = 0.9, high = 1.1 }\n'
            '[robot.uncertain]\n"arm.l1.mass" = "m"\n"arm.j1.origin.z" = 0.2\n'
            '[coordinates]\nj1 = {}\n[trajectory]\nj1 = "sin(t)"\n[control]\n'
            'law = "computed-torque"\nkp = 100.0\nkd = 20.0\n[time]\nstart = 0.0\n'
            'stop = 1.0\nsteps = 11\n')
    path = one_joint(tmp_path, body, link="arm.l1")
    text = (tmp_path / "r.urdf").read_text().replace("name='j1'", "name='arm.j1'")
    (tmp_path / "r.urdf").write_text(text)
    path.write_text(path.read_text().replace("j1 = {}", "").replace('j1 = "sin(t)"', ""))
    with pytest.raises(ProblemFileError, match="not valid coordinate names"):
        mbuq.load(path)  # a movable joint needs an identifier for its name
    (tmp_path / "r.urdf").write_text(text.replace("name='arm.j1'", "name='j1'"))
    path.write_text(one_joint(tmp_path, body.replace('"arm.j1.origin.z"', '"j1.origin.z"'),
                              link="arm.l1").read_text())
    problem = mbuq.load(path)
    assert problem.parameter_names == ("m", "arm.l1.mass", "j1.origin.z")
    assert problem.robot.inertial_links == ("arm.l1",)
