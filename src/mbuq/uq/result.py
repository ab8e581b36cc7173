"""The result object of an uncertainty propagation, read by the CLI, JSON and reports."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["QuantityResult", "PropagationResult", "LEVELS"]

#: Kinematic levels, in order.
LEVELS = ("position", "velocity", "acceleration")


def _lists(a):
    """Nested lists for JSON; non-finite numbers become None."""
    if a is None:
        return None
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return float(a) if np.isfinite(a) else None
    return np.where(np.isfinite(a), a, None).tolist()


@dataclass(eq=False)
class QuantityResult:
    """Statistics of one random quantity (a coordinate or output at one level).

    Arrays have shape ``time`` (``()`` for one configuration, ``(n_t,)`` over a
    motion); units are those of the quantity (rad, m, per s, per s²).

    Attributes
    ----------
    mean, std : ndarray
    coefficients : ndarray or None
        PCE coefficients, shape ``(n_terms,) + time`` (PCE methods only).
    sobol_first, sobol_total : dict of str to ndarray, or None
        Sobol indices by random-variable name (PCE methods only).
    stderr_mean, stderr_std : ndarray or None
        Monte Carlo standard errors of mean and std (Monte Carlo only).
    """

    mean: np.ndarray
    std: np.ndarray
    coefficients: np.ndarray | None = None
    sobol_first: dict | None = None
    sobol_total: dict | None = None
    stderr_mean: np.ndarray | None = None
    stderr_std: np.ndarray | None = None

    def to_dict(self) -> dict:
        out = {"mean": _lists(self.mean), "std": _lists(self.std)}
        if self.coefficients is not None:
            # Over a motion: one list of coefficients per time step.
            c = np.asarray(self.coefficients)
            out["coefficients"] = _lists(np.moveaxis(c, 0, -1))
        if self.sobol_first is not None:
            out["sobol_first"] = {k: _lists(v) for k, v in self.sobol_first.items()}
            out["sobol_total"] = {k: _lists(v) for k, v in self.sobol_total.items()}
        if self.stderr_mean is not None:
            out["stderr_mean"] = _lists(self.stderr_mean)
            out["stderr_std"] = _lists(self.stderr_std)
        return out


@dataclass(eq=False)
class PropagationResult:
    """Mean, std (and PCE coefficients or MC standard errors) of every quantity.

    Attributes
    ----------
    problem : str
        Problem name.
    method : str
        Propagation method name.
    order : int or None
        PCE order (None for Monte Carlo).
    terms : int or None
        Number of PCE terms.
    samples : int or None
        Deterministic solves used: Monte Carlo samples (all runs of a grid),
        regression design points; None for quadrature-based methods (see
        ``nodes``).
    seed : int or None
    wall_time_s : float
        Time of the propagation itself (s).
    setup_time_s : float
        Loading, parsing and symbolic derivation (s), measured by the caller.
    time : ndarray or None
        The motion's time grid (s), or None for one configuration.
    results : dict
        ``results[level][name]`` is a :class:`QuantityResult`; levels from
        :data:`LEVELS`, names of dependent coordinates, outputs, and driven
        coordinates when they are random.
    random_variables : tuple of str
    nodes : int or None
        Quadrature nodes (deterministic solves or kernel evaluations per
        iteration) of quadrature-based methods.
    failed, dropped : int
        Failed samples, and how many of them were dropped (Monte Carlo).
    basis : mbuq.pce.Basis or None
    extra : dict
        Method-specific information (iterations, grid size, ...), JSON-ready.
    """

    problem: str
    method: str
    order: int | None
    terms: int | None
    samples: int | None
    seed: int | None
    wall_time_s: float
    results: dict
    random_variables: tuple = ()
    time: np.ndarray | None = None
    setup_time_s: float = 0.0
    nodes: int | None = None
    failed: int = 0
    dropped: int = 0
    basis: object = None
    extra: dict = field(default_factory=dict)

    def __getitem__(self, key) -> QuantityResult:
        """``result["position", "theta2"]`` or ``result["theta2"]`` (position level)."""
        level, name = key if isinstance(key, tuple) else ("position", key)
        try:
            return self.results[level][name]
        except KeyError:
            names = sorted(self.results.get(level, {}))
            raise KeyError(f"no quantity {name!r} at level {level!r}; available: {names}") from None

    @property
    def mean(self) -> dict:
        """``mean[level][name]``."""
        return {lv: {k: q.mean for k, q in qs.items()} for lv, qs in self.results.items()}

    @property
    def std(self) -> dict:
        """``std[level][name]``."""
        return {lv: {k: q.std for k, q in qs.items()} for lv, qs in self.results.items()}

    @property
    def coefficients(self) -> dict:
        """``coefficients[level][name]`` (None for Monte Carlo)."""
        return {lv: {k: q.coefficients for k, q in qs.items()} for lv, qs in self.results.items()}

    def to_dict(self) -> dict:
        """The JSON document of ``mbuq run --json``."""
        out = {
            "problem": self.problem,
            "method": self.method,
            "order": self.order,
            "terms": self.terms,
            "samples": self.samples,
            "seed": self.seed,
            "wall_time_s": self.wall_time_s,
            "setup_time_s": self.setup_time_s,
        }
        if self.time is not None:
            out["time"] = _lists(self.time)
        out["random_variables"] = list(self.random_variables)
        if self.nodes is not None:
            out["nodes"] = self.nodes
        if self.failed or self.dropped:
            out["failed"] = self.failed
            out["dropped"] = self.dropped
        if self.extra:
            out["extra"] = self.extra
        out["results"] = {
            level: {name: q.to_dict() for name, q in quantities.items()}
            for level, quantities in self.results.items()
        }
        return out
