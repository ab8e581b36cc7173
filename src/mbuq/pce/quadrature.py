"""Multivariate quadrature in germ space: tensor Gauss grids and Smolyak sparse grids.

Both work for any mix of Askey families and data measures, one Gauss rule per variable.
Weights are for the joint probability density of the germs, so they sum to 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import comb

import numpy as np

from . import polynomials
from .distributions import Distribution

__all__ = ["Grid", "tensor_grid", "smolyak_grid", "gauss", "product_grid", "MAX_TENSOR_NODES",
           "smolyak_size", "product_grid_size", "product_grid_counts"]

#: Largest tensor grid :func:`product_grid` builds before it switches to a Smolyak grid.
MAX_TENSOR_NODES = 20_000


@dataclass(frozen=True)
class Grid:
    """Quadrature nodes and weights in germ space.

    Attributes
    ----------
    nodes : ndarray, shape (n_nodes, n_vars)
        Germ values ``ζ``.
    weights : ndarray, shape (n_nodes,)
        Weights; they sum to 1 (Smolyak weights may be negative).
    kind : str
        ``"tensor"`` or ``"smolyak"``.
    """

    nodes: np.ndarray
    weights: np.ndarray
    kind: str

    @property
    def n_nodes(self) -> int:
        return self.nodes.shape[0]

    def integrate(self, values) -> np.ndarray:
        """``Σ_k w_k f(ζ_k)`` for values of shape ``(n_nodes, ...)``."""
        return np.tensordot(self.weights, np.asarray(values, dtype=float), axes=(0, 0))


def _families(distributions):
    if isinstance(distributions, Distribution):
        distributions = (distributions,)
    return tuple(d.family for d in distributions)


def gauss(distribution: Distribution, n: int) -> tuple[np.ndarray, np.ndarray]:
    """1-D Gauss rule with ``n`` nodes for a distribution's germ; exact to degree ``2n - 1``."""
    return polynomials.gauss(distribution.family, n)


def _tensor(rules) -> tuple[np.ndarray, np.ndarray]:
    nodes = np.stack(np.meshgrid(*[r[0] for r in rules], indexing="ij"), axis=-1)
    weights = np.ones(())
    for r in rules:
        weights = np.multiply.outer(weights, r[1])
    return nodes.reshape(-1, len(rules)), weights.reshape(-1)


def tensor_grid(distributions, n) -> Grid:
    """Tensor product of Gauss rules.

    Parameters
    ----------
    distributions : Distribution or sequence of Distribution
        One per germ.
    n : int or sequence of int
        Nodes per variable; exact for polynomials of degree ``≤ 2n_j - 1`` in
        each variable ``j``.
    """
    families = _families(distributions)
    if np.ndim(n) > 1 or (np.ndim(n) == 1 and len(n) != len(families)):
        raise ValueError(
            f"tensor_grid: n must be one node count or one per variable ({len(families)}), "
            f"got {n!r}"
        )
    counts = np.broadcast_to(np.asarray(n, dtype=int), (len(families),))
    nodes, weights = _tensor([polynomials.gauss(f, int(m)) for f, m in zip(families, counts)])
    return Grid(nodes, weights, "tensor")


