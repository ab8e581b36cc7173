"""Figures of computed torque control results (``mbuq run FILE --report DIR``).

:func:`plot_control` reads one :class:`~mbuq.uq.result.PropagationResult` of a
control problem (levels ``position``, ``error``, ``force``) and writes PNG files:

- ``trajectories.png`` — every joint's mean motion with ±1σ and ±2σ bands and,
  when the problem is given, the desired trajectory q_d(t);
- ``forces.png`` — every driving force's mean with ±1σ and ±2σ bands;
- ``tracking_error.png`` — mean tracking error with ±1σ and ±2σ bands, when the
  motion is random (the ``nominal`` controller; in the ``plant`` setting the
  error is deterministic and shown as a line).

Units come from :func:`mbuq.model.units.coordinate_units` (names, then the
use of each coordinate in the energies); pass ``units`` to override.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.units import coordinate_units, force_unit

__all__ = ["plot_control"]

def _force_unit(unit: str) -> str:
    return force_unit(unit) or "N·m"


def _label(name: str) -> str:
    """``theta1`` → ``θ1`` for axis labels (mathtext-free, so no font surprises)."""
    greek = {"theta": "θ", "phi": "φ", "psi": "ψ", "alpha": "α", "beta": "β", "gamma": "γ"}
    for word, letter in greek.items():
        if name.startswith(word):
            return letter + name[len(word):]
    return name


def _bands(ax, t, mean, std, label, color="tab:blue"):
    ax.fill_between(t, mean - 2 * std, mean + 2 * std, color=color, alpha=0.15, lw=0,
                    label="±2σ")
    ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.3, lw=0, label="±1σ")
    ax.plot(t, mean, color=color, lw=1.5, label=label)


def _figure(n: int):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 1.9 * n + 1.0), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def _title(result, what: str) -> str:
    setting = result.extra.get("controller_model", "")
    method = result.method + (f", order {result.order}" if result.order is not None else
                              f", {result.samples} samples")
    return f"{result.problem}\n{what} — {setting} controller, {method}"


def plot_control(result, outdir, problem=None, units=None, dpi: int = 120) -> list:
    """Write the control figures of ``result`` into ``outdir``; see the module docstring.

    Parameters
    ----------
    result : PropagationResult
        Of a control problem (:func:`mbuq.control.propagate`).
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
        The files written.
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(result.results["position"])
    units = {**coordinate_units(problem, names), **(units or {})}
    t = np.asarray(result.time, dtype=float)
    n = len(names)
    written = []
    desired = problem.dynamics_model.desired(t)[:, 0] if problem is not None else None

    force_units = {name: _force_unit(unit) for name, unit in units.items()}
    panels = [
        ("position", "q", "tab:blue", units, "joint trajectories", "trajectories.png", None),
        ("force", "f", "tab:red", force_units, "driving forces, mean ± std", "forces.png", None),
        ("error", "e", "tab:green", units, "tracking error e = q_d − q, mean ± std",
         "tracking_error.png", 0.0),
    ]
    for level, symbol, color, level_units, title, filename, baseline in panels:
        fig, axes = _figure(n)
        for j, (ax, name) in enumerate(zip(axes, names)):
            x = result.results[level][name]
            if level == "position" and desired is not None:
                ax.plot(t, desired[:, j], color="k", ls="--", lw=1.0, label="desired q_d")
            _bands(ax, t, np.asarray(x.mean), np.asarray(x.std), f"mean {symbol}", color=color)
            if baseline is not None:
                ax.axhline(baseline, color="k", lw=0.6)
            prefix = "" if level == "position" else f"{symbol}_"
            ax.set_ylabel(f"{prefix}{_label(name)} ({level_units[name]})")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=8, ncols=4 if level == "position" else 3)
        axes[-1].set_xlabel("time t (s)")
        fig.suptitle(_title(result, title), fontsize=10)
        written.append(_save(fig, out / filename, dpi))
    return written


def _save(fig, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
    return path
