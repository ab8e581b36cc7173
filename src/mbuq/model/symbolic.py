"""Symbolic derivation of the kinematic equations of a problem (thesis ch. 3.2; docs/theory.md).

With q = [u; v] (dependent u, driven v; stored in declaration order, not
partitioned), parameters s and velocity symbols q̇:

=================  ==========================================  ==============
name               meaning                                     shape
=================  ==========================================  ==============
``phi``            Φ(q; s)                                     (n_c,)
``phi_q``          ∂Φ/∂q                                       (n_c, n)
``phi_u``          ∂Φ/∂u                                       (n_c, k)
``phi_v``          ∂Φ/∂v                                       (n_c, r)
``gamma``          (Φ_q q̇)_q q̇ (quadratic velocity term)       (n_c,)
``psi``            Ψ(q, q̇; s)                                  (n_o,)
``psi_q``          ∂Ψ/∂q                                       (n_o, n)
``psi_qd``         ∂Ψ/∂q̇ (0 but for velocity outputs)          (n_o, n)
``psi_gamma``      (Ψ_q q̇)_q q̇ = Ψ̇_q q̇ (0: velocity outputs)   (n_o,)
``drive``          rows v(s, t), v̇(s, t), v̈(s, t)              (3, r)
``guess``          initial guess of u (s)                      (k,)
``parameters``     s as a function of the random variables x   (m,)
=================  ==========================================  ==============

Parameters stay symbols in every matrix but ``parameters``, and are computed from
the random variables by :attr:`SymbolicModel.parameter_assignments`: each
parameter's definition, in dependency order, in the random variables and the
parameters before it. A chain ``p_i = p_{i-1} + sin(p_{i-1})/1000`` then costs
one line per link; substituted into each other, as the expression trees of
``parameters`` are, it doubles in size per link (``parameters`` is built only
when asked for).

Derivatives of non-smooth functions (``abs``) are taken away from their kinks:
d abs(f) = sign(f) df, d sign(f) = 0, without the Dirac deltas sympy would put
there (:func:`mbuq.model.expressions.jacobian`).

so that velocity and acceleration follow from
Φ_u u̇ = -Φ_v v̇ and Φ_u ü = -γ - Φ_v v̈, and outputs from Ż = Ψ_q q̇,
Z̈ = Ψ_q q̈ + (Ψ_q q̇)_q q̇.

*Velocity outputs* (:attr:`SymbolicModel.velocity_outputs`) use coordinate velocities,
written ``<coordinate>_dot`` in a file (a transmission ratio ``theta3_dot/theta1_dot``):
Z = Ψ(q, q̇; s), reported at the position level, and Ż = Ψ_q q̇ + Ψ_q̇ q̈ at the
velocity level. Their acceleration would need the jerk q⃛, which kinematics does not
compute: it is not reported (``psi_gamma`` is 0 on their rows).
"""

from __future__ import annotations

from functools import cached_property

import sympy

from .expressions import jacobian

__all__ = ["SymbolicModel"]


