"""Convergence and efficiency studies: every PCE order and every Monte Carlo count on
one problem, against one reference (the thesis's ch. 3 studies; docs/theory.md).

For each run the study keeps the mean and standard deviation of every random
quantity at every level, their relative errors against the reference, and the
wall time. The tables, figures and ``study.json`` of :mod:`mbuq.report` all
read the one :class:`StudyResult`, so they cannot disagree.

Relative errors
---------------
For one configuration the error of a statistic ``x`` is ``|x - x_ref| / |x_ref|``
(thesis ch. 3.3–3.5; docs/theory.md). Over a motion it is summarised by

    ``max_t |x(t) - x_ref(t)| / max_t |x_ref(t)|``,

the largest error over time relative to the largest reference magnitude over
time. The pointwise ratio ``|x(t) - x_ref(t)| / |x_ref(t)|`` is not used as the
summary because a mean that crosses zero (a velocity changing sign) makes it
unbounded for any method; the full time series stay in the result for the
figures. A statistic whose reference is zero (a deterministic quantity: the
velocity of a driven joint with a random offset has std 0) has no relative
error; it is reported as ``None`` and left out of the summaries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import compiled
from ..engine import METHODS, propagate
from ..engine.budget import BudgetError, note_long_run
from ..engine.methods import accepts, budget_of, expected_seconds
from ..engine.result import json_lists
from ..errors import BackendError, OptionError, StudyError
from .units import quantity_units

__all__ = [
    "run_study", "StudyResult", "Run", "Reference", "parse_orders", "parse_samples",
    "parse_reference", "exact_reference_settings", "relative_error", "STATISTICS",
]

STATISTICS = ("mean", "std")

#: The exact reference's order above the highest studied order.
EXACT_ORDER_MARGIN = 6
#: Extra Gauss nodes per variable beyond the reference order (a tensor grid of
#: ``order + 1 + margin`` nodes integrates the projections of the smooth
#: kinematics well below the errors studied), when the grid stays small.
EXACT_NODE_MARGIN = 3
#: Bound on the exact reference's tensor-grid size (deterministic solves), so a
#: four-variable problem over a motion stays a few seconds.
EXACT_MAX_NODES = 30_000
#: ``solve_ivp`` tolerances of a control problem's exact reference (every node is a
#: closed-loop simulation; the default rtol 1e-10 would put a floor of ~6e-11 under
#: every error, the reference's, not the method's). Costs ~10 % more than the default.
EXACT_CONTROL_SOLVER = {"rtol": 1e-12, "atol": 1e-14}
#: A standard deviation below this fraction of the quantity's mean magnitude
#: (or exactly zero) is a deterministic quantity: no relative error.
DETERMINISTIC_STD = 1e-12

PCE_METHODS = tuple(name for name, m in METHODS.items() if m.polynomial_chaos)


# ---------------------------------------------------------------- parsing

def _integer(text, what):
    """A positive integer from ``"1e4"``, ``"10000"`` or an int; StudyError otherwise."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise StudyError(f"{what}: expected a positive integer such as 10000 or 1e4, "
                         f"got {text!r}") from None
    if not math.isfinite(value) or value != int(value) or value < 1:
        raise StudyError(f"{what}: expected a positive integer such as 10000 or 1e4, "
                         f"got {text!r}")
    return int(value)


def parse_orders(text) -> list[int]:
    """PCE orders from ``"1,2,3,4"`` (or a sequence): sorted, unique, each ≥ 1."""
    items = text.split(",") if isinstance(text, str) else list(text)
    items = [i.strip() if isinstance(i, str) else i for i in items]
    if not items or any(i == "" for i in items):
        raise StudyError(f"--orders: expected comma-separated PCE orders such as 1,2,3,4, "
                         f"got {text!r}")
    orders = []
    for item in items:
        if isinstance(item, str) and not (item.isdigit() and int(item) >= 1):
            raise StudyError(f"--orders: PCE orders are positive integers, got {item!r} "
                             f"in {text!r}")
        order = _integer(item, "--orders")
        orders.append(order)
    return sorted(set(orders))


