"""The sections that give a mechanism its dynamics: ``[bodies]`` and ``[dynamics]`` (format:
``docs/problem-files.md``, "Bodies and dynamics").

Both kinematic files (which then report the driving forces and the constraint reactions
along their motion) and control files read them here, with the helpers of the kinematic
loader (:class:`mbuq.io.problem_file._Loader`): the energies come either from the rigid
bodies of ``[bodies]`` (with ``[dynamics] gravity``) or from ``[dynamics] kinetic`` and
``potential`` written out, never both; ``[dynamics] forces`` adds non-conservative
generalized forces (friction, springs, loads) in either case.
"""

from __future__ import annotations

import math

import sympy

from ..model.bodies import Body, axis_rotation, body_energies
from ..model.expressions import parse_value

__all__ = ["DYNAMICS_KEYS", "BODY_KEYS", "energies", "expression", "generalized_forces"]

#: Keys of ``[dynamics]``.
DYNAMICS_KEYS = ("kinetic", "potential", "forces", "gravity")
#: Keys of one body of ``[bodies]``: all but ``rotation`` (spatial) and ``angle`` (planar)
#: are required.
BODY_KEYS = ("mass", "com", "angle", "rotation", "inertia")
#: Tolerance of the orthonormality check of a rotation given as a matrix (at the nominal
#: parameters and the first configuration).
ROTATION_TOL = 1e-9


def expression(loader, key: str, value, allowed: tuple, time: bool, context: str):
    """An expression string (or number) of ``allowed`` sections' names; TOML multi-line
    strings are welcome (line breaks are spaces)."""
    if not isinstance(value, (str, int, float)) or isinstance(value, bool):
        raise loader.err(key, value, "expected an expression string")
    if isinstance(value, str):
        value = " ".join(value.split())
    return parse_value(value, loader.names(*allowed, time=time), where=loader.where(key),
                       forbidden=loader.forbidden(allowed, time, context))


def energies(loader, q: list, qd: list, parameters: list):
    """T, V and the bodies of a file: from ``[bodies]`` or from ``[dynamics]``.

    Parameters
    ----------
    loader : mbuq.io.problem_file._Loader
    q, qd : list of sympy.Symbol
        The coordinates and their velocity symbols (declared).
    parameters : list of mbuq.model.Parameter
        The file's parameters (a rotation matrix is checked at their nominal values).

    Returns
    -------
    (sympy.Expr, sympy.Expr, tuple of Body)
        T, V, and the bodies (empty when the energies are written out).
    """
    raw = loader.table("dynamics")
    extra = [k for k in raw if k not in DYNAMICS_KEYS]
    if extra:
        raise loader.err(f"dynamics.{extra[0]}", None,
                         f"unknown key; expected {list(DYNAMICS_KEYS)}")
    if "bodies" in loader.data:
        for key in ("kinetic", "potential"):
            if key in raw:
                raise loader.err(f"dynamics.{key}", None,
                                 "the energies come from [bodies]: give either [bodies] or "
                                 "the energies 'kinetic' and 'potential', not both")
        found = bodies(loader)
        dimension = len(found[0].com)
        gravity = _gravity(loader, raw.get("gravity"), dimension)
        kinetic, potential = body_energies(found, gravity, q, qd)
        _check_rotations(loader, found, parameters)
        return kinetic, potential, found
    if "gravity" in raw:
        raise loader.err("dynamics.gravity", raw["gravity"],
                         "gravity acts on [bodies]; without them write its work into "
                         "'potential'")
    if "kinetic" not in raw:
        raise loader.err("dynamics", raw, "the kinetic energy 'kinetic' is required (or a "
                                          "[bodies] section)")
    kinetic = expression(loader, "dynamics.kinetic", raw["kinetic"],
                         ("coordinates", "velocities", "parameters"), False,
                         "the kinetic energy")
    potential = expression(loader, "dynamics.potential", raw.get("potential", 0),
                           ("coordinates", "parameters"), False, "the potential energy")
    return kinetic, potential, ()