class SymbolicModel:
    """Derived symbolic matrices of a :class:`~mbuq.model.problem.Problem`.

    Attributes
    ----------
    q, qd : list of sympy.Symbol
        Coordinates and their time derivatives (displayed as ``name'``), declaration order.
    u_index, v_index : list of int
        Positions of the dependent / driven coordinates in ``q``.
    s : list of sympy.Symbol
        Parameters, in ``problem.parameter_names`` order.
    x : list of sympy.Symbol
        Random variables, in ``problem.random_variable_names`` order.
    t : sympy.Symbol
        Time (s).
    phi, phi_q, phi_u, phi_v, gamma, psi, psi_q, psi_qd, psi_gamma, drive, guess, parameters
        ``sympy.Matrix`` objects, shapes in the module docstring (vectors as columns).
    velocity_outputs : tuple of int
        Positions (in ``problem.outputs``) of the outputs that use coordinate velocities;
        their velocity symbols ``<coordinate>_dot`` are replaced by ``qd`` in ``psi``.
    velocity_output_names : tuple of str
        Their names.
    parameter_assignments : list of (sympy.Symbol, sympy.Expr)
        Every parameter with its definition, in dependency order (see the module
        docstring); None if the definitions do not form such an order.
    parameter_randomness : dict of sympy.Symbol to frozenset
        For each parameter, the random variables it depends on.
    """

    def __init__(self, problem):
        sym = problem.symbols
        self.q = [sym[c.name] for c in problem.coordinates]
        # A prime cannot appear in a declared name, so these never collide with the file's.
        self.qd = [sympy.Symbol(f"{c.name}'", real=True) for c in problem.coordinates]
        self.u_index = [i for i, c in enumerate(problem.coordinates) if not c.driven]
        self.v_index = [i for i, c in enumerate(problem.coordinates) if c.driven]
        self.s = [sym[p.name] for p in problem.parameters]
        self.x = [sym[rv.name] for rv in problem.random_variables]
        self.t = sym["t"]
        u = [self.q[i] for i in self.u_index]
        v = [self.q[i] for i in self.v_index]
        n = len(self.q)
        qd = sympy.Matrix(self.qd) if n else sympy.zeros(0, 1)

        self.phi = _column([e.expr for e in problem.constraints])
        self.phi_q = _jacobian(self.phi, self.q)
        self.phi_u = _jacobian(self.phi, u)
        self.phi_v = _jacobian(self.phi, v)
        self.gamma = _quadratic_velocity_term(self.phi_q, self.q, qd)

        dots = _velocity_symbols(problem, self.qd)
        self.psi = _column([e.expr.xreplace(dots) for e in problem.outputs])
        self.velocity_outputs = tuple(o for o, e in enumerate(self.psi)
                                      if e.free_symbols & set(self.qd))
        self.velocity_output_names = tuple(problem.outputs[o].name
                                           for o in self.velocity_outputs)
        self.psi_q = _jacobian(self.psi, self.q)
        self.psi_qd = _jacobian(self.psi, self.qd)
        self.psi_gamma = _quadratic_velocity_term(self.psi_q, self.q, qd)
        for o in self.velocity_outputs:
            self.psi_gamma[o, 0] = sympy.Integer(0)  # no acceleration level: see the docstring

        driven = [c for c in problem.coordinates if c.driven]
        self.drive = sympy.Matrix([[c.value for c in driven], [c.velocity for c in driven],
                                   [c.acceleration for c in driven]]) if driven \
            else sympy.zeros(3, 0)
        self.guess = _column([c.guess for c in problem.coordinates if not c.driven])
        self._values = [p.value for p in problem.parameters]
        self.parameter_assignments = _assignments(
            [(sym[p.name], p.definition if p.definition is not None else p.value)
             for p in problem.parameters], set(self.x))
        if self.parameter_assignments is None:
            self.parameter_randomness = {s: frozenset(v.free_symbols & set(self.x))
                                         for s, v in zip(self.s, self._values)}
        else:
            self.parameter_randomness = _dependencies(self.parameter_assignments)

    @cached_property
    def parameters(self) -> sympy.Matrix:
        """s as expressions of the random variables x, shape ``(m, 1)`` (resolved trees:
        the kernels use :attr:`parameter_assignments` instead).

        Raises
        ------
        ValueError
            When the trees would exceed :data:`MAX_RESOLVED_NODES` nodes (a chain of
            definitions doubles per link): every traversal of them would take as long.
        """
        if self.parameter_assignments is not None:
            sizes: dict = {}
            for symbol, definition in self.parameter_assignments:
                sizes[symbol] = _tree_size(definition, sizes, symbol)
                if sizes[symbol] > MAX_RESOLVED_NODES:
                    raise ValueError(
                        f"parameter {symbol.name!r}: its definition with the parameters it "
                        f"uses substituted in would have {sizes[symbol]:.3g} nodes (more "
                        f"than {MAX_RESOLVED_NODES}); use parameter_assignments, which "
                        "computes the parameters one after the other")
        return _column(self._values)

    @property
    def dependent(self) -> list:
        """Dependent coordinate symbols u."""
        return [self.q[i] for i in self.u_index]

    @property
    def driven(self) -> list:
        """Driven coordinate symbols v."""
        return [self.q[i] for i in self.v_index]