def parse_samples(text) -> list[int]:
    """Monte Carlo counts from ``"1e4,1e5"`` (or a sequence): sorted, unique, each ≥ 2
    (a standard deviation needs two samples; with a grid, two values per variable).

    ``""`` or ``"none"`` means no Monte Carlo runs.
    """
    if isinstance(text, str):
        if text.strip().lower() in ("", "none"):
            return []
        items = [i.strip() for i in text.split(",")]
    else:
        items = list(text)
    counts = sorted({_integer(i, "--samples") for i in items})
    if counts and counts[0] < 2:
        raise StudyError(f"--samples: every count must be at least 2 (a standard deviation "
                         f"needs two samples), got {counts[0]}")
    return counts


def parse_reference(text) -> tuple[str, int | None]:
    """``"exact"`` → ``("exact", None)``; ``"METHOD:ARG"`` → ``(METHOD, ARG)``.

    ARG is the PCE order for a PCE method, the sample count for
    ``monte-carlo`` (per variable with ``grid``, as for ``--samples``).
    """
    text = str(text).strip()
    if text == "exact":
        return "exact", None
    method, sep, arg = text.partition(":")
    if not sep or method not in METHODS:
        raise StudyError(f"--reference: expected 'exact' or METHOD:ARG with METHOD one of "
                         f"{sorted(METHODS)} (e.g. monte-carlo:1e7, nisp:12), got {text!r}")
    return method, _integer(arg, f"--reference {method}")


def _check_method(method):
    if method not in PCE_METHODS:
        raise StudyError(f"study method must be a polynomial chaos method, one of "
                         f"{list(PCE_METHODS)}, got {method!r}")


def exact_reference_settings(n_random: int, max_order: int,
                             max_nodes: int = EXACT_MAX_NODES) -> tuple[int, int]:
    """``(order, nodes per variable)`` of the exact reference: a tensor Gauss NISP run.

    The order is ``max_order + EXACT_ORDER_MARGIN``; the nodes are
    ``order + 1 + EXACT_NODE_MARGIN``. While the grid would exceed
    ``max_nodes`` deterministic solves the nodes are reduced, and the order
    with them (never fewer than ``order + 1`` nodes, the classical minimum),
    but not below ``max_order + 2`` nodes, so the reference's order always
    exceeds every studied order.
    """
    order = max_order + EXACT_ORDER_MARGIN
    nodes = order + 1 + EXACT_NODE_MARGIN
    while nodes > max_order + 2 and nodes ** n_random > max_nodes:
        nodes -= 1
    return min(order, nodes - 1), nodes


# ---------------------------------------------------------------- errors

def relative_error(x, ref, statistic="mean", ref_mean=None):
    """Relative error of ``x`` against ``ref`` (scalars, or series over time).

    Returns ``|x - ref| / |ref|`` for scalars, ``max_t |x - ref| / max_t |ref|``
    over a motion (module docstring), or None when the reference is zero (a
    deterministic quantity's std, or a mean identically zero).
    """
    x, ref = np.asarray(x, float), np.asarray(ref, float)
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    floor = 0.0
    if statistic == "std" and ref_mean is not None:
        floor = DETERMINISTIC_STD * float(np.max(np.abs(np.asarray(ref_mean, float))))
    if not scale > floor:
        return None
    return float(np.max(np.abs(x - ref))) / scale


def error_series(x, ref):
    """Pointwise ``|x(t) - ref(t)| / max_t |ref(t)|`` over a motion (for figures)."""
    x, ref = np.asarray(x, float), np.asarray(ref, float)
    scale = float(np.max(np.abs(ref)))
    return np.abs(x - ref) / scale if scale > 0 else np.full_like(x, np.nan)


# ---------------------------------------------------------------- result

