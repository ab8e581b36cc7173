"""The control sections of a problem file: ``[dynamics]``, ``[trajectory]``, ``[control]``,
``[time]`` (format: ``docs/problem-files.md``, "Control problems").

A file with ``[control]`` (or ``[trajectory]``, ``[time]``) is a control problem: a
chain given by its bodies or energies, a desired trajectory of its actuated coordinates
and a computed-torque controller. An open chain is fully actuated; in a closed chain
(``[constraints]``) the coordinates written ``{ guess = ... }`` are dependent, follow
from the constraints, and the reduced dynamics drive the actuated ones.
:func:`control_problem` reads it with the helpers of the kinematic
loader (:class:`mbuq.io.problem_file._Loader`), so parameters, germs, names
and messages follow the same rules.
"""

from __future__ import annotations

import numpy as np

from ..model.dynamics import CONTROLLER_MODELS, LAWS, ControlSpec, Dynamics
from ..model.expressions import differentiate, parse_value
from ..model.problem import Coordinate, Problem, TimeGrid
from .dynamics_file import energies, expression, generalized_forces

__all__ = ["CONTROL_SECTIONS", "control_problem", "check_mass_matrix"]

#: Sections that only a control problem may have (besides ``[dynamics]`` itself).
CONTROL_SECTIONS = ("trajectory", "control", "time")
#: Kinematic sections that make no sense for a fully actuated open chain driven by forces.
_KINEMATIC_ONLY = {
    "motion": "a control problem takes its time grid from [time], not [motion]",
}
_CONTROL_KEYS = ("law", "kp", "kd", "ki", "initial_error", "controller_model")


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
    if robot is not None:
        for section in ("constraints", "outputs", "bodies"):
            if section in loader.data:
                raise loader.err(f"[{section}]", None, "a robot's control problem takes its "
                                 "chain and inertias from its URDF")
    elif "dynamics" not in loader.data and "bodies" not in loader.data:
        raise loader.err("[dynamics]", None, "a control problem needs its dynamics: a "
                         "[bodies] section or [dynamics] kinetic (and potential)")
    for section in CONTROL_SECTIONS:
        loader.table(section, required=True)

    coordinates_raw = _coordinates(loader)
    names = list(coordinates_raw)
    velocities = loader.velocities(names, "in [dynamics]")
    q = [loader.symbols[n] for n in names]
    if robot is None:
        kinetic, potential, bodies = energies(loader, q, velocities, parameters)
        forces = generalized_forces(loader, names)
    else:
        _robot_coordinates(loader, names, robot.description)
        kinetic, potential, bodies = None, None, ()
        forces = generalized_forces(loader, names, robot_only=True)
    actuated = [n for n in names if "guess" not in coordinates_raw[n]]
    trajectory = _trajectory(loader, actuated)
    control = _control(loader, len(actuated))
    t = loader.symbols["t"]
    desired = dict(zip(actuated, trajectory))
    coordinates = []
    for coordinate in names:
        if coordinate in desired:
            velocity = differentiate(desired[coordinate], t)
            coordinates.append(Coordinate(coordinate, True, desired[coordinate], velocity,
                                          differentiate(velocity, t)))
        else:
            coordinates.append(Coordinate(coordinate, False, guess=_guess(
                loader, coordinate, coordinates_raw[coordinate]["guess"])))
    constraints = loader.equations("constraints", "constraints")
    outputs = loader.equations("outputs", "outputs")
    velocity_outputs = [e.name for e in outputs if e.expr.free_symbols & set(velocities)]
    if velocity_outputs:
        raise loader.err(f"outputs.{velocity_outputs[0]}", None, "outputs of a control "
                         "problem are functions of the coordinates only (their velocity "
                         "level is reported)")
    loader.check_structure(coordinates, constraints)
    if len(constraints) > len(names) - len(actuated):
        raise loader.err("[constraints]", None, f"{len(constraints)} constraints for "
                         f"{len(names) - len(actuated)} dependent coordinates: a controlled "
                         "closed chain needs independent constraints, one per dependent "
                         "coordinate")
    problem = Problem(
        name=name,
        source=loader.source,
        symbols=dict(loader.symbols),
        parameters=tuple(parameters),
        random_variables=tuple(random_variables),
        coordinates=tuple(coordinates),
        constraints=tuple(constraints),
        outputs=tuple(outputs),
        motion=TimeGrid(control.start, control.stop, control.steps),
        analysis=loader.analysis("control"),
        description=description,
        dynamics=Dynamics(kinetic, potential, tuple(forces), tuple(velocities),
                          tuple(trajectory), bodies),
        control=control,
        robot=robot,
        correlation=loader.correlation(random_variables),
    )
    check_mass_matrix(loader, problem)
    return problem


