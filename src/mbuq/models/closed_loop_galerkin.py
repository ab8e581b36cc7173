"""Intrusive polynomial chaos for computed torque control.

Both settings of ``[control] controller_model`` (thesis ch. 4; docs/theory.md):

``plant`` — the controller uses the plant's own (uncertain) parameters, so the
error obeys ë + K_d ė + K_p e = 0 for every parameter value: the motion q(t)
is deterministic and only the forces are random,

    f̃(t, ζ) = M(q; s̃)(q̈_d - w) + N(q, q̇; s̃).

``galerkin`` (default ``motion="closed-form"``) takes q(t) from the closed
form of the error equation (:mod:`mbuq.dynamics.closed_form`) and evaluates the
generated M and N kernels on the polynomial chaos expansions s̃ of the
parameters with the intrusive arithmetic of :mod:`mbuq.pce.algebra`: sums are
exact, products of random values are Galerkin products (the exact projection
of the product of truncated expansions), cos/sin act on the deterministic q.
The forces are polynomials in masses and lengths, so at an order at least their
degree the expansion is exact to rounding. ``motion="integrate"`` instead runs
the stochastic Galerkin state system below with the plant as controller, and
shows the motion's variance vanishing intrusively.

``nominal`` — the controller uses the parameters' means s̄; the motion is
random. ``galerkin`` integrates the stochastic Galerkin system of the state
coefficients: with y(t, ζ) ≈ Σ_m Y_m(t) Λ_m(ζ), y = [q, q̇(, ∫e)],

    dY_m/dt = ⟨F(t, y(·), s̃), Λ_m⟩ / c_m²,    Y_m(0) = y(0) δ_m0,

where F is the closed-loop right-hand side (plant with s̃, controller with
s̄, :class:`~mbuq.dynamics.ClosedLoopSystem`). The projection ⟨·, Λ_m⟩
is computed by quadrature: the state is evaluated from its coefficients at the
nodes of the engine's grid (:func:`mbuq.engine.spectral.default_grid`: 2p + 1
Gauss nodes per variable, exact to degree 4p + 1), F is evaluated there on the
whole node batch and projected back. This is the Galerkin system with its inner products
computed by quadrature (rather than the PC arithmetic, which would truncate
every intermediate product and divide through a block Galerkin solve for q̈).
It is one ODE of n_terms·len(y) unknowns, integrated with the same
``solve_ivp`` settings as the deterministic loop (:data:`~mbuq.dynamics.closed_loop.SOLVER`).
The forces f = M(q; s̄)(q̈_d - w) + N(q, q̇; s̄) are evaluated at the nodes
from the state and projected the same way.

A closed chain's state system is the same with its reduced dynamics; its state carries
the dependent coordinates only to keep Newton on its branch, so every level (the
actuated coordinates included, for one rule) is evaluated at the nodes from the state
and projected.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..dynamics.closed_loop import ClosedLoopMotion, ClosedLoopSystem
from ..errors import ConvergenceError
from ..pce import Basis, PolynomialChaos

__all__ = ["plant_forces_pc", "galerkin_states"]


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
    random = problem.inputs.expansions(basis)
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


def galerkin_states(problem, setup, controller, settings: dict, compiled=None) -> tuple:
    """Integrate the stochastic Galerkin system of the state coefficients.

    Parameters
    ----------
    setup : mbuq.engine.spectral.SpectralSetup
    controller : ndarray or None
        The controller's parameters (None: the plant's, at every node).
    settings : dict
        ``solve_ivp`` settings.
    compiled : mbuq.compiled.state_rhs.StateRHS, optional
        The whole right-hand side compiled (an open chain; :class:`ClosedLoopSystem`'s
        ``compiled``).

    Returns
    -------
    (dict, dict)
        Coefficients ``{level: (n_terms, n_t, n)}`` and information for ``extra``.
    """
    design, projector = setup.design, setup.projector                     # (K, P), (P, K)
    plant = problem.parameter_values(setup.points.T)
    loop = ClosedLoopSystem(problem, plant, controller, compiled)
    spec = problem.control
    times = spec.time
    n_terms, n_state = setup.basis.n_terms, loop.n_state
    y0 = np.zeros((n_terms, n_state))
    y0[0] = loop.initial_state()[0]  # the initial state is deterministic

    def rhs(t, y):
        values = design @ y.reshape(n_terms, n_state)
        derivative = loop.derivative(t, values)
        if np.any(np.isfinite(loop.lost_at)):
            raise _lost(problem, setup, loop)  # the expansion has no meaning from here on
        return (projector @ derivative).reshape(-1)

    sol = solve_ivp(rhs, (spec.start, spec.stop), y0.reshape(-1), t_eval=times, **settings)
    if not sol.success:
        raise ConvergenceError(f"problem {problem.name!r}: Galerkin system integration failed "
                               f"({sol.message}); solver settings {settings}")
    if np.any(np.isfinite(loop.lost_at)):
        raise _lost(problem, setup, loop)

    states = sol.y.reshape(n_terms, n_state, times.size).transpose(0, 2, 1)  # (P, n_t, ns)
    n = loop.n
    desired = problem.dynamics_model.desired(times)
    error = -states[..., :n]
    error[0] += desired[:, 0]
    # Forces: a smooth function of the random state, projected at the same nodes.
    at_nodes = np.tensordot(design, states, axes=(1, 0))                  # (K, n_t, ns)
    ctrl = plant[:, None, :] if controller is None else controller
    outputs = loop.outputs(times, at_nodes, ctrl)
    info = {"nfev": int(sol.nfev), "unknowns": n_terms * n_state}
    if "dependent" in outputs:
        motion = ClosedLoopMotion(times, outputs["q"], outputs["qd"], outputs["error"],
                                  outputs["error_rate"], outputs["integral"], outputs["force"],
                                  dependent=outputs["dependent"])
        return {level: np.tensordot(projector, values, axes=(1, 0))
                for level, values in motion.levels().items()}, info
    forces = outputs["force"]
    coefficients = {
        "position": states[..., :n],
        "velocity": states[..., n: 2 * n],
        "error": error,
        "force": np.tensordot(projector, forces, axes=(1, 0)),
    }
    return coefficients, info


def _lost(problem, setup, loop) -> ConvergenceError:
    """The error of a Galerkin state system whose closed chain could not be assembled at
    some quadrature node."""
    lost = np.isfinite(loop.lost_at)
    first = int(np.argmin(loop.lost_at))
    point = ", ".join(f"{n}={v:.6g}" for n, v in
                      zip(problem.random_variable_names, setup.points[:, first]))
    return ConvergenceError(
        f"problem {problem.name!r}: the closed chain cannot be assembled at "
        f"{int(lost.sum())} of {lost.size} quadrature nodes of the Galerkin system (the "
        f"first at t={loop.lost_at[first]:.6g} s, {point}): a polynomial chaos expansion "
        "needs the closed loop to exist everywhere in the support; use Monte Carlo with "
        "drop_failed, or narrower distributions")
