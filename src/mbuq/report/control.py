"""Figures of computed torque control results (``mbuq run FILE --report DIR``).

Each figure function reads one :class:`~mbuq.engine.result.PropagationResult` of
a control problem (levels ``position``, ``error``, ``force``), draws one panel per
joint — into the caller's axes with ``ax=`` (a sequence of Axes, one per joint),
else into a new :class:`matplotlib.figure.Figure` (no pyplot) — and returns the
figure:

- :func:`trajectories_figure` — every joint's mean motion with ±1σ and ±2σ bands
  and, when the problem is given, the desired trajectory q_d(t);
- :func:`forces_figure` — every driving force's mean with ±1σ and ±2σ bands;
- :func:`tracking_error_figure` — mean tracking error with ±1σ and ±2σ bands
  (the ``nominal`` controller; in the ``plant`` setting the error is
  deterministic and the bands have no width).

:func:`plot_control` writes the three as ``trajectories.png``, ``forces.png`` and
``tracking_error.png``.

Units come from :func:`mbuq.model.units.coordinate_units` (names, then the
use of each coordinate in the energies, when the problem is given); pass
``units`` to override.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..dynamics.closed_loop import ClosedLoopSystem
from ..engine.plotting import draw_bands
from ..model.units import coordinate_units, force_unit

__all__ = ["plot_control", "trajectories_figure", "forces_figure", "tracking_error_figure",
           "FILES"]

#: The files :func:`plot_control` writes, in order.
FILES = ("trajectories.png", "forces.png", "tracking_error.png")


def _force_unit(unit: str) -> str:
    return force_unit(unit) or "N·m"


def _label(name: str) -> str:
    """``theta1`` → ``θ1`` for axis labels (mathtext-free, so no font surprises)."""
    greek = {"theta": "θ", "phi": "φ", "psi": "ψ", "alpha": "α", "beta": "β", "gamma": "γ"}
    for word, letter in greek.items():
        if name.startswith(word):
            return letter + name[len(word):]
    return name


def _axes(ax, n: int):
    """(figure, axes, own): the caller's ``n`` axes, or a new figure's."""
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.0, 1.9 * n + 1.0), layout="constrained")
        return fig, list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]), True
    axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
    if len(axes) != n:
        raise ValueError(f"ax: {len(axes)} axes for {n} joints")
    return axes[0].figure, axes, False


def _title(result, what: str) -> str:
    setting = result.extra.get("controller_model", "")
    method = result.method + (f", order {result.order}" if result.order is not None else
                              f", {result.samples} samples")
    return f"{result.problem}\n{what} — {setting} controller, {method}"


def _units(result, problem, units):
    names = list(result.results["position"])
    return {**coordinate_units(problem, names), **(units or {})}


def _joint_figure(result, level, ax, *, symbol, color, units, title, desired=None,
                  baseline=None):
    """One panel per joint: the bands of ``result[level, joint]``."""
    names = list(result.results[level])
    fig, axes, own = _axes(ax, len(names))
    t = np.asarray(result.time, dtype=float)
    for j, (axis, name) in enumerate(zip(axes, names)):
        x = result.results[level][name]
        if desired is not None:
            axis.plot(t, desired[:, j], color="k", ls="--", lw=1.0, label="desired q_d")
        draw_bands(axis, t, x.mean, x.std, label=f"mean {symbol}", color=color)
        if baseline is not None:
            axis.axhline(baseline, color="k", lw=0.6)
        prefix = "" if level == "position" else f"{symbol}_"
        axis.set_ylabel(f"{prefix}{_label(name)} ({units[name]})")
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8, ncols=4 if level == "position" else 3)
    axes[-1].set_xlabel("time t (s)")
    if own:
        fig.suptitle(_title(result, title), fontsize=10)
    return fig


def trajectories_figure(result, problem=None, ax=None, *, units=None):
    """Every joint's mean motion with ±1σ and ±2σ bands (and q_d(t) given ``problem``; a
    closed chain's dependent coordinates and outputs against the nominal chain's on the
    desired motion).

    Parameters
    ----------
    result : PropagationResult
        Of a control problem (:func:`mbuq.propagate`).
    problem : mbuq.model.Problem, optional
        Adds the desired trajectory; its energies refine the units.
    ax : sequence of matplotlib.axes.Axes, optional
        One per joint; default: a new figure (titled, constrained layout).
    units : dict, optional
        ``{coordinate: "rad" | "m"}`` overriding :func:`coordinate_units`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax``, or the new one.
    """
    t = np.asarray(result.time, dtype=float)
    desired = _desired(problem, t) if problem is not None else None
    return _joint_figure(result, "position", ax, symbol="q", color="tab:blue",
                         units=_units(result, problem, units), title="joint trajectories",
                         desired=desired)


def _desired(problem, t) -> np.ndarray:
    """``(n_t, n_quantities)``: q_d(t) of the actuated coordinates and, for a closed chain,
    the nominal chain's dependent coordinates and outputs along it."""
    desired = problem.dynamics_model.desired(t)[:, 0]
    if not problem.constraints:
        return desired
    loop = ClosedLoopSystem(problem, problem.nominal_parameters)
    return np.concatenate([desired, *loop.desired_dependent(t)], axis=1)


def forces_figure(result, ax=None, *, problem=None, units=None):
    """Every driving force's mean with ±1σ and ±2σ bands.

    Parameters as :func:`trajectories_figure` (``problem`` only refines the units).

    Returns
    -------
    matplotlib.figure.Figure
    """
    force_units = {name: _force_unit(unit)
                   for name, unit in _units(result, problem, units).items()}
    return _joint_figure(result, "force", ax, symbol="f", color="tab:red", units=force_units,
                         title="driving forces, mean ± std")


def tracking_error_figure(result, ax=None, *, problem=None, units=None):
    """The mean tracking error e = q_d − q of every joint with ±1σ and ±2σ bands.

    Parameters as :func:`trajectories_figure` (``problem`` only refines the units).

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _joint_figure(result, "error", ax, symbol="e", color="tab:green",
                         units=_units(result, problem, units),
                         title="tracking error e = q_d − q, mean ± std", baseline=0.0)


def plot_control(result, outdir, problem=None, units=None, dpi: int = 120) -> list:
    """Write the control figures of ``result`` into ``outdir``; see the module docstring.

    Parameters
    ----------
    result : PropagationResult
        Of a control problem (:func:`mbuq.propagate`).
    outdir : str or os.PathLike
        Folder, created if missing.
    problem : mbuq.model.Problem, optional
        Adds the desired trajectory to ``trajectories.png``.
    units : dict, optional
        ``{coordinate: "rad" | "m"}`` overriding :func:`coordinate_units`.
    dpi : int

    Returns
    -------
    list of pathlib.Path
        The files written (:data:`FILES`, in ``outdir``).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    figures = (trajectories_figure(result, problem, units=units),
               forces_figure(result, problem=problem, units=units),
               tracking_error_figure(result, problem=problem, units=units))
    written = []
    for fig, name in zip(figures, FILES):
        fig.savefig(out / name, dpi=dpi)
        written.append(out / name)
    return written
