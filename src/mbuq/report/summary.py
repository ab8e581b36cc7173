"""Plain-text descriptions of a problem and of a kinematic solution (``mbuq check``)."""

from __future__ import annotations

import numpy as np
import sympy

from ..status import Status

__all__ = ["describe_problem", "describe_derivation", "describe_solution", "describe_control",
           "describe_closed_loop", "describe_robot", "describe_frames"]


def _num(x) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.10g}"


def _expr(e) -> str:
    # full_prec=False: Floats print as "0.2", not sympy's 15-digit "0.200000000000000".
    return sympy.sstr(e, full_prec=False)


def _value(e) -> str:
    return _num(float(e)) if not e.free_symbols else _expr(e)


def describe_problem(problem) -> str:
    """The parsed problem: parameters, random variables, coordinates, equations, DOF."""
    lines = [f"Problem: {problem.name}", f"File: {problem.source}", ""]
    nominal = problem.nominal_parameters
    lines.append(f"Parameters ({len(problem.parameters)}), SI units:")
    for p, value in zip(problem.parameters, nominal):
        if p.kind == "number":
            lines.append(f"  {p.name} = {_num(value)}")
        elif p.kind == "distribution":
            d = p.distribution
            lines.append(f"  {p.name} ~ {d!r}   (random variable; mean {_num(d.mean)}, "
                         f"std {_num(d.std)})")
        else:
            lines.append(f"  {p.name} = {_expr(p.definition)}   (nominal {_num(value)})")
    lines.append("")
    lines.append(f"Random variables ({len(problem.random_variables)}), in sampling order:")
    correlated = set(problem.inputs.correlated)
    for rv in problem.random_variables:
        family = "hermite (its Nataf germ)" if rv.name in correlated else rv.distribution.family
        lines.append(f"  {rv.name} ~ {rv.distribution!r}   [{rv.section}], "
                     f"polynomials: {family}")
    for copula in problem.correlation:
        rows = "; ".join(" ".join(f"{v:g}" for v in row) for row in copula.matrix)
        lines.append(f"  Gaussian copula over {list(copula.variables)}: correlation of the "
                     f"normal scores [{rows}]")
    if not problem.random_variables:
        lines.append("  (none: the problem is deterministic)")
    lines.append("")
    lines.append(f"Coordinates ({len(problem.coordinates)}):")
    actuated = problem.driven_names
    for c in problem.coordinates:
        if problem.is_control and c.driven:
            lines.append(f"  {c.name}: actuated, desired q_d(t) = "
                         f"{_value(problem.dynamics.trajectory[actuated.index(c.name)])}")
        elif c.driven:
            lines.append(f"  {c.name}: driven, value = {_value(c.value)}, velocity = "
                         f"{_value(c.velocity)}, acceleration = {_value(c.acceleration)}")
        else:
            lines.append(f"  {c.name}: dependent, guess = {_value(c.guess)}")
    if problem.constraints:
        lines.append("")
        lines.append(f"Constraints ({len(problem.constraints)}), each = 0:")
        lines.extend(f"  {e.name}: {e.text}" for e in problem.constraints)
    if problem.outputs:
        lines.append("")
        lines.append(f"Outputs ({len(problem.outputs)}):")
        lines.extend(f"  {e.name} = {e.text}" for e in problem.outputs)
    if problem.dynamics is not None and problem.dynamics.bodies:
        lines.append("")
        lines += _body_lines(problem)
    lines.append("")
    if problem.is_control and not problem.constraints:
        lines.append(f"Degrees of freedom: {len(problem.coordinates)}, all actuated "
                     "(computed torque control)")
        return "\n".join(lines + _analysis_lines(problem))
    if problem.is_control:
        lines.append(f"Degrees of freedom: {len(problem.coordinates)} coordinates - "
                     f"{len(problem.constraints)} constraints = {problem.dof} (closed chain; "
                     f"actuated: {', '.join(actuated)}; dependent: "
                     f"{', '.join(problem.dependent_names)}; computed torque control on "
                     "the reduced dynamics)")
        return "\n".join(lines + _analysis_lines(problem))
    chain = "open chain" if problem.is_open_chain else "closed chain"
    independent = len(problem.constraints) - problem.redundant
    redundant = (f" ({len(problem.constraints)} constraints, {problem.redundant} redundant: "
                 "solved by least squares, their consistency checked by the residual)"
                 if problem.redundant else "")
    counted = f"{independent} independent constraints" if problem.redundant else \
        f"{independent} constraints"
    lines.append(f"Degrees of freedom: {len(problem.coordinates)} coordinates - "
                 f"{counted} = {problem.dof}{redundant} ({chain}; "
                 f"driven: {', '.join(problem.driven_names) or 'none'}; dependent: "
                 f"{', '.join(problem.dependent_names) or 'none'})")
    if problem.motion is not None:
        m = problem.motion
        lines.append(f"Motion: t from {_num(m.start)} s to {_num(m.stop)} s, {m.steps} points")
    return "\n".join(lines + _analysis_lines(problem))


