"""The chain equations of URDF robots (mbuq.model.robot_equations) against Pinocchio.

The reference is Pinocchio on the URDF *text* with the uncertain quantities written
into it (joint origins of movable and fixed joints, masses, centres of mass, inertia
entries), so that it shares nothing with mbuq but the file: the programs are evaluated
through :class:`mbuq.model.kernels.Kernel` (``numpy``, groups ``q, qd, qdd, s``), the
path production uses.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import sympy

from mbuq.io.urdf import parse_urdf
from mbuq.model.kernels import Kernel
from mbuq.model.robot import INERTIA_ATTRIBUTES, ORIGIN_ATTRIBUTES
from mbuq.model.robot_equations import ChainEquations, Payload, Program

pinocchio = pytest.importorskip("pinocchio")

ROBOTS = Path(__file__).resolve().parents[1] / "examples" / "robots"
TOL = 1e-10

#: Uncertain quantities of each robot: movable and fixed joints (also before the first
#: movable one and on side branches), masses with and without inertia entries (the
#: scaling rule), centres of mass, inertia entries, a zero nominal mass, a link fixed to
#: the root (no effect on the dynamics).
KEYS = {
    "ur5": [
        "world_joint.origin.x", "world_joint.origin.yaw", "world_joint.origin.roll",
        "base_link-base_fixed_joint.origin.roll", "base_link-base_fixed_joint.origin.y",
        "shoulder_pan_joint.origin.z", "shoulder_lift_joint.origin.y",
        "shoulder_lift_joint.origin.pitch", "elbow_joint.origin.roll", "wrist_1_joint.origin.x",
        "wrist_3_joint.origin.yaw", "wrist_3_link-tool0_fixed_joint.origin.roll",
        "wrist_3_link-tool0_fixed_joint.origin.y", "ee_fixed_joint.origin.pitch",
        "upper_arm_link.mass", "forearm_link.mass", "forearm_link.inertia.ixx",
        "forearm_link.com.z", "wrist_1_link.com.x", "wrist_2_link.inertia.ixy",
        "ee_link.mass", "ee_link.com.y", "base_link.mass",
    ],
    "panda": [
        "panda_joint1.origin.z", "panda_joint1.origin.yaw", "panda_joint2.origin.roll",
        "panda_joint4.origin.x", "panda_joint5.origin.y", "panda_joint6.origin.pitch",
        "panda_joint7.origin.yaw", "panda_joint8.origin.z", "panda_hand_joint.origin.yaw",
        "panda_hand_joint.origin.roll", "panda_finger_joint1.origin.y",
        "panda_hand_tcp_joint.origin.x", "panda_link3.mass", "panda_link5.com.y",
        "panda_link6.inertia.ixx", "panda_link6.inertia.iyz", "panda_hand.mass",
        "panda_leftfinger.mass", "panda_leftfinger.com.x", "panda_link7.mass",
        "panda_link7.inertia.izz", "panda_link0.mass",
    ],
}
#: Frames checked: the tool, an intermediate link, a link fixed to the root, the root.
FRAMES = {
    "ur5": ["tool0", "forearm_link", "ee_link", "base", "world"],
    "panda": ["panda_hand_tcp", "panda_link4", "panda_rightfinger", "panda_link0"],
}


# -- the reference: Pinocchio on the modified URDF text ----------------------------------
def _numbers(text, default):
    return [float(v) for v in text.split()] if text else list(default)


def _write(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _random_values(description, keys, seed) -> dict:
    """Random values near the nominal ones (a zero nominal mass becomes 0.3 kg)."""
    rng = np.random.default_rng(seed)
    values = {}
    for key in keys:
        nominal = description.nominal(key)
        kind = key.split(".")[1]
        if kind == "origin":
            values[key] = nominal + rng.uniform(-0.1, 0.1)
        elif kind == "mass":
            values[key] = nominal * rng.uniform(0.7, 1.3) if nominal else 0.3
        elif kind == "com":
            values[key] = nominal + rng.uniform(-0.03, 0.03)
        else:
            values[key] = nominal * rng.uniform(0.8, 1.2) + rng.uniform(-1e-3, 1e-3)
    return values


def _reference_xml(text: str, values: dict) -> ET.Element:
    """The URDF with ``values`` written in; a mass given without inertia entries scales
    the link's inertia (same shape, new density)."""
    root = ET.fromstring(text)
    for key, value in values.items():
        owner, group, *rest = key.split(".")
        joint = root.find(f"joint[@name='{owner}']")
        if joint is not None:
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin")
            i = ORIGIN_ATTRIBUTES.index(rest[0])
            attribute = "xyz" if i < 3 else "rpy"
            numbers = _numbers(origin.get(attribute), (0.0, 0.0, 0.0))
            numbers[i % 3] = value
            origin.set(attribute, _write(numbers))
            continue
        inertial = root.find(f"link[@name='{owner}']/inertial")
        if group == "mass":
            mass = inertial.find("mass")
            nominal = float(mass.get("value"))
            mass.set("value", repr(float(value)))
            if nominal and not any(f"{owner}.inertia.{a}" in values for a in INERTIA_ATTRIBUTES):
                inertia = inertial.find("inertia")
                for a in INERTIA_ATTRIBUTES:
                    inertia.set(a, repr(float(inertia.get(a)) * value / nominal))
        elif group == "com":
            origin = inertial.find("origin")
            numbers = _numbers(origin.get("xyz"), (0.0, 0.0, 0.0))
            numbers["xyz".index(rest[0])] = value
            origin.set("xyz", _write(numbers))
        else:
            inertial.find("inertia").set(rest[0], repr(float(value)))
    return root


