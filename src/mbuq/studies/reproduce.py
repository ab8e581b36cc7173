"""Every study of the thesis, into one report (``mbuq reproduce``; SEED-NOTES §3–5).

The studies and their Monte Carlo counts, per mode:

================  ======  ======================  ==========================  ==================
study             orders  full                    ``--quick``                 (testing) smoke
================  ======  ======================  ==========================  ==================
four-bar, 1 var.  1–4     1e4, 1e5, 1e6, 1e7      1e4, 1e5, 1e6               1e2, 1e3
four-bar, 2 var.  1–4     grid 500² … 25000²      grid 100², 300², 500²       grid 10², 20²
SCARA, 4 var.     1–3     grid 41⁴, 61⁴, 81⁴      grid 11⁴, 21⁴, 31⁴          grid 3⁴, 4⁴
SCARA CTC         1–3     1e3, 1e4, 1e5           1e2, 1e3                    1e1, 1e2
================  ======  ======================  ==========================  ==================

The full run keeps the thesis's counts where this project's solver finishes
them in minutes on a 2-core machine (every four-bar count, up to the thesis's
largest 25000² = 6.25e8 runs) and stops the SCARA grid at 81⁴ = 4.3e7 runs
instead of the thesis's 221⁴ = 2.4e9 (which would take about 8 hours at the
measured ~9e4 motions per second). The computed-torque study runs when
``examples/scara_ctc.toml`` exists and its propagation succeeds; otherwise the
report says why it was skipped.

Measured on a 2-core x86_64 machine: ``--quick`` about 40 s, the full run
22 min (6 min of it the 6.25e8 four-bar runs, 11 min the SCARA grid).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from pathlib import Path

from .study import run_study

__all__ = ["StudyPlan", "PLANS", "THESIS_TIMES", "reproduce", "find_examples", "MODES"]

MODES = ("full", "quick", "smoke")
#: Bound on the exact reference's solves in smoke mode (the tests' run).
SMOKE_NODES = 700


@dataclass(frozen=True)
class StudyPlan:
    """One study of the reproduction.

    Attributes
    ----------
    key : str
        Directory name of its outputs.
    file : str
        Problem file name inside the examples directory.
    title : str
    orders : tuple of int
    samples : dict
        Monte Carlo counts per mode (per variable when ``grid``).
    grid : bool
    optional : bool
        Skipped, with the reason in the report, when missing or failing.
    levels : tuple of str or None
        Levels studied (None: every level with a random quantity).
    exact_max_nodes : int or None
        Bound on the exact reference's solves (None: the default).
    """

    key: str
    file: str
    title: str
    orders: tuple
    samples: dict
    grid: bool
    optional: bool = False
    levels: tuple | None = None
    exact_max_nodes: int | None = None


PLANS = (
    StudyPlan("fourbar_1d", "fourbar_1d.toml", "Four-bar, one random length (L1)",
              (1, 2, 3, 4), {"full": (10**4, 10**5, 10**6, 10**7),
                             "quick": (10**4, 10**5, 10**6), "smoke": (100, 1000)}, False),
    StudyPlan("fourbar_2d", "fourbar_2d.toml", "Four-bar, two random lengths (L1, L2)",
              (1, 2, 3, 4), {"full": (500, 1000, 2500, 5000, 10000, 25000),
                             "quick": (100, 300, 500), "smoke": (10, 20)}, True),
    StudyPlan("scara_kinematics", "scara_kinematics.toml",
              "SCARA kinematics, four random parameters (a1, a2, dth1, dth2), over a motion",
              (1, 2, 3), {"full": (41, 61, 81), "quick": (11, 21, 31), "smoke": (3, 4)}, True),
    StudyPlan("scara_ctc", "scara_ctc.toml",
              "SCARA computed torque control, random driving forces over the trajectory",
              (1, 2, 3), {"full": (10**3, 10**4, 10**5), "quick": (100, 1000),
                          "smoke": (10, 100)}, False, optional=True, levels=("force",),
              # The forces are low-degree polynomials in lengths and masses, and every
              # node is a closed-loop simulation: 6^4 nodes (order 5) are exact here.
              exact_max_nodes=1300),
)

#: The times the thesis reports (SEED-NOTES §4; MATLAB on 2016 hardware), seconds.
THESIS_TIMES = (
    # (study key, kind, value, thesis seconds, description)
    ("fourbar_1d", "pce", 3, 6.50, "four-bar, 1 variable: PCE order 3"),
    ("fourbar_1d", "monte-carlo", 10**6, 73.0, "four-bar, 1 variable: Monte Carlo 1e6 runs"),
    ("fourbar_2d", "pce", 2, 8.40, "four-bar, 2 variables: PCE order 2"),
    ("fourbar_2d", "pce", 3, 21.02, "four-bar, 2 variables: PCE order 3"),
    ("fourbar_2d", "monte-carlo", 25000, 11 * 3600 + 58 * 60,
     "four-bar, 2 variables: Monte Carlo 25000² = 6.25e8 runs"),
    ("scara_kinematics", "pce", 2, 9.96, "SCARA, 4 variables: PCE order 2"),
)


def find_examples(directory=None) -> Path:
    """The examples directory: ``directory``, else ``./examples``, else the source tree's."""
    from ..errors import StudyError

    candidates = [Path(directory)] if directory else [
        Path.cwd() / "examples", Path(__file__).resolve().parents[3] / "examples"]
    for path in candidates:
        if (path / PLANS[0].file).is_file():
            return path
    raise StudyError("examples directory with the thesis's problem files not found (looked in "
                     + ", ".join(str(p) for p in candidates) + "); pass --examples DIR")