def _body_lines(problem) -> list:
    """The bodies of ``[bodies]`` and the gravity their potential energy uses."""
    bodies = problem.dynamics.bodies
    lines = [f"Bodies ({len(bodies)}), {'spatial' if bodies[0].spatial else 'planar'}:"]
    for body in bodies:
        com = ", ".join(_expr(c) for c in body.com)
        turn = ("rotation R" if body.spatial else f"angle {_expr(body.orientation)}")
        inertia = ("a 3x3 matrix" if body.spatial else _expr(body.inertia))
        lines.append(f"  {body.name}: mass {_expr(body.mass)} kg, com [{com}] m, {turn}, "
                     f"inertia {inertia} kg m²")
    if not problem.is_control:
        lines.append("  reports the driving force of every driven coordinate (level force)"
                     + (" and the constraint reactions (level reaction)"
                        if problem.constraints else ""))
    return lines


def describe_dynamics(model, solution) -> str:
    """The nominal driving forces and constraint reactions of a kinematic problem with
    dynamics, at the first and last time points (``model`` a KinematicChain)."""
    lines = ["Nominal inverse dynamics (forces N or N m, conjugate to each driven "
             "coordinate; reactions per constraint):", f"  {'name':<24} {'t':>8} {'value':>16}"]
    times = np.zeros(1) if model.times is None else model.times
    names = model.quantities
    for j in sorted({0, times.size - 1}):
        for level in ("force", "reaction"):
            if level not in model.levels:
                continue
            shown = model.quantity_set.forces if level == "force" else \
                model.quantity_set.reactions
            for name in shown:
                value = solution.values[level][names.index(name), j, 0]
                lines.append(f"  {level + ' ' + name:<24} {_num(times[j]):>8} "
                             f"{_num(value):>16}")
    return "\n".join(lines)


def _analysis_lines(problem) -> list:
    if not problem.analysis:
        return []
    return ["Analysis defaults: " + ", ".join(f"{k} = {v!r}" for k, v in problem.analysis.items())]


def _matrix(title: str, matrix, rows, cols) -> list:
    lines = [f"  {title}:"]
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            entry = matrix[i, j]
            if entry != 0:
                lines.append(f"    [{r}, {c}] = {_expr(entry)}")
    if len(lines) == 1:
        lines.append("    (all zero)")
    return lines


def describe_derivation(problem) -> str:
    """The derived Jacobians and acceleration terms."""
    sm = problem.symbolic
    lines = ["Derived equations (q' = dq/dt):"]
    cons, outs = problem.constraint_names, problem.output_names
    if cons:
        lines += _matrix("Phi_u = dPhi/du", sm.phi_u, cons, problem.dependent_names)
        lines += _matrix("Phi_v = dPhi/dv", sm.phi_v, cons, problem.driven_names)
        lines.append("  (Phi_q q')_q q':")
        lines += [f"    [{r}] = {_expr(sm.gamma[i])}" for i, r in enumerate(cons)]
    if outs:
        lines += _matrix("Psi_q = dPsi/dq", sm.psi_q, outs, problem.coordinate_names)
        if sm.velocity_outputs:  # outputs in the velocities: Ż = Ψ_q q̇ + Ψ_q' q̈
            lines += _matrix("Psi_q' = dPsi/dq'", sm.psi_qd, outs, problem.coordinate_names)
        lines.append("  (Psi_q q')_q q':" + (" (not for outputs in the velocities, which have "
                                              "no acceleration level)"
                                              if sm.velocity_outputs else ""))
        lines += [f"    [{r}] = {_expr(sm.psi_gamma[i])}" for i, r in enumerate(outs)
                  if i not in sm.velocity_outputs]
    if not (cons or outs):
        lines.append("  (no constraints and no outputs)")
    return "\n".join(lines)


def describe_solution(result, index=0) -> str:
    """A table of position, velocity and acceleration at one time point of a single solve."""
    at = (index,) if result.time is not None else ()
    when = f" at t = {_num(result.time[index])} s" if result.time is not None else ""
    lines = [f"Nominal solution{when} (SI units: rad or m, per s, per s^2):",
             f"  {'name':<12} {'position':>16} {'velocity':>16} {'acceleration':>16}"]
    status = np.asarray(result.status)[at]
    for name in result.coordinate_names + result.output_names:
        p, v, a = (np.asarray(x)[at] for x in result[name])
        # A solved output without an acceleration is one in the velocities: not reported.
        shown = "-" if np.isnan(a) and int(status) == Status.OK else _num(a)
        lines.append(f"  {name:<12} {_num(p):>16} {_num(v):>16} {shown:>16}")
    lines.append(f"  status: {Status(int(status)).reason}; Newton-Raphson iterations: "
                 f"{int(np.asarray(result.iterations)[at])}")
    return "\n".join(lines)