@dataclass(eq=False)
class Run:
    """One propagation of the study, with its label and errors.

    Attributes
    ----------
    kind : {"pce", "monte-carlo"}
    label : str
        ``"order 3"``, ``"MC 1e6"`` or ``"MC 500²"``.
    value : int
        The order, or the count as given (per variable on a grid).
    result : mbuq.PropagationResult
    errors : dict
        ``errors[level][name][statistic]``: relative error (float or None).
    """

    kind: str
    label: str
    value: int
    result: object
    errors: dict = field(default_factory=dict)

    @property
    def solves(self) -> int | None:
        """Deterministic solves (MC samples, quadrature nodes), None when unknown."""
        r = self.result
        return r.samples if r.samples is not None else r.nodes

    def max_error(self, statistic) -> float | None:
        """Largest relative error of ``statistic`` over every quantity and level."""
        values = [e[statistic] for level in self.errors.values() for e in level.values()
                  if e[statistic] is not None]
        return max(values) if values else None


@dataclass(eq=False)
class Reference:
    """The reference of a study: its specification, description and result."""

    spec: str
    description: str
    result: object
    check: float | None = None
    check_description: str = ""
    #: The lower-order run ``check`` is measured against (exact reference only).
    check_result: object = None


@dataclass(eq=False)
class StudyResult:
    """All runs of a study, their errors against the reference, and their times.

    Attributes
    ----------
    problem : str
        Problem name.
    source : str
        Problem file name (no directory), or "".
    method : str
        The PCE method studied.
    grid : bool
        Monte Carlo counts are per variable (``n ** N_u`` runs).
    seed : int
        Base seed; the i-th Monte Carlo count uses ``seed + i``.
    reference : Reference
    runs : list of Run
        PCE orders ascending, then Monte Carlo counts ascending.
    levels : dict
        ``levels[level]`` is the tuple of quantity names (reference's order).
    time : ndarray or None
        The motion's time grid (s).
    units : dict
        ``units[level][name]``: unit string ("" when unknown).
    deterministic : dict
        ``deterministic[level]``: names whose reference std is zero there,
        left out of ``levels`` (and so of tables and figures).
    total_time_s : float
        Wall time of the whole study (s).
    """

    problem: str
    source: str
    method: str
    grid: bool
    seed: int
    n_random: int
    reference: Reference
    runs: list
    levels: dict
    time: np.ndarray | None
    units: dict
    deterministic: dict = field(default_factory=dict)
    total_time_s: float = 0.0

    @property
    def pce_runs(self) -> list:
        return [r for r in self.runs if r.kind == "pce"]

    @property
    def mc_runs(self) -> list:
        return [r for r in self.runs if r.kind == "monte-carlo"]

    @property
    def timed(self) -> bool:
        return self.time is not None

    def to_dict(self) -> dict:
        """The ``study.json`` document: every number of the study."""
        def stats(result):
            out = {}
            for level, names in self.levels.items():
                out[level] = {}
                for name in names:
                    q = result[level, name]
                    entry = {"mean": json_lists(q.mean), "std": json_lists(q.std)}
                    if q.stderr_mean is not None:
                        entry["stderr_mean"] = json_lists(q.stderr_mean)
                        entry["stderr_std"] = json_lists(q.stderr_std)
                    out[level][name] = entry
            return out

        ref = self.reference
        runs = []
        for run in self.runs:
            r = run.result
            results = stats(r)
            for level, names in self.levels.items():
                for name in names:
                    e = run.errors[level][name]
                    results[level][name]["rel_error_mean"] = e["mean"]
                    results[level][name]["rel_error_std"] = e["std"]
            runs.append({
                "kind": run.kind, "label": run.label,
                "order": r.order, "terms": r.terms,
                "samples": r.samples, "nodes": r.nodes,
                "samples_per_variable": run.value if run.kind == "monte-carlo" and self.grid
                else None,
                "seed": r.seed, "method": r.method,
                "wall_time_s": r.wall_time_s, "setup_time_s": r.setup_time_s,
                "max_rel_error_mean": run.max_error("mean"),
                "max_rel_error_std": run.max_error("std"),
                "results": results,
            })
        return {
            "problem": self.problem,
            "source": self.source,
            "method": self.method,
            "grid": self.grid,
            "seed": self.seed,
            "random_variables": list(self.reference.result.random_variables),
            "orders": [r.value for r in self.pce_runs],
            "samples": [r.value for r in self.mc_runs],
            "relative_error": (
                "max over time of |x - x_ref| divided by max over time of |x_ref|"
                if self.timed else "|x - x_ref| / |x_ref|")
            + "; None where the reference is zero (deterministic quantity)",
            "reference": {
                "spec": ref.spec, "description": ref.description,
                "method": ref.result.method, "order": ref.result.order,
                "nodes": ref.result.nodes, "samples": ref.result.samples,
                "wall_time_s": ref.result.wall_time_s,
                "self_check_max_rel_difference": ref.check,
                "self_check": ref.check_description,
                "results": stats(ref.result),
            },
            "time": json_lists(self.time) if self.time is not None else None,
            "units": self.units,
            "deterministic": {k: list(v) for k, v in self.deterministic.items() if v},
            "total_time_s": self.total_time_s,
            "runs": runs,
        }


