"""Polynomial chaos for computed torque control: intrusive Galerkin and NISP.

Both settings of ``[control] controller_model`` (SEED-NOTES §5):

``plant`` — the controller uses the plant's own (uncertain) parameters, so the
error obeys ë + K_d ė + K_p e = 0 for every parameter value: the motion q(t)
is deterministic and only the forces are random,

    f̃(t, ζ) = M(q; s̃)(q̈_d - w) + N(q, q̇; s̃).

``galerkin`` (default ``motion="closed-form"``) takes q(t) from the closed
form of the error equation (:mod:`mbuq.control.closed_form`) and evaluates the
generated M and N kernels on the polynomial chaos expansions s̃ of the
parameters with the intrusive arithmetic of :mod:`mbuq.pce.algebra`: sums are
exact, products of random values are Galerkin products (the exact projection
of the product of truncated expansions), cos/sin act on the deterministic q.
The forces are polynomials in masses and lengths, so at an order at least their
degree the expansion is exact to rounding. ``motion="galerkin"`` instead runs
the stochastic Galerkin state system below with the plant as controller, and
shows the motion's variance vanishing intrusively.

``nominal`` — the controller uses the parameters' means s̄; the motion is
random. ``galerkin`` integrates the stochastic Galerkin system of the state
coefficients: with y(t, ζ) ≈ Σ_m Y_m(t) Λ_m(ζ), y = [q, q̇(, ∫e)],

    dY_m/dt = ⟨F(t, y(·), s̃), Λ_m⟩ / c_m²,    Y_m(0) = y(0) δ_m0,

where F is the closed-loop right-hand side (plant with s̃, controller with
s̄, :class:`~mbuq.control.simulate.ClosedLoopModel`). The projection ⟨·, Λ_m⟩
is computed by quadrature: the state is evaluated from its coefficients at the
nodes of :func:`mbuq.pce.algebra.projection_grid` (2p + 1 Gauss nodes per
variable, exact to degree 4p + 1), F is evaluated there on the whole node
batch and projected back. This is the Galerkin system with its inner products
computed by quadrature (rather than the PC arithmetic, which would truncate
every intermediate product and divide through a block Galerkin solve for q̈).
It is one ODE of n_terms·len(y) unknowns, integrated with the same
``solve_ivp`` settings as the deterministic loop (:data:`~mbuq.control.simulate.SOLVER`).
The forces f = M(q; s̄)(q̈_d - w) + N(q, q̇; s̄) are evaluated at the nodes
from the state and projected the same way.

``nisp`` — non-intrusive spectral projection: the deterministic closed loop
is integrated at every node of a tensor Gauss grid (default: the same
projection grid) as one batch, and positions, velocities, errors and forces
are projected onto the basis.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ConvergenceError, NonPhysicalParameterError
from ..pce import Basis, PolynomialChaos
from ..pce.algebra import projection_grid
from ..pce.projection import projection_operator
from ..uq.spectral import check_order, quadrature_grid
from .closed_form import plant_motion
from .result import pce_result
from .simulate import SOLVER, ClosedLoopModel, simulate

__all__ = ["galerkin", "nisp", "plant_forces_pc"]


def _setting(problem, controller_model):
    model = controller_model or problem.control.controller_model
    if model not in ("plant", "nominal"):
        raise ValueError(f"unknown controller_model {model!r}; expected 'plant' or 'nominal'")
    return model


def _basis(problem, order) -> Basis:
    if not problem.random_variables:
        raise ValueError(f"problem {problem.name!r} has no random variables: nothing to "
                         "propagate")
    return Basis(list(problem.distributions), check_order(order))


def _deterministic(values: np.ndarray, basis: Basis) -> np.ndarray:
    out = np.zeros((basis.n_terms,) + values.shape)
    out[0] = values
    return out


def plant_forces_pc(problem, basis: Basis, motion: dict) -> np.ndarray:
    """Coefficients ``(n_terms, n_t, n)`` of f̃ along a deterministic motion, by PC arithmetic.

    Parameters
    ----------
    problem : mbuq.model.Problem
    basis : Basis
        Over the problem's random variables.
    motion : dict
        ``q``, ``qd``, ``qdd`` of shape ``(n_t, n)`` (in the plant setting
        q̈ = q̈_d - w).
    """
    random = [PolynomialChaos.variable(basis, j) for j in range(basis.n_vars)]
    s = problem.kernels.parameters(random)  # list of expansions, parameter order
    model = problem.dynamics_model
    n = len(problem.coordinates)
    q = [motion["q"][:, i] for i in range(n)]
    qd = [motion["qd"][:, i] for i in range(n)]
    qdd = motion["qdd"]
    mass = model.mass(q, s)
    bias = model.bias(q, qd, s)
    forces = []
    for i in range(n):
        f = bias[i]
        for j in range(n):
            f = f + mass[i][j] * qdd[:, j]
        forces.append(np.broadcast_to(f, qdd.shape[:1]) if isinstance(f, PolynomialChaos)
                      else PolynomialChaos.constant(np.broadcast_to(f, qdd.shape[:1]), basis))
    return np.stack([f.coefficients for f in forces], axis=-1)


def galerkin(problem, *, order: int = 3, controller_model=None, motion=None, solver=None,
             **unused):
    """Intrusive polynomial chaos for a control problem; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    order : int
        Total order of the expansion.
    controller_model : {"plant", "nominal"}, optional
        Overrides the file's ``[control] controller_model``.
    motion : {"closed-form", "galerkin"}, optional
        Plant setting only: where the deterministic motion comes from
        (default ``"closed-form"``). The nominal setting always integrates the
        Galerkin state system.
    solver : dict, optional
        ``solve_ivp`` settings overriding :data:`~mbuq.control.simulate.SOLVER`.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    setting = _setting(problem, controller_model)
    basis = _basis(problem, order)
    if motion is None:
        motion = "closed-form" if setting == "plant" else "galerkin"
    if motion not in ("closed-form", "galerkin"):
        raise ValueError(f"unknown motion {motion!r} for galerkin; expected 'closed-form' "
                         "or 'galerkin'")
    extra = {"controller_model": setting, "motion": motion}
    if motion == "closed-form":
        if setting != "plant":
            raise ValueError("motion='closed-form' holds only for controller_model='plant'; "
                             "the nominal controller's motion is random")
        exact = plant_motion(problem)
        coefficients = {
            "position": _deterministic(exact["q"], basis),
            "velocity": _deterministic(exact["qd"], basis),
            "error": _deterministic(exact["error"], basis),
            "force": plant_forces_pc(problem, basis, exact),
        }
    else:
        coefficients, info = _galerkin_states(problem, basis, setting, solver)
        extra.update(info)
    wall = time.perf_counter() - start
    return pce_result(problem, basis, coefficients, "galerkin", wall, samples=None, seed=None,
                      extra=extra)


