"""The result object of an uncertainty propagation, read by the CLI, JSON and reports."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MissingDependencyError
from ..pce import PolynomialChaos
from .plotting import plot_result
from .quantiles import exceedance_of, quantiles_of

__all__ = ["QuantityResult", "PropagationResult", "ErrorEstimate", "json_lists",
           "RELATIVE_FLAG", "relative_error_estimate"]

#: An error estimate above this fraction of the quantity's scale is flagged (the table's
#: ``!``; see :func:`relative_error_estimate`).
RELATIVE_FLAG = 1e-3


def json_lists(a):
    """Nested lists for JSON; non-finite numbers become None."""
    if a is None:
        return None
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return float(a) if np.isfinite(a) else None
    return np.where(np.isfinite(a), a, None).tolist()


@dataclass(eq=False)
class ErrorEstimate:
    """Estimated absolute errors of a PCE quantity's mean and std (same units, same
    shape as ``mean``/``std``: ``()`` or ``(n_t,)``); see :mod:`mbuq.engine.error_estimate`.
    """

    mean: np.ndarray
    std: np.ndarray

    def to_dict(self) -> dict:
        return {"mean": json_lists(self.mean), "std": json_lists(self.std)}


def relative_error_estimate(q) -> tuple:
    """``(mean, std)``: a quantity's estimated errors relative to its scale, each the
    largest over time (None without an estimate).

    The scale of the mean is ``max_t |mean|``, floored by ``max_t std`` (a quantity whose
    mean crosses or sits at zero is measured against its spread); the scale of the std is
    ``max_t std``, floored by ``1e-9 max_t |mean|`` (a deterministic quantity, std 0, is
    not flagged for an estimate at rounding level). Over a motion the scales are those of
    the whole motion, as in the studies' errors.
    """
    estimate = getattr(q, "error_estimate", None)
    if estimate is None:
        return None
    mean, std = np.atleast_1d(q.mean), np.atleast_1d(q.std)
    size_mean = float(np.nanmax(np.abs(mean), initial=0.0))
    size_std = float(np.nanmax(std, initial=0.0))
    mean_scale = max(size_mean, size_std)
    std_scale = max(size_std, 1e-9 * size_mean)

    def ratio(error, scale):
        error = float(np.nanmax(np.atleast_1d(error), initial=0.0))
        if scale > 0:
            return error / scale
        return 0.0 if error == 0 else np.inf

    return ratio(estimate.mean, mean_scale), ratio(estimate.std, std_scale)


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
    error_estimate : ErrorEstimate or None
        PCE methods: a-posteriori estimates of the absolute errors of ``mean`` and
        ``std``, per time step (:mod:`mbuq.engine.error_estimate`).
    quantiles : dict of str to ndarray, or None
        Asked with ``quantiles=``: ``{"0.01": array, ...}`` by probability level, in the
        quantity's units, shaped as ``mean`` (:mod:`mbuq.engine.quantiles`).
    quantiles_interval : dict or None
        ``{"0.01": {"lower": array, "upper": array}, ...}``: the distribution-free
        order-statistic interval (95 %) of each quantile: the sampling error of the
        draws from an expansion, or of the Monte Carlo samples.
    exceedance : dict or None
        Asked with ``exceed=``: ``{"theta3>1.2": {"probability": array, "stderr":
        array}}`` on the quantity named, per time; ``stderr`` is the sampling standard
        error of the frequency (Monte Carlo samples or draws from an expansion).
    """

    mean: np.ndarray
    std: np.ndarray
    coefficients: np.ndarray | None = None
    sobol_first: dict | None = None
    sobol_total: dict | None = None
    stderr_mean: np.ndarray | None = None
    stderr_std: np.ndarray | None = None
    error_estimate: ErrorEstimate | None = None
    quantiles: dict | None = None
    quantiles_interval: dict | None = None
    exceedance: dict | None = None

    def to_dict(self) -> dict:
        out = {"mean": json_lists(self.mean), "std": json_lists(self.std)}
        if self.error_estimate is not None:
            out["error_estimate"] = self.error_estimate.to_dict()
        if self.coefficients is not None:
            # Over a motion: one list of coefficients per time step.
            c = np.asarray(self.coefficients)
            out["coefficients"] = json_lists(np.moveaxis(c, 0, -1))
        if self.sobol_first is not None:
            out["sobol_first"] = {k: json_lists(v) for k, v in self.sobol_first.items()}
            out["sobol_total"] = {k: json_lists(v) for k, v in self.sobol_total.items()}
        if self.stderr_mean is not None:
            out["stderr_mean"] = json_lists(self.stderr_mean)
            out["stderr_std"] = json_lists(self.stderr_std)
        # Only when asked for: a result without them keeps today's document.
        if self.quantiles is not None:
            out["quantiles"] = {k: json_lists(v) for k, v in self.quantiles.items()}
            out["quantiles_interval"] = {
                k: {"lower": json_lists(v["lower"]), "upper": json_lists(v["upper"])}
                for k, v in self.quantiles_interval.items()}
        if self.exceedance is not None:
            out["exceedance"] = {
                k: {"probability": json_lists(v["probability"]), "stderr": json_lists(v["stderr"])}
                for k, v in self.exceedance.items()}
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
        ``results[level][name]`` is a :class:`QuantityResult`. Kinematic chains
        report ``position``, ``velocity`` and ``acceleration`` of the dependent
        coordinates, the outputs, and the driven coordinates when they are random;
        closed loops ``position``, ``velocity``, ``error`` and ``force`` of every
        joint coordinate.
    random_variables : tuple of str
    nodes : int or None
        Quadrature nodes (deterministic solves or kernel evaluations per
        iteration) of quadrature-based methods.
    failed, dropped : int
        Failed samples, and how many of them were dropped (Monte Carlo).
    basis : mbuq.pce.Basis or None
    extra : dict
        Method-specific information (iterations, grid size, ...), JSON-ready;
        ``extra["omitted"]`` (``{level: [names]}``), where present, names the
        quantities that a level does not report, left out of ``results``;
        ``extra["answers"]``, where quantiles or exceedances were asked, where they come
        from (``draws`` and ``seed`` of an expansion, or the Monte Carlo ``samples``
        used) and their cost ``time_s`` (not in ``wall_time_s``).
    sample_values : dict or None
        Monte Carlo with ``quantiles``: the samples kept, ``{level: {name: (n_t, n)}}``
        (one configuration: ``n_t = 1``), for :meth:`quantiles`, :meth:`exceedance` and
        the histograms of :meth:`plot` after the fact; not in the JSON. Set it to None to
        free the memory.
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
    warnings: tuple = ()
    sample_values: dict | None = None

    def __post_init__(self):
        # A model names, in its settings (here extra["omitted"]), quantities that a level
        # does not report (a kinematic chain: velocity outputs at the acceleration level).
        for level, names in self.extra.get("omitted", {}).items():
            for name in names:
                self.results.get(level, {}).pop(name, None)

    def __getitem__(self, key):
        """``result["velocity"]`` (a level: ``{name: QuantityResult}``),
        ``result["velocity"]["theta2"]``, ``result["velocity", "theta2"]``, or
        ``result["theta2"]`` (the position level)."""
        if isinstance(key, tuple):
            level, name = key
        elif key in self.results:
            return self.results[key]
        else:
            level, name = next(iter(self.results), "position"), key
        if level not in self.results:
            raise KeyError(f"no level {level!r}; levels: {list(self.results)}")
        try:
            return self.results[level][name]
        except KeyError:
            names = sorted(self.results.get(level, {}))
            raise KeyError(f"no quantity {name!r} at level {level!r}; available: {names} "
                           f"(levels {list(self.results)})") from None

    @property
    def levels(self) -> tuple:
        """The levels, in order."""
        return tuple(self.results)

    @property
    def quantities(self) -> tuple:
        """The quantity names of the first level (a level may omit some:
        ``extra["omitted"]``)."""
        return tuple(next(iter(self.results.values()), {}))

    # -- the expansion ------------------------------------------------------------------
    def expansion(self, level: str, name: str):
        """The polynomial chaos expansion of one quantity (PCE methods).

        Returns
        -------
        mbuq.pce.PolynomialChaos
            Of shape ``()`` for one configuration, ``(n_t,)`` over a motion; its
            germs are the random variables in :attr:`random_variables` order.

        Raises
        ------
        ValueError
            For a Monte Carlo result (it has no expansion).

        Examples
        --------
        >>> import mbuq
        >>> result = mbuq.propagate(mbuq.load("examples/fourbar_1d.toml"), "galerkin", order=4)
        >>> theta2 = result.expansion("position", "theta2")   # rad
        >>> print(f"{theta2.mean:.6f} {theta2.std:.6f}")  # closed form: 0.320647 0.026390
        0.320647 0.026390
        >>> draws = result.sample(5, seed=0)["position"]["theta2"]
        >>> draws.shape
        (5,)
        """
        quantity = self[level, name]
        if quantity.coefficients is None or self.basis is None:
            raise ValueError(f"a {self.method} result has no polynomial chaos expansion; "
                             "use a PCE method (galerkin, projected-newton, nisp, regression, "
                             "sparse)")
        return PolynomialChaos(np.asarray(quantity.coefficients, dtype=float), self.basis)

    def sample(self, n: int, seed=None) -> dict:
        """``n`` samples of every quantity, drawn from the expansion (PCE methods).

        All quantities are evaluated at the same ``n`` draws of the random variables,
        so their joint distribution is kept.

        Parameters
        ----------
        n : int
        seed : int or numpy.random.Generator, optional

        Returns
        -------
        dict
            ``{level: {name: ndarray}}``, arrays of shape ``(n,)`` or ``(n, n_t)``.
        """
        if self.basis is None:
            raise ValueError(f"a {self.method} result has no polynomial chaos expansion to "
                             "sample; use a PCE method")
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        if not (seed is None or isinstance(seed, np.random.Generator)
                or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
                    and seed >= 0)):
            raise ValueError(f"seed must be a non-negative integer or a numpy Generator, "
                             f"got {seed!r}")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        design = self.basis.evaluate(self.basis.sample_germ(int(n), rng))  # (n, n_terms)
        return {level: {name: np.tensordot(design, np.asarray(q.coefficients), axes=(1, 0))
                        for name, q in quantities.items()}
                for level, quantities in self.results.items()}

    # -- quantiles and exceedance ------------------------------------------------------
    def quantiles(self, probabilities, *, draws=None, seed=None, interval: bool = False) \
            -> dict:
        """Quantiles of every quantity (:mod:`mbuq.engine.quantiles`).

        A PCE result samples its expansion (``draws`` germ points, default 10⁶, drawn with
        ``seed``, default 0: the same as ``propagate(..., quantiles=...)``); a Monte Carlo
        result reads the samples it kept (propagated with ``quantiles=``), or returns the
        quantiles it was asked for.

        Parameters
        ----------
        probabilities : float, sequence of float or str
            Levels in (0, 1), e.g. ``[0.01, 0.99]`` or ``"0.01,0.99"`` (sorted, distinct).
        draws : int, optional
        seed : int or numpy.random.Generator, optional
        interval : bool
            Also return the 95 % order-statistic interval of each quantile.

        Returns
        -------
        dict
            ``{level: {name: ndarray}}``, arrays of shape ``(n_p,)`` or ``(n_p, n_t)``
            in the quantity's units; with ``interval``, ``(values, lower, upper)`` tuples.

        Examples
        --------
        >>> import mbuq
        >>> result = mbuq.propagate(mbuq.load("examples/fourbar_1d.toml"), "galerkin", order=6)
        >>> q = result.quantiles([0.05, 0.95])["position"]["theta2"]   # rad
        >>> print(f"{q[0]:.4f} {q[1]:.4f}")  # theta2 falls as L1 grows: theta2(L1 = 2.18),
        0.2794 0.3617
        >>> # theta2(L1 = 1.82) in closed form: 0.27941, 0.36167 (L1 ~ U[1.8, 2.2])
        """
        return quantiles_of(self, probabilities, draws, seed, interval)

    def exceedance(self, spec: str, *, draws=None, seed=None) -> tuple:
        """The probability that a quantity exceeds a threshold, per time.

        Parameters
        ----------
        spec : str
            ``"theta3>1.2"``, ``"velocity.theta3<0.5"`` (the first level by default; the
            value in SI units, or a constant expression such as ``"70 deg"``).
        draws, seed
            As :meth:`quantiles`.

        Returns
        -------
        (probability, stderr) : ndarray, ndarray
            Shape ``()`` or ``(n_t,)``; ``stderr`` is the sampling standard error of the
            frequency, ``sqrt(p (1 - p) / n)`` for ``n`` draws or Monte Carlo samples.

        Raises
        ------
        OptionError
            A malformed spec, or a name that is not a quantity (listing the valid ones).
        """
        return exceedance_of(self, spec, draws, seed)

    # -- presentation -------------------------------------------------------------------
    def plot(self, quantities=None, level: str | None = None, *, ax=None, reference=None,
             bands: str = "auto"):
        """The distribution of each quantity: its density for one configuration, its mean
        and quantile (or ±σ) bands over a motion (:mod:`mbuq.engine.plotting`).

        Parameters
        ----------
        quantities : str or sequence of str, optional
            Which quantities (default: all at the level).
        level : str, optional
            Default: the first level (position).
        ax : matplotlib.axes.Axes or sequence of Axes, optional
            Where to draw (one per quantity); default: a new figure.
        reference : PropagationResult, optional
            Another result of the same problem (e.g. Monte Carlo) drawn beside this one.
        bands : {"auto", "quantiles", "sigma"}
            Over a motion: 1–99 % and 5–95 % quantile bands, or ±1σ and ±2σ bands;
            ``"auto"`` takes quantiles where they are known or can be drawn from an
            expansion, else σ.

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plot_result(self, quantities, level, ax=ax, reference=reference, bands=bands)

    def to_dataframe(self):
        """The statistics as a ``pandas.DataFrame`` in long form (pandas is optional).

        One row per level, quantity and time point, with columns ``level``,
        ``quantity``, ``time`` (NaN for one configuration), ``mean``, ``std``, and
        ``stderr_mean`` / ``stderr_std`` (Monte Carlo) or ``error_estimate_mean``,
        ``error_estimate_std`` and ``sobol_total_<variable>`` (PCE methods); where asked,
        ``q<p>``, ``q<p>_lower``, ``q<p>_upper`` per quantile (``q0.01``) and
        ``P(<spec>)``, ``P(<spec>)_stderr`` per exceedance on the quantity it names.
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise MissingDependencyError("to_dataframe needs pandas: pip install pandas") \
                from exc
        return pd.DataFrame(self.records())

    def records(self) -> list:
        """The rows of :meth:`to_dataframe`, as dictionaries (no pandas needed)."""
        times = np.atleast_1d(np.nan if self.time is None else self.time)
        rows = []
        for level, quantities in self.results.items():
            for name, q in quantities.items():
                columns = {"mean": q.mean, "std": q.std}
                if q.stderr_mean is not None:
                    columns.update(stderr_mean=q.stderr_mean, stderr_std=q.stderr_std)
                if q.error_estimate is not None:
                    columns.update(error_estimate_mean=q.error_estimate.mean,
                                   error_estimate_std=q.error_estimate.std)
                for variable, index in (q.sobol_total or {}).items():
                    columns[f"sobol_total_{variable}"] = index
                for key, value in (q.quantiles or {}).items():
                    interval = q.quantiles_interval[key]
                    columns.update({f"q{key}": value, f"q{key}_lower": interval["lower"],
                                    f"q{key}_upper": interval["upper"]})
                for spec, value in (q.exceedance or {}).items():
                    columns.update({f"P({spec})": value["probability"],
                                    f"P({spec})_stderr": value["stderr"]})
                columns = {k: np.broadcast_to(np.asarray(v, dtype=float), times.shape)
                           for k, v in columns.items()}
                for i, t in enumerate(times):
                    rows.append({"level": level, "quantity": name, "time": float(t),
                                 **{k: float(v[i]) for k, v in columns.items()}})
        return rows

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
            out["time"] = json_lists(self.time)
        out["random_variables"] = list(self.random_variables)
        if self.nodes is not None:
            out["nodes"] = self.nodes
        if self.failed or self.dropped:
            out["failed"] = self.failed
            out["dropped"] = self.dropped
        if self.extra:
            out["extra"] = self.extra
        if self.warnings:
            out["warnings"] = list(self.warnings)
        out["results"] = {
            level: {name: q.to_dict() for name, q in quantities.items()}
            for level, quantities in self.results.items()
        }
        return out
