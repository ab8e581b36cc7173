"""The model of a URDF robot's kinematics for the propagation engine.

Every movable joint is driven (``[coordinates]`` gives q(t; s)), so the frames
are explicit functions of the random variables: a solve evaluates the drive
and the frame kernels of :class:`~mbuq.model.robot_spec.RobotKernels` on the
whole batch at every output time, with no Newton iteration and no
continuation. The quantities are, as for any kinematic chain, the joints whose
motion depends on a random variable (an encoder offset) and then the outputs
``<frame>_x, _y, _z`` (and ``_roll, _pitch, _yaw``), at the levels position,
velocity and acceleration (time derivatives along the motion).

The intrusive scheme ``galerkin`` evaluates the same straight-line programs on
polynomial-chaos numbers (:mod:`mbuq.pce.algebra`): the parameters' expansions
go through the drive and the frame recursions operation by operation, sums
exactly, products of random values as Galerkin products (the projection of the
product of the truncated expansions), sin and cos of a random joint angle by
pseudo-spectral projection. Every time point is one axis of the coefficient
arrays, so a whole motion is one pass through the program (thesis ch. 3: the
intrusive kinematics of an open chain).

Orientations (``orientation = true``) are URDF roll, pitch and yaw from atan2, which
wraps at ±π; a solve reports each sample's roll and yaw on the branch within π of the
nominal robot's at that time, so that samples on both sides of the cut stay one smooth
function. PC arithmetic cannot choose branches: with orientations, ``galerkin`` projects
the node solutions on the engine's grid instead (the exact Galerkin conditions of an
explicit map, as for :class:`~mbuq.models.kinematic_chain.KinematicChain`'s open chains).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..engine.model import Model, Solution, register_model
from ..errors import AssemblyError, OptionError
from ..model.quantities import QuantitySet
from ..pce import PolynomialChaos
from ..status import Status
from .kinematic_chain import KINEMATIC_LEVELS

__all__ = ["SerialRobot", "ROBOT_BATCH_POINTS", "GIMBAL_LOCK"]

#: Closest approach of a frame's pitch to ±π/2 (rad) at which its roll and yaw are still
#: reported: nearer, they are ill-defined (at the lock only their sum or difference is),
#: their rates amplified by more than 1e6, and the sample is INVALID_INPUT.
GIMBAL_LOCK = 1e-6
#: Samples × time points evaluated together. The frame kernel keeps every intermediate
#: of its program alive until it returns (a few hundred arrays for a 6-axis arm), so
#: batches stay near the L2 cache rather than at the kinematic chain's 2^19.
ROBOT_BATCH_POINTS = 2**14


@register_model
class SerialRobot(Model):
    """The frames of a serial URDF robot along driven joint motions, with uncertain
    URDF quantities.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A problem of kind ``"robot"`` (a file with ``[robot]`` and no ``[control]``).
    """

    kind = "robot"
    options = ()
    intrusive = {"galerkin": ("backend",)}
    levels = KINEMATIC_LEVELS

    def __init__(self, problem):
        super().__init__(problem)
        self.random_variables = problem.random_variable_names
        self.distributions = problem.distributions
        self.times = problem.time

    @cached_property
    def quantity_set(self) -> QuantitySet:
        """The random driven joints (the problem has no [outputs] of its own)."""
        return QuantitySet.of(self.problem)

    @property
    def quantities(self) -> tuple:
        return self.quantity_set.names + self.problem.robot.output_names

    def batch_size(self) -> int:
        return max(16, ROBOT_BATCH_POINTS // self.n_times)

    def prepare(self) -> None:
        kernels = self.problem.kernels
        kernels.parameters.generate()
        kernels.drive.generate()
        self.problem.robot_kernels.frames.generate()
        _ = self.quantity_set

    def screen(self, x) -> Solution:
        """Statuses only: the frames' positions, velocities and accelerations are finite
        wherever the parameters and the joint motions are (sums and products of them and
        of sines and cosines), so only those are evaluated. With orientations (whose
        rates divide by cos(pitch), and whose Galerkin scheme projects the node values)
        every node is solved in full."""
        if self.problem.robot.orientation:
            return self.solve(x)
        kernels = self.problem.kernels
        x = np.asarray(x, dtype=float)
        times = np.zeros(1) if self.times is None else self.times
        finite = np.ones((times.size, x.shape[1]), dtype=bool)
        with np.errstate(all="ignore"):
            # The raw functions keep each entry in its own shape (a drive of t alone is
            # one row over time): no batch-sized array per entry.
            columns = [np.asarray(c, dtype=float) for c in kernels.parameters.function(*x)]
            for column in columns:
                finite &= np.isfinite(column)
            for entry in kernels.drive.function(*columns, times[:, None]):
                finite &= np.isfinite(entry)
        return Solution(None, np.where(finite, Status.OK, Status.INVALID_INPUT)
                        .astype(np.int8))

    def _drive(self, x) -> tuple:
        """Parameters ``(B, m)`` and the joint motions ``(B, n_t, 3, n)`` at ``x``."""
        problem = self.problem
        parameters = problem.kernels.parameters.numpy(np.asarray(x, dtype=float).T)
        times = np.zeros(1) if self.times is None else self.times
        with np.errstate(all="ignore"):
            drive = problem.kernels.drive.numpy(parameters[:, None, :], times[None, :])
        return parameters, drive

    def _frames(self, parameters, drive) -> np.ndarray:
        """The frame kernel at ``(B, T)``: ``(B, T, 3, n_out)``."""
        with np.errstate(all="ignore"):
            q, qd, qdd = drive[:, :, 0], drive[:, :, 1], drive[:, :, 2]           # (B, T, n)
            return self.problem.robot_kernels.frames.numpy(q, qd, qdd,
                                                           parameters[:, None, :])

    @cached_property
    def _angle_rows(self) -> np.ndarray:
        """Columns of the frame kernel holding a roll or a yaw (wrapped to (-π, π])."""
        names = self.problem.robot.output_names
        return np.array([i for i, n in enumerate(names)
                         if n.endswith("_roll") or n.endswith("_yaw")], dtype=int)

    @cached_property
    def _pitch_rows(self) -> np.ndarray:
        """Columns of the frame kernel holding a pitch."""
        names = self.problem.robot.output_names
        return np.array([i for i, n in enumerate(names) if n.endswith("_pitch")], dtype=int)

    @cached_property
    def _reference_angles(self) -> np.ndarray:
        """Roll and yaw of the nominal robot at every time, ``(T, n_angles)``: each
        sample's angle is reported on the branch within π of them."""
        parameters, drive = self._drive(self.problem.nominal_random[:, None])
        return self._frames(parameters, drive)[0, :, 0][:, self._angle_rows]

    def solve(self, x) -> Solution:
        parameters, drive = self._drive(x)
        frames = self._frames(parameters, drive)
        if self._angle_rows.size:
            # atan2 wraps at ±π: a sample just across the cut from the nominal robot would
            # read 2π away and break the expansion. Unwrap towards the nominal angle.
            reference = self._reference_angles
            angles = frames[:, :, 0][..., self._angle_rows]
            frames[:, :, 0, self._angle_rows] = reference + np.mod(
                angles - reference + np.pi, 2 * np.pi) - np.pi
        index = self.quantity_set.coordinate_index
        values = {}
        for row, level in enumerate(self.levels):
            joints = drive[:, :, row][..., index]                                # (B, T, k)
            values[level] = np.ascontiguousarray(np.transpose(
                np.concatenate([joints, frames[:, :, row]], axis=-1), (2, 1, 0)))
        finite = np.all(np.isfinite(drive), axis=(2, 3)) & np.all(np.isfinite(frames),
                                                                   axis=(2, 3))
        if self._pitch_rows.size:
            pitch = frames[:, :, 0][..., self._pitch_rows]
            finite &= np.all(np.pi / 2 - np.abs(pitch) > GIMBAL_LOCK, axis=-1)
        status = np.where(finite.T, Status.OK, Status.INVALID_INPUT).astype(np.int8)
        return Solution(values, status)

    def prepare_scheme(self, method, setup, options) -> dict:
        """The ``backend`` option, which every intrusive scheme takes: PC arithmetic on the
        frames' straight-line programs has no compiled kernels, so ``"numba"`` is refused."""
        options = dict(options)
        if options.pop("backend") == "numba":
            raise OptionError("backend='numba': a robot's Galerkin scheme (PC arithmetic on "
                              "its frames) has no compiled kernels; use backend='numpy' or "
                              "'auto'")
        return options

    def galerkin_coefficients(self, method, setup, screened):
        problem, basis = self.problem, setup.basis
        if problem.robot.orientation:
            # Angles from atan2 are unwrapped per sample towards the nominal one (solve),
            # which PC arithmetic cannot do: project the node solution instead (the screen
            # solved every node in full), as for the open chains of KinematicChain.
            return setup.project_solution(screened), {"scheme": "projection at the nodes"}
        random = self.inputs.expansions(basis)
        times = np.zeros(1) if self.times is None else self.times
        with np.errstate(all="ignore"):
            try:
                parameters = problem.kernels.parameters(random)
                drive = problem.kernels.drive(parameters, times)             # (3, n) nested
                frames = problem.robot_kernels.frames(*drive, parameters)     # (3, n_out)
            except FloatingPointError as exc:  # a pseudo-spectral step met a non-finite value
                raise AssemblyError(f"problem {problem.name!r}: {exc}") from None
        index = self.quantity_set.coordinate_index
        shape = (basis.n_terms, times.size)
        coefficients = {}
        for row, level in enumerate(self.levels):
            entries = [drive[row][i] for i in index] + list(frames[row])
            coefficients[level] = np.stack([_coefficients(e, shape) for e in entries], axis=-1)
        if not all(np.all(np.isfinite(c)) for c in coefficients.values()):
            raise AssemblyError(f"problem {problem.name!r}: the Galerkin expansion of the "
                                "joint motions or frames is not finite; the drive's "
                                "expressions are not finite somewhere in the support")
        return coefficients, {"scheme": "polynomial-chaos arithmetic"}


def _coefficients(value, shape: tuple) -> np.ndarray:
    """``(n_terms, n_t)`` coefficients of a kernel entry: an expansion, or a deterministic
    value (float or array over time) as the constant term."""
    if isinstance(value, PolynomialChaos):
        return np.broadcast_to(value.coefficients, shape)
    out = np.zeros(shape)
    out[0] = value
    return out