#: Largest expression tree, in nodes, that :attr:`SymbolicModel.parameters` builds.
MAX_RESOLVED_NODES = 50_000


def _tree_size(expr, sizes: dict, own) -> int:
    """Nodes of ``expr`` as a tree, each symbol of ``sizes`` (but ``own``) counting as
    its own tree."""
    if expr in sizes and expr != own:
        return sizes[expr]
    return 1 + sum(_tree_size(a, sizes, own) for a in expr.args)


def _assignments(definitions: list, randoms: set) -> list | None:
    """``definitions`` ((symbol, expression) pairs) sorted so that every expression comes
    after the definitions of the symbols it uses; None for a cycle or an unknown symbol."""
    table = dict(definitions)
    order, state = [], {}
    for root, _ in definitions:
        stack = [(root, False)]
        while stack:
            name, expanded = stack.pop()
            if state.get(name) == "done":
                continue
            if expanded:
                state[name] = "done"
                order.append((name, table[name]))
                continue
            if state.get(name) == "visiting":
                return None  # a cycle
            state[name] = "visiting"
            stack.append((name, True))
            for dep in sorted(table[name].free_symbols, key=str):
                if dep == name or dep not in table:
                    if dep != name and dep not in randoms:
                        return None
                    continue
                if state.get(dep) == "visiting":
                    return None
                if state.get(dep) != "done":
                    stack.append((dep, False))
    return order


def _dependencies(assignments: list) -> dict:
    """The random variables each assigned symbol depends on, in one pass."""
    deps: dict = {}
    for name, expr in assignments:
        out = set()
        for s in expr.free_symbols:
            out |= deps.get(s, {s}) if s != name else {s}
        deps[name] = frozenset(out)
    return deps


def _velocity_symbols(problem, qd: list) -> dict:
    """``{<coordinate>_dot symbol: q̇ symbol}`` for the velocity names the problem
    declares (a problem file declares one per coordinate); never a parameter's or a
    coordinate's own symbol."""
    taken = {p.name for p in problem.parameters} | {c.name for c in problem.coordinates}
    out = {}
    for c, velocity in zip(problem.coordinates, qd):
        name = f"{c.name}_dot"
        if name in problem.symbols and name not in taken:
            out[problem.symbols[name]] = velocity
    return out


def _column(entries: list) -> sympy.Matrix:
    return sympy.Matrix(entries) if entries else sympy.zeros(0, 1)


def _jacobian(f: sympy.Matrix, x: list) -> sympy.Matrix:
    # sympy refuses jacobians of empty matrices; the shape still matters to the kernels.
    return jacobian(f, x)


def _quadratic_velocity_term(jac: sympy.Matrix, q: list, qd: sympy.Matrix) -> sympy.Matrix:
    """(J q̇)_q q̇ for a Jacobian J(q): the part of d²/dt² f(q) not multiplying q̈."""
    if jac.rows == 0 or not q:
        return sympy.zeros(jac.rows, 1)
    # expand() so printed terms read like a hand derivation; cheap, unlike simplify(),
    # as long as powers of sums stay powers: multinomial=False, or (x + y + L0)**98 would
    # become a sum of thousands of terms.
    return (jacobian(jac * qd, q) * qd).applyfunc(_expand)


def _expand(expr):
    """Products distributed over sums, powers of sums kept (no multinomial expansion)."""
    return sympy.expand(expr, multinomial=False)
