"""A planar open-chain arm with random lengths and joint offsets, and its exact moments.

The tool point of ``n`` links with lengths ``L_i`` and joint angles ``θ_j = θ0_j + δ_j``
is ``x = Σ_i L_i cos φ_i``, ``y = Σ_i L_i sin φ_i``, with the links' absolute angles
``φ = A θ``: ``φ_i = Σ_{j≤i} θ_j`` for revolute joints in series (``A`` lower triangular
ones), or ``φ_i = θ_i`` for joints that set each link's absolute angle (``A = I``:
parallelogram-driven links; the ``absolute`` arm, whose expressions stay small for many
links).

With the lengths independent of the offsets and ``δ_j ~ N(0, σ_j²)`` independent, any
``φ_i ± φ_k`` is normal with mean ``Φ_i ± Φ_k`` (``Φ = A θ0``) and variance
``V±_ik = Σ_j (A_ij ± A_kj)² σ_j²``, and ``E[cos(m + Z)] = cos(m) e^{-v/2}`` for
``Z ~ N(0, v)`` gives

    E[cos φ_i] = cos Φ_i e^{-V_i/2},    E[sin φ_i] = sin Φ_i e^{-V_i/2}    (V_i = V+_ii / 4),
    E[cos φ_i cos φ_k] = ½ [cos(Φ_i - Φ_k) e^{-V-_ik/2} + cos(Φ_i + Φ_k) e^{-V+_ik/2}],
    E[sin φ_i sin φ_k] = ½ [cos(Φ_i - Φ_k) e^{-V-_ik/2} - cos(Φ_i + Φ_k) e^{-V+_ik/2}].

With ``E[L_i L_k] = l_i l_k + δ_ik var(L_i)``: ``E[x] = Σ l_i E[cos φ_i]``,
``E[x²] = Σ_{i,k} E[L_i L_k] E[cos φ_i cos φ_k]``, and the same for ``y``.
:func:`quadrature_moments` checks the closed form by Gauss quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Arm:
    """Nominal lengths ``l`` (m), their spread ``spread`` (m: the std of a normal length,
    the half-width of a uniform one), the law of the lengths, nominal joint angles
    ``theta0`` (rad) and the std ``sigma`` (rad) of the normal joint offsets; ``absolute``:
    each joint sets its link's absolute angle (else the joints are in series)."""

    l: tuple
    spread: tuple
    law: str
    theta0: tuple
    sigma: tuple
    absolute: bool = False

    @property
    def n(self) -> int:
        return len(self.l)

    @property
    def angles(self) -> np.ndarray:
        """``A`` of ``φ = A θ``."""
        return np.eye(self.n) if self.absolute else np.tril(np.ones((self.n, self.n)))

    @property
    def length_var(self) -> np.ndarray:
        s = np.asarray(self.spread, float)
        return s**2 if self.law == "normal" else s**2 / 3.0


def arm(n: int, law: str = "normal", length_spread: float = 0.01,
        sigma: float = 0.02, absolute: bool = False) -> Arm:
    """An ``n``-link arm of lengths 1.0 .. 0.5 m with nominal joint angles alternating
    around a gentle curl; spreads relative to the length, offsets of std ``sigma`` rad."""
    lengths = tuple(float(v) for v in np.linspace(1.0, 0.5, n))
    theta0 = tuple(float(0.4 * np.cos(1.3 * j) + 0.1) for j in range(n))
    if absolute:
        theta0 = tuple(float(v) for v in np.cumsum(theta0))  # the same nominal pose
    return Arm(lengths, tuple(length_spread * v for v in lengths), law, theta0,
               tuple(float(sigma) for _ in range(n)), absolute)


