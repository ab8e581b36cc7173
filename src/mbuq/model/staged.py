"""Staged numeric kernels for sampling: each subexpression computed once, when its inputs
are known.

:mod:`mbuq.model.kernels` generates one function per matrix (Φ, Φ_u, γ, ...),
each recomputing every sine and cosine it needs. A Monte Carlo solve evaluates
Φ and Φ_u together at every Newton iteration, and Φ_u, Φ_v, Ψ, Ψ_q, γ and Ψ̇_q q̇
at the solution, mostly on the same trigonometric terms; and many terms (the
crank's ``L1*cos(theta1)``) do not depend on the unknowns at all. Here the
expressions are split into stages by the symbols that become known at each:

========  =========================  ==========================================
stage     new symbols                evaluates
========  =========================  ==========================================
prelude   s, v, v̇ (per time step)    every subexpression free of u and u̇
newton    u (each iteration)         Φ, Φ_u (sharing common subexpressions)
solution  u (converged)              Φ_u, Φ_v, Ψ, Ψ_q, and the u̇-free factors
                                     of γ and Ψ̇_q q̇
rates     u̇                          γ, Ψ̇_q q̇ from those factors; Ψ, Ψ_q q̇
                                     and Ψ_q̇ of the velocity outputs
========  =========================  ==========================================

Velocity outputs (outputs in the coordinate velocities,
:attr:`~mbuq.model.symbolic.SymbolicModel.velocity_outputs`) are known only once u̇ is:
``solution`` holds 0 in their rows of Ψ and Ψ_q, and ``rates`` appends their Ψ, Ψ_q q̇
and Ψ_q̇, from which :meth:`StagedKernels.velocity_output_levels` completes the levels.

A subexpression is moved ("hoisted") to the earliest stage where all its
symbols are known: maximal subtrees, and for sums and products the group of
their terms/factors free of the later symbols. Each stage is one
``sympy.lambdify(..., cse=True)`` function, so a sine shared by Φ and Φ_u is
computed once per iteration. The expressions are the same as the
:class:`~mbuq.model.kernels.KernelSet`'s; only the evaluation order changes,
so results agree with them up to rounding.

Calling convention: *component first*, like ``Kernel.__call__``: every
argument is one float or 1-D array (one entry per sample), and each function
returns a flat list whose entries are floats (constants) or arrays.
"""

from __future__ import annotations

import numpy as np
import sympy

__all__ = ["StagedKernels"]


#: Largest integer a float holds exactly; beyond it, constants are written as floats.
_EXACT = 2**53


def float_literals(expr):
    """``expr`` with integers and rationals beyond float precision as sympy Floats (see
    :mod:`mbuq.model.kernels`): as Python integers numpy refuses them in ``np.sin`` and
    ``np.exp``. Unchanged (the same object) when it has none."""
    if not isinstance(expr, sympy.Basic):
        return expr
    big = {r: sympy.Float(r) for r in expr.atoms(sympy.Rational)
           if abs(r.p) > _EXACT or r.q > _EXACT}
    return expr.xreplace(big) if big else expr


def private_arguments(symbols) -> tuple[list, dict]:
    """Arguments for ``sympy.lambdify``: each declared symbol as a Dummy of the same name.

    Dummies print as ``_Dummy_<n>``, so declared names never clash with the generated
    code's own (what ``dummify=True`` is for); and as they keep the names, the terms of
    a sum are printed in the order of the names. ``dummify=True`` orders them by the
    global Dummy counter instead ("Dummy_998" after "Dummy_1002"), so that the
    rounding of a kernel depended on how many kernels were generated before it.
    Returns the arguments and the renaming to apply to the expressions.
    """
    rename = {s: sympy.Dummy(s.name) for s in symbols if not isinstance(s, sympy.Dummy)}
    return [rename.get(s, s) for s in symbols], rename


def _depends(expr, varying) -> bool:
    return bool(expr.free_symbols & varying)


class Hoister:
    """Replace subexpressions free of the ``varying`` symbols by fresh symbols.

    ``table`` maps each hoisted expression to its symbol, shared between calls
    so that a subexpression met twice is hoisted once.
    """

    def __init__(self, varying, prefix: str):
        self.varying = frozenset(varying)
        self.prefix = prefix
        self.table: dict = {}

    def symbol(self, expr):
        if expr not in self.table:
            self.table[expr] = sympy.Dummy(f"{self.prefix}{len(self.table)}")
        return self.table[expr]

    def __call__(self, expr):
        if expr.is_Atom:
            return expr
        if not _depends(expr, self.varying):
            return self.symbol(expr)
        if expr.is_Add or expr.is_Mul:
            free = [a for a in expr.args if not _depends(a, self.varying)]
            bound = [self(a) for a in expr.args if _depends(a, self.varying)]
            if len(free) == 1 and free[0].is_Atom:
                # A lone number or symbol stays: hoisting it would only add an argument.
                bound.append(free[0])
            elif free:
                bound.append(self.symbol(expr.func(*free)))
            return expr.func(*bound)
        return expr.func(*[self(a) for a in expr.args])

    @property
    def symbols(self) -> list:
        return list(self.table.values())

    @property
    def expressions(self) -> list:
        return list(self.table.keys())


