"""Deterministic computed-torque closed loop, batched over parameter sets
(thesis ch. 4; docs/theory.md).

Plant: M(q; s_p) q̈ + N(q, q̇; s_p) = f. Controller, with its own parameters s_c
(the plant's in the ``plant`` setting, their means in the ``nominal`` one):

    e = q_d - q,    w = -K_d ė - K_p e - K_i ∫e,
    f = M(q; s_c)(q̈_d - w) + N(q, q̇; s_c).

The state of one sample is y = [q, q̇] (plus z = ∫e when some K_i ≠ 0), with
q(0) = q_d(0) - e(0), q̇(0) = q̇_d(0) (ė(0) = 0) and z(0) = 0. A batch of B
samples is one ODE of dimension B·len(y): the right-hand side evaluates the
generated kernels on the whole batch at once and solves the B small systems
M q̈ = f - N with one batched LAPACK call — no Python loop over samples.

Integration: :func:`scipy.integrate.solve_ivp` with an explicit Runge–Kutta
method of order 8 (``DOP853``), ``rtol = 1e-10``, ``atol = 1e-12`` by default
(:data:`SOLVER`). The closed loop is smooth and not stiff for the gains of a
tracking controller (eigenvalues of the error dynamics of a few 1/s), so an
explicit high-order method is the cheap way to tight tolerances. With a batch
the step size is shared, and the error estimate is the RMS over all samples'
components; samples differ smoothly, so that is close to each sample's own.
Outputs at the requested times come from the method's dense output.

Closed chains (``[constraints]``): v are the actuated coordinates and M, N the reduced
M_r(v), N_r(v, v̇) of :mod:`mbuq.dynamics.reduced`; the state also carries the
dependent coordinates u (the plant's, and the controller's when its parameters differ),
integrated with u̇ = A v̇ and put back on Φ(u, v; s) = 0 by Newton's method at every
evaluation. They only keep Newton on its assembly branch along the motion: the values
used are always the assembled ones. A sample whose chain cannot be assembled at some
evaluation (its plant drifted where the loop does not close, or to a singular
configuration) is *lost* from that time on: its state is frozen, the others go on, and
:func:`simulate` reports it (``lost_at``) or refuses the batch (``strict``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ConvergenceError
from ..status import Status
from .reduced import ReducedDynamics, solve_or_nan

__all__ = ["ClosedLoopMotion", "ClosedLoopSystem", "simulate", "SOLVER"]

#: Default integrator settings (``solve_ivp`` method and tolerances).
SOLVER = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12}


@dataclass(eq=False)
class ClosedLoopMotion:
    """A batch of closed-loop motions on a time grid.

    Arrays have shape ``(B, n_t, n)``: samples, times, coordinates (rad or m,
    their rates per s; forces in N or N·m, conjugate to each coordinate).

    Attributes
    ----------
    time : ndarray, shape (n_t,)
    q, qd : ndarray
        Joint positions and velocities.
    error, error_rate : ndarray
        e = q_d - q and ė = q̇_d - q̇.
    integral : ndarray or None
        ∫e dt (with integral action only).
    force : ndarray
        Driving forces f of the controller.
    nfev : int
        Right-hand side evaluations (each on the whole batch).
    solver : dict
        Method and tolerances used.
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    integral: np.ndarray | None
    force: np.ndarray
    nfev: int = 0
    solver: dict = field(default_factory=dict)
    #: Closed chains and chains with outputs: ``u``, ``ud`` (dependent coordinates; none
    #: for an open chain), ``z``, ``zd`` (outputs) and their errors ``error_u``,
    #: ``error_z`` against the nominal chain on the desired motion, each ``(B, n_t, ·)``.
    dependent: dict | None = None
    #: Closed chains: the time (s) from which each sample's chain could not be assembled
    #: or was singular (inf: never), ``(B,)``; its values are NaN from there on.
    lost_at: np.ndarray | None = None
    #: Closed chains: why (:class:`~mbuq.status.Status` codes; 0 where not lost).
    lost_status: np.ndarray | None = None

    def levels(self) -> dict:
        """``{"position", "velocity", "error", "force"}`` arrays, shape ``(B, n_t, n)``:
        the actuated coordinates, then the dependent ones (closed chains) and the outputs
        (NaN in ``force``, which only the actuated coordinates have)."""
        if self.dependent is None:
            return {"position": self.q, "velocity": self.qd, "error": self.error,
                    "force": self.force}
        d = self.dependent
        blank = np.full(d["u"].shape[:-1] + (d["u"].shape[-1] + d["z"].shape[-1],), np.nan)
        return {"position": np.concatenate([self.q, d["u"], d["z"]], axis=-1),
                "velocity": np.concatenate([self.qd, d["ud"], d["zd"]], axis=-1),
                "error": np.concatenate([self.error, d["error_u"], d["error_z"]], axis=-1),
                "force": np.concatenate([self.force, blank], axis=-1)}