def problem_text(a: Arm) -> str:
    """The arm as a problem file: lengths ``L<i>`` and offsets ``d<j>`` random, every joint
    driven (``theta<j> = theta0_j + d<j>``), the tool point ``x``, ``y`` as outputs."""
    kind = "absolute joint angles" if a.absolute else "joints in series"
    lines = [f'name = "planar arm of {a.n} links, {kind}"', "[parameters]"]
    for i, (l, s) in enumerate(zip(a.l, a.spread), 1):
        if a.law == "normal":
            lines.append(f'L{i} = {{ distribution = "normal", mean = {l!r}, std = {s!r} }}')
        else:
            lines.append(f'L{i} = {{ distribution = "uniform", low = {l - s!r}, '
                         f'high = {l + s!r} }}')
    for j, s in enumerate(a.sigma, 1):
        lines.append(f'd{j} = {{ distribution = "normal", mean = 0.0, std = {s!r} }}')
    lines.append("[coordinates]")
    for j, t in enumerate(a.theta0, 1):
        lines.append(f'theta{j} = {{ driven = true, value = "{t!r} + d{j}" }}')
    lines.append("[outputs]")
    for name, f in (("x", "cos"), ("y", "sin")):
        terms = [f"L{i}*{f}(theta{i})" if a.absolute else
                 f"L{i}*{f}({' + '.join(f'theta{j}' for j in range(1, i + 1))})"
                 for i in range(1, a.n + 1)]
        lines.append(f'{name} = "{" + ".join(terms)}"')
    return "\n".join(lines) + "\n"


def moments(a: Arm) -> dict:
    """``{"x": (mean, std), "y": (mean, std)}`` of the tool point (m), exactly."""
    l = np.asarray(a.l, float)
    A = a.angles
    big_phi = A @ np.asarray(a.theta0, float)
    var = np.asarray(a.sigma, float) ** 2
    minus = np.einsum("ikj,j->ik", (A[:, None, :] - A[None, :, :]) ** 2, var)
    plus = np.einsum("ikj,j->ik", (A[:, None, :] + A[None, :, :]) ** 2, var)
    difference = np.cos(big_phi[:, None] - big_phi[None, :]) * np.exp(-minus / 2)
    total = np.cos(big_phi[:, None] + big_phi[None, :]) * np.exp(-plus / 2)
    lengths = np.outer(l, l) + np.diag(a.length_var)
    damping = np.exp(-np.diag(plus) / 8)
    out = {}
    for name, first, sign in (("x", np.cos, 1.0), ("y", np.sin, -1.0)):
        mean = float(np.sum(l * first(big_phi) * damping))
        second = float(np.sum(lengths * 0.5 * (difference + sign * total)))
        out[name] = (mean, float(np.sqrt(second - mean**2)))
    return out


def quadrature_moments(a: Arm, nodes: int = 24) -> dict:
    """The moments of :func:`moments` by tensor Gauss quadrature over every variable
    (Gauss-Hermite for the normal ones, Gauss-Legendre for uniform lengths): for 2 links,
    exact in the lengths and converged to rounding in the offsets."""
    if a.n > 2:
        raise ValueError("tensor quadrature over 2n variables: use n <= 2")
    h, wh = np.polynomial.hermite_e.hermegauss(nodes)
    wh = wh / wh.sum()
    if a.law == "normal":
        axes_l = [(l + s * h, wh) for l, s in zip(a.l, a.spread)]
    else:
        g, wg = np.polynomial.legendre.leggauss(nodes)
        axes_l = [(l + s * g, wg / 2) for l, s in zip(a.l, a.spread)]
    axes_t = [(t + s * h, wh) for t, s in zip(a.theta0, a.sigma)]
    axes = axes_l + axes_t
    grids = np.meshgrid(*[x for x, _ in axes], indexing="ij")
    weights = grids[0] * 0 + 1.0
    for dim, (_, w) in enumerate(axes):
        shape = [1] * len(axes)
        shape[dim] = w.size
        weights = weights * w.reshape(shape)
    lengths, thetas = grids[:a.n], grids[a.n:]
    phi = np.stack(thetas) if a.absolute else np.cumsum(np.stack(thetas), axis=0)
    out = {}
    for name, f in (("x", np.cos), ("y", np.sin)):
        value = sum(lengths[i] * f(phi[i]) for i in range(a.n))
        mean = float(np.sum(weights * value))
        out[name] = (mean, float(np.sqrt(np.sum(weights * (value - mean) ** 2))))
    return out