def smolyak_grid(distributions, level: int) -> Grid:
    """Smolyak sparse grid (combination technique) of 1-D Gauss rules.

    The 1-D rule of index ``i ≥ 1`` has ``i`` nodes (exact to degree
    ``2i - 1``). With ``d`` variables the grid sums the tensor rules of the
    indices with ``max(d, level + 1) ≤ |i| ≤ level + d``, weighted by
    ``(-1)^(level + d - |i|) C(d - 1, level + d - |i|)``. It is exact for every
    polynomial of *total* degree ``≤ 2 level + 1``. Coincident nodes are merged.

    Parameters
    ----------
    distributions : Distribution or sequence of Distribution
        One per germ.
    level : int
        Accuracy level ``≥ 0``; level 0 is the one-node (mean) rule.
    """
    families = _families(distributions)
    d = len(families)
    level = int(level)
    if level < 0:
        raise ValueError(f"Smolyak level must be >= 0, got {level}")
    rules = [[polynomials.gauss(f, i) for i in range(1, level + 2)] for f in families]
    centre = np.array([r[0][0][0] for r in rules])  # the one-node rule of every variable
    chunks_nodes, chunks_weights = [], []
    # Index vectors i = 1 + e with excess e >= 0, |e| <= level; only the few
    # variables with e_j > 0 have more than one node, so each tensor rule is
    # built over those alone and the other coordinates are the one-node centre.
    for excess in range(max(0, level - d + 1), level + 1):
        coefficient = (-1) ** (level - excess) * comb(d - 1, level - excess)
        for active, extra in _sparse_compositions(excess, d):
            sub = [rules[j][e] for j, e in zip(active, extra)]
            sub_nodes, sub_weights = _tensor(sub) if sub else (np.zeros((1, 0)), np.ones(1))
            nodes = np.broadcast_to(centre, (sub_nodes.shape[0], d)).copy()
            nodes[:, list(active)] = sub_nodes
            chunks_nodes.append(nodes)
            chunks_weights.append(coefficient * sub_weights)
    nodes = np.concatenate(chunks_nodes)
    weights = np.concatenate(chunks_weights)
    # Symmetric rules share nodes (e.g. 0 for odd counts); merge them by
    # rounding to a grid far finer than any node spacing.
    keys = np.ascontiguousarray(np.round(nodes, 12)) + 0.0  # + 0.0 turns -0.0 into 0.0
    unique, first, inverse = np.unique(
        keys.view(np.dtype((np.void, keys.dtype.itemsize * d))).ravel(),
        return_index=True, return_inverse=True,
    )
    merged = np.zeros(unique.shape[0])
    np.add.at(merged, inverse.reshape(-1), weights)
    keep = merged != 0.0
    return Grid(nodes[first][keep], merged[keep], "smolyak")


def _sparse_compositions(total: int, d: int):
    """``(active, values)``: positions and positive values of the ``d``-vectors of
    non-negative integers summing to ``total`` (all such vectors, sparsely)."""
    if total == 0:
        yield (), ()
        return

    def parts(remaining, start):
        if remaining == 0:
            yield (), ()
            return
        for position in range(start, d):
            for value in range(1, remaining + 1):
                for rest_pos, rest_val in parts(remaining - value, position + 1):
                    yield (position,) + rest_pos, (value,) + rest_val

    yield from parts(total, 0)


def product_grid_counts(distributions, degrees) -> np.ndarray:
    """Nodes per variable of :func:`product_grid`'s tensor grid: ``2 p_j + 1`` for highest
    degree ``p_j``, but at most the ``n_j`` distinct points of a data measure. Its
    ``n_j``-node Gauss rule is the measure itself (the points, with their frequencies as
    weights), so an inner product over it is exact, not an approximation; a larger rule
    does not exist."""
    families = _families(distributions)
    counts = np.broadcast_to(2 * np.asarray(degrees, dtype=int) + 1, (len(families),)).copy()
    for j, family in enumerate(families):
        top = polynomials.max_nodes(family)
        if top is not None:
            counts[j] = min(counts[j], top)
    return counts


def product_grid(basis, smolyak_level: int, max_nodes: int | None = None) -> Grid:
    """The grid of inner products with the terms of ``basis``: a tensor Gauss grid of
    ``2 p_j + 1`` nodes in variable ``j`` (``p_j`` its highest degree; exact to degree
    ``4 p_j + 1``; a data measure's: at most its points, :func:`product_grid_counts`), or,
    when that grid would exceed ``max_nodes`` (default :data:`MAX_TENSOR_NODES`), a
    Smolyak grid of ``smolyak_level`` (polynomial, not exponential, growth with the
    number of variables)."""
    limit = MAX_TENSOR_NODES if max_nodes is None else max_nodes
    counts = product_grid_counts(basis.distributions, basis.max_degrees)
    if np.prod(counts.astype(float)) <= limit:
        return tensor_grid(basis.distributions, counts)
    return smolyak_grid(basis.distributions, smolyak_level)


