"""The ``report.md`` of ``mbuq reproduce``: every study, its figures, and the thesis's times."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..studies.reproduce import THESIS_TIMES
from .study_output import headline_table
from .study_tables import fmt_error, fmt_time

__all__ = ["write_report", "thesis_comparison", "accuracy_claims"]

_MODE_TEXT = {
    "full": "full (the thesis's counts where they finish in minutes here; see below)",
    "quick": "quick (`--quick`: smaller Monte Carlo counts; `mbuq reproduce` runs the full ones)",
    "smoke": "smoke (the test suite's tiny counts; numbers are not meaningful)",
}


def _find(study, kind, value):
    for run in study.runs:
        if run.kind == kind and run.value == value:
            return run
    return None


def _mc_time(study, value):
    """(seconds, how): measured if the count ran, else extrapolated from the largest run."""
    run = _find(study, "monte-carlo", value)
    if run is not None:
        return run.result.wall_time_s, "measured"
    if not study.mc_runs:
        return None, "no Monte Carlo run"
    largest = max(study.mc_runs, key=lambda r: r.result.samples)
    runs = value ** study.n_random if study.grid else value
    rate = largest.result.samples / largest.result.wall_time_s
    return runs / rate, f"extrapolated from {largest.label} at {rate:.3g} runs/s"


def thesis_comparison(studies, thesis_times) -> str:
    """Markdown table of the thesis's reported times against this run's."""
    lines = ["| case | thesis (MATLAB, 2016 hardware) | mbuq (this machine) | "
             "thesis / mbuq |", "|---|---:|---:|---:|"]
    for key, kind, value, seconds, text in thesis_times:
        study = studies.get(key)
        if study is None:
            lines.append(f"| {text} | {fmt_time(seconds)} | not run | — |")
            continue
        if kind == "pce":
            run = _find(study, "pce", value)
            ours, how = (run.result.wall_time_s, "measured") if run else (None, "not run")
        else:
            ours, how = _mc_time(study, value)
        if ours is None:
            lines.append(f"| {text} | {fmt_time(seconds)} | {how} | — |")
            continue
        mark = "" if how == "measured" else f" ({how})"
        lines.append(f"| {text} | {fmt_time(seconds)} | {fmt_time(ours)}{mark} | "
                     f"{seconds / ours:,.0f}× |")
    return "\n".join(lines) + "\n"


def _cheapest_mc_within(study, tolerance):
    runs = [r for r in study.mc_runs
            if r.max_error("std") is not None and r.max_error("std") <= tolerance]
    return min(runs, key=lambda r: r.result.wall_time_s) if runs else None


def _best_mc(study):
    runs = [r for r in study.mc_runs if r.max_error("std") is not None]
    return min(runs, key=lambda r: r.max_error("std")) if runs else None


def accuracy_claims(studies) -> str:
    """The thesis's accuracy statements (thesis ch. 3.4), checked against this run."""
    out = []
    s = studies.get("fourbar_1d")
    if s is not None and _find(s, "pce", 3) and s.mc_runs:
        p3, mc = _find(s, "pce", 3), _best_mc(s)
        verdict = "holds (order 3 is more accurate)" if p3.max_error("std") <= mc.max_error(
            "std") else "does not hold here"
        out.append(f"- *Four-bar, 1 variable — thesis: order 3 matched 1e7 Monte Carlo runs.* "
                   f"Here the largest std error is {fmt_error(p3.max_error('std'))} for order 3 "
                   f"({fmt_time(p3.result.wall_time_s)}) against {fmt_error(mc.max_error('std'))} "
                   f"for the best Monte Carlo run, {mc.label} "
                   f"({fmt_time(mc.result.wall_time_s)}): the claim {verdict}.")
    s = studies.get("fourbar_2d")
    if s is not None and _find(s, "pce", 2) and s.mc_runs:
        p2 = _find(s, "pce", 2)
        mc = _cheapest_mc_within(s, p2.max_error("std"))
        best = _best_mc(s)
        if mc is not None:
            text = (f"{mc.label} is the cheapest Monte Carlo run as accurate, "
                    f"{mc.result.wall_time_s / p2.result.wall_time_s:,.0f}× slower")
        else:
            text = (f"no Monte Carlo run reaches it: the best, {best.label}, has "
                    f"{fmt_error(best.max_error('std'))} in {fmt_time(best.result.wall_time_s)}, "
                    f"{best.result.wall_time_s / p2.result.wall_time_s:,.0f}× the time of "
                    "order 2")
        out.append(f"- *Four-bar, 2 variables — thesis: Monte Carlo ~17× slower than order 2 "
                   f"at comparable accuracy.* Order 2 has a largest std error of "
                   f"{fmt_error(p2.max_error('std'))} in "
                   f"{fmt_time(p2.result.wall_time_s)}; {text}.")
    s = studies.get("scara_kinematics")
    if s is not None and _find(s, "pce", 2) and s.mc_runs:
        p2 = _find(s, "pce", 2)
        mc = _cheapest_mc_within(s, 5e-3)
        best = _best_mc(s)
        beats = all(p2.max_error("std") < r.max_error("std") for r in s.mc_runs
                    if r.max_error("std") is not None)
        if mc is not None:
            text = (f"the cheapest Monte Carlo run within 0.5 % is {mc.label}, "
                    f"{mc.result.wall_time_s / p2.result.wall_time_s:,.0f}× slower than "
                    "order 2")
        else:
            text = (f"no Monte Carlo run here reaches 0.5 % (best: {best.label}, "
                    f"{fmt_error(best.max_error('std'))} = {100 * best.max_error('std'):.2g} %, in "
                    f"{fmt_time(best.result.wall_time_s)})")
        out.append(f"- *SCARA, 4 variables — thesis: order 2 already beat every Monte Carlo "
                   f"run; Monte Carlo ~400× slower than order 2 for ~0.5 % std error.* Order 2: "
                   f"largest std error {fmt_error(p2.max_error('std'))} in "
                   f"{fmt_time(p2.result.wall_time_s)}; it "
                   f"{'beats' if beats else 'does not beat'} every Monte Carlo run; {text}.")
    return "\n".join(out) + ("\n" if out else "")