# ---------------------------------------------------------------- the study

_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def _mc_label(n, grid, n_random):
    if grid:
        return f"MC {n}{str(n_random).translate(_SUPERSCRIPT)}"
    return f"MC {n:.0e}".replace("e+0", "e")


#: PCE runs faster than this (s) are repeated and the fastest time kept (as timeit
#: does): millisecond timings are otherwise dominated by scheduler noise.
REPEAT_BELOW_S = 0.2
REPEATS = 5


def _compiled_options(problem, method) -> dict:
    """``backend="numba"`` for a study's PCE runs where numba is installed and the method
    takes the option on this problem: a study runs every order of one problem in one
    process, so loading the compiled code once pays (docs/decisions.md)."""
    if compiled.available() and accepts(problem, method, "backend"):
        return {"backend": "numba"}
    return {}


def _timed_pce(problem, method, order):
    options = _compiled_options(problem, method)
    try:
        result = propagate(problem, method, order=order, **options)
    except (BackendError, OptionError):  # nothing compiled for this problem: numpy
        options = {}
        result = propagate(problem, method, order=order)
    best, spent = result, result.wall_time_s
    for _ in range(REPEATS - 1):
        if spent >= REPEAT_BELOW_S:
            break
        again = propagate(problem, method, order=order, **options)
        spent += again.wall_time_s
        if again.wall_time_s < best.wall_time_s:
            best = again
    return best


def _reference(problem, spec, max_order, grid, seed, progress, max_nodes=EXACT_MAX_NODES):
    kind, arg = parse_reference(spec) if isinstance(spec, str) else spec
    n_random = len(problem.random_variables)
    if kind == "exact":
        order, nodes = exact_reference_settings(n_random, max_order, max_nodes)
        control = bool(getattr(problem, "is_control", False))
        tight = {"solver": dict(EXACT_CONTROL_SOLVER)} if control else {}
        result = propagate(problem, "nisp", order=order, nodes=nodes, **tight)
        check_order, check_nodes = order - 2, nodes - 2
        check = propagate(problem, "nisp", order=check_order, nodes=check_nodes, **tight)
        desc = (f"exact: tensor Gauss NISP, order {order}, {nodes} nodes per variable "
                f"({nodes ** n_random} deterministic solves"
                + (f"; closed loop integrated with rtol {EXACT_CONTROL_SOLVER['rtol']:g}, "
                   f"atol {EXACT_CONTROL_SOLVER['atol']:g}" if control else "") + ")")
        check_desc = (f"largest relative difference to NISP order {check_order}, "
                      f"{check_nodes} nodes per variable: an estimate of the reference's "
                      "own error")
        # ``check`` is measured in run_study, over the studied quantities only.
        return Reference("exact", desc, result, None, check_desc, check)
    if kind == "monte-carlo":
        result = propagate(problem, "monte-carlo", samples=arg, grid=grid, seed=seed + 1000,
                            progress=progress)
        runs = f"{arg}^{n_random} = {result.samples:.3g}" if grid else f"{arg:.3g}"
        return Reference(spec, f"Monte Carlo, {runs} runs (seed {seed + 1000})", result)
    result = propagate(problem, kind, order=arg)
    return Reference(spec, f"{kind}, order {arg}", result)