def reproduce(out, mode="quick", examples=None, figures=True, log=print, plans=PLANS):
    """Run every study of ``plans`` in ``mode`` and write ``out/report.md``.

    Parameters
    ----------
    out : str or Path
        Output directory (one subdirectory per study, plus ``report.md``).
    mode : {"full", "quick", "smoke"}
        Monte Carlo counts (module docstring); ``smoke`` is for the tests.
    examples : str or Path, optional
        Directory of the problem files (default: :func:`find_examples`).
    figures : bool
        Write the PNG figures.
    log : callable
        Progress lines.

    Returns
    -------
    dict
        ``{"report": path, "studies": {key: StudyResult}, "skipped": {key: reason},
        "time_s": seconds}``.
    """
    from ..errors import StudyError
    from ..io import load
    from ..report.study_output import write_study
    from .reproduce_report import write_report

    if mode not in MODES:
        raise StudyError(f"mode must be one of {list(MODES)}, got {mode!r}")
    start = time.perf_counter()
    examples = find_examples(examples)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    studies, skipped, outputs = {}, {}, {}
    for plan in plans:
        path = examples / plan.file
        if not path.is_file():
            if not plan.optional:
                raise StudyError(f"problem file {path} not found")
            skipped[plan.key] = f"{plan.file} does not exist yet"
            log(f"{plan.key}: skipped ({skipped[plan.key]})")
            continue
        log(f"{plan.key}: {plan.title}")
        try:
            problem = load(path)
            extra = {} if plan.exact_max_nodes is None else {
                "exact_max_nodes": plan.exact_max_nodes}
            if mode == "smoke":  # the tests' run: small references, summary figures only
                extra["exact_max_nodes"] = min(extra.get("exact_max_nodes", SMOKE_NODES),
                                               SMOKE_NODES)
            study = run_study(problem, plan.orders, plan.samples[mode], grid=plan.grid,
                              levels=plan.levels, log=lambda line: log(f"  {line}"), **extra)
            outputs[plan.key] = write_study(
                study, out / plan.key,
                figures=("summary" if mode == "smoke" else True) if figures else False)
            if figures and getattr(problem, "is_control", False):
                # The control figures of `mbuq run --report` (joint trajectories, force and
                # tracking-error bands), from the highest PCE order studied.
                from ..report.control import plot_control

                outputs[plan.key]["figures"] += plot_control(
                    study.pce_runs[-1].result, out / plan.key, problem)
        except Exception as exc:  # noqa: BLE001 - only the optional study may fail
            if not plan.optional:
                raise
            # Computed torque control is built concurrently; the report says why it is
            # missing instead of failing the whole reproduction.
            skipped[plan.key] = f"{type(exc).__name__}: {exc}"
            log(f"{plan.key}: skipped ({skipped[plan.key]})")
            continue
        studies[plan.key] = study
        log(f"  done in {study.total_time_s:.1f} s")
    elapsed = time.perf_counter() - start
    report = write_report(out, mode, studies, skipped, plans, elapsed, machine())
    return {"report": report, "studies": studies, "skipped": skipped, "outputs": outputs,
            "time_s": time.perf_counter() - start}


def machine() -> str:
    """A one-line description of this machine and software (for the report)."""
    import os

    import numpy

    return (f"{platform.machine()} {platform.system()}, {os.cpu_count()} logical CPUs, "
            f"Python {platform.python_version()}, numpy {numpy.__version__}")
