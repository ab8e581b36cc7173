"""Plain-text tables of propagation results (what ``mbuq run`` prints).

The table reads the same :class:`~mbuq.engine.result.PropagationResult` as the
JSON output, so the two cannot disagree.
"""

from __future__ import annotations

import numpy as np

from ..engine.result import RELATIVE_FLAG, relative_error_estimate

__all__ = ["format_result"]


def _number(value) -> str:
    value = float(value)
    return "nan" if not np.isfinite(value) else f"{value:.9g}"


def _header(result) -> list[str]:
    lines = [result.problem]
    if result.method == "monte-carlo":
        what = f"{result.samples} samples"
        if result.extra.get("grid"):
            n = result.extra.get("samples_per_variable")
            what += f" (grid: {n} per variable, all combinations)"
        what += f", seed {result.seed}"
    else:
        what = f"order {result.order}, {result.terms} terms"
        if result.nodes is not None:
            what += f", {result.nodes} nodes"
        if result.samples is not None:
            what += f", {result.samples} samples"
    backend = result.extra.get("backend")
    if backend is not None:
        nodes = result.extra.get("node_solves")
        what += f", {backend} kernels" + (f" ({nodes} node solves)" if nodes not in (None,
                                                                              backend) else "")
    lines.append(f"method {result.method}: {what}")
    lines.append(f"propagation {result.wall_time_s:.4g} s, setup {result.setup_time_s:.4g} s "
                 "(loading, derivation, kernels)")
    lines.append(f"random variables: {', '.join(result.random_variables)}")
    if result.dropped:
        lines.append(f"dropped {result.dropped} failed samples of {result.samples}")
    if result.time is not None:
        t = np.asarray(result.time)
        lines.append(f"over the motion ({t.size} steps, t = {t[0]:g} .. {t[-1]:g} s): mean and "
                     f"std at the final time t = {t[-1]:g} s; max std over the motion "
                     "(use --json for every time step)")
    if "force" in result.results:
        lines.append("SI units: rad, m; velocities per s; errors as positions; forces N "
                     "(prismatic joints) or N m (revolute joints)")
    else:
        lines.append("SI units: rad, m; velocities per s, accelerations per s^2")
    return lines


def _top_sobol(q) -> str:
    std = np.atleast_1d(q.std)
    scale = np.nanmax(np.abs(np.atleast_1d(q.mean))) if np.size(q.mean) else 0.0
    # A deterministic quantity (std at rounding level) has no meaningful variance split.
    if not q.sobol_total or not np.nanmax(std, initial=0.0) > 1e-12 * max(scale, 1e-300):
        return "-"
    best_name, best = None, -np.inf
    for name, value in q.sobol_total.items():
        value = float(np.nanmax(np.atleast_1d(value)))
        if value > best:
            best_name, best = name, value
    return f"{best_name} {best:.3f}"


def _relative(value: float) -> str:
    """An estimated relative error, ``!`` after it when above :data:`RELATIVE_FLAG`."""
    if not np.isfinite(value):
        return "unknown !"
    return f"{value:.1e}" + (" !" if value > RELATIVE_FLAG else "  ")


def format_result(result) -> str:
    """A table per level: quantity, mean, std, and the MC standard errors or the
    largest Sobol total index and the estimated relative errors of mean and std (PCE
    methods; ``!`` above 1e-3), the quantiles asked for (``q0.01``, ...), then the
    exceedance probabilities asked for and the result's warnings."""
    lines = _header(result)
    mc = result.method == "monte-carlo"
    timed = result.time is not None
    estimated = any(getattr(q, "error_estimate", None) is not None
                    for qs in result.results.values() for q in qs.values())
    keys = _quantile_keys(result)
    columns = ["mean", "std"]
    if timed:
        columns.append("max std")
    columns += ["stderr(mean)", "stderr(std)"] if mc else ["top Sobol total"]
    if estimated:
        columns += ["est.err(mean)", "est.err(std)"]
    columns += [f"q{k}" for k in keys]
    name_width = max([len(level) for level in result.results]
                     + [len(n) + 2 for qs in result.results.values() for n in qs])
    rows = {level: [(name, _row(q, timed, mc, estimated) + _quantile_cells(q, keys))
                    for name, q in quantities.items()]
            for level, quantities in result.results.items()}
    # Every column is as wide as its longest entry (a Sobol index names a random
    # variable, e.g. a robot's "elbow_joint.origin.z"), and at least 16.
    widths = [max([16, len(c) + 1] + [len(row[i]) + 1 for table in rows.values()
                                      for _, row in table])
              for i, c in enumerate(columns)]
    for level, table in rows.items():
        lines.append("")
        lines.append(f"{level:<{name_width}}"
                     + "".join(f"{c:>{w}}" for c, w in zip(columns, widths)))
        for name, row in table:
            lines.append(f"  {name:<{name_width - 2}}"
                         + "".join(f"{c:>{w}}" for c, w in zip(row, widths)))
    if estimated:
        lines.append("")
        lines.append(f"est.err: a-posteriori error estimate ({_estimator(result)}), the largest "
                     "over time, relative to max|mean| (floored by max std) and to max std; "
                     f"! above {RELATIVE_FLAG:g}: not converged to that accuracy, raise the "
                     "order")
    lines += _answers(result, keys)
    for warning in getattr(result, "warnings", ()):
        lines.append(f"warning: {warning}")
    return "\n".join(lines)