def _check_budget(problem, method, orders, samples, grid, ref_spec, max_nodes) -> None:
    """Every run of the study checked before the first one starts: what cannot fit in
    memory (or exceeds the sample index) is refused now, naming its flag; a study
    expected to take more than a day says so (:mod:`mbuq.engine.budget`)."""
    kind, arg = ref_spec
    if kind == "exact":
        order, nodes = exact_reference_settings(len(problem.random_variables), max(orders),
                                                max_nodes)
        planned = [("--reference", f"exact (order {order} for --orders up to {max(orders)})",
                    "nisp", {"order": order, "nodes": nodes})]
    elif kind == "monte-carlo":
        planned = [("--reference", f"{kind}:{arg}", kind, {"samples": arg, "grid": grid})]
    else:
        planned = [("--reference", f"{kind}:{arg}", kind, {"order": arg})]
    planned += [("--orders", order, method, {"order": order}) for order in orders]
    planned += [("--samples", n, "monte-carlo", {"samples": n, "grid": grid}) for n in samples]
    estimates = []
    for flag, value, name, options in planned:
        try:
            estimates.append(budget_of(problem, name, **options))
        except BudgetError as exc:
            shown = f"{float(value):.3g}" if isinstance(value, int) and value >= 10**12 \
                else value
            raise StudyError(f"{flag} {shown}: {exc}") from None
    seconds = expected_seconds(problem, estimates)
    note_long_run(seconds, f"the study of {problem.name!r} ({len(planned)} runs)",
                  "from the model's numpy solve timed on pilot chunks; compiled Monte Carlo "
                  "kernels are several times faster", stacklevel=4)


def _max_difference(result, other, levels):
    """Largest relative difference of ``other`` to ``result`` over the studied quantities."""
    worst = None
    for level, names in levels.items():
        for name in names:
            q, o = result[level, name], other[level, name]
            for stat in STATISTICS:
                e = relative_error(getattr(o, stat), getattr(q, stat), stat, q.mean)
                if e is not None:
                    worst = e if worst is None else max(worst, e)
    return worst


def _errors(result, reference, levels) -> dict:
    out = {}
    for level, names in levels.items():
        out[level] = {}
        for name in names:
            q, r = result[level, name], reference[level, name]
            out[level][name] = {
                stat: relative_error(getattr(q, stat), getattr(r, stat), stat, r.mean)
                for stat in STATISTICS}
    return out