def check_inertia(problem, random, plant) -> None:
    """Refuse plant parameter sets whose mass matrix is not positive definite on q_d(t).

    Quadrature nodes of an unbounded distribution (a normal mass) can lie where the
    parameter is unphysical; integrating the closed loop there would quietly average
    a model that does not exist.
    """
    model = problem.dynamics_model
    q_d = model.desired(problem.control.time)[:, 0]                      # (T, n)
    mass = model.mass.numpy(q_d[None, :, :], plant[:, None, :])          # (K, T, n, n)
    with np.errstate(invalid="ignore"):
        eig = np.linalg.eigvalsh(0.5 * (mass + np.swapaxes(mass, -1, -2)))
    bad = np.flatnonzero(~np.all(eig.min(axis=-1) > 0.0, axis=1))
    if bad.size:
        k = int(bad[0])
        shown = ", ".join(f"{n}={v:.6g}" for n, v in zip(problem.random_variable_names, random[k]))
        raise NonPhysicalParameterError(
            f"the mass matrix is not positive definite at {bad.size} of {plant.shape[0]} "
            f"quadrature nodes, e.g. {shown}: a random parameter reaches unphysical values "
            "(e.g. a normal mass or length can be negative); use a bounded distribution "
            "(uniform, beta) or a smaller spread"
        )