def generalized_forces(loader, names: list, robot_only: bool = False) -> list:
    """``[dynamics] forces``, one expression per coordinate of ``names`` (0 where not
    given); for a robot, the only key ``[dynamics]`` may have."""
    raw = loader.table("dynamics")
    if robot_only:
        extra = [k for k in raw if k != "forces"]
        if extra:
            raise loader.err(f"dynamics.{extra[0]}", None,
                             "a robot's kinetic and potential energies come from its URDF; "
                             "[dynamics] may only give 'forces' (friction)")
    forces_raw = raw.get("forces", {})
    if not isinstance(forces_raw, dict):
        raise loader.err("dynamics.forces", forces_raw,
                         "expected a table { coordinate = \"expression\", ... }")
    for coordinate in forces_raw:
        if coordinate not in names:
            raise loader.err(f"dynamics.forces.{coordinate}", None,
                             f"unknown coordinate; expected one of {names}")
    return [expression(loader, f"dynamics.forces.{c}", forces_raw[c],
                       ("coordinates", "velocities", "parameters"), False,
                       "generalized forces") if c in forces_raw else sympy.Integer(0)
            for c in names]


# -- [bodies] ---------------------------------------------------------------------------
def bodies(loader) -> tuple:
    """The bodies of ``[bodies]``, in declaration order, all planar or all spatial."""
    raw = loader.table("bodies")
    if not raw:
        raise loader.err("[bodies]", None, "declare at least one body")
    out = []
    for name, spec in raw.items():
        key = f"bodies.{name}"
        if not isinstance(spec, dict):
            raise loader.err(key, spec, "expected a table { mass = ..., com = [...], "
                                        "angle = ... (or rotation = ...), inertia = ... }")
        extra = [k for k in spec if k not in BODY_KEYS]
        if extra:
            raise loader.err(f"{key}.{extra[0]}", None, f"unknown key; expected {list(BODY_KEYS)}")
        for required in ("mass", "com", "inertia"):
            if required not in spec:
                raise loader.err(key, None, f"the body needs {required!r}")
        com_raw = spec["com"]
        if not isinstance(com_raw, list) or len(com_raw) not in (2, 3):
            raise loader.err(f"{key}.com", com_raw, "expected a list of 2 (planar) or 3 "
                                                   "(spatial) expressions")
        spatial = len(com_raw) == 3
        if out and out[0].spatial != spatial:
            raise loader.err(f"{key}.com", com_raw, f"planar and spatial bodies mixed: body "
                             f"{out[0].name!r} has {len(out[0].com)} com components")
        if spatial and "angle" in spec:
            raise loader.err(f"{key}.angle", spec["angle"], "a spatial body (com of 3 "
                             "components) gives its orientation as 'rotation'")
        if not spatial and "rotation" in spec:
            raise loader.err(f"{key}.rotation", spec["rotation"], "a planar body (com of 2 "
                             "components) gives its orientation as 'angle'")
        if not spatial and "angle" not in spec:
            raise loader.err(key, None, "a planar body needs its 'angle' (rad)")
        if spatial and "rotation" not in spec:
            raise loader.err(key, None, "a spatial body needs its 'rotation'")

        def geometric(k, value, key=key):
            return expression(loader, k, value, ("coordinates", "parameters"), False,
                              f"the body {key}")

        def inertial(k, value, key=key):
            # A body's mass and inertia are its own, whatever the configuration.
            return expression(loader, k, value, ("parameters",), False,
                              f"the mass and inertia of {key}")

        mass = inertial(f"{key}.mass", spec["mass"])
        com = tuple(geometric(f"{key}.com[{i}]", c) for i, c in enumerate(com_raw))
        if spatial:
            orientation = _rotation(loader, f"{key}.rotation", spec["rotation"], geometric)
            inertia = _inertia_matrix(loader, f"{key}.inertia", spec["inertia"], inertial)
        else:
            orientation = geometric(f"{key}.angle", spec["angle"])
            inertia = inertial(f"{key}.inertia", spec["inertia"])
        out.append(Body(name, mass, com, orientation, inertia))
    return tuple(out)


