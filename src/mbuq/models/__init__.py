"""mbuq.models: one adapter per problem kind, implementing the engine's model protocol.

Importing this package registers every adapter (:func:`mbuq.engine.register_model`):

- :class:`KinematicChain` — closed and open chains given by constraints and outputs;
- :class:`ComputedTorqueLoop` — a fully actuated chain under computed torque control
  (its dynamics from energies or from a robot's URDF);
- :class:`SerialRobot` — the frames of a serial URDF robot along driven joint motions.
"""

from .closed_loop import ComputedTorqueLoop
from .kinematic_chain import KinematicChain
from .serial_robot import SerialRobot

__all__ = ["KinematicChain", "ComputedTorqueLoop", "SerialRobot"]
