"""Units of the reported quantities, for table headers and axis labels.

Problem files carry no units (everything is SI). A coordinate is taken to be
an angle (rad) when it appears inside a trigonometric function of a
constraint or an output, or when its name is a Greek angle name (theta1,
phi, ...: a control problem's base joint appears in no trigonometric term);
otherwise a length (m). Outputs are positions (m). When the problem cannot
be inspected the unit is left empty rather than guessed.
"""

from __future__ import annotations

import re

__all__ = ["quantity_units", "base_units", "display_name", "LEVEL_SUFFIX"]

_ANGLE_NAME = re.compile(r"^(theta|phi|psi|alpha|beta|gamma|q_?ang)", re.IGNORECASE)

#: Unit suffix of each level, applied to the position unit.
LEVEL_SUFFIX = {"position": "", "velocity": "/s", "acceleration": "/s²", "error": ""}


def base_units(problem) -> dict:
    """``{name: "rad" | "m" | ""}`` for every coordinate and output of ``problem``."""
    import sympy

    units = {}
    try:
        coordinates = {c.name: problem.symbols[c.name] for c in problem.coordinates}
        expressions = [e.expr for e in getattr(problem, "constraints", ())]
        expressions += [e.expr for e in getattr(problem, "outputs", ())]
        angles = set()
        for expr in expressions:
            for f in expr.atoms(sympy.sin, sympy.cos, sympy.tan):
                angles |= f.args[0].free_symbols
        for name, symbol in coordinates.items():
            units[name] = "rad" if symbol in angles or _ANGLE_NAME.match(name) else "m"
        for name in getattr(problem, "output_names", ()):
            units[name] = "m"
    except Exception:  # noqa: BLE001 - units are cosmetic; never fail a study for them
        return {}
    return units


def quantity_units(problem, levels) -> dict:
    """``units[level][name]`` for the levels and quantity names of a study.

    Kinematic levels scale the position unit (rad, rad/s, rad/s²); a
    ``force`` level (computed torque control) is N·m for an angle and N for
    a length; unknown levels and quantities get ``""``.
    """
    base = base_units(problem)
    out = {}
    for level, names in levels.items():
        out[level] = {}
        for name in names:
            unit = base.get(name, "")
            if level == "force":
                unit = {"rad": "N·m", "m": "N"}.get(unit, "")
            elif unit and level in LEVEL_SUFFIX:
                unit += LEVEL_SUFFIX[level]
            elif level not in LEVEL_SUFFIX:
                unit = ""
            out[level][name] = unit
    return out


def display_name(level, name) -> str:
    """How a quantity is named in labels: a driving force is ``f_<coordinate>``."""
    return f"f_{name}" if level == "force" else name
