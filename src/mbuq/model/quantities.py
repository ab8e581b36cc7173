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
    Every level has them all, except that outputs in the coordinate velocities
    (velocity outputs) have no acceleration level: :attr:`omitted` lists them,
    and their values there are NaN placeholders that results leave out.

    Attributes
    ----------
    names : tuple of str
    coordinate_index : ndarray of int
        Positions in ``q`` of the reported coordinates.
    n_outputs : int
    omitted : dict of str to tuple of str
        ``{level: names}`` of the quantities a level does not report (only levels that
        omit some are keys).
    """

    names: tuple
    coordinate_index: np.ndarray
    n_outputs: int
    omitted: dict = field(default_factory=dict)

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
        return cls(names, index, len(problem.output_names),
                   {"acceleration": velocity} if velocity else {})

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