def _gravity(loader, value, dimension: int) -> list:
    """g: numbers or expressions of parameters (an uncertain g, an incline's angle)."""
    if value is None:
        return [sympy.Integer(0)] * dimension
    if not isinstance(value, list) or len(value) != dimension:
        raise loader.err("dynamics.gravity", value, f"expected a list of {dimension} numbers "
                         f"or expressions of parameters (m/s²), as many as the bodies' com "
                         "components")
    return [expression(loader, f"dynamics.gravity[{i}]", g, ("parameters",), False,
                       "gravity") for i, g in enumerate(value)]


def _rotation(loader, key: str, value, geometric) -> sympy.Matrix:
    """A rotation: a list of ``[axis, angle]`` pairs (successive rotations about the moving
    body axes, R = R_1 R_2 ...) or a 3×3 matrix of expressions."""
    if not isinstance(value, list) or not value:
        raise loader.err(key, value, "expected a list of [axis, angle] pairs, e.g. "
                                     "[[\"z\", \"theta1\"], [\"x\", \"alpha\"]], or a 3x3 matrix")
    if all(isinstance(row, list) and len(row) == 2 for row in value):
        rotation = sympy.eye(3)
        for i, (axis, angle) in enumerate(value):
            if axis not in ("x", "y", "z"):
                raise loader.err(f"{key}[{i}][0]", axis, "expected the axis 'x', 'y' or 'z'")
            rotation = rotation * axis_rotation(axis, geometric(f"{key}[{i}][1]", angle))
        return rotation
    if len(value) == 3 and all(isinstance(row, list) and len(row) == 3 for row in value):
        return sympy.Matrix([[geometric(f"{key}[{i}][{j}]", e) for j, e in enumerate(row)]
                             for i, row in enumerate(value)])
    raise loader.err(key, value, "expected a list of [axis, angle] pairs or a 3x3 matrix "
                                 "(three rows of three expressions)")


def _inertia_matrix(loader, key: str, value, geometric) -> sympy.Matrix:
    """A 3×3 inertia matrix, or its 3 diagonal entries (principal axes)."""
    if isinstance(value, list) and len(value) == 3 and not any(isinstance(v, list)
                                                               for v in value):
        return sympy.diag(*[geometric(f"{key}[{i}]", v) for i, v in enumerate(value)])
    if not (isinstance(value, list) and len(value) == 3
            and all(isinstance(row, list) and len(row) == 3 for row in value)):
        raise loader.err(key, value, "expected a 3x3 matrix (three rows of three expressions) "
                                     "or its 3 diagonal entries, about the centre of mass "
                                     "in the body frame (kg m²)")
    matrix = sympy.Matrix([[geometric(f"{key}[{i}][{j}]", e) for j, e in enumerate(row)]
                           for i, row in enumerate(value)])
    for i, j in ((0, 1), (0, 2), (1, 2)):
        if sympy.expand(matrix[i, j] - matrix[j, i]) != 0:
            raise loader.err(f"{key}[{i}][{j}]", value[i][j], f"the inertia matrix must be "
                             f"symmetric; [{j}][{i}] is {value[j][i]!r}")
    return matrix


def _check_rotations(loader, found, parameters) -> None:
    """A rotation given as a matrix must be orthonormal: checked at the nominal parameters
    with every coordinate at 0.3 rad (or m), a generic configuration."""
    coordinates = {s: sympy.Float(0.3) for s in loader.names("coordinates").values()}
    nominal = {loader.symbols[p.name]: p.value for p in parameters}
    for body in found:
        if not body.spatial:
            continue
        try:
            rotation = [[float(e.xreplace(coordinates).xreplace(nominal).xreplace(loader.means))
                         for e in row] for row in body.orientation.tolist()]
        except (TypeError, ValueError):
            continue  # not a number there (e.g. a singular expression): left to the solves
        gram = sympy.Matrix(rotation).T * sympy.Matrix(rotation)
        error = max(abs(float(gram[i, j]) - (i == j)) for i in range(3) for j in range(3))
        if not math.isfinite(error) or error > ROTATION_TOL:
            raise loader.err(f"bodies.{body.name}.rotation", None,
                             f"not a rotation matrix: RᵀR differs from the identity by "
                             f"{error:.3g} at a sample configuration")
        if float(sympy.Matrix(rotation).det()) < 0:
            raise loader.err(f"bodies.{body.name}.rotation", None,
                             "a reflection (det R = -1), not a rotation")
