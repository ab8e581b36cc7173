"""The robot sections of a problem file: ``[robot]``, ``[robot.uncertain]``,
``[robot.payload]`` (format: ``docs/problem-files.md``, "Robots").

A file with ``[robot]`` describes a serial URDF robot. Without ``[control]`` it
is a kinematic problem: every movable joint is driven, and the results are the
origins (and, on request, orientations) of the listed frames. With
``[control]`` it is a control problem whose dynamics come from the URDF
(:func:`mbuq.io.control_file.control_problem_from`).

Each URDF quantity made uncertain becomes a parameter named by its key
(``elbow_joint.origin.z``); a distribution table makes it a random variable of
that name. Inside ``[robot.uncertain]`` the name ``nominal`` is the URDF's
value of the key being defined. Payload quantities are parameters named
``payload.mass`` and ``payload.com.x|y|z``.
"""

from __future__ import annotations

import math
from pathlib import Path

import sympy

from ..model.expressions import numeric_value, parse_value
from ..model.problem import Parameter, Problem, RandomVariable
from ..model.robot import COM_ATTRIBUTES, MAX_MAGNITUDE
from ..model.robot_equations import Payload
from ..model.robot_spec import STANDARD_GRAVITY, RobotSpec
from .control_file import control_problem_from
from .urdf import read_urdf

__all__ = ["robot_problem", "ROBOT_KEYS", "PAYLOAD_KEYS"]

#: Keys of ``[robot]``.
ROBOT_KEYS = ("urdf", "frames", "gravity", "orientation", "uncertain", "payload")
#: Keys of ``[robot.payload]``.
PAYLOAD_KEYS = ("link", "mass", "com")
#: The name that stands, in ``[robot.uncertain]``, for the URDF's value of the key.
NOMINAL = "nominal"

_KINEMATIC_REFUSED = {
    "constraints": "a robot is a serial chain: it has no [constraints]",
    "outputs": "a robot's outputs are the origins of the links listed in [robot] frames",
    "dynamics": "[dynamics] belongs to a robot control problem, which needs [control]",
    "bodies": "a robot's bodies are the links of its URDF",
    "trajectory": "[trajectory] belongs to a robot control problem, which needs [control]",
    "time": "[time] belongs to a robot control problem, which needs [control]; a kinematic "
            "problem's time grid is [motion]",
}


def robot_problem(loader, name: str, description: str) -> Problem:
    """Read a problem with a ``[robot]`` section with ``loader`` (a ``_Loader``)."""
    raw = loader.table("robot")
    extra = [k for k in raw if k not in ROBOT_KEYS]
    if extra:
        raise loader.err(f"robot.{extra[0]}", None, f"unknown key; expected {list(ROBOT_KEYS)}")
    robot = _urdf(loader, raw)
    control = "control" in loader.data
    if control:
        for key in ("frames", "orientation"):
            if key in raw:
                raise loader.err(f"robot.{key}", raw[key], "frames are the results of kinematic "
                                 "problems; a control problem reports joint motions and torques")
    else:
        for section, reason in _KINEMATIC_REFUSED.items():
            if section in loader.data:
                raise loader.err(f"[{section}]", None, reason)
        for key in ("payload", "gravity"):
            if key in raw:
                raise loader.err(f"robot.{key}", None, f"a {key} acts on the dynamics: it "
                                 "belongs to a robot control problem ([control]); a kinematic "
                                 "problem's frames do not depend on it")
        table = raw.get("uncertain", {})
        inertial = [k for k in table if robot.split_key(k)[1]
                    in ("mass", "com", "inertia")] if isinstance(table, dict) else []
        if inertial:
            raise loader.err(f'robot.uncertain."{inertial[0]}"', None, "masses, centres of "
                             "mass and inertias act on the dynamics: they belong to a robot "
                             "control problem ([control]); a kinematic problem's frames do "
                             "not depend on them")
    for section in ("germs", "parameters"):
        if NOMINAL in loader.table(section):
            raise loader.err(f"{section}.{NOMINAL}", None, f"{NOMINAL!r} is reserved in a robot "
                             "problem: it stands for the URDF's value in [robot.uncertain]")

    random_variables = loader.germs()
    parameters, param_rvs = loader.parameters()
    random_variables += param_rvs
    quantities, more, more_rvs = _uncertain(loader, raw, robot, parameters)
    payload, payload_parameters, payload_rvs = _payload(loader, raw, robot, parameters)
    parameters += more + payload_parameters
    random_variables += more_rvs + payload_rvs
    gravity = _gravity(loader, raw)
    if control:
        spec = RobotSpec(robot, quantities, payload, gravity)
        return control_problem_from(loader, name, description, parameters, random_variables,
                                    robot=spec)
    frames = _frames(loader, raw, robot)
    orientation = raw.get("orientation", False)
    if not isinstance(orientation, bool):
        raise loader.err("robot.orientation", orientation, "expected true or false")
    coordinates = _driven(loader, robot)
    spec = RobotSpec(robot, quantities, payload, gravity, frames, orientation)
    for output in spec.output_names:
        if output in loader.declared:
            section = loader.declared[output]
            raise loader.err("robot.frames", list(frames), f"the output {output!r} of frame "
                             f"{output.rsplit('_', 1)[0]!r} has the name of a "
                             f"{'joint' if section == 'coordinates' else 'name'} declared in "
                             f"[{section}]; a result names each quantity once: rename one")
    return Problem(
        name=name,
        source=loader.source,
        symbols=dict(loader.symbols),
        parameters=tuple(parameters),
        random_variables=tuple(random_variables),
        coordinates=tuple(coordinates),
        constraints=(),
        outputs=(),
        motion=loader.motion(),
        analysis=loader.analysis("robot"),
        description=description,
        robot=spec,
        correlation=loader.correlation(random_variables),
    )