# -- sections ------------------------------------------------------------------------
def _coordinates(loader) -> dict:
    """``{name: spec}``: ``{}`` (or ``{ driven = true }``) for an actuated coordinate,
    ``{ guess = ... }`` for a dependent one of a closed chain."""
    raw = loader.table("coordinates", required=True)
    if not raw:
        raise loader.err("[coordinates]", None, "declare at least one coordinate")
    closed = "constraints" in loader.data
    dependent = " or { guess = ... } (a dependent one)" if closed else ""
    for name, spec in raw.items():
        key = f"coordinates.{name}"
        if not isinstance(spec, dict):
            raise loader.err(key, spec, "expected {} (an actuated coordinate, which follows "
                                        f"its [trajectory]){dependent}")
        allowed = ("guess",) if closed and "guess" in spec else ("driven",)
        extra = [k for k in spec if k not in allowed]
        if extra or spec.get("driven", True) is not True:
            raise loader.err(key, spec, f"unexpected keys {sorted(spec)}: in a control problem "
                             f"write {name} = {{}} for an actuated coordinate (the motion comes "
                             f"from [trajectory] and the controller){dependent}")
        loader.declare("coordinates", name)
    if all("guess" in spec for spec in raw.values()):
        raise loader.err("[coordinates]", None, "no actuated coordinate: write at least one "
                                                "as name = {}")
    return raw


def _guess(loader, name: str, value):
    return parse_value(value, loader.names("parameters"),
                       where=loader.where(f"coordinates.{name}.guess"),
                       forbidden=loader.forbidden(("parameters",), False, "guesses"))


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


def _trajectory(loader, names: list) -> list:
    raw = loader.table("trajectory")
    extra = [k for k in raw if k not in names]
    if extra:
        raise loader.err(f"trajectory.{extra[0]}", None,
                         f"unknown or dependent coordinate; expected one of the actuated "
                         f"{names}")
    missing = [n for n in names if n not in raw]
    if missing:
        raise loader.err("[trajectory]", None, f"no desired trajectory for coordinate(s) "
                                               f"{missing}; give one expression in t for each")
    return [expression(loader, f"trajectory.{n}", raw[n], (), True, "desired trajectories")
            for n in names]


def _vector(loader, key: str, value, n: int, positive: bool = False,
            nonnegative: bool = False) -> np.ndarray:
    """A list of ``n`` numbers (or one number for all coordinates)."""
    items = value if isinstance(value, list) else [value] * n
    if isinstance(value, list) and len(value) != n:
        raise loader.err(key, value, f"expected a list of {n} numbers (one per actuated "
                                     f"coordinate), got {len(value)}")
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


def check_mass_matrix(loader, problem: Problem) -> None:
    """M must be free of velocities and, for an open chain, positive definite along q_d at
    the nominal values (a closed chain's reduced M is checked along its solved motion, by
    the model)."""
    model = problem.dynamics_model
    velocity = model.velocity_dependent_mass
    if velocity:
        key, value = (("bodies", None) if problem.dynamics.bodies
                      else ("dynamics.kinetic", str(problem.dynamics.kinetic)))
        raise loader.err(key, value,
                         f"the mass matrix ∂²T/∂q̇² depends on {[str(v) for v in velocity]}; "
                         "the kinetic energy must be quadratic in the velocities")
    key = ("robot.urdf" if problem.robot is not None
           else "bodies" if problem.dynamics.bodies else "dynamics.kinetic")
    nominal = problem.nominal_parameters
    found = model.violations(nominal[None, :])[0]
    if problem.robot is None:
        checks = ((key, found),)
    else:
        checks = ((key, model.fixed_violations()),
                  ("robot.uncertain", [w for w in found if not w.startswith("payload")]),
                  ("robot.payload.mass", [w for w in found if w.startswith("payload")]))
    for where, wrong in checks:
        if wrong:
            raise loader.err(where, None, f"unphysical at the nominal parameters: "
                                          f"{'; '.join(wrong)}")
    if problem.constraints or problem.control is None:
        return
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
