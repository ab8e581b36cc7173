"""The control sections of a problem file: ``[dynamics]``, ``[trajectory]``, ``[control]``,
``[time]`` (format: ``docs/problem-files.md``, "Control problems").

A file with ``[dynamics]`` is a control problem: a fully actuated open chain
given by its energies, a desired trajectory q_d(t) and a computed-torque
controller. :func:`control_problem` reads it with the helpers of the kinematic
loader (:class:`mbuq.io.problem_file._Loader`), so parameters, germs, names
and messages follow the same rules.
"""

from __future__ import annotations

import numpy as np
import sympy

from ..model.dynamics import CONTROLLER_MODELS, LAWS, ControlSpec, Dynamics
from ..model.expressions import differentiate, parse_value
from ..model.problem import Coordinate, Problem, TimeGrid

__all__ = ["CONTROL_SECTIONS", "control_problem", "refuse_control_sections"]

#: Sections that only a control problem may have (besides ``[dynamics]`` itself).
CONTROL_SECTIONS = ("trajectory", "control", "time")
#: Kinematic sections that make no sense for a fully actuated open chain driven by forces.
_KINEMATIC_ONLY = {
    "constraints": "control problems are fully actuated open chains: closed-chain "
                   "[constraints] are not supported with [dynamics]",
    "outputs": "[outputs] are not supported with [dynamics]; the results are the joint "
               "motion, the tracking error and the driving forces",
    "motion": "a control problem takes its time grid from [time], not [motion]",
}
_DYNAMICS_KEYS = ("kinetic", "potential", "forces")
_CONTROL_KEYS = ("law", "kp", "kd", "ki", "initial_error", "controller_model")


def refuse_control_sections(loader) -> None:
    """In a kinematic file (no ``[dynamics]``), refuse the control-only sections."""
    for name in CONTROL_SECTIONS:
        if name in loader.data:
            raise loader.err(f"[{name}]", None, "this section belongs to a control problem, "
                                                "which needs a [dynamics] section")


def control_problem(loader, name: str, description: str) -> Problem:
    """Read a control problem with ``loader`` (a ``_Loader``); see the module docstring."""
    random_variables = loader.germs()
    parameters, param_rvs = loader.parameters()
    return control_problem_from(loader, name, description, parameters,
                                random_variables + param_rvs)


def control_problem_from(loader, name: str, description: str, parameters: list,
                         random_variables: list, robot=None) -> Problem:
    """The control problem of ``loader``'s file, its parameters already read; with a
    ``robot`` (:class:`~mbuq.model.robot_spec.RobotSpec`) the dynamics are its URDF's,
    and ``[dynamics]`` may give only ``forces``."""
    for section, reason in _KINEMATIC_ONLY.items():
        if section in loader.data:
            raise loader.err(f"[{section}]", None, reason)
    required = CONTROL_SECTIONS if robot is not None else ("dynamics",) + CONTROL_SECTIONS
    for section in required:
        loader.table(section, required=True)

    names = _coordinates(loader)
    velocities = loader.velocities(names, "in [dynamics]")
    if robot is None:
        kinetic, potential, forces = _dynamics(loader, names)
    else:
        _robot_coordinates(loader, names, robot.description)
        kinetic, potential, forces = None, None, _forces(loader, names, robot_only=True)
    trajectory = _trajectory(loader, names)
    control = _control(loader, len(names))
    t = loader.symbols["t"]
    coordinates = []
    for coordinate, q_d in zip(names, trajectory):
        velocity = differentiate(q_d, t)
        coordinates.append(Coordinate(coordinate, True, q_d, velocity,
                                      differentiate(velocity, t)))
    problem = Problem(
        name=name,
        source=loader.source,
        symbols=dict(loader.symbols),
        parameters=tuple(parameters),
        random_variables=tuple(random_variables),
        coordinates=tuple(coordinates),
        constraints=(),
        outputs=(),
        motion=TimeGrid(control.start, control.stop, control.steps),
        analysis=loader.analysis("control"),
        description=description,
        dynamics=Dynamics(kinetic, potential, tuple(forces), tuple(velocities),
                          tuple(trajectory)),
        control=control,
        robot=robot,
    )
    _check_mass_matrix(loader, problem)
    return problem