def _lambdify(args, exprs):
    if not exprs:
        return lambda *a: []
    # Declared names can never clash with the generated code's own names.
    args, rename = private_arguments(args)
    return sympy.lambdify(args, [float_literals(e).xreplace(rename) for e in exprs],
                          modules="numpy", cse=True, dummify=False)


class StagedKernels:
    """The four stage functions of a problem (see the module docstring).

    Parameters
    ----------
    symbolic : mbuq.model.symbolic.SymbolicModel

    Attributes
    ----------
    k, r, n, n_c, n_o : int
        Dependent and driven coordinates, all coordinates, constraints, outputs.
    prelude : callable
        ``prelude(*s, *v, *vd) -> c`` (list of hoisted values).
    newton : callable
        ``newton(*u, *c, *s, *v, *vd) -> [*Φ (n_c), *Φ_u (n_c·k, row-major)]``.
    solution : callable
        ``solution(*u, *c, *s, *v, *vd) -> [*Φ_u, *Φ_v (n_c·r), *Ψ (n_o), *Ψ_q (n_o·n), *h]``
        where ``h`` are the u̇-free factors passed on to ``rates``.
    rates : callable
        ``rates(*ud, *h, *u, *s, *v, *vd) -> [*γ (n_c), *Ψ̇_q q̇ (n_o), *w]``, where ``w``
        are, for the velocity outputs, ``[*Ψ (n_w), *Ψ_q q̇ (n_w), *Ψ_q̇ (n_w·n)]``.
    velocity_outputs : tuple of int
        Positions of the velocity outputs among the outputs; ``n_w`` of them.
    n_prelude, n_factors : int
        Lengths of ``c`` and ``h``.
    """

    def __init__(self, symbolic):
        sm = symbolic
        u = sm.dependent
        v = sm.driven
        ud = [sm.qd[i] for i in sm.u_index]
        vd = [sm.qd[i] for i in sm.v_index]
        s = list(sm.s)
        self.k, self.r, self.n = len(u), len(v), len(sm.q)
        self.n_c, self.n_o = sm.phi.rows, sm.psi.rows
        self.velocity_outputs = tuple(sm.velocity_outputs)
        self.n_w = len(self.velocity_outputs)
        base = s + v + vd

        # Velocity outputs: Ψ, Ψ_q q̇ and Ψ_q̇ once u̇ is known (zero placeholders before).
        psi, psi_q = sm.psi.copy(), sm.psi_q.copy()
        qd = sympy.Matrix(sm.qd) if sm.qd else sympy.zeros(0, 1)
        late = [sm.psi[o] for o in self.velocity_outputs]
        late += [(sm.psi_q[o, :] * qd)[0, 0] for o in self.velocity_outputs]
        late += [sm.psi_qd[o, i] for o in self.velocity_outputs for i in range(self.n)]
        for o in self.velocity_outputs:
            psi[o, 0] = sympy.Integer(0)
            psi_q[o, :] = sympy.zeros(1, self.n)

        rates_hoist = Hoister(ud, "h")
        rates = [rates_hoist(e) for e in list(sm.gamma) + list(sm.psi_gamma) + late]
        factors = rates_hoist.symbols

        pre = Hoister(u, "c")
        newton = [pre(e) for e in list(sm.phi) + list(sm.phi_u)]
        solution = [pre(e) for e in list(sm.phi_u) + list(sm.phi_v) + list(psi)
                    + list(psi_q) + rates_hoist.expressions]
        c = pre.symbols
        self.n_prelude, self.n_factors = len(c), len(factors)

        self.prelude = _lambdify(base, pre.expressions)
        self.newton = _lambdify(u + c + base, newton)
        self.solution = _lambdify(u + c + base, solution)
        self.rates = _lambdify(ud + factors + u + base, rates)

    def velocity_output_levels(self, z: list, zd: list, zdd: list, w: list, qdd: list):
        """Complete the output levels ``z``, ``zd``, ``zdd`` (lists of n_o components,
        changed in place) with the velocity outputs, from the entries ``w`` that
        :attr:`rates` appends and the accelerations ``qdd`` (n components): Z = Ψ,
        Ż = Ψ_q q̇ + Ψ_q̇ q̈, and NaN for Z̈ (not reported at the acceleration level)."""
        n_w, n = self.n_w, self.n
        for j, o in enumerate(self.velocity_outputs):
            row = w[2 * n_w + j * n:2 * n_w + (j + 1) * n]
            rate = w[n_w + j]
            for a, b in zip(row, qdd):
                if np.ndim(a) or a != 0:  # constant zeros (most of Ψ_q̇) skipped
                    rate = rate + a * b
            z[o], zd[o], zdd[o] = w[j], rate, np.nan
        return z, zd, zdd

    def __repr__(self) -> str:
        return (f"StagedKernels(k={self.k}, r={self.r}, n_c={self.n_c}, n_o={self.n_o}, "
                f"prelude={self.n_prelude}, factors={self.n_factors})")