# -- sizes, without building ------------------------------------------------------------
def _symmetric(family) -> bool:
    """Whether the family's Gauss rules are symmetric about 0 (every odd rule holds 0,
    which is also the one-node rule's node). A data measure is when every ``α_k``
    vanishes (data symmetric about their mean), to below the 1e-12 to which
    :func:`smolyak_grid` merges nodes; measured data almost never are."""
    if family.name == "data":
        return all(abs(alpha) < 1e-12 for alpha, _ in family.recurrence)
    return family.name in ("legendre", "hermite") or \
        (family.name == "jacobi" and family.a == family.b)


def _times(a: list, b: list, top: int) -> list:
    """Product of two polynomials (coefficient lists), truncated above degree ``top``."""
    out = [0] * (top + 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b[:top + 1 - i]):
                out[i + j] += x * y
    return out


def _power(a: list, n: int, top: int) -> list:
    out = [1] + [0] * top
    while n:
        if n & 1:
            out = _times(out, a, top)
        a = _times(a, a, top)
        n >>= 1
    return out


def smolyak_size(distributions, level: int) -> tuple[int, int]:
    """``(nodes, built)`` of :func:`smolyak_grid` without building it: ``built`` the nodes
    of its tensor rules before coincident ones are merged (what its construction holds),
    ``nodes`` the merged count.

    Counted with generating functions over the Smolyak excess ``e = i - 1`` of each
    variable: rule ``i`` has ``i`` nodes. Merged: the rules of a symmetric family (Legendre,
    Hermite, symmetric Jacobi) share only 0, which every odd rule holds; other families
    share none. ``nodes`` is exact under that assumption (nodes whose weights cancel
    exactly would be dropped too: an estimate to within a few per cent, tested).
    """
    families = _families(distributions)
    d, level = len(families), int(level)
    if level < 0:
        raise ValueError(f"Smolyak level must be >= 0, got {level}")
    low = max(0, level - d + 1)
    every = [e + 1 for e in range(level + 1)]  # h(x): rule e + 1 has e + 1 nodes
    built = sum(_power(every, d, level)[low:])
    n_sym = sum(_symmetric(f) for f in families)
    # Symmetric variable: 0 (taken by any odd rule) or a non-zero node of rule e + 1.
    nonzero = [0] + [e + 1 - (e % 2 == 0) for e in range(1, level + 1)]
    rest = _power(every, d - n_sym, level)
    with_zero = _times(_power([1] + nonzero[1:], n_sym, level), rest, level)
    without_zero = _times(_power(nonzero, n_sym, level), rest, level)
    # A node whose non-zero coordinates use excess S is in the grid when S <= level and
    # S >= low, or when one of its coordinates is 0 (whose rule's excess can make up the
    # rest: any even number, and low..level holds one when d >= 2).
    nodes = sum(with_zero) - sum(without_zero[:low]) if d >= 2 else built
    return int(nodes), int(built)


def product_grid_size(distributions, max_degree: int, smolyak_level: int,
                      max_nodes: int | None = None) -> tuple[str, int, int]:
    """``(kind, nodes, built)`` of :func:`product_grid` for a basis whose highest degree
    in every variable is ``max_degree``, without building it (see :func:`smolyak_size`)."""
    limit = MAX_TENSOR_NODES if max_nodes is None else max_nodes
    tensor = math.prod(int(c) for c in product_grid_counts(distributions, int(max_degree)))
    if tensor <= limit:
        return "tensor", tensor, tensor
    nodes, built = smolyak_size(distributions, smolyak_level)
    return "smolyak", nodes, built