def _urdf(loader, raw: dict):
    if "urdf" not in raw:
        raise loader.err("robot", None, "the URDF file 'urdf' is required (a path relative to "
                                        "the problem file)")
    urdf = raw["urdf"]
    if not isinstance(urdf, str) or not urdf:
        raise loader.err("robot.urdf", urdf, "expected the path of a URDF file")
    source = Path(loader.source)
    base = source.parent if source.name and not loader.source.startswith("<") else Path()
    path = base / urdf
    robot = read_urdf(path, shown=str(path))
    names = robot.coordinate_names
    bad = [n for n in names if not (n.isidentifier() and n.isascii())]
    if bad:
        raise loader.err("robot.urdf", urdf, f"movable joint(s) {bad} of the URDF are not valid "
                                              "coordinate names (letters, digits and _); rename "
                                              "them in the URDF")
    return robot


def _frames(loader, raw: dict, robot) -> tuple:
    frames = raw.get("frames")
    if frames is None:
        raise loader.err("robot", None, "a kinematic robot problem needs 'frames', the links "
                                        f"whose origin it reports; links: {list(robot.links)}")
    if not isinstance(frames, list) or not frames or not all(isinstance(f, str) for f in frames):
        raise loader.err("robot.frames", frames, "expected a non-empty list of link names")
    for frame in frames:
        if frame not in robot.links:
            raise loader.err("robot.frames", frames, f"{frame!r} is not a link of "
                                                     f"{robot.source}; links: {list(robot.links)}")
    if len(set(frames)) != len(frames):
        raise loader.err("robot.frames", frames, "a link is listed twice")
    return tuple(frames)


def _gravity(loader, raw: dict) -> tuple:
    if "gravity" not in raw:
        return STANDARD_GRAVITY
    value = raw["gravity"]
    if not isinstance(value, list) or len(value) != 3:
        raise loader.err("robot.gravity", value, "expected 3 numbers (m/s², in the root link's "
                                                 "frame), e.g. [0.0, 0.0, -9.81]")
    return tuple(loader.constant("robot.gravity", v) for v in value)


def _driven(loader, robot) -> list:
    """``[coordinates]`` of a kinematic robot problem: every movable joint, driven."""
    raw = loader.table("coordinates", required=True)
    names = list(robot.coordinate_names)
    for key in raw:
        if key not in names:
            raise loader.err(f"coordinates.{key}", None, f"not a movable joint of "
                                                         f"{robot.source}; joints: {names}")
    missing = [n for n in names if n not in raw]
    if missing:
        raise loader.err("[coordinates]", None, f"no motion for joint(s) {missing}; every "
                         "movable joint is driven: joint = { driven = true, value = \"...\" }")
    for key, spec in raw.items():
        if not (isinstance(spec, dict) and spec.get("driven") is True):
            raise loader.err(f"coordinates.{key}", spec, "every joint of a kinematic robot "
                             "problem is driven: { driven = true, value = \"expression of t and "
                             "parameters\" }")
    return loader.coordinates()


