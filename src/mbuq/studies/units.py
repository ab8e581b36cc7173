"""Units of the reported quantities, for table headers and axis labels.

Base units come from :func:`mbuq.model.units.coordinate_units`; when the
problem cannot be inspected the unit is left empty rather than guessed.
"""

from __future__ import annotations

from ..model.units import coordinate_units, force_unit

__all__ = ["quantity_units", "base_units", "display_name", "LEVEL_SUFFIX"]

#: Unit suffix of each level, applied to the position unit.
LEVEL_SUFFIX = {"position": "", "velocity": "/s", "acceleration": "/s²", "error": ""}


def base_units(problem) -> dict:
    """``{name: "rad" | "m"}`` for every coordinate and output (:mod:`mbuq.model.units`)."""
    try:
        return coordinate_units(problem)
    except Exception:  # noqa: BLE001 - units are cosmetic; never fail a study for them
        return {}


def quantity_units(problem, levels) -> dict:
    """``units[level][name]`` for the levels and quantity names of a study.

    Kinematic levels scale the position unit (rad, rad/s, rad/s²); a
    ``force`` level (computed torque control, driving forces) is N·m for an angle and N
    for a length; a ``reaction`` is in force per unit of its constraint, which the
    constraint's text alone does not say, and unknown levels and quantities get ``""``.
    """
    base = base_units(problem)
    out = {}
    for level, names in levels.items():
        out[level] = {}
        for name in names:
            unit = base.get(name, "")
            if level == "force":
                unit = force_unit(unit)
            elif unit and level in LEVEL_SUFFIX:
                unit += LEVEL_SUFFIX[level]
            elif level not in LEVEL_SUFFIX:
                unit = ""
            out[level][name] = unit
    return out


def display_name(level, name) -> str:
    """How a quantity is named in labels: a driving force is ``f_<coordinate>``, a
    constraint's reaction ``λ_<constraint>``."""
    return {"force": f"f_{name}", "reaction": f"λ_{name}"}.get(level, name)
