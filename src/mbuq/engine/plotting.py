"""The figure of a :class:`~mbuq.engine.result.PropagationResult` (matplotlib, optional).

For one configuration: the probability density of each quantity — for a PCE result a
Gaussian kernel density estimate of :data:`DENSITY_DRAWS` draws from the expansion
(:func:`density`), for a Monte Carlo result that kept its samples (``quantiles=``) their
histogram, else the normal density with the Monte Carlo mean and standard deviation.

Over a motion: the mean of each quantity against time with quantile bands, 1–99 % and
5–95 % (:data:`BANDS`, :func:`draw_quantile_bands`): those the result was asked for when
they hold symmetric pairs, else drawn from the expansion (:data:`BAND_DRAWS` draws) or
from the kept Monte Carlo samples; a Monte Carlo result without samples, or
``bands="sigma"``, gets the ±1σ and ±2σ bands of :func:`draw_bands` (shared with the
report's figures), as before quantiles existed.

``reference=`` (another result of the problem, e.g. Monte Carlo beside a PCE result)
draws its density or histogram into the same axes, or over a motion its mean and outer
band as dashed lines.

Figures are made without pyplot (:class:`matplotlib.figure.Figure`), so drawing
touches no global matplotlib state; writing a file is the caller's choice
(``fig.savefig(path)``).
"""

from __future__ import annotations

import textwrap

import numpy as np

from ..errors import MissingDependencyError
from ..model.answers import probability_key
from .quantiles import SEED, effective_samples, from_expansion, from_samples

__all__ = ["plot_result", "draw_bands", "draw_quantile_bands", "density", "BANDS",
           "DENSITY_DRAWS", "BAND_DRAWS"]

#: Draws from an expansion for a single-configuration density.
DENSITY_DRAWS = 100_000
#: Draws from an expansion for the quantile bands of a motion, when none were asked.
BAND_DRAWS = 100_000
#: Quantile bands over a motion, as pairs of probability levels, outer first.
BANDS = ((0.01, 0.99), (0.05, 0.95))
#: Bins of the kernel density estimate (:func:`density`) and of a histogram.
DENSITY_BINS, HISTOGRAM_BINS = 1024, 60
#: Characters of a figure title per inch of figure width (at the "medium" font size).
TITLE_CHARS_PER_INCH = 11


def _new_figure(**kwargs):
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingDependencyError("plots need matplotlib: pip install 'mbuq[plot]'") from exc
    return Figure(**kwargs)


def draw_bands(ax, t, mean, std, *, label="mean", color="C0"):
    """Draw ``mean`` against ``t`` with ±1σ and ±2σ bands of ``std`` into ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t, mean, std : array_like
        Of one length: times, the mean and the standard deviation at each time.
    label : str
        Legend label of the mean line (the bands are labelled ``±1σ`` and ``±2σ``).
    color : color
        Of the line and (lighter) of the bands.

    Returns
    -------
    matplotlib.lines.Line2D
        The mean line.
    """
    t = np.asarray(t, dtype=float)
    mean = np.asarray(mean, dtype=float)
    std = np.asarray(std, dtype=float)
    ax.fill_between(t, mean - 2 * std, mean + 2 * std, color=color, alpha=0.15, lw=0,
                    label="±2σ")
    ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.3, lw=0, label="±1σ")
    (line,) = ax.plot(t, mean, color=color, lw=1.5, label=label)
    return line


def draw_quantile_bands(ax, t, mean, bands, *, median=None, label="mean", color="C0"):
    """Draw ``mean`` against ``t`` with quantile bands into ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t, mean : array_like
        Times and the mean at each.
    bands : sequence of (p_low, p_high, lower, upper)
        Probability levels and the quantiles at each time, outermost first (drawn
        lighter); labelled ``"1–99 %"``.
    median : array_like, optional
        Drawn dashed, labelled ``median``.
    label, color
        Of the mean line (and, lighter, of the bands).

    Returns
    -------
    matplotlib.lines.Line2D
        The mean line.
    """
    t = np.asarray(t, dtype=float)
    for i, (low, high, lower, upper) in enumerate(bands):
        ax.fill_between(t, np.asarray(lower, dtype=float), np.asarray(upper, dtype=float),
                        color=color, alpha=0.15 + 0.15 * i, lw=0,
                        label=f"{100 * low:g}–{100 * high:g} %")
    if median is not None:
        ax.plot(t, np.asarray(median, dtype=float), color=color, lw=1.0, ls="--",
                label="median")
    (line,) = ax.plot(t, np.asarray(mean, dtype=float), color=color, lw=1.5, label=label)
    return line