def _grid_note(studies) -> str:
    grid = [s for s in studies.values() if s.grid and len(s.mc_runs) > 1]
    if not grid:
        return ""
    parts = []
    for s in grid:
        a, b = s.mc_runs[0], s.mc_runs[-1]
        parts.append(f"{s.problem.split(',')[0]} ({s.n_random} variables): "
                     f"{fmt_error(a.max_error('std'))} at {a.label} ({a.result.samples:,} runs), "
                     f"{fmt_error(b.max_error('std'))} at {b.label} ({b.result.samples:,} runs)")
    return ("The thesis's Monte Carlo design (n values drawn per variable, every one of the "
            "n^N combinations solved) is followed for the grid studies. The n^N runs reuse "
            "the same n values of each variable, so the error of the main effects falls like "
            "n^(−1/2) in the values per variable, about runs^(−1/(2N)), not like runs^(−1/2) "
            "(the dashed guide of the convergence figures). Largest std errors, one seed each: "
            + "; ".join(parts) + ". Independent sampling (`mbuq study` without `--grid`) "
            "reaches a given accuracy with far fewer runs.\n")


def _backend_note(studies) -> str:
    """Which kernels the PCE runs used (their ``extra``): compiled where numba is installed
    and the problem has compiled kernels (a study runs every order in one process)."""
    compiled = sorted({f"`{s.source}`" for s in studies.values() for r in s.pce_runs
                       if "numba" in (r.result.extra.get("backend"),
                                      r.result.extra.get("node_solves"))})
    if not compiled:
        return "The PCE runs use the numpy kernels. "
    return ("The PCE runs of " + ", ".join(compiled) + " use compiled kernels "
            "(`backend=\"numba\"`), the others numpy. ")


