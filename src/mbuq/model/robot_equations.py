"""The equations of a serial URDF robot as symbolic straight-line programs.

:class:`ChainEquations` turns a :class:`~mbuq.model.robot.RobotDescription` into
*programs*: a list of assignments ``t_k = expr_k`` (each ``t_k`` a fresh
:class:`sympy.Dummy`, each ``expr_k`` a small expression of the coordinates, the
uncertain quantities and the ``t`` before it) and a result matrix of such
expressions. Nothing is ever expanded or substituted back: every value the
recursions below compute is given a name as soon as it is formed, so that the
sympy work, the generated code and its run time grow linearly with the number
of joints (quadratically for the mass matrix, which has n² entries), and a
program is exactly what :class:`mbuq.model.kernels.Kernel` takes (its
``assignments`` and ``matrix``).

Frames and conventions
----------------------
Everything is in the URDF's terms. A joint's ``<origin>`` places the joint
frame in its parent link's frame, ``T = Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll)``;
the child link's frame is the joint frame rotated by ``q`` about the unit
``<axis>`` (revolute, continuous: a plain angle, unbounded) or translated by
``q * axis`` (prismatic). A rotation ``R`` maps the coordinates of a vector in
the child frame to its coordinates in the parent frame. Positions, velocities
and accelerations of frames, and the gravity vector, are in the root link's
frame; the root does not move.

Bodies: links joined by fixed joints are one rigid body. Body ``i`` is the
child link of the ``i``-th movable joint (in
:attr:`~mbuq.model.robot.RobotDescription.movable_joints` order) with every link
fixed to it, side branches included (a gripper's fingers, a tool frame); its
inertia is the sum of theirs, moved into its frame. Links fixed to the root do
not move and take no part in the dynamics.

Algorithms
----------
*Kinematics of frames* (:meth:`ChainEquations.frame_kinematics`,
:meth:`~ChainEquations.frame_orientation`): the forward recursion in root
coordinates. With ``A = R_parent R_tree`` (``R_tree``: the constant placement of
the joint frame in the parent body), the joint axis in root coordinates is
``z = A a`` and ``rho = R_parent p_tree`` (plus ``z q`` for a prismatic joint) is
the vector from the parent body's origin to the child's; then

- revolute: ``R = A R_J(q)``, ``w = w_p + z qd``, ``dw = dw_p + (w_p x z) qd + z qdd``,
  ``v = v_p + w_p x rho``, ``a = a_p + dw_p x rho + w_p x (w_p x rho)``;
- prismatic: ``R = A``, ``w = w_p``, ``dw = dw_p``, ``v = v_p + w_p x rho + z qd``,
  ``a = a_p + dw_p x rho + w_p x (w_p x rho) + 2 (w_p x z) qd + z qdd``.

A frame fixed to a body at ``p_f`` (body coordinates) follows from its body as a
point of a rigid body. Roll, pitch and yaw are read from ``R = Rz(y) Ry(p) Rx(r)``
with ``atan2`` (``p = atan2(-R20, sqrt(R21² + R22²))`` in ``[-pi/2, pi/2]``,
``y = atan2(R10, R00)``, ``r = atan2(R21, R22)``, as ``pinocchio.rpy.matrixToRpy``
away from ``cos p = 0``); their rates come from the angular velocity: with
``u = Rz(y)^T w`` the relation ``w = yd e_z + pd Rz(y) e_y + rd Rz(y) Ry(p) e_x``
reads ``u = (rd cos p, pd, yd - rd sin p)``, and its time derivative gives the
second derivatives from ``Rz(y)^T dw`` (see :meth:`~ChainEquations.frame_orientation`).
Roll and yaw rates are singular at ``cos p = 0`` (gimbal lock): they are the one
place where a program divides by a value that may be random, ``1 / cos p``.

*Dynamics* in body coordinates, with each body's inertia as its mass ``m``, its
first moment ``h = m c`` and its rotational inertia ``I`` about the body origin
(``I_O = I_c + m (|c|² 1 - c c^T)``), so that nothing divides by a mass.
A rotation into a child frame is applied in two steps, by the constant
``R_tree^T`` then by ``R_J(q)^T``, which for the usual coordinate axes and right
angles costs a few products (the zeros of the URDF fold away).

- :meth:`~ChainEquations.bias` and :meth:`~ChainEquations.inverse_dynamics`: the
  recursive Newton-Euler algorithm. Forward, with the root's acceleration set to
  ``-g`` (gravity as a fictitious acceleration):
  ``w = E^T w_p + a qd``, ``dw = E^T dw_p + (E^T w_p) x a qd + a qdd``,
  ``acc = E^T (acc_p + dw_p x r + w_p x (w_p x r))`` (revolute; for prismatic
  ``w = E^T w_p``, ``dw = E^T dw_p`` and ``acc`` gains ``2 w x a qd + a qdd``),
  with ``E`` the rotation and ``r`` the origin of the body in its parent's frame.
  Backward: ``f = m acc + dw x h + w x (w x h)``,
  ``n = I dw + w x (I w) + h x acc``, plus the children's ``E f_c`` and
  ``E n_c + r_c x E f_c``; ``tau = a . n`` (revolute) or ``a . f`` (prismatic).
- :meth:`~ChainEquations.mass_matrix`: the composite rigid body algorithm.
  Composite inertias are accumulated from the tip: moved to the parent frame,
  ``m' = m``, ``h' = E h + m r``,
  ``I' = E I E^T + m (|r|² 1 - r r^T) + 2 (r . E h) 1 - E h r^T - r (E h)^T``.
  The force ``(f, n)`` of the joint's unit motion on the composite body
  (revolute: ``f = a x h``, ``n = I a``; prismatic: ``f = m a``, ``n = h x a``)
  gives ``M_ii``, and carried down the chain (``f' = E f``, ``n' = E n + r x f'``)
  ``M_ij`` for every joint ``j`` below.

Numbers and operations
----------------------
Every quantity not in ``quantities`` is the URDF's number and folds: integral
values become sympy Integers (so ``0 * x`` and ``1 * x`` vanish), other values
Floats of 17 digits (they print back to the same double). Rotation entries within
1e-15 of 0 or ±1 are snapped to them: ``cos(pi/2)`` of the double ``pi/2`` is
6e-17, a rounding error that would keep a product alive. No assignment holds a
number or a bare symbol; identical expressions share one assignment. The only
operations are ``+``, ``-``, ``*``, division by numbers, ``sin``, ``cos``,
``sqrt`` and ``atan2`` (and the ``1 / cos p`` above), so that programs run on
numpy arrays and on polynomial chaos numbers alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from .programs import Program, Recorder, as_number, cross, dot
from .robot import INERTIA_ATTRIBUTES, RobotDescription

__all__ = ["Payload", "ChainEquations"]

#: Rotation entries this close to 0, 1 or -1 are taken as exactly that (see the module
#: docstring): below the rounding error of unit vectors' components.
_SNAP = 1e-15


@dataclass(frozen=True)
class Payload:
    """A point mass rigidly attached to a link (no rotational inertia of its own).

    Attributes
    ----------
    link : str
        Any link of the robot, fixed ones included.
    mass : sympy.Expr
        kg.
    com : tuple of 3 sympy.Expr
        Its position in ``link``'s frame (m).
    """

    link: str
    mass: sympy.Expr
    com: tuple


def _expr(value) -> sympy.Expr:
    """A user's value as a sympy expression, numbers as :func:`~mbuq.model.programs.as_number`."""
    e = sympy.sympify(value)
    return as_number(e) if e.is_number else e


