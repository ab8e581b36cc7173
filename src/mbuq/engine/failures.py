"""Errors for failed deterministic solves, worded once for every method and model."""

from __future__ import annotations

import math

import numpy as np

from ..errors import (
    AssemblyError,
    ConvergenceError,
    NonPhysicalParameterError,
    SingularConfigurationError,
)
from ..status import Status

__all__ = ["error_class", "first_failures", "describe_failures", "describe_regions", "reasons"]

#: Failing samples whose values a message lists.
SHOWN = 3


def error_class(code: Status) -> type:
    """The exception type that reports a failure of status ``code``."""
    if code in (Status.NO_ASSEMBLY, Status.INVALID_INPUT):
        return AssemblyError
    if code == Status.SINGULAR:
        return SingularConfigurationError
    if code == Status.NON_PHYSICAL:
        return NonPhysicalParameterError
    return ConvergenceError


def first_failures(status: np.ndarray, rows: np.ndarray) -> tuple:
    """``(time index, status code)`` of the first failing time of each sample in ``rows``;
    ``status`` has shape ``(n_t, B)``."""
    columns = status[:, rows]
    step = np.argmax(columns != Status.OK, axis=0)
    return step, columns[step, np.arange(rows.size)]


def reasons(codes: np.ndarray) -> dict:
    """``{status name: count}`` of failure codes."""
    return {Status(int(c)).name: int(np.sum(codes == c)) for c in np.unique(codes)}


def describe_failures(model, x: np.ndarray, status: np.ndarray, rows: np.ndarray,
                      limit: int = SHOWN) -> str:
    """Lines naming the random-variable values (and the model's other parameters), the
    time and the reason of the first ``limit`` failing samples ``rows`` of ``x``
    (``(n_random, B)``)."""
    step, codes = first_failures(status, rows)
    shown = rows[:limit]
    extra = model.describe(x[:, shown])
    lines = []
    for i, row in enumerate(shown):
        values = [f"{n}={v:.6g}" for n, v in zip(model.random_variables, x[:, row])]
        values += extra[i]
        when = f" at t={model.times[step[i]]:.6g} s" if model.times is not None else ""
        lines.append(f"  {', '.join(values)}{when}: {Status(int(codes[i])).reason}")
    if rows.size > limit:
        lines.append(f"  ... and {rows.size - limit} more")
    return "\n".join(lines)


def describe_regions(model, probes, regions, status: np.ndarray, range_name: str) -> str:
    """Lines naming, per failing interval of a per-variable sweep
    (:func:`mbuq.engine.probes.sweep_regions`), the variable, the interval, its share of
    the range, the time and the reason (of its first failing point); ``status`` is the
    probes' ``(n_t, n_probes)``, ``range_name`` what bounds an unbounded variable's range
    (``"quadrature nodes"``)."""
    lines = []
    for region in regions:
        j = region.variable
        name = model.random_variables[j]
        low, high, width = probes.low[j], probes.high[j], probes.width[j]
        interval = _interval(region, width)
        share = f"{_percent(region.fraction)} of its support" if probes.bounded[j] else (
            f"{_percent(region.fraction)} of its range [{low:.6g}, {high:.6g}] reached by "
            f"the {range_name}")
        others = ", other variables at their means" if len(model.random_variables) > 1 else ""
        step, codes = first_failures(status, np.array([region.sample]))
        when = f" at t={model.times[step[0]]:.6g} s" if model.times is not None else ""
        lines.append(f"  {name} in {interval} ({share}{others}){when}: "
                     f"{Status(int(codes[0])).reason}")
    return "\n".join(lines)


def _interval(region, width: float) -> str:
    """``(a, b)`` with the failing ends rounded inwards to about 1e-3 of ``width`` (every
    value shown inside fails, to the bisection's tolerance); an end of the range is
    shown as it is, closed: ``[a`` or ``b]``."""
    first = max(0, math.ceil(-math.log10(1e-3 * width))) if width > 0 else 6
    for places in range(first, first + 12):  # noqa: B007 (the last one is used)
        scale = 10.0**places
        low = region.low if region.low_end else math.ceil(region.low * scale) / scale
        high = region.high if region.high_end else math.floor(region.high * scale) / scale
        if low < high:
            break
    else:  # narrower than the rounding: the failing values themselves
        low, high = region.low, region.high
    left = f"[{low:.6g}" if region.low_end else f"({_decimal(low, places)}"
    right = f"{high:.6g}]" if region.high_end else f"{_decimal(high, places)})"
    return f"{left}, {right}"


def _decimal(value: float, places: int) -> str:
    text = f"{value:.{places}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def _percent(fraction: float) -> str:
    return f"{100 * fraction:.3g} %"