class ClosedLoopSystem:
    """The closed-loop right-hand side of one problem, for batches of parameter sets.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    plant : array_like, shape (B, m)
        Plant parameters per sample (SI units, ``problem.parameter_names`` order).
    controller : array_like, shape (m,) or (B, m), optional
        Controller parameters; default: the plant's (the ``plant`` setting).
    compiled : mbuq.compiled.state_rhs.StateRHS, optional
        An open chain's whole derivative compiled (the Galerkin state system's
        ``backend="numba"``); default: evaluated with numpy.
    """

    def __init__(self, problem, plant, controller=None, compiled=None):
        self.problem = problem
        self.model = problem.dynamics_model
        self.spec = problem.control
        self.n = len(problem.driven_names)
        self.plant = np.atleast_2d(np.asarray(plant, dtype=float))
        self.same = controller is None
        self.controller = self.plant if self.same else np.asarray(controller, dtype=float)
        self.integral = self.spec.integral
        self.reduced = ReducedDynamics(problem) if problem.constraints else None
        self.compiled = compiled if self.reduced is None else None
        base = 3 * self.n if self.integral else 2 * self.n
        k = self.reduced.k if self.reduced is not None else 0
        #: Where the plant's and the controller's dependent coordinates lie in the state.
        self.plant_u = slice(base, base + k)
        self.controller_u = slice(base + k, base + (k if self.same else 2 * k))
        self.n_state = self.controller_u.stop
        #: Closed chains: when each sample was lost (inf: not lost), and why (a Status).
        self.lost_at = np.full(self.batch, np.inf)
        self.lost_status = np.zeros(self.batch, dtype=np.int8)

    @property
    def batch(self) -> int:
        return self.plant.shape[0]

    def initial_state(self) -> np.ndarray:
        """y(0) of every sample, shape ``(B, n_state)``."""
        desired = self.model.desired(np.array([self.spec.start]))[0]
        y0 = np.zeros((self.batch, self.n_state))
        y0[:, : self.n] = desired[0] - self.spec.initial_error
        y0[:, self.n: 2 * self.n] = desired[1]
        if self.reduced is not None:
            v0, reduced = y0[:, : self.n], self.reduced
            u, ok = reduced.positions(v0, reduced.guess(self.plant), self.plant, strict=False)
            y0[:, self.plant_u] = u
            if not self.same:
                u, ok_c = reduced.positions(v0, reduced.guess(self.controller), self.controller,
                                            strict=False)
                y0[:, self.controller_u] = u
                ok &= ok_c
            self._lose(self.spec.start, ~ok, Status.NO_ASSEMBLY)
            y0[~ok] = 0.0  # frozen: never integrated
        return y0

    def _lose(self, t: float, rows: np.ndarray, status: Status) -> None:
        """Mark the samples ``rows`` (a mask) lost at ``t`` with ``status`` unless they
        already are."""
        fresh = rows & ~np.isfinite(self.lost_at)
        self.lost_at[fresh] = float(t)
        self.lost_status[fresh] = status

    def outer_loop(self, desired, q, qd, z):
        """e, ė and q̈_d - w for states of any batch shape (desired broadcasts)."""
        kp, kd, ki = self.spec.kp, self.spec.kd, self.spec.ki
        e = desired[..., 0, :] - q
        ed = desired[..., 1, :] - qd
        w = -kd * ed - kp * e
        if z is not None:
            w = w - ki * z
        return e, ed, desired[..., 2, :] - w

    def derivative(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for states ``y`` of shape ``(B, n_state)`` at time ``t`` (s)."""
        n = self.n
        plant, controller, same = self.plant, self.controller, self.same
        q, qd = y[:, :n], y[:, n: 2 * n]
        z = y[:, 2 * n: 3 * n] if self.integral else None
        desired = self.model.trajectory.numpy(float(t))
        if self.compiled is not None:
            return self.compiled.derivative(y, plant, None if same else controller, desired)
        e, _, accel = self.outer_loop(desired, q, qd, z)
        out = np.empty_like(y)
        if self.reduced is not None:
            mass_p, bias_p, mass_c, bias_c = self._reduced(t, y, q, qd, out)
        else:
            mass_p = self.model.mass.numpy(q, plant)
            bias_p = self.model.bias.numpy(q, qd, plant)
            if not same:
                mass_c = self.model.mass.numpy(q, controller)
                bias_c = self.model.bias.numpy(q, qd, controller)
        if same:
            # f - N_p = M_p (q̈_d - w): kept as a solve (not short-cut to q̈ = q̈_d - w)
            # so that the batch shows numerically that the motion is parameter-free.
            rhs = np.einsum("bij,bj->bi", mass_p, accel)
        else:
            rhs = np.einsum("bij,bj->bi", mass_c, accel) + bias_c - bias_p
        if self.reduced is None:
            qdd = np.linalg.solve(mass_p, rhs[..., None])[..., 0]
        else:
            qdd = solve_or_nan(mass_p, rhs)
            # M_r singular away from a singular configuration: no inertia in some direction.
            self._lose(t, ~np.all(np.isfinite(qdd), axis=-1), Status.NON_PHYSICAL)
        out[:, :n] = qd
        out[:, n: 2 * n] = qdd
        if self.integral:
            out[:, 2 * n: 3 * n] = e
        if self.reduced is not None:
            out[np.isfinite(self.lost_at)] = 0.0  # lost samples stay where they were lost
        return out

    def _reduced(self, t, y, v, vd, out) -> tuple:
        """M_r, N_r of the plant and the controller at the states ``y``; writes the
        dependent coordinates' rates into ``out``."""
        reduced = self.reduced
        u, ok = reduced.positions(v, y[:, self.plant_u], self.plant, strict=False)
        mass_p, bias_p, out[:, self.plant_u], _, _, singular = reduced.reduce(v, vd, u,
                                                                              self.plant)
        mass_c = bias_c = None
        if not self.same:
            u, ok_c = reduced.positions(v, y[:, self.controller_u], self.controller,
                                        strict=False)
            mass_c, bias_c, out[:, self.controller_u], _, _, singular_c = reduced.reduce(
                v, vd, u, self.controller)
            ok &= ok_c
            singular |= singular_c
        self._lose(t, ~ok, Status.NO_ASSEMBLY)
        self._lose(t, singular, Status.SINGULAR)
        return mass_p, bias_p, mass_c, bias_c

    def outputs(self, times, states: np.ndarray, controller=None) -> dict:
        """Positions, velocities, errors, integral and forces from states ``(..., n_t, n_state)``.

        ``controller`` has shape ``(m,)`` or broadcasts against the states'
        leading axes plus a time axis, e.g. ``(B, 1, m)``.
        """
        n = self.n
        if controller is None:
            controller = self.controller if self.controller.ndim == 1 else \
                self.controller[:, None, :]
        q, qd = states[..., :n], states[..., n: 2 * n]
        z = states[..., 2 * n: 3 * n] if self.integral else None
        desired = self.model.desired(times)  # (n_t, 3, n): broadcasts over leading axes
        e, ed, accel = self.outer_loop(desired, q, qd, z)
        if self.reduced is not None:
            return self._closed_outputs(times, states, controller, q, qd, z, e, ed, accel)
        mass = self.model.mass.numpy(q, controller)
        force = np.einsum("...ij,...j->...i", mass, accel) + self.model.bias.numpy(q, qd,
                                                                                    controller)
        out = {"q": q, "qd": qd, "error": e, "error_rate": ed, "integral": z, "force": force}
        if self.problem.outputs:
            plant = self.plant[:, None, :] if states.ndim == 3 else self.plant
            none = np.zeros(q.shape[:-1] + (0,))
            out["dependent"] = self.dependent_levels(times, none, none, q, qd, plant)
        return out

    def _closed_outputs(self, times, states, controller, v, vd, z, e, ed, accel) -> dict:
        """:meth:`outputs` of a closed chain: the forces from the controller's reduced
        dynamics, and the dependent coordinates and outputs of the plant."""
        reduced = self.reduced
        plant = self.plant[:, None, :] if states.ndim == 3 else self.plant
        u, _ = reduced.positions(v, states[..., self.plant_u], plant, strict=False)
        mass, bias, ud, q, qd, _ = reduced.reduce(v, vd, u, plant)
        if not self.same:
            u_c, _ = reduced.positions(v, states[..., self.controller_u], controller,
                                       strict=False)
            mass, bias = reduced.reduce(v, vd, u_c, controller)[:2]
        force = np.einsum("...ij,...j->...i", mass, accel) + bias
        out = {"q": v, "qd": vd, "error": e, "error_rate": ed, "integral": z, "force": force}
        out["dependent"] = self.dependent_levels(times, u, ud, q, qd, plant)
        return out

    def dependent_levels(self, times, u, ud, q, qd, plant) -> dict:
        """The dependent coordinates ``u``, ``ud`` (none for an open chain), the outputs and
        their errors against :meth:`desired_dependent`, at states ``q``, ``qd`` (all
        coordinates) of the plant ``plant``; arrays ``(..., n_t, ·)``."""
        kernels = self.problem.kernels
        if self.problem.outputs:
            positions = kernels.psi.numpy(q, plant)
            velocities = np.einsum("...oi,...i->...o", kernels.psi_q.numpy(q, plant), qd)
        else:
            positions = velocities = np.zeros(q.shape[:-1] + (0,))
        desired_u, desired_z = self.desired_dependent(times)
        return {"u": u, "ud": ud, "z": positions, "zd": velocities,
                "error_u": desired_u - u, "error_z": desired_z - positions}

    def desired_dependent(self, times) -> tuple:
        """The dependent coordinates and outputs of the nominal chain on the desired motion,
        ``(n_t, k)`` and ``(n_t, n_o)``: what the errors of a closed chain's dependent
        coordinates and of any chain's outputs are measured against."""
        nominal = self.problem.nominal_parameters
        v_d = self.model.desired(times)[:, 0]
        if self.reduced is None:
            u_d, q_d = np.zeros((len(times), 0)), v_d
        else:
            u_d = self.reduced.along(v_d, nominal, times)
            q_d = self.reduced.assemble(u_d, v_d)
        z_d = self.problem.kernels.psi.numpy(q_d, nominal) if self.problem.outputs else \
            np.zeros((len(times), 0))
        return u_d, z_d


def simulate(problem, plant, controller=None, *, times=None, solver=None,
             strict: bool = True) -> ClosedLoopMotion:
    """Integrate the closed loop for a batch of plant parameter sets.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem.
    plant : array_like, shape (m,) or (B, m)
        Plant parameters (SI units, ``problem.parameter_names`` order).
    controller : array_like, shape (m,) or (B, m), optional
        Controller parameters; default: the plant's (``plant`` setting).
    times : array_like, optional
        Output times (s); default the problem's ``[time]`` grid.
    solver : dict, optional
        Overrides of :data:`SOLVER` (``method``, ``rtol``, ``atol``, and any
        other ``solve_ivp`` option).
    strict : bool
        Closed chains: whether a sample that cannot be assembled somewhere is an error
        (else it is reported in ``lost_at``, NaN from there on).

    Returns
    -------
    ClosedLoopMotion
        Arrays of shape ``(B, n_t, n)``.

    Raises
    ------
    ConvergenceError
        The integration fails, or (``strict``) some sample's closed chain cannot be
        assembled along its motion.
    """
    loop = ClosedLoopSystem(problem, plant, controller)
    times = problem.control.time if times is None else np.asarray(times, dtype=float)
    settings = {**SOLVER, **(solver or {})}
    batch, n_state = loop.batch, loop.n_state

    def rhs(t, y):
        return loop.derivative(t, y.reshape(batch, n_state)).reshape(-1)

    sol = solve_ivp(rhs, (problem.control.start, float(times[-1])),
                    loop.initial_state().reshape(-1),
                    t_eval=times, **settings)
    if not sol.success:
        raise ConvergenceError(f"problem {problem.name!r}: closed-loop integration failed "
                               f"({sol.message}); solver settings {settings}")
    states = sol.y.reshape(batch, n_state, times.size).transpose(0, 2, 1)
    out = loop.outputs(times, states)
    lost_at = None
    if loop.reduced is not None:
        lost_at = loop.lost_at.copy()
        lost = np.isfinite(lost_at)
        if strict and np.any(lost):
            first = int(np.argmin(lost_at))
            raise ConvergenceError(
                f"problem {problem.name!r}: the closed chain of {int(lost.sum())} of {batch} "
                f"sample(s) cannot be assembled along its motion (the first at "
                f"t={lost_at[first]:.6g} s, sample {first}: "
                f"{Status(int(loop.lost_status[first])).reason})")
        after = times[None, :] >= lost_at[:, None]                          # (B, n_t)
        for key in ("q", "qd", "error", "error_rate", "integral", "force"):
            if out[key] is not None:
                out[key][after] = np.nan
        for values in out["dependent"].values():
            values[after] = np.nan
    return ClosedLoopMotion(times, out["q"], out["qd"], out["error"], out["error_rate"],
                            out["integral"], out["force"], int(sol.nfev), settings,
                            out.get("dependent"), lost_at,
                            None if lost_at is None else loop.lost_status.copy())
