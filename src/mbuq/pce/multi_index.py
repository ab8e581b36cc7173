"""Multi-index sets of polynomial chaos bases.

Every set is listed in the thesis's *graded* order (thesis ch. 2; docs/theory.md): by total
degree, and within one degree by decreasing power of the first variable, then
of the second, and so on (reverse lexicographic). For two variables and order
2 this is ``[[0,0],[1,0],[0,1],[2,0],[1,1],[0,2]]``.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb, factorial

import numpy as np

__all__ = ["total_order", "tensor", "hyperbolic", "multi_indices", "n_terms_total", "count_terms",
           "TRUNCATIONS"]

TRUNCATIONS = ("total", "tensor", "hyperbolic")


def _sparse(n_vars: int, degree: int, cap: int, q: float, limit: float | None):
    """The ``n_vars``-vectors of non-negative integers summing to ``degree``, every entry at
    most ``cap`` (and, for ``q < 1``, q-norm at most ``limit``), in reverse-lexicographic
    order, as ``(positions, values)`` of their non-zero entries.

    Output-sensitive: a branch is entered only if it can still be completed (the rest fits
    the entries left; for the q-norm, the cheapest completion, the whole rest in one entry,
    since ``b**q`` is subadditive), so the cost is the set's size times the degree, not the
    ``C(n_vars + degree - 1, degree)`` compositions a filter would look at. In reverse-lex
    order the vectors whose next non-zero entry is at position ``j`` come before those
    whose next non-zero entry is later, larger values first.
    """
    slack = None if limit is None else limit + 1e-9  # prune loosely; the exact test is last

    def grow(start, remaining, total, positions, values):
        if remaining == 0:
            yield positions, values
            return
        for j in range(start, n_vars):
            room = (n_vars - j - 1) * cap
            for v in range(min(remaining, cap), 0, -1):
                rest = remaining - v
                if rest > room:
                    break
                grown = total + v ** q if slack is not None else total
                if slack is not None and \
                        (grown + (rest ** q if rest else 0.0)) ** (1.0 / q) > slack:
                    continue
                yield from grow(j + 1, rest, grown, positions + (j,), values + (v,))

    yield from grow(0, degree, 0.0, (), ())


def _check(n_vars, order) -> tuple[int, int]:
    if isinstance(n_vars, bool) or int(n_vars) != n_vars or n_vars < 1:
        raise ValueError(f"number of variables must be a positive integer, got {n_vars!r}")
    if isinstance(order, bool) or int(order) != order or order < 0:
        raise ValueError(f"order must be a non-negative integer, got {order!r}")
    return int(n_vars), int(order)


@lru_cache(maxsize=128)
def _graded(n_vars: int, max_degree: int, max_each: int | None, q: float) -> np.ndarray:
    cap = max_degree if max_each is None else max_each
    limit = max_each + 1e-10 if q < 1.0 else None
    rows, cols, vals = [], [], []
    count = 0
    for degree in range(max_degree + 1):
        for positions, values in _sparse(n_vars, degree, cap, q, limit):
            if limit is not None and sum(b**q for b in values) ** (1.0 / q) > limit:
                continue
            rows.extend([count] * len(positions))
            cols.extend(positions)
            vals.extend(values)
            count += 1
    out = np.zeros((count, n_vars), dtype=np.int64)
    out[rows, cols] = vals
    out.setflags(write=False)
    return out


def total_order(n_vars: int, order: int) -> np.ndarray:
    """Multi-indices with total degree ``≤ order``; shape ``(n_terms, n_vars)``.

    ``n_terms = (n_vars + order)! / (n_vars! order!)``.
    """
    n_vars, order = _check(n_vars, order)
    return _graded(n_vars, order, None, 1.0)


def tensor(n_vars: int, order: int) -> np.ndarray:
    """Multi-indices with every degree ``≤ order`` (full tensor); ``(order+1)**n_vars`` rows."""
    n_vars, order = _check(n_vars, order)
    return _graded(n_vars, n_vars * order, order, 1.0)


def hyperbolic(n_vars: int, order: int, q: float) -> np.ndarray:
    """Hyperbolic (q-norm) truncation: ``(Σ_j β_j^q)^(1/q) ≤ order``, ``0 < q ≤ 1``.

    ``q = 1`` is the total-order set; smaller ``q`` drops high-order
    interaction terms first.
    """
    n_vars, order = _check(n_vars, order)
    q = float(q)
    if not 0.0 < q <= 1.0:
        raise ValueError(f"hyperbolic truncation needs 0 < q <= 1, got q={q!r}")
    return _graded(n_vars, order, order, q) if q < 1.0 else total_order(n_vars, order)


def multi_indices(n_vars: int, order: int, truncation: str = "total", q: float | None = None):
    """The multi-index set of a truncation scheme chosen by name.

    Parameters
    ----------
    truncation : {"total", "tensor", "hyperbolic"}
        Scheme; ``"hyperbolic"`` needs ``q``.
    """
    if truncation == "total":
        return total_order(n_vars, order)
    if truncation == "tensor":
        return tensor(n_vars, order)
    if truncation == "hyperbolic":
        if q is None:
            raise ValueError("hyperbolic truncation needs a q-norm parameter q in (0, 1]")
        return hyperbolic(n_vars, order, q)
    raise ValueError(f"unknown truncation {truncation!r}; expected one of {list(TRUNCATIONS)}")


def n_terms_total(n_vars: int, order: int) -> int:
    """Number of total-order terms, ``(n_vars + order)! / (n_vars! order!)``."""
    n_vars, order = _check(n_vars, order)
    return comb(n_vars + order, order)


def count_terms(n_vars: int, order: int, truncation: str = "total", q: float | None = None,
                cap: int | None = None) -> int:
    """Number of multi-indices of a truncation, counted without listing them.

    ``total``: ``C(n_vars + order, order)``; ``tensor``: ``(order + 1) ** n_vars``;
    ``hyperbolic``: the index vectors with ``k`` non-zero entries are ``C(n_vars, k)``
    placements of the ordered ``k``-tuples of positive degrees within the q-norm, whose
    number does not depend on ``n_vars``; those tuples are counted as partitions (each
    with its number of orderings), so the count costs the partitions of at most
    ``order ** q`` parts, however many variables there are. The same sets as
    :func:`multi_indices` (tested).

    ``cap``: stop as soon as the count exceeds it and return that partial count (some
    number above ``cap``), so a huge hyperbolic set costs no more to refuse than a small
    one to count.
    """
    n_vars, order = _check(n_vars, order)
    if truncation == "total":
        return comb(n_vars + order, order)
    if truncation == "tensor":
        return (order + 1) ** n_vars
    if truncation != "hyperbolic":
        raise ValueError(f"unknown truncation {truncation!r}; expected one of {list(TRUNCATIONS)}")
    if q is None:
        raise ValueError("hyperbolic truncation needs a q-norm parameter q in (0, 1]")
    q = float(q)
    if not 0.0 < q <= 1.0:
        raise ValueError(f"hyperbolic truncation needs 0 < q <= 1, got q={q!r}")
    if q == 1.0:
        return comb(n_vars + order, order)
    # The same test as _graded: (sum b**q) ** (1/q) <= order + 1e-10.
    limit = order + 1e-10
    found = [1]  # the zero index

    def partitions(largest: int, total: float, parts: tuple) -> bool:
        # Non-increasing positive tuples extending ``parts``, parts at most ``largest``;
        # False once the count passed ``cap``.
        for b in range(largest, 0, -1):
            grown = total + b ** q
            if grown ** (1.0 / q) > limit:
                continue
            tail = parts + (b,)
            found[0] += comb(n_vars, len(tail)) * _orderings(tail)
            if cap is not None and found[0] > cap:
                return False
            if len(tail) < n_vars and not partitions(b, grown, tail):
                return False
        return True

    partitions(order, 0.0, ())
    return found[0]


def _orderings(parts: tuple) -> int:
    """Distinct orderings of a multiset ``parts``: ``k! / prod(multiplicity!)``."""
    out, seen = factorial(len(parts)), {}
    for p in parts:
        seen[p] = seen.get(p, 0) + 1
    for m in seen.values():
        out //= factorial(m)
    return out