def _quantity(loader, key: str, where: str, value, names: dict, forbidden: dict,
              parameters: list, nominal=None) -> tuple:
    """The parameter (and random variable, for a distribution table) ``key``."""
    symbol = sympy.Symbol(key, real=True)
    if key in loader.declared:
        raise loader.err(where, None, f"{key!r} is already declared in "
                                      f"[{loader.declared[key]}]")
    constants = {} if nominal is None else {NOMINAL: sympy.Float(nominal)}
    if isinstance(value, dict):
        dist = loader.distribution(where, value, names=constants)
        if max(abs(dist.mean), dist.std) > MAX_MAGNITUDE:
            raise loader.err(where, value, f"mean or std of magnitude above {MAX_MAGNITUDE:g} "
                                           "(SI units) describes no robot; rescale")
        loader.declared[key], loader.symbols[key] = "robot", symbol
        loader.means[symbol] = dist.mean
        return (Parameter(key, "distribution", symbol, symbol, dist),
                RandomVariable(key, dist, "robot"))
    expr = parse_value(value, {**names, **constants}, where=loader.where(where),
                       forbidden=forbidden)
    values = {loader.symbols[p.name]: p.value for p in parameters}
    with sympy.evaluate(False):
        resolved = expr.xreplace(values)
    number = numeric_value(resolved, loader.means)
    if not math.isfinite(number):
        raise loader.err(where, value, f"its nominal value is not a finite number ({number})")
    if abs(number) > MAX_MAGNITUDE:
        raise loader.err(where, value, f"its nominal value {number:g} is above "
                                       f"{MAX_MAGNITUDE:g} in magnitude (SI units) and describes "
                                       "no robot; rescale")
    loader.declared[key], loader.symbols[key] = "robot", symbol
    kind = "expression" if resolved.free_symbols else "number"
    return Parameter(key, kind, expr, resolved), None


def _uncertain(loader, raw: dict, robot, parameters: list) -> tuple:
    table = raw.get("uncertain", {})
    if not isinstance(table, dict):
        raise loader.err("robot.uncertain", table, "expected a table [robot.uncertain]")
    names = loader.names("germs", "parameters")
    forbidden = loader.forbidden(("germs", "parameters"), time=False,
                                 context="[robot.uncertain]")
    quantities, out, rvs = {}, [], []
    keys = robot.quantity_keys()
    for key, value in table.items():
        where = f'robot.uncertain."{key}"'
        why = robot.check_key(key)
        if why is not None:
            if isinstance(value, dict) and any(isinstance(v, dict) for v in value.values()):
                why += ("; quote keys with dots (\"elbow_joint.origin.z\" = ...): unquoted, "
                        "TOML reads them as nested tables")
            raise loader.err(where, None, why)
        if isinstance(value, str) and any(k in value for k in keys):
            raise loader.err(where, value, "a URDF quantity cannot be used in an expression; "
                             "to tie two quantities together, define a parameter in "
                             "[parameters] and use it in both")
        owner, group, _ = robot.split_key(key)
        if group == "mass" and robot.nominal(key) == 0.0 and not any(
                robot.split_key(k)[:2] == (owner, "inertia") for k in table):
            raise loader.err(where, None, f"link {owner!r} has no mass in the URDF, so its "
                             "inertia cannot be scaled with the mass; give its "
                             f"'{owner}.inertia.*' entries too")
        parameter, rv = _quantity(loader, key, where, value, names, forbidden, parameters,
                                  nominal=robot.nominal(key))
        out.append(parameter)
        if rv is not None:
            rvs.append(rv)
        quantities[key] = loader.symbols[key]
    return quantities, out, rvs


def _payload(loader, raw: dict, robot, parameters: list) -> tuple:
    if "payload" not in raw:
        return (), [], []
    table = raw["payload"]
    if not isinstance(table, dict):
        raise loader.err("robot.payload", table, "expected a table [robot.payload] with "
                                                 f"keys {list(PAYLOAD_KEYS)}")
    extra = [k for k in table if k not in PAYLOAD_KEYS]
    if extra:
        raise loader.err(f"robot.payload.{extra[0]}", None,
                         f"unknown key; expected {list(PAYLOAD_KEYS)}")
    for key in ("link", "mass"):
        if key not in table:
            raise loader.err("robot.payload", table, f"the payload's {key!r} is required")
    link = table["link"]
    if not isinstance(link, str) or link not in robot.links:
        raise loader.err("robot.payload.link", link, f"not a link of {robot.source}; links: "
                                                     f"{list(robot.links)}")
    com = table.get("com", [0.0, 0.0, 0.0])
    if not isinstance(com, list) or len(com) != 3:
        raise loader.err("robot.payload.com", com, "expected 3 entries (m, in the link's frame)")
    names = loader.names("germs", "parameters")
    forbidden = loader.forbidden(("germs", "parameters"), time=False, context="[robot.payload]")
    entries = [("payload.mass", "robot.payload.mass", table["mass"])]
    entries += [(f"payload.com.{a}", f"robot.payload.com[{i}]", com[i])
                for i, a in enumerate(COM_ATTRIBUTES)]
    out, rvs = [], []
    for key, where, value in entries:
        parameter, rv = _quantity(loader, key, where, value, names, forbidden, parameters)
        out.append(parameter)
        if rv is not None:
            rvs.append(rv)
    symbols = [loader.symbols[key] for key, _, _ in entries]
    return (Payload(link, symbols[0], tuple(symbols[1:])),), out, rvs
