"""mbuq.kinematics: batched deterministic kinematics (position, velocity,
acceleration) of problems from :mod:`mbuq.model`."""

from .linalg import solve_stacked
from .result import KinematicsResult, Status
from .solver import ASSEMBLY_TOL, MAX_ITER, TOL, solve

__all__ = ["solve", "KinematicsResult", "Status", "solve_stacked", "TOL", "MAX_ITER",
           "ASSEMBLY_TOL"]