def _pinocchio(root: ET.Element, gravity=None):
    model = pinocchio.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    if gravity is not None:
        model.gravity.linear = np.asarray(gravity, dtype=float)
    return model, model.createData()


class _Coordinates:
    """mbuq's coordinates (one angle per joint) as Pinocchio's q and v."""

    def __init__(self, model, names):
        self.joints = [model.joints[model.getJointId(name)] for name in names]
        self.nq, self.idx_v = model.nq, [j.idx_v for j in self.joints]

    def q(self, q):
        out = np.zeros(self.nq)
        for joint, value in zip(self.joints, q):
            if joint.nq == 2:  # continuous: Pinocchio's (cos, sin) pair
                out[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                out[joint.idx_q] = value
        return out

    def v(self, v):
        out = np.zeros(len(self.idx_v))
        out[self.idx_v] = v
        return out


def _states(n, count=4, seed=1):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-2.0, 2.0, (count, n)), rng.uniform(-1.5, 1.5, (count, n)),
            rng.uniform(-3.0, 3.0, (count, n)))


def _close(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(1.0, float(np.abs(expected).max(initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=TOL * scale)


# -- the equations under test ----------------------------------------------------------
class _Case:
    """One robot: its description, quantities (symbols s), equations and kernels."""

    def __init__(self, text, keys, seed=0, payloads=(), gravity=(0.0, 0.0, -9.81),
                 numbers=None):
        self.text = text
        self.description = parse_urdf(text)
        n = len(self.description.movable_joints)
        self.q = list(sympy.symbols(f"q0:{n}"))
        self.qd = list(sympy.symbols(f"qd0:{n}"))
        self.qdd = list(sympy.symbols(f"qdd0:{n}"))
        self.values = _random_values(self.description, keys, seed)
        self.s = [sympy.Symbol(f"s{k}") for k in range(len(keys))]
        quantities = dict(zip(keys, self.s))
        for key, value in (numbers or {}).items():  # quantities given as numbers
            quantities[key] = value
            self.values[key] = value
        self.s_values = np.array([self.values[k] for k in keys])
        self.equations = ChainEquations(self.description, quantities, self.q, self.qd,
                                        self.qdd, payloads=payloads, gravity=gravity)
        self.groups = [("q", self.q), ("qd", self.qd), ("qdd", self.qdd), ("s", self.s)]
        self._kernels: dict = {}

    def kernel(self, name: str, results) -> Kernel:
        """The kernel (made once) of the program of ``results()``, a matrix of results."""
        if name not in self._kernels:
            program: Program = self.equations.program(results())
            self._kernels[name] = Kernel(name, program.result, self.groups, False,
                                         assignments=program.assignments)
        return self._kernels[name]

    def frames(self, frames, states) -> tuple:
        """Kinematics and orientation of ``frames`` (one kernel), each (batch, 3, 3 F)."""
        eq = self.equations

        def results():
            return sympy.Matrix.vstack(eq.frame_kinematics(frames).result,
                                       eq.frame_orientation(frames).result)

        out = self.kernel(f"frames {frames}", results).numpy(*states, self.s_values)
        return out[:, :3], out[:, 3:]

    def dynamics(self, states, parts=("M", "N")) -> dict:
        """``parts`` of M, N and the inverse dynamics tau = M qdd + N at ``states`` (one
        kernel): ``{part: array}``, M of shape (batch, n, n), the others (batch, n)."""
        eq = self.equations
        programs = {"M": eq.mass_matrix, "N": eq.bias, "tau": eq.inverse_dynamics}

        def results():
            return sympy.Matrix.hstack(*(programs[p]().result for p in parts))

        out = self.kernel(f"dynamics {parts}", results).numpy(*states, self.s_values)
        n, start, values = len(self.q), 0, {}
        for part in parts:
            width = n if part == "M" else 1
            values[part] = out[..., start:start + width]
            if width == 1:
                values[part] = values[part][..., 0]
            start += width
        return values


@functools.cache
def _case(robot: str) -> _Case:
    return _Case((ROBOTS / f"{robot}.urdf").read_text(), KEYS[robot])


def _check_dynamics(case, states, values, gravity=None, root=None):
    """M against crba, N against nonLinearEffects, M qdd + N and tau against rnea."""
    root = _reference_xml(case.text, case.values) if root is None else root
    model, data = _pinocchio(root, gravity)
    coordinates = _Coordinates(model, case.description.coordinate_names)
    idx = coordinates.idx_v
    for k, (q, qd, qdd) in enumerate(zip(*states)):
        qp, vp, ap = coordinates.q(q), coordinates.v(qd), coordinates.v(qdd)
        rnea = pinocchio.rnea(model, data, qp, vp, ap)[idx]
        N_ref = pinocchio.nonLinearEffects(model, data, qp, vp)[idx]
        if "N" in values:
            _close(values["N"][k], N_ref)
        if "tau" in values:
            _close(values["tau"][k], rnea)
        if "M" in values:
            M = values["M"][k]
            M_ref = pinocchio.crba(model, data, qp)
            M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
            _close(M, M_ref[np.ix_(idx, idx)])
            np.testing.assert_array_equal(M, M.T)
            _close(M @ qdd + values["N"][k], rnea)


def _check_frames(case, frames, states, gravity=None):
    """Positions, velocities, accelerations and roll-pitch-yaw of ``frames``."""
    kinematics, orientation = case.frames(frames, states)
    assert kinematics.shape == orientation.shape == (len(states[0]), 3, 3 * len(frames))
    model, data = _pinocchio(_reference_xml(case.text, case.values), gravity)
    coordinates = _Coordinates(model, case.description.coordinate_names)
    root = case.description.root

    def rpy_along(q, qd, qdd, fid, t):  # Pinocchio's rpy along q(t) = q + qd t + qdd t²/2
        pinocchio.framesForwardKinematics(model, data, coordinates.q(q + qd * t
                                                                     + qdd * t * t / 2))
        return pinocchio.rpy.matrixToRpy(data.oMf[fid].rotation)

    for k, (q, qd, qdd) in enumerate(zip(*states)):
        qp, vp, ap = coordinates.q(q), coordinates.v(qd), coordinates.v(qdd)
        pinocchio.forwardKinematics(model, data, qp, vp, ap)
        pinocchio.updateFramePlacements(model, data)
        for f, name in enumerate(frames):
            columns = slice(3 * f, 3 * f + 3)
            position, velocity, acceleration = kinematics[k][:, columns]
            rpy, rpy_d, rpy_dd = orientation[k][:, columns]
            if name == root:  # Pinocchio's universe: still, at the origin
                np.testing.assert_array_equal(kinematics[k][:, columns], 0.0)
                np.testing.assert_array_equal(orientation[k][:, columns], 0.0)
                continue
            fid = model.getFrameId(name, pinocchio.BODY)
            local = pinocchio.LOCAL_WORLD_ALIGNED
            _close(position, data.oMf[fid].translation)
            twist = pinocchio.getFrameVelocity(model, data, fid, local)
            _close(velocity, twist.linear)
            _close(acceleration,
                   pinocchio.getFrameClassicalAcceleration(model, data, fid, local).linear)
            _close(rpy, pinocchio.rpy.matrixToRpy(data.oMf[fid].rotation))
            # The rates give Pinocchio's angular velocity:
            # w = yd e_z + pd Rz(y) e_y + rd Rz(y) Ry(p) e_x.
            r, p, y = rpy
            rates_to_w = np.column_stack([
                [np.cos(y) * np.cos(p), np.sin(y) * np.cos(p), -np.sin(p)],
                [-np.sin(y), np.cos(y), 0.0], [0.0, 0.0, 1.0]])
            _close(rates_to_w @ rpy_d, twist.angular)
            # and its time derivative Pinocchio's angular acceleration.
            rd, pd, yd = rpy_d
            derivative = np.column_stack([
                [-np.sin(y) * np.cos(p) * yd - np.cos(y) * np.sin(p) * pd,
                 np.cos(y) * np.cos(p) * yd - np.sin(y) * np.sin(p) * pd, -np.cos(p) * pd],
                [-np.cos(y) * yd, -np.sin(y) * yd, 0.0], [0.0, 0.0, 0.0]])
            _close(rates_to_w @ rpy_dd + derivative @ rpy_d,
                   pinocchio.getFrameAcceleration(model, data, fid, local).angular)
            # Central differences of Pinocchio's angles along the motion (errors ~ h²
            # times the third and fourth derivatives, which are large near cos p = 0).
            h = 1e-4
            ahead, here, behind = (rpy_along(q, qd, qdd, fid, t) for t in (h, 0.0, -h))
            np.testing.assert_allclose(rpy_d, (ahead - behind) / (2 * h), rtol=1e-4,
                                       atol=1e-4)
            np.testing.assert_allclose(rpy_dd, (ahead - 2 * here + behind) / h**2, rtol=1e-4,
                                       atol=1e-4)
            pinocchio.forwardKinematics(model, data, qp, vp, ap)
            pinocchio.updateFramePlacements(model, data)


# -- tests -------------------------------------------------------------------------------
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_frames_match_pinocchio(robot):
    case = _case(robot)
    _check_frames(case, FRAMES[robot], _states(len(case.q)))


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_mass_matrix_and_bias_match_pinocchio(robot):
    case = _case(robot)
    states = _states(len(case.q))
    _check_dynamics(case, states, case.dynamics(states))


def test_non_default_gravity():
    gravity = (1.5, -2.0, -9.0)
    case = _Case((ROBOTS / "ur5.urdf").read_text(), KEYS["ur5"], gravity=gravity)
    states = _states(len(case.q), count=2, seed=5)
    values = case.dynamics(states, ("N", "tau"))  # (M does not depend on gravity)
    _check_dynamics(case, states, values, gravity=gravity)
    # The default gravity gives other forces.
    assert np.abs(_case("ur5").dynamics(states)["N"] - values["N"]).max() > 1.0


def test_mass_scaling_rule():
    case = _case("ur5")
    inertials = case.equations.link_inertials()
    description = case.description
    values = dict(zip(case.s, case.s_values))

    def numbers(link):
        mass, inertia = inertials[link]
        return float(mass.subs(values)), [float(sympy.sympify(e).subs(values)) for e in inertia]

    def nominal(link):
        return [description.nominal(f"{link}.inertia.{a}") for a in INERTIA_ATTRIBUTES]

    # A mass alone: same shape, new density.
    mass, inertia = numbers("upper_arm_link")
    ratio = case.values["upper_arm_link.mass"] / description.nominal("upper_arm_link.mass")
    np.testing.assert_allclose(inertia, np.array(nominal("upper_arm_link")) * ratio, rtol=1e-15)
    assert mass == case.values["upper_arm_link.mass"]
    # A mass with an inertia entry: the entry given, the others nominal.
    mass, inertia = numbers("forearm_link")
    expected = nominal("forearm_link")
    expected[0] = case.values["forearm_link.inertia.ixx"]
    assert inertia == expected
    # An inertia entry alone, and untouched links, keep the nominal mass.
    mass, inertia = numbers("wrist_2_link")
    assert mass == description.nominal("wrist_2_link.mass")
    assert inertia[3] == case.values["wrist_2_link.inertia.ixy"]
    assert numbers("shoulder_link") == (3.7, nominal("shoulder_link"))
    # A zero nominal mass scales nothing.
    assert numbers("ee_link") == (0.3, [0.0] * 6)
    assert "world" not in inertials  # no <inertial>
    # The dynamics use the rule: checked against the reference URDF written by hand
    # (_reference_xml) in test_mass_matrix_and_bias_match_pinocchio.


def test_payloads_match_a_fixed_link():
    text = (ROBOTS / "ur5.urdf").read_text()
    m1, m2, m3, x, y, z = sympy.symbols("m1 m2 m3 x y z")
    payloads = (Payload("tool0", m1, (x, y, z)),
                Payload("forearm_link", m2, (0.01, sympy.Integer(0), 0.2)),
                Payload("base", m3, (0.1, 0.1, 0.1)))  # fixed to the root: no effect
    case = _Case(text, KEYS["ur5"], payloads=payloads)
    case.groups[3] = ("s", case.s + [m1, m2, m3, x, y, z])
    extra = {"tool0": (1.7, (0.02, -0.03, 0.11)), "forearm_link": (0.9, (0.01, 0.0, 0.2)),
             "base": (5.0, (0.1, 0.1, 0.1))}
    case.s_values = np.concatenate([case.s_values, [1.7, 0.9, 5.0, 0.02, -0.03, 0.11]])
    states = _states(len(case.q), count=3, seed=7)
    values = case.dynamics(states, ("M", "N", "tau"))
    # Reference: each payload a link with that mass and no inertia, fixed to its link.
    root = _reference_xml(text, case.values)
    for k, (link, (mass, com)) in enumerate(extra.items()):
        element = ET.SubElement(root, "link", name=f"payload{k}")
        inertial = ET.SubElement(element, "inertial")
        ET.SubElement(inertial, "mass", value=repr(mass))
        ET.SubElement(inertial, "origin", xyz=_write(com), rpy="0 0 0")
        ET.SubElement(inertial, "inertia", ixx="0", iyy="0", izz="0", ixy="0", ixz="0",
                      iyz="0")
        joint = ET.SubElement(root, "joint", name=f"payload{k}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=link)
        ET.SubElement(joint, "child", link=f"payload{k}")
    _check_dynamics(case, states, values, root=root)
    # And the payloads matter.
    assert np.abs(_case("ur5").dynamics(states)["N"] - values["N"]).max() > 1.0


SMALL = """<?xml version="1.0"?>
<robot name="small">
  <link name="base"/>
  <link name="l1">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.3 -0.2 0.5"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" iyy="0.03" izz="0.015" ixy="0.001" ixz="-0.002" iyz="0.0015"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <origin xyz="0.0 0.05 0.1" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.01" iyy="0.012" izz="0.008" ixy="0" ixz="0.0005" iyz="0"/>
    </inertial>
  </link>
  <link name="l3">
    <inertial>
      <origin xyz="0.1 0 0.02" rpy="0 1.5707963267948966 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.004" iyy="0.005" izz="0.003" ixy="0.0002" ixz="0" iyz="0.0001"/>
    </inertial>
  </link>
  <link name="tip">
    <inertial>
      <origin xyz="0 0 0.01"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0.05 0 0.3" rpy="0 -0.4 0"/>
    <axis xyz="0.6 0 0.8"/>
    <limit effort="100" velocity="1" lower="-1" upper="1"/>
  </joint>
  <joint name="bend" type="revolute">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0 0.1 0.2" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0.6 -0.8"/>
    <limit effort="100" velocity="1" lower="-3" upper="3"/>
  </joint>
  <joint name="tool" type="fixed">
    <parent link="l3"/>
    <child link="tip"/>
    <origin xyz="0.2 0 0.05" rpy="0 0 0.7"/>
  </joint>
</robot>
"""


def test_prismatic_and_continuous_joints():
    keys = ["slide.origin.pitch", "slide.origin.x", "bend.origin.yaw", "tool.origin.z",
            "l2.mass", "l3.com.z", "l1.inertia.ixy", "tip.mass"]
    case = _Case(SMALL, keys, seed=3, numbers={"spin.origin.z": 0.12})
    assert [j.type for j in case.description.movable_joints] == ["continuous", "prismatic",
                                                                "revolute"]
    states = _states(3, count=3, seed=11)
    _check_frames(case, ["tip", "l2", "base"], states)
    values = case.dynamics(states, ("M", "N", "tau"))
    _check_dynamics(case, states, values)
    # The continuous joint is a plain angle: a full turn changes nothing.
    q, qd, qdd = states
    turned = case.dynamics((q + np.array([2 * np.pi, 0.0, 0.0]), qd, qdd), ("M", "N", "tau"))
    for part, value in values.items():
        _close(turned[part], value)


def _functions(expr) -> set:
    return {type(f).__name__ for f in expr.atoms(sympy.Function)}


def _divisions(expr) -> list:
    """Powers with a negative exponent of a non-number: divisions by a value."""
    return [p for p in expr.atoms(sympy.Pow) if p.exp.is_negative and not p.base.is_number]


def _repeated(program) -> list:
    """Non-atomic subexpressions a program uses more than once (counted on its DAG)."""
    uses: dict = {}

    def count(e):
        if not e.is_Atom:
            uses[e] = uses.get(e, 0) + 1
            if uses[e] == 1:
                for arg in e.args:
                    count(arg)

    for _, e in program.assignments:
        count(e)
    for e in program.result:
        count(e)
    return [e for e, c in uses.items() if c > 1]


def test_programs_are_straight_line_and_division_free():
    equations = _case("panda").equations
    programs = {"M": equations.mass_matrix(), "N": equations.bias(),
                "kinematics": equations.frame_kinematics(FRAMES["panda"]),
                "orientation": equations.frame_orientation(["panda_hand_tcp"])}
    for name, program in programs.items():
        symbols = [s for s, _ in program.assignments]
        exprs = [e for _, e in program.assignments]
        assert len(set(symbols)) == len(symbols), name
        assert all(isinstance(s, sympy.Dummy) for s in symbols), name
        assert not any(e.is_Atom or e.is_number for e in exprs), name  # no numbers, symbols
        assert len(set(exprs)) == len(exprs), name  # an expression met twice is one name
        assert not _repeated(program), name  # nor is any subexpression used twice
        used = set().union(*(e.free_symbols for e in exprs), program.result.free_symbols)
        assert set(symbols) <= used, name  # nothing dead
        functions = set().union(*(_functions(e) for e in exprs))
        assert functions <= {"sin", "cos", "atan2"}, (name, functions)
        divisions = [d for e in exprs for d in _divisions(e)]
        if name == "orientation":  # 1 / cos(pitch), the roll and yaw rates' singularity
            assert len(divisions) == 1 and divisions[0].exp == -1, divisions
        else:
            assert not divisions, (name, divisions)
        powers = {p.exp for e in exprs for p in e.atoms(sympy.Pow) if p not in divisions}
        assert powers <= {2, sympy.Rational(1, 2)}, (name, powers)
    M = programs["M"].result
    assert M == M.T
    # The zeros of the URDF fold: a frame on the root is constant, with no assignment.
    still = equations.frame_kinematics(["panda_link0"])
    assert still.assignments == () and still.result[1:, :] == sympy.zeros(2, 3)


def _program_sizes(robot, build) -> list:
    """Assignments of ``build``'s programs, every quantity of KEYS[robot] uncertain."""
    description = parse_urdf((ROBOTS / f"{robot}.urdf").read_text())
    n = len(description.movable_joints)
    q, qd, qdd = (list(sympy.symbols(f"{g}0:{n}")) for g in ("q", "qd", "qdd"))
    s = [sympy.Symbol(f"s{k}") for k in range(len(KEYS[robot]))]
    equations = ChainEquations(description, dict(zip(KEYS[robot], s)), q, qd, qdd)
    return [len(p.assignments) for p in build(equations)]


def test_programs_grow_linearly_not_by_expansion():
    """The Panda's M and N and the UR5's frame kinematics, every quantity of KEYS uncertain,
    are a few hundred assignments each (expanded expressions would be thousands of terms);
    their build and generation times are printed by benchmarks/bench_robots.py."""
    assert sum(_program_sizes("panda", lambda e: (e.mass_matrix(), e.bias()))) < 1500
    assert _program_sizes("ur5", lambda e: (e.frame_kinematics(["tool0"]),))[0] < 500


def test_invalid_input_is_refused():
    description = parse_urdf((ROBOTS / "ur5.urdf").read_text())
    q = list(sympy.symbols("q0:6"))
    with pytest.raises(ValueError, match="elbow_joint"):
        ChainEquations(description, {"elbow_joint.origin.w": 1.0}, q, q, q)
    with pytest.raises(ValueError, match="neither a link nor a joint"):
        ChainEquations(description, {"nothing.mass": 1.0}, q, q, q)
    with pytest.raises(ValueError, match="6 symbols"):
        ChainEquations(description, {}, q[:5], q, q)
    with pytest.raises(ValueError, match="not a link"):
        ChainEquations(description, {}, q, q, q, payloads=(Payload("hand", 1.0, (0, 0, 0)),))
    equations = ChainEquations(description, {}, q, q, q)
    with pytest.raises(ValueError, match="not a link"):
        equations.frame_kinematics(["elbow_joint"])