def density(values, bins: int = DENSITY_BINS):
    """A Gaussian kernel density estimate of ``values``: ``(x, y)``, or None for values
    without spread.

    The bandwidth is Silverman's rule, ``0.9 min(σ, IQR/1.34) n^(-1/5)``; the values are
    counted into ``bins`` bins over their range widened by three bandwidths and the
    counts convolved with the kernel sampled on the bin grid (a binned KDE: the estimate
    of ``scipy.stats.gaussian_kde`` with that bandwidth, to the bin width, at a cost
    linear in the values).
    """
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if v.size < 2:
        return None
    low25, high75 = np.percentile(v, [25, 75])
    std = float(v.std())
    spread = min(std, (high75 - low25) / 1.34) or std
    if not spread > 1e-12 * max(float(np.abs(v).max()), 1e-300):
        return None
    h = 0.9 * spread * v.size ** -0.2
    counts, edges = np.histogram(v, bins, range=(v.min() - 3 * h, v.max() + 3 * h))
    dx = edges[1] - edges[0]
    half = int(np.ceil(4 * h / dx))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * dx / h) ** 2)
    kernel /= kernel.sum()
    smooth = np.convolve(counts, kernel)[half:half + bins]  # centred, as long as counts
    return 0.5 * (edges[:-1] + edges[1:]), smooth / (v.size * dx)


def _has_expansion(result) -> bool:
    return result.basis is not None and all(
        q.coefficients is not None for qs in result.results.values() for q in qs.values())


def _stored_bands(result, level, names):
    """``{name: bands}`` from the quantiles ``result`` was asked for: their symmetric pairs
    ``(p, 1 - p)``, outermost first; None without such a pair."""
    out = {}
    for name in names:
        q = result.results[level][name].quantiles
        if not q:
            return None
        levels = sorted(float(k) for k in q)
        pairs = [(p, 1.0 - p) for p in levels if p < 0.5
                 and any(abs(p + other - 1.0) < 1e-9 for other in levels)]
        if not pairs:
            return None
        keys = {float(k): k for k in q}
        out[name] = [(low, high, q[keys[low]], q[next(k for f, k in keys.items()
                                                      if abs(f - high) < 1e-9)])
                     for low, high in pairs]
    return out


def _quantile_bands(result, level, names, bands):
    """``{name: [(p_low, p_high, lower, upper), ...]}`` for the bands over a motion, or
    None for σ bands (see the module docstring)."""
    if bands == "sigma":
        return None
    stored = _stored_bands(result, level, names)
    if stored is not None:
        return stored
    levels = sorted({p for pair in BANDS for p in pair})
    if _has_expansion(result):
        found, _ = from_expansion(result, levels, (), BAND_DRAWS, SEED,
                                  pairs=[(level, name) for name in names])
    elif getattr(result, "sample_values", None) is not None:
        values = {level: {name: result.sample_values[level][name] for name in names}}
        found = from_samples(values, levels, effective=effective_samples(result))
    elif bands == "quantiles":
        raise ValueError(f"bands='quantiles': a {result.method} result without kept samples "
                         "has no quantiles; propagate with quantiles=[0.01, 0.05, 0.95, 0.99]")
    else:
        return None
    return {name: [(low, high, found[level][name][0][levels.index(low)],
                    found[level][name][0][levels.index(high)]) for low, high in BANDS]
            for name in names}


def _median(result, level, name):
    q = result.results[level][name].quantiles or {}
    return q.get(probability_key(0.5))


def _draw_motion(axis, result, level, name, bands, color="C0", reference=False):
    q = result.results[level][name]
    if reference:
        label = f"reference mean ({result.method})"
        axis.plot(result.time, q.mean, color=color, lw=1.2, ls="--", label=label)
        if bands is None:
            edges = (np.asarray(q.mean) - 2 * np.asarray(q.std),
                     np.asarray(q.mean) + 2 * np.asarray(q.std))
            what = "±2σ"
        else:
            low, high, lower, upper = bands[0]
            edges, what = (lower, upper), f"{100 * low:g}–{100 * high:g} %"
        for i, edge in enumerate(edges):
            axis.plot(result.time, edge, color=color, lw=0.8, ls=":",
                      label=f"reference {what}" if i == 0 else None)
    elif bands is None:
        draw_bands(axis, result.time, q.mean, q.std, color=color)
    else:
        draw_quantile_bands(axis, result.time, q.mean, bands,
                            median=_median(result, level, name), color=color)


