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

import numpy as np
import sympy

from .expressions import differentiate

__all__ = ["Body", "body_energies", "axis_rotation", "inertial_matrix", "inertial_violations",
           "principal_moments", "triangle_inequality", "TRIANGLE_TOLERANCE"]


@dataclass(frozen=True)
class Body:
    """One rigid body of a ``[bodies]`` section.

    Attributes
    ----------
    name : str
    mass : sympy.Expr
        m (kg), an expression of parameters.
    com : tuple of sympy.Expr
        The centre of mass, 2 (planar) or 3 (spatial) expressions (m).
    orientation : sympy.Expr or sympy.Matrix
        The angle θ (rad) of a planar body, the 3×3 rotation matrix R of a spatial one.
    inertia : sympy.Expr or sympy.Matrix
        About the centre of mass (kg m²): a scalar (planar), a 3×3 matrix in the body
        frame (spatial); expressions of parameters.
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


#: Relative tolerance of the inertia checks (rounding of moments that are exactly on the
#: boundary, e.g. a thin rod's zero moment about its axis).
INERTIA_TOL = 1e-12
#: Relative slack of the triangle inequalities of principal moments: a thin plate
#: (I3 = I1 + I2) lies on their boundary, and rounding must not make it unphysical.
TRIANGLE_TOLERANCE = 1e-9


def principal_moments(tensor: np.ndarray) -> tuple:
    """Principal moments ``(..., 3)`` (ascending; 0 where not finite) and finiteness
    ``(...)`` of inertia tensors ``(..., 3, 3)`` (kg m²)."""
    finite = np.all(np.isfinite(tensor), axis=(-2, -1))
    tensor = np.where(finite[..., None, None], tensor, 0.0)
    # Scaled to unit size first: the signs and the triangle inequalities do not change,
    # and huge entries (1e300) would not converge.
    scale = np.max(np.abs(tensor), axis=(-2, -1))
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.eigvalsh(tensor / scale[..., None, None]) * scale[..., None], finite


def triangle_inequality(moments: np.ndarray) -> np.ndarray:
    """Whether principal moments ``(..., 3)`` satisfy I_i <= I_j + I_k (the largest at most
    half their sum), with :data:`TRIANGLE_TOLERANCE` of relative slack and an absolute one
    at rounding level of their size."""
    size = np.max(np.abs(moments), axis=-1)
    return (2.0 * moments.max(axis=-1)
            <= moments.sum(axis=-1) * (1.0 + TRIANGLE_TOLERANCE) + 1e-12 * size)


def inertial_violations(bodies, values: np.ndarray, messages: bool = True) -> tuple:
    """What is unphysical in the bodies' masses and inertias, per parameter set.

    Parameters
    ----------
    bodies : sequence of Body
    values : ndarray, shape (B, n_values)
        :func:`inertial_matrix` evaluated at B parameter sets.
    messages : bool
        Whether to write the messages (the mask alone is cheaper).

    Returns
    -------
    (ndarray of bool, list of list of str)
        Per parameter set, whether something is unphysical, and what (when
        ``messages``): a negative mass, a negative inertia (planar), an inertia matrix
        that is not positive semidefinite or whose principal moments break a triangle
        inequality I_i <= I_j + I_k (spatial). A massless body is fine.
    """
    values = np.atleast_2d(values)
    size = values.shape[0]
    bad = np.zeros(size, dtype=bool)
    out = [[] for _ in range(size)] if messages else []
    column = 0
    for body in bodies:
        mass = values[:, column]
        if body.spatial:
            upper = values[:, column + 1: column + 7]
            inertia = np.empty((size, 3, 3))
            for entry, (i, j) in zip(upper.T, _UPPER):
                inertia[:, i, j] = inertia[:, j, i] = entry
            moments, finite = principal_moments(inertia)
            moments[~finite] = np.nan
            column += 7
        else:
            moments = values[:, column + 1: column + 2]
            column += 2
        with np.errstate(invalid="ignore"):
            scale = INERTIA_TOL * np.maximum(np.max(np.abs(moments), axis=1), 1e-300)
            negative_mass = ~(mass >= 0)
            indefinite = ~np.all(moments >= -scale[:, None], axis=1) & ~negative_mass
            triangle = (~triangle_inequality(moments) if body.spatial
                        else np.zeros(size, dtype=bool))
        triangle &= ~negative_mass & ~indefinite
        bad |= negative_mass | indefinite | triangle
        if not messages:
            continue
        for row in np.flatnonzero(negative_mass):
            out[row].append(f"body {body.name}: mass {mass[row]:.6g} kg is negative")
        for row in np.flatnonzero(indefinite | triangle):
            shown = ", ".join(f"{v:.6g}" for v in moments[row])
            out[row].append(f"body {body.name}: inertia is not positive semidefinite "
                            f"(principal moments {shown} kg m²)" if indefinite[row] else
                            f"body {body.name}: principal moments {shown} kg m² break the "
                            "triangle inequality I_i <= I_j + I_k")
    return bad, out


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def inertial_matrix(bodies) -> sympy.Matrix:
    """The bodies' masses and inertias as one column (mass, then the planar inertia or the
    six upper-triangle entries of the spatial one, per body)."""
    entries = []
    for body in bodies:
        entries.append(body.mass)
        if body.spatial:
            entries += [sympy.Matrix(body.inertia)[i, j] for i, j in _UPPER]
        else:
            entries.append(body.inertia)
    return sympy.Matrix(entries)