def write_report(out, mode, studies, plans, elapsed, machine) -> Path:
    """Write ``out/report.md``; return its path."""
    out = Path(out)
    lines = ["# The thesis's studies, reproduced by mbuq", "",
             f"Mode: {_MODE_TEXT[mode]}. Total time: {fmt_time(elapsed)} on {machine}.", "",
             "Every study runs the intrusive Galerkin PCE at each order and Monte Carlo at each "
             "count, and measures relative errors of the mean and std of every quantity at "
             "every level against a reference (a tensor Gauss NISP run of much higher order, "
             "\"exact\" to round-off; its own error is estimated against a lower-order one). "
             "Over a motion the error is the largest over time divided by the largest "
             "reference magnitude over time. Wall times are of the propagation itself "
             "(symbolic derivation and kernel generation excluded, reported in each "
             "`times.csv`). " + _backend_note(studies) + "Each study's directory holds "
             "`study.json` (every number), `tables.md` with CSV copies, and the figures.", ""]

    lines += ["## Times against the thesis", "",
              "The thesis's times (thesis ch. 3.4) were measured with MATLAB on 2016 hardware; "
              "ours with Python and numpy on the machine above. The ratio mixes hardware, "
              "language and implementation: it is not a comparison of the methods. Rows "
              "marked extrapolated were not run in this mode and are estimated from the "
              "measured Monte Carlo throughput.", "",
              thesis_comparison(studies, THESIS_TIMES)]
    claims = accuracy_claims(studies)
    if claims:
        lines += ["## The thesis's accuracy statements, checked", "", claims]
    note = _grid_note(studies)
    if note:
        lines += [note]

    for plan in plans:
        study = studies[plan.key]
        lines += [f"## {plan.title}", ""]
        counts = ", ".join(r.label for r in study.mc_runs) or "none"
        lines += [f"Problem `{study.source}`; PCE orders "
                  f"{', '.join(str(r.value) for r in study.pce_runs)}; Monte Carlo {counts} "
                  f"(seeds {study.seed}, {study.seed + 1}, …); reference: "
                  f"{study.reference.description}"
                  + (f"; reference's own error ≤ {fmt_error(study.reference.check)}"
                     if study.reference.check is not None else "") + ".", ""]
        fixed = {lv: names for lv, names in study.deterministic.items() if names}
        if fixed:
            lines += ["Deterministic (std 0 in the reference), left out: " + "; ".join(
                f"{', '.join(names)} at {lv} level" for lv, names in fixed.items()) + ".", ""]
        if plan.levels is not None:
            lines += [f"Levels studied: {', '.join(plan.levels)}.", ""]
            others = [(lv, q) for lv, qs in study.reference.result.results.items()
                      if lv not in plan.levels for q in qs.values()]
            if others:
                worst = max(float(np.max(np.abs(q.std))) for _, q in others)
                scale = max(float(np.max(np.abs(q.mean))) for _, q in others)
                names = ", ".join(sorted({lv for lv, _ in others}))
                if worst <= 1e-8 * max(scale, 1.0):
                    lines += [f"The other levels ({names}) are deterministic: their largest "
                              f"std in the reference is {worst:.2g} (rad, m or their rates), "
                              "round-off and solver tolerance, as the thesis's analysis "
                              "predicts when the controller uses the plant's model.", ""]
                else:
                    lines += [f"The other levels ({names}) are random too; `mbuq run` reports "
                              "them, this study measures the ones above.", ""]
        lines += [headline_table(study), "",
                  f"![accuracy against wall time]({plan.key}/accuracy_vs_time.png)", ""]
        first = next(iter(study.levels))
        lines += [f"![convergence, {first} level]({plan.key}/convergence_{first}.png)", ""]
        if (out / plan.key / "forces.png").is_file():
            best = study.pce_runs[-1]
            lines += [f"Driving forces along the trajectory, mean ± 1σ and 2σ bands "
                      f"({study.method}, {best.label}); the joint motion is in "
                      f"[trajectories.png]({plan.key}/trajectories.png), the tracking error "
                      f"in [tracking_error.png]({plan.key}/tracking_error.png):", "",
                      f"![driving forces, mean ± std]({plan.key}/forces.png)", ""]
        figures = sorted(p.name for p in (out / plan.key).glob("*.png"))
        if figures:
            lines += ["All figures: " + ", ".join(f"[{name}]({plan.key}/{name})"
                                                  for name in figures) + ".", ""]
        lines += [f"Tables: [{plan.key}/tables.md]({plan.key}/tables.md); every number: "
                  f"[{plan.key}/study.json]({plan.key}/study.json).", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
