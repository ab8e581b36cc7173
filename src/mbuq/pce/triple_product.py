"""Triple products ``⟨Λ_i Λ_j Λ_k⟩`` and the Galerkin product of expansions.

The multivariate triple product factors over variables,
``⟨Λ_i Λ_j Λ_k⟩ = Π_d ⟨λ_{β_id} λ_{β_jd} λ_{β_kd}⟩``, and each 1-D factor is
computed exactly by a Gauss rule of ``⌈(3p + 1) / 2⌉`` nodes. A 1-D factor
vanishes unless each degree is at most the sum of the other two, so the
tensor is sparse; it is stored as coordinate lists and cached on the basis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import sparse

from . import polynomials
from .basis import Basis

__all__ = ["TripleProduct", "triple_product", "galerkin_product", "galerkin_matrix"]

# Entries below this, relative to c_i c_j c_k, are rounding noise of exact zeros.
_ZERO = 1e-13
# Dense (n_terms, n_terms, chunk) blocks of at most this many entries.
_BLOCK = 4_000_000
#: A Galerkin product keeps only the entries touching its operands' non-zero terms when
#: they are fewer than this share of all (selecting them costs about as much as a
#: fraction of the full product).
SPARSE_OPERANDS = 0.5


@dataclass(frozen=True, eq=False)
class TripleProduct:
    """Sparse ``⟨Λ_i Λ_j Λ_k⟩`` in coordinate form.

    Attributes
    ----------
    i, j, k : ndarray of int
        Coordinates of the non-zero entries.
    value : ndarray
        ``⟨Λ_i Λ_j Λ_k⟩``.
    reduce : scipy.sparse.csr_matrix, shape (n_terms, nnz)
        ``value / c_k²`` placed at row ``k``: the Galerkin product is
        ``reduce @ (a[i] * b[j])``.
    """

    i: np.ndarray
    j: np.ndarray
    k: np.ndarray
    value: np.ndarray
    reduce: sparse.csr_matrix

    @property
    def nnz(self) -> int:
        return self.value.size

    @cached_property
    def by_output(self) -> tuple:
        """``(i, j, k, value / c_k²)`` sorted by ``k``, for products that need some
        entries only (summed by :func:`numpy.add.reduceat`)."""
        order = np.argsort(self.k, kind="stable")
        # reduce holds value / c_k² in row k of each entry's column: read the weights back.
        weights = np.asarray(self.reduce.sum(axis=0)).ravel()
        return self.i[order], self.j[order], self.k[order], weights[order]

    def dense(self) -> np.ndarray:
        """The full ``(n_terms, n_terms, n_terms)`` array (for small bases and tests)."""
        n = self.reduce.shape[0]
        out = np.zeros((n, n, n))
        out[self.i, self.j, self.k] = self.value
        return out


def _one_d_table(family, degree: int, normalized: bool) -> np.ndarray:
    nodes, weights = polynomials.gauss(family, (3 * degree) // 2 + 1)
    values = polynomials.evaluate(family, degree, nodes, normalized)
    return np.einsum("an,bn,cn,n->abc", values, values, values, weights)


def triple_product(basis: Basis) -> TripleProduct:
    """The sparse triple-product tensor of ``basis``, computed once and cached on it."""
    return basis.derived("triple_product", lambda: _triple_product(basis))


def _triple_product(basis: Basis) -> TripleProduct:
    beta = basis.multi_indices
    n = basis.n_terms
    tables = [
        _one_d_table(f, int(basis.max_degrees[d]), basis.normalized)
        for d, f in enumerate(basis.families)
    ]
    root_norms = np.sqrt(basis.norms)
    chunk = max(1, _BLOCK // max(1, n * n))
    found_i, found_j, found_k, found_v = [], [], [], []
    for start in range(0, n, chunk):
        ks = np.arange(start, min(n, start + chunk))
        block = np.ones((n, n, ks.size))
        for d, table in enumerate(tables):
            b = beta[:, d]
            block *= table[b[:, None, None], b[None, :, None], b[ks][None, None, :]]
        size = root_norms[:, None, None] * root_norms[None, :, None] * root_norms[ks][None, None, :]
        ii, jj, kk = np.nonzero(np.abs(block) > _ZERO * size)
        found_i.append(ii)
        found_j.append(jj)
        found_k.append(ks[kk])
        found_v.append(block[ii, jj, kk])
    i, j, k = (np.concatenate(x) for x in (found_i, found_j, found_k))
    value = np.concatenate(found_v)
    reduce = sparse.csr_matrix(
        (value / basis.norms[k], (k, np.arange(value.size))), shape=(n, value.size)
    )
    return TripleProduct(i, j, k, value, reduce)


def galerkin_product(basis: Basis, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Coefficients of the Galerkin product: ``c_k = Σ_ij a_i b_j ⟨Λ_i Λ_j Λ_k⟩ / c_k²``.

    This is the exact projection onto the basis of the product of the two
    truncated expansions.

    Parameters
    ----------
    a, b : ndarray, shapes (n_terms, *s_a) and (n_terms, *s_b)
        Coefficient arrays whose trailing shapes broadcast.
    """
    t = triple_product(basis)
    i, j, k, weights = t.by_output
    used = _used_terms(a)[i] & _used_terms(b)[j]
    if np.count_nonzero(used) < SPARSE_OPERANDS * t.nnz:
        # Operands that use few terms (a function of one variable, a product of two
        # such) need only the entries that touch those terms.
        entries = np.flatnonzero(used)
        products = a[i[entries]] * b[j[entries]]
        shape = products.shape[1:]
        out = np.zeros((basis.n_terms,) + shape)
        if entries.size:
            ks = k[entries]
            starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
            weighted = products * weights[entries].reshape((-1,) + (1,) * len(shape))
            out[ks[starts]] = np.add.reduceat(weighted, starts, axis=0)
        return out
    products = a[t.i] * b[t.j]
    shape = products.shape[1:]
    out = t.reduce @ products.reshape(t.nnz, -1)
    return np.asarray(out).reshape((basis.n_terms,) + shape)


def _used_terms(a: np.ndarray) -> np.ndarray:
    """Whether each term of a coefficient array is non-zero anywhere, ``(n_terms,)``."""
    return np.any(a.reshape(a.shape[0], -1) != 0, axis=1)


def galerkin_matrix(basis: Basis, a: np.ndarray) -> np.ndarray:
    """Matrices ``G(a)`` with ``galerkin_product(a, b) = G(a) @ b`` for every ``b``.

    Parameters
    ----------
    a : ndarray, shape (n_terms, *s)
        Coefficients of one expansion (or of an array of them).

    Returns
    -------
    ndarray, shape (*s, n_terms, n_terms)
        ``G[..., k, j] = Σ_i a_i ⟨Λ_i Λ_j Λ_k⟩ / c_k²``. These are the blocks of
        intrusive Galerkin Jacobians.
    """
    t = triple_product(basis)
    n = basis.n_terms
    shape = a.shape[1:]
    flat = a.reshape(n, -1)
    out = np.zeros((flat.shape[1], n, n))
    weights = t.value / basis.norms[t.k]
    contrib = flat[t.i].T * weights  # (m, nnz)
    np.add.at(out, (slice(None), t.k, t.j), contrib)
    return out.reshape(shape + (n, n))
