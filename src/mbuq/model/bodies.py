"""Rigid bodies and the energies they give (docs/theory.md, "Bodies").

A body is its mass m, the position c(q; s) of its centre of mass, its orientation and
its inertia about the centre of mass. Planar bodies have ``c = [x, y]``, an angle θ(q; s)
and a scalar inertia I; spatial bodies have ``c = [x, y, z]``, a rotation matrix R(q; s)
from the body frame to the frame of ``c`` and an inertia matrix I (body frame). With
ċ = ∂c/∂q q̇ and the angular velocity ω = θ̇ (planar) or ω = vee(Rᵀ Ṙ) (spatial, body
frame, Ṙ = Σ_i ∂R/∂q_i q̇_i),

    T = Σ ½ m |ċ|² + ½ ωᵀ I ω,        V = -Σ m g·c,

g the gravity vector in the frame of ``c``. These are exact for rigid bodies; the
equations of motion follow from them by Lagrange's equations
(:func:`mbuq.model.dynamics.lagrange_equations`).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from .expressions import differentiate

__all__ = ["Body", "body_energies", "axis_rotation"]


@dataclass(frozen=True)
class Body:
    """One rigid body of a ``[bodies]`` section.

    Attributes
    ----------
    name : str
    mass : sympy.Expr
        m (kg).
    com : tuple of sympy.Expr
        The centre of mass, 2 (planar) or 3 (spatial) expressions (m).
    orientation : sympy.Expr or sympy.Matrix
        The angle θ (rad) of a planar body, the 3×3 rotation matrix R of a spatial one.
    inertia : sympy.Expr or sympy.Matrix
        About the centre of mass (kg m²): a scalar (planar), a 3×3 matrix in the body
        frame (spatial).
    """

    name: str
    mass: sympy.Expr
    com: tuple
    orientation: object
    inertia: object

    @property
    def spatial(self) -> bool:
        return len(self.com) == 3


def axis_rotation(axis: str, angle) -> sympy.Matrix:
    """The rotation matrix of ``angle`` (rad) about the body axis ``"x"``, ``"y"`` or ``"z"``."""
    c, s = sympy.cos(angle), sympy.sin(angle)
    if axis == "x":
        return sympy.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return sympy.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    if axis == "z":
        return sympy.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    raise ValueError(f"unknown rotation axis {axis!r}; expected 'x', 'y' or 'z'")


def _rate(expr, q, qd):
    """d expr / dt = Σ_i ∂expr/∂q_i q̇_i."""
    return sympy.Add(*[differentiate(expr, c) * v for c, v in zip(q, qd)])


def body_energies(bodies, gravity, q, qd) -> tuple:
    """T and V of ``bodies`` (see the module docstring).

    Parameters
    ----------
    bodies : sequence of Body
        All planar or all spatial.
    gravity : sequence of sympy.Expr
        g, as many components as the centres of mass (m/s²).
    q, qd : sequence of sympy.Symbol
        Coordinates and their velocity symbols.

    Returns
    -------
    (sympy.Expr, sympy.Expr)
        The kinetic energy T(q, q̇; s) and the potential energy V(q; s) (J).
    """
    kinetic, potential = sympy.Integer(0), sympy.Integer(0)
    for body in bodies:
        velocity = [_rate(c, q, qd) for c in body.com]
        translation = sympy.Add(*[v**2 for v in velocity])
        if body.spatial:
            rotation = sympy.Matrix(body.orientation)
            rate = rotation.applyfunc(lambda e: _rate(e, q, qd))
            spin = rotation.T * rate  # skew-symmetric: ω in the body frame
            omega = sympy.Matrix([spin[2, 1], spin[0, 2], spin[1, 0]])
            rotational = (omega.T * sympy.Matrix(body.inertia) * omega)[0, 0]
        else:
            rotational = body.inertia * _rate(body.orientation, q, qd) ** 2
        kinetic += sympy.Rational(1, 2) * (body.mass * translation + rotational)
        potential -= body.mass * sympy.Add(*[g * c for g, c in zip(gravity, body.com)])
    return kinetic, potential
