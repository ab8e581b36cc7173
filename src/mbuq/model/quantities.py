"""Which quantities a propagation reports, and their values from a kinematic solve."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["QuantitySet"]


@dataclass(frozen=True)
class QuantitySet:
    """The reported quantities of a problem.

    They are, in this order: the dependent coordinates, the driven
    coordinates whose motion depends on a random variable, and the outputs.
    Every kinematic level has them all, except that outputs in the coordinate
    velocities (velocity outputs) have no acceleration level: :attr:`omitted` lists
    them, and their values there are NaN placeholders that results leave out.

    A problem with dynamics has two more levels: ``force`` (every driven coordinate,
    :attr:`forces`) and ``reaction`` (every constraint, :attr:`reactions`). The names
    then go on with the driven coordinates not named yet and the constraints; each
    level omits the names of the others.

    Attributes
    ----------
    names : tuple of str
    coordinate_index : ndarray of int
        Positions in ``q`` of the reported coordinates.
    n_outputs : int
    omitted : dict of str to tuple of str
        ``{level: names}`` of the quantities a level does not report (only levels that
        omit some are keys).
    forces, reactions : tuple of str
        The quantities of the levels ``force`` and ``reaction`` (empty without dynamics).
    """

    names: tuple
    coordinate_index: np.ndarray
    n_outputs: int
    omitted: dict = field(default_factory=dict)
    forces: tuple = ()
    reactions: tuple = ()

    @classmethod
    def of(cls, problem) -> QuantitySet:
        sm = problem.symbolic
        random_parameters = {s for s in sm.s if sm.parameter_randomness.get(s)}
        random_driven = []
        for column, index in enumerate(sm.v_index):
            symbols = set().union(*(sm.drive[row, column].free_symbols for row in range(3)))
            if symbols & random_parameters:
                random_driven.append(index)
        index = np.array(list(sm.u_index) + random_driven, dtype=int)
        names = tuple(problem.coordinate_names[i] for i in index) + tuple(problem.output_names)
        velocity = sm.velocity_output_names
        omitted = {"acceleration": velocity} if velocity else {}
        if not problem.has_dynamics:
            return cls(names, index, len(problem.output_names), omitted)
        kinematic = names
        forces = problem.driven_names
        reactions = problem.constraint_names if problem.constraints else ()
        names = kinematic + tuple(n for n in forces if n not in kinematic) + reactions
        extra = tuple(n for n in names if n not in kinematic)
        omitted = {level: tuple(omitted.get(level, ())) + extra
                   for level in ("position", "velocity", "acceleration")}
        omitted = {level: left for level, left in omitted.items() if left}
        omitted["force"] = tuple(n for n in names if n not in forces)
        if reactions:
            omitted["reaction"] = tuple(n for n in names if n not in reactions)
        return cls(names, index, len(problem.output_names), omitted, forces, reactions)

    @property
    def levels(self) -> tuple:
        """The levels: position, velocity, acceleration, and with dynamics force and
        (with constraints) reaction."""
        return ("position", "velocity", "acceleration") + (
            ("force",) if self.forces else ()) + (("reaction",) if self.reactions else ())

    def complete(self, values: dict, force=None, reaction=None, axis: int = 0) -> dict:
        """Every level of :attr:`levels` with all :attr:`names` along ``axis``: the
        kinematic levels of ``values`` (the first names, along ``axis``), the
        driving forces ``force`` (every driven coordinate, declaration order) and the
        reactions ``reaction`` (every constraint), NaN where a level omits a name."""
        if not self.forces:
            return values
        size = len(self.names)
        out = {}
        for level, array in values.items():
            out[level] = _padded(array, size, axis, slice(0, array.shape[axis]))
        position = {name: i for i, name in enumerate(self.names)}
        driven_rows = [position[n] for n in self.forces]
        out["force"] = _scattered(force, size, axis, driven_rows)
        if self.reactions:
            out["reaction"] = _scattered(reaction, size, axis,
                                         [position[n] for n in self.reactions])
        return out

    def at(self, level: str) -> tuple:
        """The names a level reports, in :attr:`names` order."""
        left_out = self.omitted.get(level, ())
        return tuple(n for n in self.names if n not in left_out)

    @cached_property
    def size(self) -> int:
        return len(self.names)

    def from_kinematics(self, solution) -> dict:
        """Level arrays ``{level: (..., n_quantities)}`` from a :class:`KinematicsResult`."""
        return self.from_arrays(
            solution.q, solution.qd, solution.qdd, solution.z, solution.zd, solution.zdd
        )

    def from_arrays(self, q, qd, qdd, z, zd, zdd) -> dict:
        """As :meth:`from_kinematics`, from the six arrays."""
        i = self.coordinate_index
        return {
            "position": np.concatenate([q[..., i], z], axis=-1),
            "velocity": np.concatenate([qd[..., i], zd], axis=-1),
            "acceleration": np.concatenate([qdd[..., i], zdd], axis=-1),
        }


def _padded(array, size: int, axis: int, where) -> np.ndarray:
    shape = list(array.shape)
    shape[axis] = size
    out = np.full(shape, np.nan)
    index = [slice(None)] * array.ndim
    index[axis] = where
    out[tuple(index)] = array
    return out


def _scattered(array, size: int, axis: int, rows: list) -> np.ndarray:
    return _padded(array, size, axis, np.asarray(rows, dtype=int))