# -- sections ------------------------------------------------------------------------
def _coordinates(loader) -> list:
    raw = loader.table("coordinates", required=True)
    if not raw:
        raise loader.err("[coordinates]", None, "declare at least one coordinate")
    for name, spec in raw.items():
        key = f"coordinates.{name}"
        if not isinstance(spec, dict):
            raise loader.err(key, spec, "expected {} (every coordinate of a control problem is "
                                        "actuated and follows its [trajectory])")
        if spec:
            raise loader.err(key, spec, f"unexpected keys {sorted(spec)}: in a control problem "
                                        f"write {name} = {{}}; the motion comes from "
                                        "[trajectory] and the controller")
        loader.declare("coordinates", name)
    return list(raw)


def _expression(loader, key: str, value, allowed: tuple, time: bool, context: str):
    if not isinstance(value, (str, int, float)) or isinstance(value, bool):
        raise loader.err(key, value, "expected an expression string")
    if isinstance(value, str):
        # Energies are long: TOML multi-line strings are welcome, line breaks are spaces.
        value = " ".join(value.split())
    return parse_value(value, loader.names(*allowed, time=time), where=loader.where(key),
                       forbidden=loader.forbidden(allowed, time, context))


def _dynamics(loader, names: list):
    raw = loader.table("dynamics")
    extra = [k for k in raw if k not in _DYNAMICS_KEYS]
    if extra:
        raise loader.err(f"dynamics.{extra[0]}", None,
                         f"unknown key; expected {list(_DYNAMICS_KEYS)}")
    if "kinetic" not in raw:
        raise loader.err("dynamics", raw, "the kinetic energy 'kinetic' is required")
    kinetic = _expression(loader, "dynamics.kinetic", raw["kinetic"],
                          ("coordinates", "velocities", "parameters"), False,
                          "the kinetic energy")
    potential = _expression(loader, "dynamics.potential", raw.get("potential", 0),
                            ("coordinates", "parameters"), False, "the potential energy")
    return kinetic, potential, _forces(loader, names)


def _robot_coordinates(loader, names: list, robot) -> None:
    """The coordinates of a robot control problem are its movable joints, all of them."""
    joints = list(robot.coordinate_names)
    unknown = [n for n in names if n not in joints]
    if unknown:
        raise loader.err(f"coordinates.{unknown[0]}", None,
                         f"not a movable joint of {robot.source}; joints: {joints}")
    missing = [n for n in joints if n not in names]
    if missing:
        raise loader.err("[coordinates]", None, f"joint(s) {missing} of {robot.source} are "
                         "missing; list every movable joint as joint = {}")


def _forces(loader, names: list, robot_only: bool = False) -> list:
    """``[dynamics] forces`` (friction), one expression per coordinate (0 if not given);
    for a robot, the only key ``[dynamics]`` may have."""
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
    forces = []
    for coordinate, _value in forces_raw.items():
        if coordinate not in names:
            raise loader.err(f"dynamics.forces.{coordinate}", None,
                             f"unknown coordinate; expected one of {names}")
    for coordinate in names:
        if coordinate in forces_raw:
            forces.append(_expression(loader, f"dynamics.forces.{coordinate}",
                                      forces_raw[coordinate],
                                      ("coordinates", "velocities", "parameters"), False,
                                      "generalized forces"))
        else:
            forces.append(sympy.Integer(0))
    return forces


def _trajectory(loader, names: list) -> list:
    raw = loader.table("trajectory")
    extra = [k for k in raw if k not in names]
    if extra:
        raise loader.err(f"trajectory.{extra[0]}", None,
                         f"unknown coordinate; expected one of {names}")
    missing = [n for n in names if n not in raw]
    if missing:
        raise loader.err("[trajectory]", None, f"no desired trajectory for coordinate(s) "
                                               f"{missing}; give one expression in t for each")
    return [_expression(loader, f"trajectory.{n}", raw[n], (), True, "desired trajectories")
            for n in names]


def _vector(loader, key: str, value, n: int, positive: bool = False,
            nonnegative: bool = False) -> np.ndarray:
    """A list of ``n`` numbers (or one number for all coordinates)."""
    items = value if isinstance(value, list) else [value] * n
    if isinstance(value, list) and len(value) != n:
        raise loader.err(key, value, f"expected a list of {n} numbers (one per coordinate), "
                                     f"got {len(value)}")
    out = np.array([loader.constant(key, v) for v in items], dtype=float)
    if positive and not np.all(out > 0):
        raise loader.err(key, value, "expected positive gains (the error dynamics "
                                     "ë + K_d ė + K_p e = 0 is stable only then)")
    if nonnegative and not np.all(out >= 0):
        raise loader.err(key, value, "expected non-negative gains")
    return out


