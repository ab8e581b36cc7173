"""Non-smooth functions in a kinematic problem, and where their kinks lie.

The expression whitelist (:data:`mbuq.model.expressions.FUNCTIONS`) admits one
function with a kink, ``abs`` (its derivatives hold ``sign``, which jumps at the
same place), and one with a jump, ``atan2`` (its branch cut: ``y`` = 0 with
``x`` < 0, where it jumps by 2π); sympy may also write ``Abs``/``sign``,
``Heaviside``, ``Min``/``Max`` into an expression it simplifies. A polynomial
chaos expansion of a quantity that depends on one of them across its kink
converges slowly (algebraically, not spectrally), so the PCE methods check,
at their nodes, whether the argument takes both signs (the kink lies inside
the support): :func:`nonsmooth_terms` lists the calls, :func:`sign_changes`
evaluates their arguments. (``sqrt``, ``log``, ``asin``, ``acos`` are not
smooth at the edge of their domain only; outside it a solve fails, which the
assembly check reports.)
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy

from .kernels import Kernel

__all__ = ["NonSmooth", "NonSmoothSet", "nonsmooth_terms", "nonsmooth_calls"]

#: Largest length of a call's text in a message.
TEXT_LIMIT = 60


@dataclass(frozen=True)
class NonSmooth:
    """One call of a non-smooth function in a problem's expressions.

    Attributes
    ----------
    where : str
        ``"constraint"``, ``"output"``, ``"driven coordinate"`` or ``"parameter"``.
    key : str
        The name of the constraint, output, coordinate or parameter.
    function : str
        ``"abs"``, ``"sign"``, ``"heaviside"``, ``"min"``, ``"max"`` (a kink or jump where
        ``argument`` = 0) or ``"atan2"`` (a jump where ``argument`` = y = 0 and
        ``guard`` = x < 0).
    argument : sympy.Expr
    guard : sympy.Expr or None
    text : str
        The call as text (shortened), for messages.
    """

    where: str
    key: str
    function: str
    argument: sympy.Expr
    guard: sympy.Expr | None
    text: str

    @property
    def is_jump(self) -> bool:
        """Whether the function itself jumps there (rather than having a kink)."""
        return self.function in ("atan2", "sign", "heaviside")


def _text(expr) -> str:
    # As a file writes it: abs, not sympy's Abs; velocities as <coordinate>_dot.
    text = str(expr).replace("Abs(", "abs(").replace("'", "_dot")
    return text if len(text) <= TEXT_LIMIT else text[:TEXT_LIMIT - 3] + "..."


def nonsmooth_calls(expr) -> list:
    """``(function, argument, guard, call)`` for every non-smooth call in ``expr``."""
    if not isinstance(expr, sympy.Basic):
        return []
    found = []
    for e in sympy.preorder_traversal(expr):
        if isinstance(e, sympy.Abs):
            found.append(("abs", e.args[0], None, e))
        elif isinstance(e, sympy.sign):
            found.append(("sign", e.args[0], None, e))
        elif isinstance(e, sympy.Heaviside):
            found.append(("heaviside", e.args[0], None, e))
        elif isinstance(e, (sympy.Min, sympy.Max)) and len(e.args) == 2:
            found.append((type(e).__name__.lower(), e.args[0] - e.args[1], None, e))
        elif isinstance(e, sympy.atan2):
            found.append(("atan2", e.args[0], e.args[1], e))
    return found


def nonsmooth_terms(problem) -> tuple:
    """Every non-smooth call in a kinematic problem's constraints, outputs, driven
    coordinates' motion and parameter definitions (each argument once per key), as
    :class:`NonSmooth`. Control problems (``[dynamics]``): none are listed."""
    if getattr(problem, "is_control", False):
        return ()
    sm = problem.symbolic
    sources = []
    sources += [("constraint", e.name, sm.phi[i]) for i, e in enumerate(problem.constraints)]
    sources += [("output", e.name, sm.psi[i]) for i, e in enumerate(problem.outputs)]
    driven = [c for c in problem.coordinates if c.driven]
    for column, c in enumerate(driven):
        sources += [("driven coordinate", c.name, sm.drive[row, column]) for row in range(3)]
    sources += [("parameter", p.name, p.definition) for p in problem.parameters
                if p.kind == "expression"]
    terms, seen = [], set()
    for where, key, expr in sources:
        for function, argument, guard, call in nonsmooth_calls(expr):
            mark = (where, key, function, argument, guard)
            if mark in seen:
                continue
            seen.add(mark)
            terms.append(NonSmooth(where, key, function, argument, guard, _text(call)))
    return tuple(terms)


class NonSmoothSet:
    """A problem's non-smooth calls (:func:`nonsmooth_terms`) with a kernel of their
    arguments, evaluated at solved samples by :meth:`sign_changes`.

    Parameters
    ----------
    problem : mbuq.model.Problem
    """

    def __init__(self, problem):
        # Weakly where it can: the set is cached for its problem (mbuq.engine.kinks), and a
        # strong reference back would keep every problem ever run alive.
        try:
            self._problem = weakref.ref(problem)
        except TypeError:
            self._problem = lambda: problem
        self.terms = nonsmooth_terms(problem)

    @property
    def problem(self):
        return self._problem()

    @cached_property
    def symbols(self) -> list:
        """The kernel's arguments: q, q̇, s, the random variables that are not
        parameters, t."""
        sm = self.problem.symbolic
        taken = set(sm.s)
        return [*sm.q, *sm.qd, *sm.s, *[x for x in sm.x if x not in taken], sm.t]

    @cached_property
    def kernel(self) -> Kernel:
        rows = []
        for term in self.terms:
            rows += [term.argument, term.guard if term.guard is not None else sympy.Integer(-1)]
        return Kernel("nonsmooth", sympy.Matrix(rows), [("v", self.symbols)], True)

    def randomness(self, term: NonSmooth, names) -> list:
        """The random variables (of ``names``, in their order) that ``term``'s
        argument depends on: through parameters directly, through the dependent
        coordinates (every random variable their constraints and drives use), or
        through driven coordinates."""
        sm = self.problem.symbolic
        x_names = [x.name for x in sm.x]
        free = set(term.argument.free_symbols)
        if term.guard is not None:
            free |= term.guard.free_symbols
        depends = set()
        coordinates = set(sm.q) | set(sm.qd)
        if free & coordinates:
            every = set().union(*(e.free_symbols for e in sm.phi), *(e.free_symbols
                                                                     for e in sm.drive))
            free |= every
        for symbol in free:
            if symbol.name in x_names:
                depends.add(symbol.name)
            depends |= {x.name for x in sm.parameter_randomness.get(symbol, ())}
        return [n for n in names if n in depends]

    def sign_changes(self, x, coordinates: dict, velocities: dict, times) -> list:
        """For each term, the time indices where its argument takes both signs.

        Parameters
        ----------
        x : ndarray, shape (n_random, B)
            Random-variable values (physical units) of the samples.
        coordinates, velocities : dict of str to ndarray
            ``{coordinate name: (n_t, B)}`` of the solved dependent coordinates (the
            driven ones come from their motion); a coordinate missing here is NaN, and
            a term that needs it is not checked.
        times : ndarray or None
            The motion's time grid, or None for one configuration (t = 0).

        Returns
        -------
        list of ndarray of int
            One array of time indices per term (empty: no sign change seen).
        """
        problem = self.problem
        sm = problem.symbolic
        x = np.asarray(x, dtype=float)
        size = x.shape[1]
        t = np.zeros(1) if times is None else np.asarray(times, dtype=float)
        n_t = t.size
        s = problem.parameter_values(x.T)                               # (B, m)
        drive = problem.kernels.drive.numpy(s[:, None, :], t[None, :])   # (B, n_t, 3, r)
        n = len(sm.q)
        q = np.full((size, n_t, n), np.nan)
        qd = np.full((size, n_t, n), np.nan)
        names = problem.coordinate_names
        for column, i in enumerate(sm.v_index):
            q[..., i], qd[..., i] = drive[..., 0, column], drive[..., 1, column]
        for i in sm.u_index:
            if names[i] in coordinates:
                q[..., i] = np.asarray(coordinates[names[i]]).T
            if names[i] in velocities:
                qd[..., i] = np.asarray(velocities[names[i]]).T
        taken = set(sm.s)
        extra = [j for j, v in enumerate(sm.x) if v not in taken]
        columns = [q, qd, np.broadcast_to(s[:, None, :], (size, n_t, s.shape[1])),
                   np.broadcast_to(x.T[:, extra][:, None, :], (size, n_t, len(extra))),
                   np.broadcast_to(t[None, :, None], (size, n_t, 1))]
        values = self.kernel.numpy(np.concatenate(columns, axis=-1))  # (B, n_t, 2 n_terms)
        out = []
        for k, term in enumerate(self.terms):
            a, guard = values[..., 2 * k], values[..., 2 * k + 1]
            if term.guard is not None:
                a = np.where(guard < 0, a, np.nan)  # the cut of atan2: y = 0 with x < 0
            size_a = np.nanmax(np.abs(a), axis=0, initial=0.0)
            tol = 1e-12 * size_a
            with np.errstate(invalid="ignore"):
                both = np.any(a > tol, axis=0) & np.any(a < -tol, axis=0)
            out.append(np.flatnonzero(both))
        return out