def _row(q, timed: bool, mc: bool, estimated: bool) -> list:
    """The table cells of one quantity (see :func:`format_result`)."""
    mean, std = np.atleast_1d(q.mean), np.atleast_1d(q.std)
    row = [_number(mean[-1]), _number(std[-1])]
    if timed:
        row.append(_number(np.nanmax(std)) if np.any(np.isfinite(std)) else "nan")
    if mc:
        row += [_number(np.atleast_1d(q.stderr_mean)[-1]),
                _number(np.atleast_1d(q.stderr_std)[-1])]
    else:
        row.append(_top_sobol(q))
    if estimated:
        relative = relative_error_estimate(q)
        row += ["-", "-"] if relative is None else [_relative(r) for r in relative]
    return row


def _quantile_keys(result) -> list:
    """The probability levels of the quantiles the result was asked for, as keys."""
    for quantities in result.results.values():
        for q in quantities.values():
            if getattr(q, "quantiles", None):
                return list(q.quantiles)
    return []


def _quantile_cells(q, keys) -> list:
    quantiles = getattr(q, "quantiles", None) or {}
    return [_number(np.atleast_1d(quantiles[k])[-1]) if k in quantiles else "-" for k in keys]


def _probability(p, se) -> str:
    return f"{_number(p)} ± {float(se):.2g}"


def _answers(result, keys) -> list:
    """The lines under the table: where the quantiles come from, and the exceedance
    probabilities (one configuration: the value; over a motion: the largest over time,
    when, and at the final time)."""
    info = result.extra.get("answers")
    if not info:
        return []
    if info.get("from") == "expansion":
        source = (f"{info['draws']:,} draws of the expansion (seed {info['seed']}); their "
                  "errors are the sampling errors of the draws, not the expansion's")
    else:
        source = f"{info['samples']:,} Monte Carlo samples"
        if "effective_samples" in info:
            source += (f" (a grid: standard errors and intervals as for "
                       f"{info['effective_samples']:.6g} independent samples)")
    found = [(level, name, spec, value)
             for level, quantities in result.results.items()
             for name, q in quantities.items()
             for spec, value in (getattr(q, "exceedance", None) or {}).items()]
    what = " and ".join(w for w, asked in (("quantiles", keys), ("exceedances", found))
                        if asked)
    lines = ["", f"{what} from {source}"]
    if keys:
        lines.append("q<p>: the quantile of probability p"
                     + (" at the final time" if result.time is not None else "")
                     + f"; {100 * info['confidence']:g} % order-statistic intervals in "
                     "--json (quantiles_interval)")
    if found:
        lines.append("exceedance probabilities (frequency ± standard error):")
        width = max(len(f"{spec} ({level})") for level, _, spec, _ in found) + 2
        t = None if result.time is None else np.asarray(result.time, dtype=float)
        for level, _, spec, value in found:
            p, se = np.atleast_1d(value["probability"]), np.atleast_1d(value["stderr"])
            what = f"{spec} ({level})"
            if t is None:
                lines.append(f"  {what:<{width}}P = {_probability(p[0], se[0])}")
            else:
                i = int(np.nanargmax(p)) if np.any(np.isfinite(p)) else 0
                lines.append(f"  {what:<{width}}max P = {_probability(p[i], se[i])} at t = "
                             f"{t[i]:g} s; final P = {_probability(p[-1], se[-1])}")
    return lines


def _estimator(result) -> str:
    info = result.extra.get("error_estimate", {})
    what = info.get("estimator", "?")
    if "time_s" in info:
        what += f", {info['time_s']:.2g} s"
        if info.get("solves"):
            what += f" and {info['solves']} extra solves"
        what += " besides the propagation"
    return what
