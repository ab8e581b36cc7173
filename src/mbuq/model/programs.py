"""Straight-line programs: sympy assignments in evaluation order, then a result.

A :class:`Recorder` names each expression it is given (:meth:`Recorder.let`), reusing
the name of an expression met before, so that programs built from shared pieces share
them; :meth:`Recorder.program` keeps the assignments a result needs and names every
subexpression used more than once (:func:`share_subexpressions`). A :class:`Program` is
exactly what :class:`mbuq.model.kernels.Kernel` takes (its ``assignments`` and
``matrix``), so one program serves numpy batches and polynomial-chaos numbers alike.
Nothing is ever expanded or substituted back: sympy work and generated code grow
linearly with the recursions that record them (:mod:`mbuq.model.robot_equations`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import sympy

__all__ = ["Program", "Recorder", "share_subexpressions", "as_number", "cross", "dot"]


@dataclass(frozen=True)
class Program:
    """A straight-line program: ``assignments`` in evaluation order, then ``result``.

    Attributes
    ----------
    assignments : tuple of (sympy.Symbol, sympy.Expr)
        Each symbol (a :class:`sympy.Dummy`) is defined from the arguments and the
        symbols before it; only those the result needs are kept.
    result : sympy.Matrix
        The program's value, in the arguments and the assigned symbols.
    """

    assignments: tuple
    result: sympy.Matrix


def as_number(value) -> sympy.Expr:
    """A float as a sympy number: integral values as Integers (so that they fold), others
    as 17-digit Floats (which print back to the same double)."""
    v = float(value)
    if math.isfinite(v) and v.is_integer() and abs(v) < 2.0**53:
        return sympy.Integer(int(v))
    return sympy.Float(v, 17)


def cross(a, b) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b) -> sympy.Expr:
    return sympy.Add(*[x * y for x, y in zip(a, b)])


class Recorder:
    """The assignments of one set of programs (e.g. one
    :class:`~mbuq.model.robot_equations.ChainEquations`), shared by all of them.

    :meth:`let` names an expression; an expression met again gets the same name
    (value numbering), so that programs built from the same pieces share them.
    """

    def __init__(self):
        self.assignments: list = []
        self._name_of: dict = {}

    def let(self, expr, name: str = "t") -> sympy.Expr:
        """``expr`` itself if it is a number or a symbol, else the symbol assigned to it."""
        expr = sympy.sympify(expr)
        if expr.is_number:
            # Constants such as cos(1) or atan2(-1, 0) = -pi/2 stay unevaluated in sympy.
            return as_number(expr)
        if expr.is_Atom:
            return expr
        symbol = self._name_of.get(expr)
        if symbol is None:
            symbol = sympy.Dummy(name)
            self._name_of[expr] = symbol
            self.assignments.append((symbol, expr))
        return symbol

    def vector(self, exprs, name: str = "t") -> list:
        return [self.let(e, name) for e in exprs]

    def add(self, *vectors, name: str = "t") -> list:
        return [self.let(sympy.Add(*parts), name) for parts in zip(*vectors)]

    def cross(self, a, b, name: str = "t") -> list:
        return self.vector(cross(a, b), name)

    def matvec(self, R, v, name: str = "t") -> list:
        return [self.let(dot(row, v), name) for row in R]

    def matTvec(self, R, v, name: str = "t") -> list:
        return [self.let(dot([R[k][i] for k in range(3)], v), name) for i in range(3)]

    def matmul(self, A, B, name: str = "R") -> tuple:
        return tuple(tuple(self.let(dot(A[i], [B[k][j] for k in range(3)]), name)
                           for j in range(3)) for i in range(3))

    def congruence(self, R, S, name: str = "I") -> tuple:
        """``R S R^T`` of a symmetric ``S`` (its upper triangle computed once)."""
        A = self.matmul(R, S, name)
        out = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(i, 3):
                out[i][j] = out[j][i] = self.let(dot(A[i], R[j]), name)
        return tuple(tuple(row) for row in out)

    def program(self, result: sympy.Matrix) -> Program:
        """The assignments ``result`` needs (in order) and ``result``, with every
        subexpression used more than once made an assignment (:func:`share_subexpressions`)."""
        needed = set(result.free_symbols)
        kept = []
        for symbol, e in reversed(self.assignments):
            if symbol in needed:
                kept.append((symbol, e))
                needed |= e.free_symbols
        assignments, result = share_subexpressions(tuple(reversed(kept)), result)
        return Program(assignments, result)


def share_subexpressions(assignments, result) -> tuple:
    """Name every subexpression that a program uses more than once.

    The recursions name each value they form, but a product such as ``cos(q) h_x`` may
    still be formed inline in two sums (a rotation applied to two vectors that share an
    entry). Uses are counted on the expression DAG (a repeated node's arguments count
    once), so this is linear in the program's size. The new assignment comes just
    before its first use; an assignment whose expression was met before, inside
    another, becomes an alias of that name.
    """
    uses: dict = {}

    def count(e):
        if e.is_Atom:
            return
        if e in uses:
            uses[e] += 1
            return
        uses[e] = 1
        for arg in e.args:
            count(arg)

    for _, e in assignments:
        count(e)
    for e in result:
        count(e)
    out: list = []
    name: dict = {}   # repeated expression -> its symbol
    alias: dict = {}  # dropped assignment's symbol -> the symbol of the same value

    def rewrite(e, top: bool = False):
        if e.is_Atom:
            return alias.get(e, e)
        if e in name:
            return name[e]
        args = [rewrite(arg) for arg in e.args]
        new = e.func(*args) if any(a is not b for a, b in zip(args, e.args)) else e
        if uses[e] > 1 and not top and not (new.is_Atom or new.is_number):
            symbol = sympy.Dummy("t")
            out.append((symbol, new))
            name[e] = symbol
            return symbol
        return new

    for symbol, e in assignments:
        if e in name:
            alias[symbol] = name[e]
            continue
        new = rewrite(e, top=True)
        if new.is_Atom or new.is_number:
            alias[symbol] = as_number(new) if new.is_number else new
            continue
        if uses[e] > 1:
            name[e] = symbol
        out.append((symbol, new))
    return tuple(out), result.applyfunc(rewrite)