def run_study(problem, orders, samples, method="galerkin", grid=False, reference="exact",
              seed=2016, progress=False, log=None, levels=None,
              exact_max_nodes=EXACT_MAX_NODES) -> StudyResult:
    """Run every PCE order and every Monte Carlo count of a study.

    Parameters
    ----------
    problem : mbuq.model.Problem
        From :func:`mbuq.load`.
    orders : sequence of int or str
        PCE orders (``"1,2,3,4"`` accepted).
    samples : sequence of int or str
        Monte Carlo counts (``"1e4,1e5"`` accepted); with ``grid``, values per
        random variable (``n ** N_u`` runs each). Empty: no Monte Carlo.
    method : str
        The PCE method: ``"galerkin"`` (default), ``"projected-newton"``,
        ``"nisp"`` or ``"regression"``.
    grid : bool
        The thesis's full-factorial Monte Carlo design.
    reference : str
        ``"exact"`` (tensor Gauss NISP, see :func:`exact_reference_settings`)
        or ``"METHOD:ARG"`` (``"monte-carlo:1e7"``, ``"nisp:12"``).
    seed : int
        Base seed; the i-th Monte Carlo count uses ``seed + i``, a Monte
        Carlo reference ``seed + 1000``, so counts are independent.
    progress : bool
        Monte Carlo progress bars on stderr.
    log : callable, optional
        Called with one line of text per finished run.
    levels : sequence of str, optional
        Study only these levels (default: every level with a random quantity).
    exact_max_nodes : int
        Bound on the exact reference's deterministic solves (a closed-loop
        simulation costs far more than a kinematic solve).

    Returns
    -------
    StudyResult

    Raises
    ------
    StudyError
        Invalid orders, counts, method or reference.
    """
    start = time.perf_counter()
    orders = parse_orders(orders)
    samples = parse_samples(samples)
    _check_method(method)
    ref_spec = parse_reference(reference) if isinstance(reference, str) else reference
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise StudyError(f"seed must be a non-negative integer, got {seed!r}")
    log = log or (lambda line: None)
    levels_wanted = None if levels is None else tuple(levels)
    n_random = len(problem.random_variables)
    if n_random == 0:
        raise StudyError(f"problem {problem.name!r} has no random variables: nothing to study")

    _check_budget(problem, method, orders, samples, grid, ref_spec, int(exact_max_nodes))

    ref = _reference(problem, ref_spec, max(orders), grid, int(seed), progress,
                     int(exact_max_nodes))
    ref.spec = str(reference)
    log(f"reference: {ref.description} ({ref.result.wall_time_s:.3g} s)")
    levels, deterministic = _random_quantities(ref.result)
    if levels_wanted is not None:
        unknown = [lv for lv in levels_wanted if lv not in ref.result.results]
        if unknown:
            raise StudyError(f"levels {unknown} not in the results; available: "
                             f"{list(ref.result.results)}")
        levels = {lv: names for lv, names in levels.items() if lv in levels_wanted}
    if ref.check_result is not None:
        ref.check = _max_difference(ref.result, ref.check_result, levels)

    runs = []
    for order in orders:
        result = _timed_pce(problem, method, order)
        runs.append(Run("pce", f"order {order}", order, result))
        log(f"{method} order {order}: {result.wall_time_s:.3g} s")
    for i, n in enumerate(samples):
        result = propagate(problem, "monte-carlo", samples=n, grid=grid, seed=int(seed) + i,
                            progress=progress)
        runs.append(Run("monte-carlo", _mc_label(n, grid, n_random), n, result))
        log(f"monte-carlo {result.samples:.3g} runs: {result.wall_time_s:.3g} s")
    for run in runs:
        run.errors = _errors(run.result, ref.result, levels)

    units = quantity_units(problem, levels)
    return StudyResult(
        problem=problem.name, source=_source_name(problem), method=method, grid=bool(grid),
        seed=int(seed), n_random=n_random, reference=ref, runs=runs, levels=levels,
        time=ref.result.time, units=units, deterministic=deterministic,
        total_time_s=time.perf_counter() - start)


def _random_quantities(reference):
    """Quantities per level whose reference std is non-zero, and the deterministic rest.

    A driven joint with a random offset is random in position but not in
    velocity: its std there is round-off, and neither tables nor figures
    should present round-off as a result. The round-off floor is
    ``DETERMINISTIC_STD`` times the largest mean magnitude of the whole level,
    not only of the quantity itself: a tracking error that is identically zero
    (a joint started on its trajectory) has a mean of solver-tolerance size
    (1e-12 rad) and a std of 1e-17, which is no random quantity either.
    """
    levels, deterministic = {}, {}
    for level, quantities in reference.results.items():
        scale = max((float(np.max(np.abs(np.asarray(q.mean, float)))) if np.size(q.mean)
                     else 0.0) for q in quantities.values()) if quantities else 0.0
        keep = [name for name, q in quantities.items()
                if relative_error(q.std, q.std, "std", np.maximum(
                    np.abs(np.asarray(q.mean, float)), scale)) is not None]
        if keep:  # a level with nothing random (a control problem's joint motion) is left out
            levels[level] = tuple(keep)
        deterministic[level] = tuple(n for n in quantities if n not in keep)
    return levels, deterministic


def _source_name(problem) -> str:
    source = getattr(problem, "source", None)
    return Path(str(source)).name if source else ""