def describe_robot(problem) -> str:
    """The URDF of a robot problem: joints, frames, uncertain quantities, payload, gravity."""
    spec = problem.robot
    robot = spec.description
    lines = [f"Robot {robot.name!r} from {robot.source}: root link {robot.root!r}, "
             f"{len(robot.movable_joints)} movable joints (base to tip):"]
    for joint in robot.movable_joints:
        axis = ", ".join(_num(a) for a in joint.axis)
        lines.append(f"  {joint.name}: {joint.type}, axis [{axis}], {joint.parent} -> "
                     f"{joint.child}")
    fixed = [j.name for j in robot.joints if not j.movable]
    if fixed:
        lines.append(f"  fixed joints (merged): {', '.join(fixed)}")
    if spec.quantities:
        lines.append("Uncertain URDF quantities (URDF value -> parameter):")
        lines += [f"  {key}: {_num(robot.nominal(key))} -> {key}" for key in spec.quantities]
    for payload in spec.payloads:
        com = ", ".join(_expr(c) for c in payload.com)
        lines.append(f"Payload on {payload.link}: mass {_expr(payload.mass)} kg at [{com}] m")
    lines.append(f"Gravity: [{', '.join(_num(g) for g in spec.gravity)}] m/s² (root frame)")
    if spec.frames:
        lines.append(f"Frames reported: {', '.join(spec.frames)} (outputs "
                     f"{', '.join(spec.output_names)})")
    return "\n".join(lines)


def describe_frames(model, solution) -> str:
    """Nominal frame outputs of a robot problem at the first and last time points."""
    names = model.quantities
    lines = ["Nominal solution (SI units: m, m/s, m/s²; rad, rad/s, rad/s²):",
             f"  {'name':<24} {'t':>8} {'position':>16} {'velocity':>16} "
             f"{'acceleration':>16}"]
    times = np.zeros(1) if model.times is None else model.times
    for j in sorted({0, times.size - 1}):
        for i, name in enumerate(names):
            row = [_num(solution.values[level][i, j, 0]) for level in model.levels]
            lines.append(f"  {name:<24} {_num(times[j]):>8} {row[0]:>16} {row[1]:>16} "
                         f"{row[2]:>16}")
    return "\n".join(lines)


def describe_control(problem) -> str:
    """Equations of motion M(q) q̈ + N(q, q̇) = f and the controller of a control problem."""
    model = problem.dynamics_model
    control = problem.control
    names = problem.coordinate_names
    if problem.robot is not None:
        lines = [describe_robot(problem), "",
                 "Equations of motion M(q) q'' + N(q, q') = f from the URDF (M by the "
                 "composite-rigid-body algorithm, N by recursive Newton-Euler)."]
        if any(f != 0 for f in problem.dynamics.forces):
            lines.append("  friction Q (N = N_URDF - Q): " + ", ".join(
                f"{n}: {_expr(f)}" for n, f in zip(names, problem.dynamics.forces)))
    else:
        lines = ["Equations of motion M(q) q'' + N(q, q') = f (Lagrange), q' written "
                 "<name>_dot:"]
        lines += _matrix("M", model.mass_matrix, names, names)
        lines.append("  N:")
        lines += [f"    [{r}] = {_expr(model.bias_vector[i])}" for i, r in enumerate(names)]
        if problem.constraints:
            lines.append("  reduced to the actuated coordinates by coordinate partitioning: "
                         "M_r = R^T M R, N_r = R^T (M c + N), q' = R v', R = [-Phi_u^-1 "
                         "Phi_v; I]")
    lines.append("")
    lines.append(f"Controller: {control.law}, f = M(q)(q_d'' - w) + N(q, q'), "
                 "w = -Kd e' - Kp e" + (" - Ki int(e)" if control.integral else "")
                 + ", e = q_d - q")
    for label, gains in (("Kp", control.kp), ("Kd", control.kd), ("Ki", control.ki)):
        if label != "Ki" or control.integral:
            lines.append(f"  {label} = [{', '.join(_num(g) for g in gains)}]")
    lines.append(f"  e(0) = [{', '.join(_num(e) for e in control.initial_error)}]; "
                 f"controller model: {control.controller_model}")
    lines.append(f"  time: {_num(control.start)} s to {_num(control.stop)} s, "
                 f"{control.steps} points")
    return "\n".join(lines)


def describe_closed_loop(problem, loop) -> str:
    """Nominal closed-loop motion and driving forces at the first and last time points."""
    lines = ["Nominal closed loop (SI units: rad or m, per s; forces N or N m):",
             f"  {'name':<12} {'t':>8} {'position':>16} {'velocity':>16} {'error':>16} "
             f"{'force':>16}"]
    levels = loop.levels()
    names = problem.driven_names + problem.dependent_names + problem.output_names
    for j in (0, loop.time.size - 1):
        for i, name in enumerate(names):
            force = levels["force"][0, j, i]
            lines.append(f"  {name:<12} {_num(loop.time[j]):>8} "
                         f"{_num(levels['position'][0, j, i]):>16} "
                         f"{_num(levels['velocity'][0, j, i]):>16} "
                         f"{_num(levels['error'][0, j, i]):>16} "
                         f"{'-' if np.isnan(force) else _num(force):>16}")
    return "\n".join(lines)