def _galerkin_states(problem, basis, setting, solver):
    """Integrate the stochastic Galerkin system of the state coefficients."""
    grid = projection_grid(basis)
    design, projector = projection_operator(basis, grid)                  # (K, P), (P, K)
    random = basis.to_physical(grid.nodes)
    plant = problem.parameter_values(random)
    check_inertia(problem, random, plant)
    controller = None if setting == "plant" else problem.nominal_parameters
    loop = ClosedLoopModel(problem, plant, controller)
    spec = problem.control
    times = spec.time
    n_terms, n_state = basis.n_terms, loop.n_state
    y0 = np.zeros((n_terms, n_state))
    y0[0] = loop.initial_state()[0]  # the initial state is deterministic
    settings = {**SOLVER, **(solver or {})}

    def rhs(t, y):
        values = design @ y.reshape(n_terms, n_state)
        return (projector @ loop.derivative(t, values)).reshape(-1)

    sol = solve_ivp(rhs, (spec.start, spec.stop), y0.reshape(-1), t_eval=times, **settings)
    if not sol.success:
        raise ConvergenceError(f"problem {problem.name!r}: Galerkin system integration failed "
                               f"({sol.message}); solver settings {settings}")
    states = sol.y.reshape(n_terms, n_state, times.size).transpose(0, 2, 1)  # (P, n_t, ns)
    n = loop.n
    desired = problem.dynamics_model.desired(times)
    error = -states[..., :n]
    error[0] += desired[:, 0]
    # Forces: a smooth function of the random state, projected at the same nodes.
    at_nodes = np.tensordot(design, states, axes=(1, 0))                  # (K, n_t, ns)
    ctrl = plant[:, None, :] if controller is None else controller
    forces = loop.outputs(times, at_nodes, ctrl)["force"]
    coefficients = {
        "position": states[..., :n],
        "velocity": states[..., n: 2 * n],
        "error": error,
        "force": np.tensordot(projector, forces, axes=(1, 0)),
    }
    info = {"nodes": grid.n_nodes, "quadrature": grid.kind, "nfev": int(sol.nfev),
            "unknowns": n_terms * n_state, "solver": _json(settings)}
    return coefficients, info


def nisp(problem, *, order: int = 3, controller_model=None, quadrature: str = "tensor",
         nodes=None, level=None, solver=None, **unused):
    """Non-intrusive spectral projection of the closed loop; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    order : int
        Total order of the expansion.
    controller_model : {"plant", "nominal"}, optional
        Overrides the file's setting.
    quadrature : {"tensor", "smolyak"}
    nodes : int, optional
        Tensor-grid nodes per variable (default: the projection grid, 2·order + 1).
    level : int, optional
        Smolyak level (default ``order``).
    solver : dict, optional
        ``solve_ivp`` settings overriding :data:`~mbuq.control.simulate.SOLVER`.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    setting = _setting(problem, controller_model)
    basis = _basis(problem, order)
    grid = quadrature_grid(basis, quadrature, nodes, level, default=projection_grid)
    _, projector = projection_operator(basis, grid)
    random = basis.to_physical(grid.nodes)
    plant = problem.parameter_values(random)
    check_inertia(problem, random, plant)
    controller = None if setting == "plant" else problem.nominal_parameters
    loop = simulate(problem, plant, controller, solver=solver)
    coefficients = {level_: np.tensordot(projector, values, axes=(1, 0))
                    for level_, values in loop.levels().items()}
    wall = time.perf_counter() - start
    return pce_result(problem, basis, coefficients, "nisp", wall, samples=None, seed=None,
                      nodes=grid.n_nodes,
                      extra={"controller_model": setting, "quadrature": grid.kind,
                             "nfev": loop.nfev, "solver": _json(loop.solver)})


def _json(settings: dict) -> dict:
    return {k: v for k, v in settings.items() if isinstance(v, (str, int, float, bool))}