def _snap(e) -> sympy.Expr:
    """A rotation entry, with near 0 and near ±1 numbers made exact."""
    if not e.is_Number:
        return e
    v = float(e)
    for target in (0, 1, -1):
        if abs(v - target) <= _SNAP:
            return sympy.Integer(target)
    return as_number(v)


_ZERO3 = (sympy.Integer(0),) * 3
_IDENTITY = tuple(tuple(sympy.Integer(int(i == j)) for j in range(3)) for i in range(3))


@dataclass(frozen=True)
class _Joint:
    """A movable joint as the recursions use it (all in the parent body's frame)."""

    kind: str     # "revolute" (continuous too) or "prismatic"
    parent: int   # the parent body, -1 for the root
    R_tree: tuple  # the joint frame in the parent body: rotation ...
    p_tree: list   # ... and origin
    axis: tuple    # unit axis (numbers), in the joint frame and in the child frame
    R_J: tuple     # the joint's rotation (identity for prismatic)
    r: list        # origin of the child body in the parent body's frame


class ChainEquations:
    """The kinematics and dynamics of a serial URDF robot as straight-line programs.

    Parameters
    ----------
    description : RobotDescription
        The robot (:func:`mbuq.io.urdf.read_urdf`).
    quantities : dict of str to sympy.Expr
        Values overriding the URDF's, under the keys of
        :meth:`RobotDescription.check_key` (``<joint>.origin.x|y|z|roll|pitch|yaw``,
        fixed joints included; ``<link>.mass``, ``<link>.com.x|y|z``,
        ``<link>.inertia.ixx|iyy|izz|ixy|ixz|iyz``); every other quantity is the
        URDF's number. A ``<link>.mass`` given without any ``<link>.inertia.*``
        scales the link's nominal inertia by ``mass / nominal mass`` (same shape, new
        density); given inertia entries override and the others stay nominal.
    q, qd, qdd : sequence of sympy.Symbol
        Coordinates, velocities and accelerations, one per movable joint, in
        :attr:`RobotDescription.movable_joints` order (rad or m).
    payloads : sequence of Payload, optional
        Point masses rigidly attached to links.
    gravity : sequence of 3 float, optional
        The gravitational acceleration in the root link's frame (m/s²).

    Raises
    ------
    ValueError
        For an invalid quantity key, a payload on an unknown link, or groups of the
        wrong length.
    """

    def __init__(self, description: RobotDescription, quantities: dict, q, qd, qdd,
                 payloads=(), gravity=(0.0, 0.0, -9.81)):
        self.description = description
        n = len(description.movable_joints)
        for group, symbols in (("q", q), ("qd", qd), ("qdd", qdd)):
            if len(symbols) != n:
                raise ValueError(f"{description.source}: {group} needs {n} symbols (one per "
                                 f"movable joint {list(description.coordinate_names)}), got "
                                 f"{len(symbols)}")
        for key in quantities:
            problem = description.check_key(key)
            if problem is not None:
                raise ValueError(f"{description.source}: quantity {key!r}: {problem}")
        self.quantities = {key: _expr(v) for key, v in quantities.items()}
        self.q, self.qd, self.qdd = list(q), list(qd), list(qdd)
        self.n = n
        self.payloads = tuple(payloads)
        for payload in self.payloads:
            if payload.link not in description.links:
                raise ValueError(f"{description.source}: payload on {payload.link!r}, which "
                                 f"is not a link; links: {list(description.links)}")
            if len(payload.com) != 3:
                raise ValueError(f"payload on {payload.link!r}: com needs 3 components")
        if len(gravity) != 3:
            raise ValueError(f"gravity needs 3 components, got {len(gravity)}")
        self.gravity = [as_number(g) for g in gravity]
        self._rec = Recorder()
        self._parent_joint = {j.child: j for j in description.joints}
        self._body = {name: description.body_of(name) for name in description.links}
        self._placements: dict = {}
        self._joints: dict = {}
        self._global: dict = {}
        self._inertias: list | None = None

    # -- quantities ------------------------------------------------------------------
    def _value(self, key: str) -> sympy.Expr:
        if key in self.quantities:
            return self.quantities[key]
        return as_number(self.description.nominal(key))

    def link_inertials(self) -> dict:
        """The inertial quantities of every link that has them, after the mass-scaling rule.

        Returns
        -------
        dict of str to (sympy.Expr, tuple of 6 sympy.Expr)
            ``{link: (mass, (ixx, iyy, izz, ixy, ixz, iyz))}``, the inertia about the
            centre of mass in the link's inertia frame (``<inertial><origin rpy>``), as
            in the URDF. Links with an ``<inertial>``, and links without one for which
            ``quantities`` gives some inertial value (their missing values are 0).
            When the nominal mass is 0 a given mass scales nothing (the inertia stays
            the URDF's).
        """
        out = {}
        for name, link in self.description.links.items():
            given = [k for k in self.quantities
                     if self.description.split_key(k)[0] == name
                     and self.description.split_key(k)[1] in ("mass", "com", "inertia")]
            if link.inertial is None and not given:
                continue
            mass = self._value(f"{name}.mass")
            keys = [f"{name}.inertia.{a}" for a in INERTIA_ATTRIBUTES]
            inertia = [self._value(k) for k in keys]
            nominal_mass = self.description.nominal(f"{name}.mass")
            scaled = (f"{name}.mass" in self.quantities and nominal_mass != 0.0
                      and not any(k in self.quantities for k in keys))
            if scaled:
                # Same shape, new density: each entry times mass / nominal mass (a number).
                inertia = [mass * as_number(self.description.nominal(k) / nominal_mass)
                           for k in keys]
            out[name] = (mass, tuple(inertia))
        return out

    # -- placements --------------------------------------------------------------------
    def _rotation_rpy(self, roll, pitch, yaw) -> tuple:
        """``Rz(yaw) Ry(pitch) Rx(roll)``, folded for numbers, named entries otherwise."""
        let = self._rec.let
        cr, sr = let(sympy.cos(roll), "c"), let(sympy.sin(roll), "s")
        cp, sp = let(sympy.cos(pitch), "c"), let(sympy.sin(pitch), "s")
        cy, sy = let(sympy.cos(yaw), "c"), let(sympy.sin(yaw), "s")
        cysp, sysp = let(cy * sp, "c"), let(sy * sp, "s")
        rows = ((cy * cp, cysp * sr - sy * cr, cysp * cr + sy * sr),
                (sy * cp, sysp * sr + cy * cr, sysp * cr - cy * sr),
                (-sp, cp * sr, cp * cr))
        return tuple(tuple(let(_snap(sympy.sympify(e)), "R") for e in row) for row in rows)

    def _origin(self, joint) -> tuple:
        """The joint frame in its parent link's frame: (rotation, origin)."""
        x, y, z, roll, pitch, yaw = (self._value(f"{joint.name}.origin.{a}")
                                     for a in ("x", "y", "z", "roll", "pitch", "yaw"))
        return self._rotation_rpy(roll, pitch, yaw), [x, y, z]

    def _compose(self, first, second) -> tuple:
        (R1, p1), (R2, p2) = first, second
        return (self._rec.matmul(R1, R2),
                self._rec.add(p1, self._rec.matvec(R1, p2, "p"), name="p"))

    def _placement(self, link: str) -> tuple:
        """``link``'s frame in the frame of the body it is fixed to (or the root's)."""
        if link not in self._placements:
            joint = self._parent_joint.get(link)
            if joint is None or joint.movable:
                placement = (_IDENTITY, list(_ZERO3))
            else:
                placement = self._compose(self._placement(joint.parent), self._origin(joint))
            self._placements[link] = placement
        return self._placements[link]

    def _joint(self, i: int) -> _Joint:
        if i not in self._joints:
            rec = self._rec
            joint = self.description.movable_joints[i]
            R_tree, p_tree = self._compose(self._placement(joint.parent), self._origin(joint))
            a = tuple(float(c) for c in joint.axis)
            axis = tuple(as_number(c) for c in a)
            if joint.type == "prismatic":
                R_J = _IDENTITY
                r = rec.add(p_tree, [e * self.q[i] for e in rec.matvec(R_tree, axis)],
                            name="r")
            else:
                c = rec.let(sympy.cos(self.q[i]), "c")
                s = rec.let(sympy.sin(self.q[i]), "s")
                # Rodrigues, R = c (1 - a a^T) + a a^T + s [a]x, written so that the
                # entries of a coordinate axis fold to 0, 1, ±c, ±s.
                K = ((0.0, -a[2], a[1]), (a[2], 0.0, -a[0]), (-a[1], a[0], 0.0))
                R_J = tuple(tuple(
                    rec.let(c * as_number(float(i_ == j_) - a[i_] * a[j_])
                            + as_number(a[i_] * a[j_]) + s * as_number(K[i_][j_]), "R")
                    for j_ in range(3)) for i_ in range(3))
                r = p_tree
            parent = self._body[joint.parent]
            kind = "prismatic" if joint.type == "prismatic" else "revolute"
            self._joints[i] = _Joint(kind, parent, R_tree, p_tree, axis, R_J, r)
        return self._joints[i]

    def _to_child(self, i: int, v) -> list:
        """Parent-body coordinates of ``v`` to body ``i``'s: ``R_J^T (R_tree^T v)``."""
        J = self._joint(i)
        v = self._rec.matTvec(J.R_tree, v, "v")
        return v if J.kind == "prismatic" else self._rec.matTvec(J.R_J, v, "v")

    def _to_parent(self, i: int, v) -> list:
        """Body ``i``'s coordinates of ``v`` to its parent's: ``R_tree (R_J v)``."""
        J = self._joint(i)
        if J.kind == "revolute":
            v = self._rec.matvec(J.R_J, v, "v")
        return self._rec.matvec(J.R_tree, v, "v")

    # -- kinematics (root coordinates) -------------------------------------------------
    def _motion(self, i: int) -> dict:
        """Body ``i``'s pose and motion in root coordinates (the root's for -1): R, p,
        angular velocity w and acceleration dw, velocity v and acceleration acc of its
        origin."""
        if i in self._global:
            return self._global[i]
        if i < 0:
            zero = list(_ZERO3)
            state = {"R": _IDENTITY, "p": zero, "w": zero, "dw": zero, "v": zero,
                     "acc": zero}
            self._global[i] = state
            return state
        rec = self._rec
        J = self._joint(i)
        P = self._motion(J.parent)
        A = rec.matmul(P["R"], J.R_tree)
        z = rec.matvec(A, J.axis, "z")
        rho = rec.matvec(P["R"], J.p_tree, "rho")
        qd, qdd = self.qd[i], self.qdd[i]
        wz = rec.cross(P["w"], z, "wz")
        if J.kind == "prismatic":
            rho = rec.add(rho, [e * self.q[i] for e in z], name="rho")
        p = rec.add(P["p"], rho, name="p")
        v = rec.add(P["v"], rec.cross(P["w"], rho, "v"), name="v")
        acc = rec.add(P["acc"], rec.cross(P["dw"], rho, "a"),
                      rec.cross(P["w"], rec.cross(P["w"], rho, "v"), "a"), name="a")
        if J.kind == "prismatic":
            R, w, dw = A, P["w"], P["dw"]
            v = rec.add(v, [e * qd for e in z], name="v")
            acc = rec.add(acc, [2 * e * qd for e in wz], [e * qdd for e in z], name="a")
        else:
            R = rec.matmul(A, J.R_J)
            w = rec.add(P["w"], [e * qd for e in z], name="w")
            dw = rec.add(P["dw"], [e * qd for e in wz], [e * qdd for e in z], name="dw")
        state = {"R": R, "p": p, "w": w, "dw": dw, "v": v, "acc": acc}
        self._global[i] = state
        return state

    def _frame(self, link: str) -> dict:
        """A link's frame in root coordinates: its rotation R, the position, velocity
        and acceleration of its origin, and its angular velocity and acceleration."""
        if link not in self.description.links:
            raise ValueError(f"{self.description.source}: {link!r} is not a link; links: "
                             f"{list(self.description.links)}")
        rec = self._rec
        R_f, p_f = self._placement(link)
        B = self._motion(self._body[link])
        rho = rec.matvec(B["R"], p_f, "rho")
        return {
            "R": rec.matmul(B["R"], R_f),
            "p": rec.add(B["p"], rho, name="p"),
            "v": rec.add(B["v"], rec.cross(B["w"], rho, "v"), name="v"),
            "acc": rec.add(B["acc"], rec.cross(B["dw"], rho, "a"),
                           rec.cross(B["w"], rec.cross(B["w"], rho, "v"), "a"), name="a"),
            "w": B["w"], "dw": B["dw"],
        }

    def frame_kinematics(self, frames) -> Program:
        """Positions, velocities and accelerations of link frames' origins.

        Parameters
        ----------
        frames : sequence of str
            Link names (fixed links and the root included); one name is one frame.

        Returns
        -------
        Program
            Result of shape ``(3, 3 F)``: row 0 holds ``x, y, z`` of each frame's origin
            in the root link's frame (m), row 1 their first time derivatives (m/s), row 2
            their second (the classical acceleration, m/s²); in ``q``, ``qd``, ``qdd``.
        """
        rows = [[], [], []]
        for link in [frames] if isinstance(frames, str) else frames:
            f = self._frame(link)
            for row, key in zip(rows, ("p", "v", "acc")):
                row.extend(f[key])
        return self._rec.program(sympy.Matrix(rows))

    def frame_orientation(self, frames) -> Program:
        """Roll, pitch, yaw of link frames in the root link's frame, and their rates.

        Parameters
        ----------
        frames : sequence of str
            Link names (fixed links and the root included); one name is one frame.

        Returns
        -------
        Program
            Result of shape ``(3, 3 F)``: row 0 holds roll, pitch, yaw of each frame
            (rad; ``R = Rz(yaw) Ry(pitch) Rx(roll)``, pitch in ``[-pi/2, pi/2]``), row 1
            their first time derivatives (rad/s), row 2 their second (rad/s²).

        Notes
        -----
        With ``u = Rz(y)^T w`` and ``u' = Rz(y)^T dw`` (``w``, ``dw``: the frame's
        angular velocity and acceleration in root coordinates), differentiating
        ``w = yd e_z + pd Rz(y) e_y + rd Rz(y) Ry(p) e_x`` gives

        - ``rd = u_x / cos p``, ``pd = u_y``, ``yd = u_z + rd sin p``;
        - ``rdd = (u'_x + pd yd + rd pd sin p) / cos p``,
          ``pdd = u'_y - rd yd cos p``, ``ydd = u'_z + rdd sin p + rd pd cos p``.

        ``cos p = sqrt(R21² + R22²)`` and ``sin p = -R20``; the roll and yaw rates
        diverge at ``cos p = 0`` (gimbal lock), where the angles themselves jump.
        """
        rec = self._rec
        rows = [[], [], []]
        for link in [frames] if isinstance(frames, str) else frames:
            f = self._frame(link)
            R, w, dw = f["R"], f["w"], f["dw"]
            still = all(e == 0 for e in list(w) + list(dw))  # a frame on the root
            cp = rec.let(sympy.sqrt(R[2][1] ** 2 + R[2][2] ** 2), "cp")
            sp = rec.let(-R[2][0], "sp")
            pitch = rec.let(sympy.atan2(sp, cp), "pitch")
            yaw = rec.let(sympy.atan2(R[1][0], R[0][0]), "yaw")
            roll = rec.let(sympy.atan2(R[2][1], R[2][2]), "roll")
            rows[0].extend([roll, pitch, yaw])
            if still:
                rows[1].extend([sympy.Integer(0)] * 3)
                rows[2].extend([sympy.Integer(0)] * 3)
                continue
            cy, sy = rec.let(sympy.cos(yaw), "cy"), rec.let(sympy.sin(yaw), "sy")
            Rz = ((cy, -sy, 0), (sy, cy, 0), (0, 0, 1))
            u = rec.matTvec(Rz, w, "u")
            du = rec.matTvec(Rz, dw, "du")
            # The singular factor of the roll and yaw rates (see Notes).
            # A frame at gimbal lock for every q (cp the number 0) has no roll or yaw rate:
            # NaN, which the model reports as an invalid sample, not sympy's zoo.
            inverse_cp = sympy.nan if cp == 0 else rec.let(1 / cp, "icp")
            rd = rec.let(u[0] * inverse_cp, "rd")
            pd = u[1]
            yd = rec.let(u[2] + rd * sp, "yd")
            rd_pd = rec.let(rd * pd, "rdpd")
            rdd = rec.let((du[0] + pd * yd + rd_pd * sp) * inverse_cp, "rdd")
            pdd = rec.let(du[1] - rd * yd * cp, "pdd")
            ydd = rec.let(du[2] + rdd * sp + rd_pd * cp, "ydd")
            rows[1].extend([rd, pd, yd])
            rows[2].extend([rdd, pdd, ydd])
        return rec.program(sympy.Matrix(rows))

    # -- inertias (body coordinates) ----------------------------------------------------
    def _body_inertias(self) -> list:
        """Each body's mass ``m``, first moment ``h`` and rotational inertia ``I`` about
        its origin, in its frame: the sum over the links fixed to it and the payloads."""
        if self._inertias is not None:
            return self._inertias
        rec = self._rec
        parts = [[] for _ in range(self.n)]  # (mass, com in body frame, I_com in body frame)
        inertials = self.link_inertials()
        for name, (mass, (ixx, iyy, izz, ixy, ixz, iyz)) in inertials.items():
            body = self._body[name]
            if body < 0:
                continue  # fixed to the root: never moves
            I = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
            I = tuple(tuple(rec.let(e, "I") for e in row) for row in I)
            inertial = self.description.links[name].inertial
            com = [self._value(f"{name}.com.{a}") for a in ("x", "y", "z")]
            if inertial is not None and any(inertial.rpy):
                I = rec.congruence(self._rotation_rpy(*(as_number(v) for v in inertial.rpy)), I)
            R_l, p_l = self._placement(name)
            I = rec.congruence(R_l, I)
            x = rec.add(p_l, rec.matvec(R_l, com, "c"), name="c")
            parts[body].append((mass, x, I))
        for payload in self.payloads:
            body = self._body[payload.link]
            if body < 0:
                continue
            R_l, p_l = self._placement(payload.link)
            com = [_expr(c) for c in payload.com]
            x = rec.add(p_l, rec.matvec(R_l, com, "c"), name="c")
            parts[body].append((_expr(payload.mass), x, (_ZERO3,) * 3))
        inertias = []
        for body_parts in parts:
            m = rec.let(sympy.Add(*[mass for mass, _, _ in body_parts]), "m")
            I = [[None] * 3 for _ in range(3)]
            moved = []
            for mass, x, I_c in body_parts:
                mx = rec.vector([mass * e for e in x], "h")
                # Parallel axes without dividing by a mass: m (|x|² 1 - x x^T).
                mxx = rec.let(mass * rec.let(dot(x, x), "xx"), "mxx")
                moved.append((mx, [[I_c[i][j] + (mxx if i == j else 0) - mx[i] * x[j]
                                    for j in range(3)] for i in range(3)]))
            h = [rec.let(sympy.Add(*[mx[i] for mx, _ in moved]), "h") for i in range(3)]
            for i in range(3):
                for j in range(i, 3):
                    I[i][j] = I[j][i] = rec.let(sympy.Add(*[Ik[i][j] for _, Ik in moved]),
                                                "I")
            inertias.append((m, h, tuple(tuple(row) for row in I)))
        self._inertias = inertias
        return inertias

    # -- dynamics ----------------------------------------------------------------------
    def _newton_euler(self, qdd) -> list:
        """Joint forces of the motion (q, qd, qdd) with gravity (recursive Newton-Euler)."""
        rec = self._rec
        n = self.n
        inertias = self._body_inertias()
        w, dw, acc = [None] * n, [None] * n, [None] * n
        for i in range(n):
            J = self._joint(i)
            a, qd = J.axis, self.qd[i]
            if J.parent < 0:
                # The root is still; gravity enters as an upward acceleration of it.
                w_p, dw_p, lin = _ZERO3, _ZERO3, [-g for g in self.gravity]
            else:
                w_p, dw_p = w[J.parent], dw[J.parent]
                lin = rec.add(acc[J.parent], rec.cross(dw_p, J.r, "a"),
                              rec.cross(w_p, rec.cross(w_p, J.r, "v"), "a"), name="a")
            w_c = self._to_child(i, w_p)
            dw_c = self._to_child(i, dw_p)
            acc_c = self._to_child(i, lin)
            if J.kind == "revolute":
                w[i] = rec.add(w_c, [e * qd for e in a], name="w")
                dw[i] = rec.add(dw_c, [e * qd for e in cross(w_c, a)],
                                [e * qdd[i] for e in a], name="dw")
                acc[i] = acc_c
            else:
                w[i], dw[i] = w_c, dw_c
                acc[i] = rec.add(acc_c, [2 * e * qd for e in cross(w_c, a)],
                                 [e * qdd[i] for e in a], name="a")
        force = [list(_ZERO3) for _ in range(n)]
        moment = [list(_ZERO3) for _ in range(n)]
        tau = [None] * n
        for i in reversed(range(n)):
            J = self._joint(i)
            m, h, I = inertias[i]
            wh = rec.cross(w[i], h, "f")
            f = rec.add([m * e for e in acc[i]], cross(dw[i], h), cross(w[i], wh),
                        force[i], name="f")
            Iw = rec.matvec(I, w[i], "n")
            nn = rec.add(rec.matvec(I, dw[i], "n"), cross(w[i], Iw), cross(h, acc[i]),
                         moment[i], name="n")
            tau[i] = rec.let(dot(J.axis, nn if J.kind == "revolute" else f), "tau")
            if J.parent >= 0:
                f_p = self._to_parent(i, f)
                n_p = self._to_parent(i, nn)
                force[J.parent] = rec.add(force[J.parent], f_p, name="f")
                moment[J.parent] = rec.add(moment[J.parent], n_p, cross(J.r, f_p), name="n")
        return tau

    def bias(self) -> Program:
        """The bias forces ``N(q, qd)``: inverse dynamics with ``qdd = 0``.

        Returns
        -------
        Program
            Result of shape ``(n, 1)``: Coriolis, centrifugal and gravity forces of the
            joints (N m or N), so that ``M(q) qdd + N(q, qd)`` are the joint forces.
        """
        tau = self._newton_euler([sympy.Integer(0)] * self.n)
        return self._rec.program(sympy.Matrix(tau))

    def inverse_dynamics(self) -> Program:
        """The joint forces ``M(q) qdd + N(q, qd)`` (recursive Newton-Euler).

        Returns
        -------
        Program
            Result of shape ``(n, 1)``, in ``q``, ``qd``, ``qdd``.
        """
        return self._rec.program(sympy.Matrix(self._newton_euler(self.qdd)))

    def mass_matrix(self) -> Program:
        """The joint-space mass matrix ``M(q)`` (composite rigid body algorithm).

        Returns
        -------
        Program
            Result of shape ``(n, n)``, symmetric (its entries ``M[i, j]`` and
            ``M[j, i]`` are one symbol), kg m², kg m or kg.
        """
        rec = self._rec
        n = self.n
        composite = list(self._body_inertias())
        for i in reversed(range(n)):
            J = self._joint(i)
            if J.parent >= 0:
                moved = self._move_inertia(i, composite[i])
                composite[J.parent] = self._add_inertia(composite[J.parent], moved)
        M = sympy.zeros(n, n)
        for i in range(n):
            J = self._joint(i)
            m, h, I = composite[i]
            if J.kind == "revolute":
                f, nn = rec.cross(J.axis, h, "f"), rec.matvec(I, J.axis, "n")
                M[i, i] = rec.let(dot(J.axis, nn), "M")
            else:
                f, nn = rec.vector([m * e for e in J.axis], "f"), rec.cross(h, J.axis, "n")
                M[i, i] = rec.let(dot(J.axis, f), "M")
            j = i
            while self._joint(j).parent >= 0:
                # The same force seen from the joint below: f' = E f, n' = E n + r x f'.
                Jj = self._joint(j)
                f = self._to_parent(j, f)
                nn = rec.add(self._to_parent(j, nn), cross(Jj.r, f), name="n")
                j = Jj.parent
                Jk = self._joint(j)
                M[i, j] = M[j, i] = rec.let(
                    dot(Jk.axis, nn if Jk.kind == "revolute" else f), "M")
        return rec.program(M)

    def program(self, result) -> Program:
        """The program of any matrix built from the results of this object's programs.

        Parameters
        ----------
        result : sympy.Matrix
            For instance ``sympy.Matrix.hstack(M.result, N.result)``: one program (one
            kernel) for several results, which then share their common assignments
            (sines and cosines of the coordinates, rotations, inertias).

        Returns
        -------
        Program
            The assignments ``result`` needs, in evaluation order, and ``result``.
        """
        return self._rec.program(sympy.Matrix(result))

    def _move_inertia(self, i: int, inertia) -> tuple:
        """Body ``i``'s (m, h, I) in its parent's frame (see the module docstring)."""
        rec = self._rec
        J = self._joint(i)
        m, h, I = inertia
        r = J.r
        Eh = self._to_parent(i, h)
        h_p = rec.add(Eh, [m * e for e in r], name="h")
        EIE = I if J.kind == "prismatic" else rec.congruence(J.R_J, I)
        EIE = rec.congruence(J.R_tree, EIE)
        # The same on the three diagonal entries: m |r|² + 2 r . E h.
        diagonal = rec.let(m * rec.let(dot(r, r), "rr") + 2 * dot(r, Eh), "d")
        out = [[None] * 3 for _ in range(3)]
        for a in range(3):
            for b in range(a, 3):
                out[a][b] = out[b][a] = rec.let(
                    EIE[a][b] + (diagonal if a == b else 0) - m * r[a] * r[b]
                    - Eh[a] * r[b] - r[a] * Eh[b], "I")
        return m, h_p, tuple(tuple(row) for row in out)

    def _add_inertia(self, first, second) -> tuple:
        rec = self._rec
        (m1, h1, I1), (m2, h2, I2) = first, second
        I = [[None] * 3 for _ in range(3)]
        for a in range(3):
            for b in range(a, 3):
                I[a][b] = I[b][a] = rec.let(I1[a][b] + I2[a][b], "I")
        return (rec.let(m1 + m2, "m"), rec.add(h1, h2, name="h"),
                tuple(tuple(row) for row in I))
