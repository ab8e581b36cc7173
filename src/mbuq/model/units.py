"""Units of coordinates and outputs, for table headers and axis labels.

Problem files carry no units (everything is SI), so a coordinate's unit is
inferred, in this order:

1. its name: a Greek angle name (``theta1``, ``phi``, ``alpha2``, ...) is an
   angle (rad); ``d``, ``s``, ``x``, ``y``, ``z`` alone or followed by a digit
   (the Denavit–Hartenberg habit, ``d3``) is a length (m);
2. its use: a coordinate inside a sine, cosine or tangent of a constraint, an
   output or an energy is an angle;
3. otherwise a length.

Outputs are positions (m). A robot's units come from its URDF instead: revolute and
continuous joints in rad, prismatic ones in m, frame positions in m and orientations in
rad. The units are cosmetic: nothing is computed from them.
"""

from __future__ import annotations

import re

__all__ = ["coordinate_units", "force_unit"]

_ANGLE_NAME = re.compile(r"^(theta|phi|psi|alpha|beta|gamma|q_?ang)", re.IGNORECASE)
_LENGTH_NAME = re.compile(r"^[dsxyz](\d.*)?$")


def _trig_arguments(problem) -> set:
    import sympy

    expressions = [e.expr for e in getattr(problem, "constraints", ())]
    expressions += [e.expr for e in getattr(problem, "outputs", ())]
    dynamics = getattr(problem, "dynamics", None)
    if dynamics is not None:
        expressions += [dynamics.kinetic, dynamics.potential]
    symbols = set()
    for expr in expressions:
        for f in expr.atoms(sympy.sin, sympy.cos, sympy.tan):
            symbols |= f.args[0].free_symbols
    return symbols


def coordinate_units(problem=None, names=None) -> dict:
    """``{name: "rad" | "m"}`` for the coordinates and outputs of ``problem``.

    With ``names`` only (no problem), the names alone decide (rule 1, then "rad"
    for other names, as for a robot's joints).
    """
    if problem is None:
        return {n: "m" if _LENGTH_NAME.match(n) else "rad" for n in names or ()}
    robot = getattr(problem, "robot", None)
    if robot is not None:
        # A URDF says what each joint is; a frame output says what it measures.
        units = {j.name: "m" if j.type == "prismatic" else "rad"
                 for j in robot.description.movable_joints}
        for name in robot.output_names:
            units[name] = "rad" if name.rsplit("_", 1)[-1] in ("roll", "pitch", "yaw") else "m"
        return units
    angles = _trig_arguments(problem)
    units = {}
    for c in problem.coordinates:
        if _ANGLE_NAME.match(c.name):
            units[c.name] = "rad"
        elif _LENGTH_NAME.match(c.name):
            units[c.name] = "m"
        else:
            units[c.name] = "rad" if problem.symbols[c.name] in angles else "m"
    velocity = set(getattr(getattr(problem, "symbolic", None), "velocity_output_names", ()))
    for name in getattr(problem, "output_names", ()):
        # An output in the velocities (a transmission ratio, a speed) has no unit to guess.
        units[name] = "" if name in velocity else "m"
    return units


def force_unit(unit: str) -> str:
    """The unit of the generalized force conjugate to a coordinate in ``unit``."""
    return {"rad": "N·m", "m": "N"}.get(unit, "")