def _control(loader, n: int) -> ControlSpec:
    raw = loader.table("control")
    extra = [k for k in raw if k not in _CONTROL_KEYS]
    if extra:
        raise loader.err(f"control.{extra[0]}", None,
                         f"unknown key; expected {list(_CONTROL_KEYS)}")
    law = raw.get("law")
    if law is None:
        raise loader.err("control", raw, f"the control law 'law' is required; expected one of "
                                         f"{list(LAWS)}")
    if law not in LAWS:
        raise loader.err("control.law", law, f"unknown control law; expected one of {list(LAWS)}")
    for gain in ("kp", "kd"):
        if gain not in raw:
            raise loader.err("control", raw, f"the gains {gain!r} are required")
    kp = _vector(loader, "control.kp", raw["kp"], n, positive=True)
    kd = _vector(loader, "control.kd", raw["kd"], n, positive=True)
    ki = (_vector(loader, "control.ki", raw["ki"], n, nonnegative=True) if "ki" in raw
          else np.zeros(n))
    unstable = np.flatnonzero(ki >= kd * kp)
    if unstable.size:
        i = int(unstable[0])
        raise loader.err("control.ki", raw["ki"], f"coordinate {i}: the error dynamics "
                         "e''' + kd ë + kp ė + ki e = 0 is unstable unless ki < kd·kp "
                         f"(Routh-Hurwitz), got ki={ki[i]:g}, kd·kp={kd[i] * kp[i]:g}")
    initial = (_vector(loader, "control.initial_error", raw["initial_error"], n)
               if "initial_error" in raw else np.zeros(n))
    model = raw.get("controller_model", "plant")
    if model not in CONTROLLER_MODELS:
        raise loader.err("control.controller_model", model,
                         f"unknown controller model; expected one of {list(CONTROLLER_MODELS)}")
    start, stop, steps = _time(loader)
    return ControlSpec(law, kp, kd, ki, initial, model, start, stop, steps)


def _time(loader):
    grid = loader.time_grid("time", loader.table("time"))
    return grid.start, grid.stop, grid.steps


def _check_mass_matrix(loader, problem: Problem) -> None:
    """M must be free of velocities and positive definite along q_d at the nominal values."""
    model = problem.dynamics_model
    velocity = model.velocity_dependent_mass
    if velocity:
        raise loader.err("dynamics.kinetic", str(problem.dynamics.kinetic),
                         f"the mass matrix ∂²T/∂q̇² depends on {[str(v) for v in velocity]}; "
                         "the kinetic energy must be quadratic in the velocities")
    key = "dynamics.kinetic" if problem.robot is None else "robot.urdf"
    nominal = problem.nominal_parameters
    found = model.violations(nominal[None, :])[0]
    for where, wrong in ((key, model.fixed_violations()),
                         ("robot.uncertain", [w for w in found if not w.startswith("payload")]),
                         ("robot.payload.mass", [w for w in found if w.startswith("payload")])):
        if wrong:
            raise loader.err(where, None, f"unphysical at the nominal parameters: "
                                          f"{'; '.join(wrong)}")
    times = problem.control.time
    q_d = model.desired(times)[:, 0]
    mass = model.mass.numpy(q_d, nominal)
    if not np.all(np.isfinite(mass)):
        bad = int(np.flatnonzero(~np.isfinite(mass).all(axis=(1, 2)))[0])
        raise loader.err(key, None, f"the mass matrix is not finite at "
                                    f"t={times[bad]:g} s on the trajectory")
    eig = np.linalg.eigvalsh(0.5 * (mass + np.swapaxes(mass, 1, 2)))
    bad = np.flatnonzero(eig.min(axis=1) <= 1e-12 * np.maximum(eig.max(axis=1), 1.0))
    if bad.size:
        k = int(bad[0])
        shown = ", ".join(f"{c}={v:.6g}" for c, v in zip(problem.coordinate_names, q_d[k]))
        raise loader.err(key, None,
                         "the mass matrix is not positive definite at the nominal "
                         f"parameters on the trajectory, t={times[k]:g} s ({shown}); every "
                         "coordinate must carry inertia")
