"""What a problem file says about its robot, and the kernels made from it.

A problem file with a ``[robot]`` section names a URDF, the frames to report
(kinematic problems), the gravity, the URDF quantities made uncertain and an
optional payload (format: ``docs/problem-files.md``, "Robots"). The loader
(:mod:`mbuq.io.robot_file`) turns each uncertain quantity into a parameter of
the problem, named by its key (``elbow_joint.origin.z``), and gives a
:class:`RobotSpec` to the :class:`~mbuq.model.problem.Problem`.

:class:`RobotKernels` generates, from the straight-line programs of
:class:`~mbuq.model.robot_equations.ChainEquations`, the kernels every backend
uses (numpy batches and polynomial-chaos numbers alike; see
:mod:`mbuq.model.kernels`):

==============  ========================  ==============================================
kernel          groups                    shape
==============  ========================  ==============================================
``frames``      ``(q, qd, qdd, s)``       ``(3, n_out)``: rows position, velocity and
                                          acceleration of :attr:`RobotSpec.output_names`
``inertials``   ``(s,)``                  ``(n_links, 7)``: mass and inertia entries
                                          (``ixx, iyy, izz, ixy, ixz, iyz``) of the
                                          links whose inertials are uncertain
``mass``        ``(q, s)``                ``(n, n)``: M(q; s)
``bias``        ``(q, qd, s)``            ``(n,)``: N(q, q̇; s), gravity and payload in
==============  ========================  ==============================================
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy

from .bodies import principal_moments, triangle_inequality
from .kernels import Kernel
from .programs import Program
from .robot_equations import ChainEquations

__all__ = ["RobotSpec", "RobotKernels", "FRAME_AXES", "ORIENTATION_AXES", "STANDARD_GRAVITY"]

#: Suffixes of a frame's position outputs (m, in the root link's frame).
FRAME_AXES = ("x", "y", "z")
#: Suffixes of a frame's orientation outputs (rad): URDF roll, pitch, yaw.
ORIENTATION_AXES = ("roll", "pitch", "yaw")
#: The default gravity, along the root link's -z (m/s²).
STANDARD_GRAVITY = (0.0, 0.0, -9.81)
# The triangle inequalities (mbuq.model.bodies.triangle_inequality) hold with a relative
# slack for thin plates; a thin rod, with a zero moment, is not positive definite: refused
# when uncertain.


@dataclass(frozen=True)
class RobotSpec:
    """The ``[robot]`` section of a problem file, resolved.

    Attributes
    ----------
    description : mbuq.model.robot.RobotDescription
        The URDF.
    quantities : dict of str to sympy.Symbol
        ``{key: parameter symbol}`` of the URDF quantities the file makes uncertain
        (or overrides); every other quantity is the URDF's.
    payloads : tuple of mbuq.model.robot_equations.Payload
        Point masses rigidly attached to links (parameters' symbols in mass and com).
    gravity : tuple of 3 float
        In the root link's frame (m/s²).
    frames : tuple of str
        Links whose origin a kinematic problem reports.
    orientation : bool
        Whether a kinematic problem also reports each frame's roll, pitch and yaw.
    """

    description: object
    quantities: dict
    payloads: tuple = ()
    gravity: tuple = STANDARD_GRAVITY
    frames: tuple = ()
    orientation: bool = False

    @property
    def output_names(self) -> tuple:
        """``<frame>_x, _y, _z`` for every frame, then ``<frame>_roll, _pitch, _yaw``."""
        names = [f"{frame}_{axis}" for frame in self.frames for axis in FRAME_AXES]
        if self.orientation:
            names += [f"{frame}_{axis}" for frame in self.frames for axis in ORIENTATION_AXES]
        return tuple(names)

    @property
    def inertial_links(self) -> tuple:
        """Links whose mass or inertia the file makes uncertain (a centre of mass does not
        change the inertia about it)."""
        links = []
        for key in self.quantities:
            owner, group, _ = self.description.split_key(key)
            if group in ("mass", "inertia") and owner not in links:
                links.append(owner)
        return tuple(links)


class RobotKernels:
    """The generated kernels of a robot problem (see the module docstring), built on
    first use and cached.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A problem with a :class:`RobotSpec` (``problem.robot``).

    Attributes
    ----------
    q, qd, qdd : list of sympy.Symbol
        Joint coordinates and their first and second time derivatives, in the order of
        the problem's ``[coordinates]`` (any order of the URDF's movable joints).
    s : list of sympy.Symbol
        Parameters, ``problem.parameter_names`` order.
    """

    def __init__(self, problem):
        spec = problem.robot
        self.spec = spec
        self.q = [problem.symbols[c.name] for c in problem.coordinates]
        # A prime cannot appear in a declared name, so these never collide with the file's.
        # A control problem's friction forces are written in its velocity symbols
        # ``<joint>_dot``: the bias kernel takes those.
        self.qd = (list(problem.dynamics.velocities) if problem.dynamics is not None
                   else [sympy.Symbol(f"{c.name}'", real=True) for c in problem.coordinates])
        self.qdd = [sympy.Symbol(f"{c.name}''", real=True) for c in problem.coordinates]
        self.s = [problem.symbols[p.name] for p in problem.parameters]

    @cached_property
    def order(self) -> list:
        """For each coordinate of the problem (file order), its index among the URDF's
        movable joints: the equations are built in the URDF's order, the kernels take
        and return the file's."""
        joints = list(self.spec.description.coordinate_names)
        return [joints.index(symbol.name) for symbol in self.q]

    @cached_property
    def equations(self) -> ChainEquations:
        spec = self.spec
        urdf = [self.order.index(k) for k in range(len(self.q))]  # URDF joint k in file
        return ChainEquations(spec.description, dict(spec.quantities),
                              [self.q[i] for i in urdf], [self.qd[i] for i in urdf],
                              [self.qdd[i] for i in urdf], payloads=spec.payloads,
                              gravity=spec.gravity)

    def mass_program(self) -> Program:
        """M(q; s) in the file's coordinate order."""
        program = self.equations.mass_matrix()
        return Program(program.assignments, program.result.extract(self.order, self.order))

    def bias_program(self) -> Program:
        """N(q, q̇; s) (URDF only: no friction) in the file's coordinate order."""
        program = self.equations.bias()
        return Program(program.assignments, program.result.extract(self.order, [0]))

    @cached_property
    def frames(self) -> Kernel:
        """Frame positions (and orientations) with their time derivatives."""
        spec = self.spec
        programs = [self.equations.frame_kinematics(spec.frames)]
        if spec.orientation:
            programs.append(self.equations.frame_orientation(spec.frames))
        assignments = tuple(a for program in programs for a in program.assignments)
        matrix = sympy.Matrix.hstack(*(program.result for program in programs))
        return Kernel("frames", matrix, [("q", self.q), ("qd", self.qd), ("qdd", self.qdd),
                                         ("s", self.s)], vector=False, assignments=assignments)

    @cached_property
    def inertials(self) -> Kernel:
        """Mass (kg) and inertia about the centre of mass (kg m²) of
        :attr:`RobotSpec.inertial_links`, one row each."""
        return self._inertial_kernel("inertials", self.spec.inertial_links)

    def _inertial_kernel(self, name: str, links) -> Kernel:
        """Rows ``mass, ixx, iyy, izz, ixy, ixz, iyz`` of ``links``, in ``s``."""
        table = self.equations.link_inertials()
        rows = [[table[link][0], *table[link][1]] for link in links]
        matrix = sympy.Matrix(rows) if rows else sympy.zeros(0, 7)
        return Kernel(name, matrix, [("s", self.s)], vector=False)

    def violations(self, parameters: np.ndarray) -> list:
        """Per parameter set (rows of ``parameters``, ``(B, m)``), what is unphysical in
        the uncertain inertials: a mass not positive, an inertia not positive definite or
        whose principal moments break a triangle inequality (I_i <= I_j + I_k), a
        negative payload. Lists of strings (empty: physical)."""
        _, messages = self._check(parameters)
        out = [[] for _ in range(parameters.shape[0])]
        for row, text in messages:
            out[row].append(text)
        return out

    def urdf_violations(self, parameters: np.ndarray) -> list:
        """What is unphysical, at one parameter set ``(m,)``, in the inertials of the moving
        links that no uncertain quantity touches: a negative mass, an indefinite inertia,
        broken triangle inequalities (the URDF's own numbers; a massless link with zero
        inertia is fine). Strings naming each link."""
        links, _ = self._moving_links
        mass, moments, finite = _principal(self._moving_inertials.numpy(
            np.atleast_2d(np.asarray(parameters, dtype=float))))
        uncertain = set(self.spec.inertial_links)
        out = []
        for j, link in enumerate(links):
            if link in uncertain:
                continue  # checked at every node and sample (violations)
            m, moment = mass[0, j], moments[0, j]
            size = max(abs(moment).max(), 1e-300)
            shown = ", ".join(f"{v:.6g}" for v in moment)
            if not finite[0, j] or m < 0:
                out.append(f"link {link}: mass {m:.6g} kg is negative in the URDF")
            elif moment[0] < -1e-12 * size:
                out.append(f"link {link}: inertia is not positive semidefinite in the URDF "
                           f"(principal moments {shown} kg m²)")
            elif not triangle_inequality(moment):
                out.append(f"link {link}: principal moments {shown} kg m² in the URDF break "
                           "the triangle inequality I_i <= I_j + I_k")
        return out

    def admissible(self, parameters: np.ndarray) -> np.ndarray:
        """Whether every uncertain inertial is physical, per parameter set, ``(B,)``."""
        return ~self._check(parameters, messages=False)[0]

    def _check(self, parameters, messages: bool = True) -> tuple:
        parameters = np.atleast_2d(np.asarray(parameters, dtype=float))
        size = parameters.shape[0]
        bad = np.zeros(size, dtype=bool)
        found = []
        links = self.spec.inertial_links
        if links:
            mass, moments, finite = _principal(self.inertials.numpy(parameters))
            wrong = (~finite | ~(mass > 0) | ~(moments[..., 0] > 0)
                     | ~triangle_inequality(moments))
            bad |= wrong.any(axis=1)
            if messages:
                for row, j in zip(*np.nonzero(wrong)):
                    shown = ", ".join(f"{m:.6g}" for m in moments[row, j])
                    if not mass[row, j] > 0:
                        why = f"mass {mass[row, j]:.6g} kg is not positive"
                    elif not moments[row, j, 0] > 0:
                        why = (f"inertia is not positive definite (principal moments {shown} "
                               "kg m²)")
                    else:
                        why = (f"principal moments {shown} kg m² break the triangle "
                               "inequality I_i <= I_j + I_k")
                    found.append((int(row), f"link {links[j]}: {why}"))
        for payload in self.payloads_mass(parameters):
            link, mass = payload
            wrong = ~(mass >= 0)
            bad |= wrong
            if messages:
                found += [(int(row), f"payload on {link}: mass {mass[row]:.6g} kg is negative")
                          for row in np.flatnonzero(wrong)]
        return bad, found

    def mass_certainly_positive_definite(self, parameters: np.ndarray) -> np.ndarray:
        """Whether M(q; s) is positive definite at every q, by the bodies' inertias alone,
        per parameter set ``(B,)`` (False: not certain, evaluate M).

        M = Jᵀ diag(I_b) J with J the stacked body Jacobians, block lower triangular
        with the joints' non-zero motion axes on its diagonal, hence of full column rank
        for every q and every joint origin. So M is positive definite when every moving
        body's spatial inertia is, that is when each has a part (a link merged into it,
        or a payload) of positive mass and positive definite inertia and no part is
        indefinite (a negative mass or moment).
        """
        parameters = np.atleast_2d(np.asarray(parameters, dtype=float))
        n = len(self.spec.description.movable_joints)
        links, bodies = self._moving_links
        mass, moments, finite = _principal(self._moving_inertials.numpy(parameters))
        definite = finite & (mass > 0) & (moments[..., 0] > 0)
        semidefinite = finite & (mass >= 0) & (moments[..., 0] >= 0)
        ok = np.all(semidefinite, axis=1)
        carried = np.zeros((parameters.shape[0], n), dtype=bool)
        for j, body in enumerate(bodies):
            carried[:, body] |= definite[:, j]
        for _, payload_mass in self.payloads_mass(parameters):
            ok &= payload_mass >= 0  # a point mass alone never makes a body definite
        return ok & np.all(carried, axis=1)

    @cached_property
    def _moving_links(self) -> tuple:
        """The links with inertials that move, and the body (movable joint) of each."""
        robot = self.spec.description
        links = [link for link in self.equations.link_inertials() if robot.body_of(link) >= 0]
        return tuple(links), tuple(robot.body_of(link) for link in links)

    @cached_property
    def _moving_inertials(self) -> Kernel:
        return self._inertial_kernel("moving inertials", self._moving_links[0])

    def payloads_mass(self, parameters: np.ndarray) -> list:
        """``[(link, masses (B,))]`` of the payloads (kg)."""
        return [(payload.link, kernel.numpy(parameters)[..., 0])
                for payload, kernel in zip(self.spec.payloads, self._payload_mass)]

    @cached_property
    def _payload_mass(self) -> list:
        return [Kernel("payload mass", sympy.Matrix([payload.mass]), [("s", self.s)],
                       vector=True) for payload in self.spec.payloads]

    @cached_property
    def mass(self) -> Kernel:
        program = self.mass_program()
        return Kernel("mass", program.result, [("q", self.q), ("s", self.s)], vector=False,
                      assignments=program.assignments)

    @cached_property
    def bias(self) -> Kernel:
        program = self.bias_program()
        return Kernel("bias", program.result, [("q", self.q), ("qd", self.qd), ("s", self.s)],
                      vector=True, assignments=program.assignments)


def _principal(values: np.ndarray) -> tuple:
    """Masses ``(B, L)``, principal moments ``(B, L, 3)`` (ascending; 0 where not finite)
    and finiteness ``(B, L)`` of inertial rows ``(B, L, 7)``: mass, then the URDF's
    ``ixx, iyy, izz, ixy, ixz, iyz`` (the tensor's entries)."""
    ixx, iyy, izz, ixy, ixz, iyz = np.moveaxis(values[..., 1:], -1, 0)
    tensor = np.stack([np.stack([ixx, ixy, ixz], -1), np.stack([ixy, iyy, iyz], -1),
                       np.stack([ixz, iyz, izz], -1)], -2)                    # (B, L, 3, 3)
    moments, finite = principal_moments(tensor)
    return values[..., 0], moments, finite & np.isfinite(values[..., 0])