def _draw_point(axis, result, name, draws, q, color="C0", reference=False):
    """One configuration: the density of ``result``'s quantity ``name`` into ``axis``."""
    prefix = "reference: " if reference else ""
    values = None if draws is None else np.ravel(draws[name])
    if values is not None and _has_expansion(result):
        found = density(values)
        if found is not None:
            axis.plot(*found, color=color, lw=1.5,
                      label=f"{prefix}{result.method}, order {result.order}: density "
                            f"(KDE of {values.size:,} draws)")
    elif values is not None:
        axis.hist(values, bins=HISTOGRAM_BINS, density=True, color=color, alpha=0.45,
                  label=f"{prefix}{result.method}: histogram of {values.size:,} samples")
    elif float(q.std) > 0:
        mean, std = float(q.mean), float(q.std)
        x = np.linspace(mean - 4 * std, mean + 4 * std, 200)
        axis.plot(x, np.exp(-0.5 * ((x - mean) / std) ** 2) / (std * np.sqrt(2 * np.pi)),
                  color=color, ls="--" if reference else "-",
                  label=f"{prefix}normal with the sample mean and std")
    axis.axvline(float(q.mean), color="k" if not reference else color, lw=1,
                 ls="-" if not reference else ":", label=f"{prefix}mean")


def _point_draws(result, level):
    """Values to draw one configuration's densities from: draws from an expansion, the
    kept Monte Carlo samples, or None."""
    if _has_expansion(result):
        return result.sample(DENSITY_DRAWS, seed=SEED)[level]
    kept = getattr(result, "sample_values", None)
    return None if kept is None else kept.get(level)


def _check_reference(result, reference, level, names):
    if (result.time is None) != (reference.time is None):
        raise ValueError("reference: one result is of one configuration, the other of a "
                         "motion; expected two results of the same problem")
    if level not in reference.results:
        raise KeyError(f"reference: no level {level!r}; levels: {list(reference.results)}")
    for name in names:
        if name not in reference.results[level]:
            raise KeyError(f"reference: no quantity {name!r} at level {level!r}")


def _title(fig, text: str) -> str:
    """``text`` wrapped to the width of ``fig`` (a long problem name is never clipped)."""
    width = max(30, int(fig.get_figwidth() * TITLE_CHARS_PER_INCH))
    return textwrap.fill(text, width=width, break_long_words=True)


def plot_result(result, quantities=None, level=None, *, ax=None, reference=None,
                bands: str = "auto"):
    """Draw ``result``; see the module docstring and :meth:`PropagationResult.plot`.

    With ``ax`` (one Axes per quantity) it draws into the caller's axes and leaves
    their figure's title and layout alone; without, it makes a new figure (constrained
    layout, titled with the problem and method).

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax``, or the new one.
    """
    level = result.levels[0] if level is None else level
    if level not in result.results:
        raise KeyError(f"no level {level!r}; levels: {list(result.results)}")
    available = list(result.results[level])
    names = available if quantities is None else \
        [quantities] if isinstance(quantities, str) else list(quantities)
    for name in names:
        if name not in available:
            raise KeyError(f"no quantity {name!r} at level {level!r}; available: {available}")
    if bands not in ("auto", "quantiles", "sigma"):
        raise ValueError(f"bands={bands!r}: expected 'auto', 'quantiles' or 'sigma'")
    if reference is not None:
        _check_reference(result, reference, level, names)
    own = ax is None
    if own:
        fig = _new_figure(figsize=(6.4, 2.2 + 1.8 * len(names)), layout="constrained")
        axes = list(fig.subplots(len(names), 1, squeeze=False,
                                 sharex=result.time is not None)[:, 0])
    else:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        if len(axes) != len(names):
            raise ValueError(f"ax: {len(axes)} axes for {len(names)} quantities")
        fig = axes[0].figure
    if result.time is not None:
        own_bands = _quantile_bands(result, level, names, bands)
        other_bands = None if reference is None else \
            _quantile_bands(reference, level, names, "auto" if bands == "quantiles" else bands)
        for axis, name in zip(axes, names):
            _draw_motion(axis, result, level, name, None if own_bands is None
                         else own_bands[name])
            if reference is not None:
                _draw_motion(axis, reference, level, name, None if other_bands is None
                             else other_bands[name], color="C1", reference=True)
            axis.set_xlabel("time (s)")
            axis.set_ylabel(name)
            axis.set_title(f"{name} ({level})", fontsize="medium")
    else:
        draws = _point_draws(result, level)
        other = None if reference is None else _point_draws(reference, level)
        for axis, name in zip(axes, names):
            _draw_point(axis, result, name, draws, result.results[level][name])
            if reference is not None:
                _draw_point(axis, reference, name, other, reference.results[level][name],
                            color="C1", reference=True)
            axis.set_xlabel(name)
            axis.set_ylabel("density")
            axis.set_title(f"{name} ({level})", fontsize="medium")
    axes[0].legend(fontsize="small", loc="best")
    if own:
        fig.suptitle(_title(fig, f"{result.problem}: {result.method}"), fontsize="medium")
    return fig
