"""Every study of the thesis, into one report (``mbuq reproduce``; thesis ch. 3–4; docs/theory.md).

The studies and their Monte Carlo counts, per mode:

================  ======  ======================  ==========================  ==================
study             orders  full                    ``--quick``                 (testing) smoke
================  ======  ======================  ==========================  ==================
four-bar, 1 var.  1–4     1e4, 1e5, 1e6, 1e7      1e4, 1e5, 1e6               1e2, 1e3
four-bar, 2 var.  1–4     grid 500² … 25000²      grid 100², 300², 500²       grid 10², 20²
SCARA, 4 var.     1–3     grid 41⁴, 61⁴, 81⁴      grid 11⁴, 21⁴, 31⁴          grid 3⁴, 4⁴
SCARA CTC         1–3     1e3, 1e4, 1e5           1e2, 1e3                    1e1, 1e2
four-bar torque   1–4     1e3, 1e4, 1e5           1e2, 1e3                    1e1, 1e2
================  ======  ======================  ==========================  ==================

The full run keeps the thesis's counts where this project's solver finishes
them in minutes on a 2-core machine (every four-bar count, up to the thesis's
largest 25000² = 6.25e8 runs) and stops the SCARA grid at 81⁴ = 4.3e7 runs
instead of the thesis's 221⁴ = 2.4e9 (which would take about 8 hours at the
measured ~9e4 motions per second). Every study must succeed: a failing one
fails the reproduction. :func:`mbuq.report.reproduce.reproduce` runs the plans
and writes the report.

Measured on a 2-core x86_64 machine: ``--quick`` about 85 s, the full run
22 min (6 min of it the 6.25e8 four-bar runs, 11 min the SCARA grid).
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from pathlib import Path

import numpy

from ..errors import StudyError
from ..io import load
from .study import run_study

__all__ = ["StudyPlan", "PLANS", "THESIS_TIMES", "run_plan", "find_examples", "machine",
           "MODES"]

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
                          "smoke": (10, 100)}, False, levels=("force",),
              # The forces are low-degree polynomials in lengths and masses, and every
              # node is a closed-loop simulation: 6^4 nodes (order 5) are exact here.
              exact_max_nodes=1300),
    StudyPlan("fourbar_torque", "fourbar_torque.toml",
              "Four-bar crank torque (bodies: random crank length and link masses), over a "
              "revolution", (1, 2, 3, 4), {"full": (10**3, 10**4, 10**5),
                                          "quick": (100, 1000), "smoke": (10, 100)}, False,
              levels=("force",)),
)

#: The times the thesis reports (ch. 3.4; MATLAB on 2016 hardware), seconds.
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
    candidates = [Path(directory)] if directory else [
        Path.cwd() / "examples", Path(__file__).resolve().parents[3] / "examples"]
    for path in candidates:
        if (path / PLANS[0].file).is_file():
            return path
    raise StudyError("examples directory with the thesis's problem files not found (looked in "
                     + ", ".join(str(p) for p in candidates) + "); pass --examples DIR")


def run_plan(plan: StudyPlan, mode: str, examples: Path, log=print):
    """Run the study of ``plan`` in ``mode`` on the problem file in ``examples``.

    Returns
    -------
    (problem, StudyResult)
    """
    if mode not in MODES:
        raise StudyError(f"mode must be one of {list(MODES)}, got {mode!r}")
    path = examples / plan.file
    if not path.is_file():
        raise StudyError(f"problem file {path} not found")
    problem = load(path)
    extra = {} if plan.exact_max_nodes is None else {"exact_max_nodes": plan.exact_max_nodes}
    if mode == "smoke":  # the tests' run: small references
        extra["exact_max_nodes"] = min(extra.get("exact_max_nodes", SMOKE_NODES), SMOKE_NODES)
    study = run_study(problem, plan.orders, plan.samples[mode], grid=plan.grid,
                      levels=plan.levels, log=log, **extra)
    return problem, study


def machine() -> str:
    """A one-line description of this machine and software (for the report)."""
    return (f"{platform.machine()} {platform.system()}, {os.cpu_count()} logical CPUs, "
            f"Python {platform.python_version()}, numpy {numpy.__version__}")
