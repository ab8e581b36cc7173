"""The compiled right-hand side of a computed-torque loop's Galerkin state system (#15).

The stochastic Galerkin state system of the ``nominal`` setting
(:func:`mbuq.models.closed_loop_galerkin.galerkin_states`) evaluates, at every quadrature
node and every right-hand-side call of the integrator, the closed-loop derivative of an
open chain: the outer loop ``q̈_d − w`` with ``w = −K_d ė − K_p e (− K_i ∫e)``, the plant's
``M_p`` and ``N_p`` at the node's parameters, the controller's ``M_c``, ``N_c`` at its
own, and the solve ``M_p q̈ = M_c (q̈_d − w) + N_c − N_p``
(:meth:`mbuq.dynamics.ClosedLoopSystem.derivative`). On numpy that is a dozen array
operations and a stacked LAPACK solve per call; the generated function does all of it for
one node in registers (M and N from the sympy expressions of the
:class:`~mbuq.model.dynamics.DynamicsModel`, their common subexpressions shared, the
n × n solve by the LU of :mod:`mbuq.compiled.runtime`), in one compiled loop over the
nodes. Same numbers to rounding.

The source is printed from the model's expressions with generated names only (checked),
compiled and cached by :mod:`mbuq.compiled.loader` as every generated kernel is.
"""

from __future__ import annotations

import weakref

import numpy as np
import sympy

from ..errors import BackendError
from ..model.staged import float_literals
from .codegen import NumbaPrinter, source_salt
from .loader import GeneratedSource, compiled_once, load, numba_array

__all__ = ["StateRHS", "state_rhs", "state_rhs_source"]

_RHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def state_rhs_source(model) -> str:
    """The numba source of the closed-loop derivative of ``model`` (a
    :class:`~mbuq.model.dynamics.DynamicsModel` of an open chain): ``evaluate(y, plant,
    controller, desired, kp, kd, ki, same, integral, out)`` with states ``y`` ``(B,
    n_state)``, parameter rows ``plant`` and ``controller`` (row ``b % rows`` is read),
    ``desired`` ``(3, n)``, gains ``(n,)`` and ``out`` ``(B, n_state)``."""
    n, m = len(model.q), len(model.s)
    Q = [sympy.Symbol(f"g_q{i}", real=True) for i in range(n)]
    QD = [sympy.Symbol(f"g_qd{i}", real=True) for i in range(n)]
    P = [sympy.Symbol(f"g_s{j}", real=True) for j in range(m)]
    C = [sympy.Symbol(f"g_c{j}", real=True) for j in range(m)]
    states = {**dict(zip(model.q, Q)), **dict(zip(model.qd, QD))}

    def entries(parameters):
        rename = {**states, **dict(zip(model.s, parameters))}
        mass = [float_literals(sympy.sympify(model.mass_matrix[i, j])).xreplace(rename)
                for i in range(n) for j in range(n)]
        bias = [float_literals(sympy.sympify(e)).xreplace(rename) for e in model.bias_vector]
        return mass + bias

    plant, controller = entries(P), entries(C)
    known = {str(s) for s in Q + QD + P + C}
    if {str(s) for e in plant + controller for s in e.free_symbols} - known:
        raise BackendError("internal error: the dynamics hold symbols that are not the "
                           "state's or the parameters'; refusing to generate code")
    printer = NumbaPrinter()

    def stage(exprs, targets, prefix):
        replacements, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols(
            prefix, cls=sympy.Symbol, real=True))
        return ([f"{s} = {printer.doprint(e)}" for s, e in replacements]
                + [f"{t} = {printer.doprint(e)}" for t, e in zip(targets, reduced)])

    targets = [f"a[{i}, {j}]" for i in range(n) for j in range(n)] + \
        [f"bias_p[{i}]" for i in range(n)]
    plant_lines = stage(plant, targets, "w")
    controller_lines = stage(controller, [f"mass_c[{i}, {j}]" for i in range(n)
                                          for j in range(n)]
                             + [f"bias_c[{i}]" for i in range(n)], "v")
    body = [f"g_q{i} = y[row, {i}]" for i in range(n)]
    body += [f"g_qd{i} = y[row, {n + i}]" for i in range(n)]
    body += [f"g_s{j} = plant[row % n_plant, {j}]" for j in range(m)]
    body += ["for i in range(N):",
             "    e = desired[0, i] - y[row, i]",
             "    w = -kd[i] * (desired[1, i] - y[row, N + i]) - kp[i] * e",
             "    if integral:",
             "        w -= ki[i] * y[row, 2 * N + i]",
             "        out[row, 2 * N + i] = e",
             "    accel[i] = desired[2, i] - w",
             "    out[row, i] = y[row, N + i]"]
    body += plant_lines
    body += ["if same:",
             "    for i in range(N):",
             "        total = 0.0",
             "        for j in range(N):",
             "            total += a[i, j] * accel[j]",
             "        b[i] = total",
             "else:"]
    body += [f"    g_c{j} = controller[row % n_controller, {j}]" for j in range(m)]
    body += ["    " + line for line in controller_lines]
    body += ["    for i in range(N):",
             "        total = bias_c[i] - bias_p[i]",
             "        for j in range(N):",
             "            total += mass_c[i, j] * accel[j]",
             "        b[i] = total",
             "lu_factor(a, piv)",
             "lu_solve(a, piv, b)",
             "for i in range(N):",
             "    out[row, N + i] = b[i]"]
    lines = ["import math", "import numba", "import numpy as np",
             "from mbuq.compiled.runtime import lu_factor, lu_solve", "", f"N = {n}", "",
             "",
             '@numba.njit(cache=True, nogil=True, error_model="numpy")',
             "def evaluate(y, plant, controller, desired, kp, kd, ki, same, integral, out):",
             "    n_plant = max(1, plant.shape[0])",
             "    n_controller = max(1, controller.shape[0])",
             "    a = np.empty((N, N))",
             "    mass_c = np.empty((N, N))",
             "    bias_p = np.empty(N)",
             "    bias_c = np.empty(N)",
             "    accel = np.empty(N)",
             "    b = np.empty(N)",
             "    piv = np.zeros(N, dtype=np.int64)",
             "    for row in range(y.shape[0]):"]
    lines += ["        " + line for line in body]
    return "\n".join(lines) + "\n"


