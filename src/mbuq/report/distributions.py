"""Figures of the distributions of a propagation's quantities (``mbuq run FILE --report
DIR`` for problems other than closed loops).

One figure per level, drawn by :meth:`PropagationResult.plot
<mbuq.engine.result.PropagationResult.plot>` (:mod:`mbuq.engine.plotting`): for one
configuration the density of each quantity (``density_<level>.png``: the kernel density of
draws from an expansion, or the histogram of the Monte Carlo samples kept with
``--quantiles``), over a motion its mean with quantile bands (``bands_<level>.png``:
1–99 % and 5–95 %, or ±σ for a Monte Carlo run without ``--quantiles``).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_distributions", "file_name"]


def file_name(result, level: str) -> str:
    """The file :func:`plot_distributions` writes for ``level``."""
    return f"{'density' if result.time is None else 'bands'}_{level}.png"


def plot_distributions(result, outdir, reference=None, dpi: int = 110) -> list:
    """Write one figure per level of ``result`` into ``outdir`` (created if missing).

    Parameters
    ----------
    result : PropagationResult
    outdir : str or os.PathLike
    reference : PropagationResult, optional
        Drawn beside ``result`` (e.g. Monte Carlo beside a PCE result).
    dpi : int

    Returns
    -------
    list of pathlib.Path
        The files written, in level order (:func:`file_name`).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for level in result.levels:
        if not result.results[level]:
            continue
        fig = result.plot(level=level, reference=reference)
        path = out / file_name(result, level)
        fig.savefig(path, dpi=dpi)
        written.append(path)
    return written
