"""Tensor Gauss rules from scipy.special.roots_* — an implementation independent of mbuq's
Golub–Welsch rules, for checking norms, expectations and triple products."""

from __future__ import annotations

import itertools

import numpy as np
from scipy import special

import mbuq


def scipy_tensor_rule(dists, n):
    """Nodes ``(n**d, d)`` in germ space and probability weights of the tensor rule."""
    rules = []
    for d in dists:
        if isinstance(d, mbuq.Uniform):
            x, w = special.roots_legendre(n)
        elif isinstance(d, mbuq.Normal):
            x, w = special.roots_hermitenorm(n)
        elif isinstance(d, mbuq.Exponential):
            x, w = special.roots_laguerre(n)
        elif isinstance(d, mbuq.Gamma):
            x, w = special.roots_genlaguerre(n, d.shape - 1)
        else:
            x, w = special.roots_jacobi(n, d.beta - 1, d.alpha - 1)
        rules.append((x, w / w.sum()))
    nodes = np.array(list(itertools.product(*[r[0] for r in rules])))
    weights = np.prod(np.array(list(itertools.product(*[r[1] for r in rules]))), axis=1)
    return nodes, weights