class StateRHS:
    """The compiled closed-loop derivative of one open-chain control problem
    (:func:`state_rhs_source`); :meth:`derivative` as
    :meth:`ClosedLoopSystem.derivative <mbuq.dynamics.ClosedLoopSystem.derivative>`."""

    def __init__(self, problem):
        model = problem.dynamics_model
        spec = problem.control
        self.n = len(model.q)
        try:
            self.code = GeneratedSource(state_rhs_source(model), source_salt())
        except BackendError:
            raise
        except Exception as exc:  # printer gaps (an unsupported function) and the like
            raise BackendError(f"problem {problem.name!r}: cannot generate the compiled "
                               f"state system ({type(exc).__name__}: {exc})") from exc
        self._function = load(self.code, prefix="mbuq_rhs").evaluate
        self.gains = [np.ascontiguousarray(np.broadcast_to(np.asarray(g, dtype=float),
                                                           (self.n,)))
                      for g in (spec.kp, spec.kd, spec.ki if spec.integral else 0.0)]
        self.integral = bool(spec.integral)

    def derivative(self, y, plant, controller, desired) -> np.ndarray:
        """dy/dt at states ``y`` ``(B, n_state)``: plant parameters ``(B or 1, m)``,
        controller's ``(B or 1, m)`` or None (the plant's), ``desired`` ``(3, n)``."""
        out = np.empty_like(y)
        same = controller is None
        rows = [numba_array(np.atleast_2d(a)) for a in (plant, plant if same else controller)]
        self._function(numba_array(y), rows[0], rows[1], numba_array(desired), *self.gains, same,
                       self.integral, out)
        return out


def state_rhs(problem, label: str) -> StateRHS:
    """The :class:`StateRHS` of ``problem``, generated and compiled (or loaded from the
    cache) once per problem; says so on stderr when compiling takes over a second.

    Raises
    ------
    MissingDependencyError
        numba is not installed.
    BackendError
        The state system cannot be generated or compiled.
    """
    def build():
        found = StateRHS(problem)
        n_state = (3 if found.integral else 2) * found.n
        found.derivative(np.zeros((1, n_state)), np.ones((1, len(problem.dynamics_model.s))),
                         None, np.zeros((3, found.n)))
        return found

    return compiled_once(_RHS, problem, label, build)
