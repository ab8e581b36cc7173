"""Tables of a study, as Markdown and CSV (the thesis's Tables 3.1–3.12 and 3.14 analogues).

Every table is a :class:`Table` (a title, a note, column headers and rows of
plain values) built from a :class:`~mbuq.studies.study.StudyResult`, then
rendered both ways, so the Markdown and the CSV hold the same numbers.

- ``values_<level>``: mean and std of every quantity, per PCE order and per
  Monte Carlo count, with the reference first (Tables 3.1–3.12). Over a
  motion each quantity is shown at the time its reference std peaks (the
  time is in the column header; the full series are in ``study.json``).
- ``errors_<level>``: relative errors of mean and std against the reference.
- ``times``: wall time, deterministic solves and terms of every run (Table 3.14).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from ..studies.units import display_name

__all__ = ["Table", "study_tables", "fmt", "fmt_error", "fmt_time"]


@dataclass
class Table:
    """A table: ``key`` names its files, ``rows`` hold numbers or strings."""

    key: str
    title: str
    note: str
    headers: list
    rows: list

    def markdown(self) -> str:
        """GitHub Markdown, numbers formatted for reading (CSV keeps full precision)."""
        def cell(v):
            if isinstance(v, float):
                return fmt(v)
            return "—" if v is None else str(v)

        lines = [f"**{self.title}**", ""]
        if self.note:
            lines += [self.note, ""]
        lines.append("| " + " | ".join(self.headers) + " |")
        lines.append("|" + "|".join("---" if i == 0 else "---:" for i in range(len(self.headers)))
                     + "|")
        for row in self.rows:
            lines.append("| " + " | ".join(cell(v) for v in row) + " |")
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        """CSV with full precision (``repr`` of floats); empty cells for None."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.headers)
        for row in self.rows:
            writer.writerow(["" if v is None else (repr(v) if isinstance(v, float) else v)
                             for v in row])
        return buffer.getvalue()


def fmt(value, digits: int = 10) -> str:
    """A number for a table: ``digits`` significant digits, None as a dash."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    return f"{value:.{digits}g}"


def fmt_error(value) -> str:
    """A relative error, ``1.2e-05`` style; None as a dash."""
    return "—" if value is None else f"{value:.2e}"


def fmt_time(seconds) -> str:
    """Seconds, or ``2 h 05 min`` / ``3 min 20 s`` for long times."""
    if seconds is None:
        return "—"
    if seconds >= 3600:
        return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"
    if seconds >= 60:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    if seconds >= 1:
        return f"{seconds:.2f} s"
    return f"{1e3 * seconds:.3g} ms"


def _with_unit(name, unit):
    return f"{name} [{unit}]" if unit else name


def _peak_index(study, level, name):
    """Time index where the reference std of a quantity peaks (0 for one configuration)."""
    if not study.timed:
        return None
    return int(np.argmax(np.asarray(study.reference.result[level, name].std)))


def _at(values, index):
    a = np.asarray(values, float)
    return float(a if index is None else a[index])


def values_table(study, level) -> Table:
    names = study.levels[level]
    headers = ["method"]
    peaks = {}
    for name in names:
        unit = study.units.get(level, {}).get(name, "")
        peaks[name] = _peak_index(study, level, name)
        at = "" if peaks[name] is None else f" at t={study.time[peaks[name]]:.3g} s"
        shown = display_name(level, name)
        headers += [_with_unit(f"mean {shown}{at}", unit), _with_unit(f"std {shown}{at}", unit)]
    rows = []
    for label, result in [("reference", study.reference.result)] + [
            (run.label, run.result) for run in study.runs]:
        row = [label]
        for name in names:
            q = result[level, name]
            row += [_at(q.mean, peaks[name]), _at(q.std, peaks[name])]
        rows.append(row)
    note = f"Reference: {study.reference.description}."
    fixed = study.deterministic.get(level, ())
    if fixed:
        note += (f" Deterministic at this level (reference std 0), left out: "
                 f"{', '.join(fixed)}.")
    if study.timed:
        note += (" Over the motion, each quantity is shown at the time its reference std "
                 "peaks; every time step is in study.json.")
    return Table(f"values_{level}", f"Mean and standard deviation, {level} level", note,
                 headers, rows)


def errors_table(study, level) -> Table:
    names = study.levels[level]
    headers = ["method"]
    for name in names:
        shown = display_name(level, name)
        headers += [f"rel. error mean {shown}", f"rel. error std {shown}"]
    rows = []
    for run in study.runs:
        row = [run.label]
        for name in names:
            e = run.errors[level][name]
            row += [e["mean"], e["std"]]
        rows.append(row)
    how = ("max over time of |x − x_ref| / max over time of |x_ref|" if study.timed
           else "|x − x_ref| / |x_ref|")
    note = (f"Relative error {how}, against the reference ({study.reference.description}); "
            "— where the reference is zero (a deterministic quantity).")
    return Table(f"errors_{level}", f"Relative errors, {level} level", note, headers, rows)


def times_table(study) -> Table:
    headers = ["method", "PCE terms", "deterministic solves", "wall time [s]",
               "setup time [s]", "max rel. error mean", "max rel. error std"]
    rows = []
    ref = study.reference.result
    rows.append(["reference", ref.terms, ref.samples if ref.samples is not None else ref.nodes,
                 ref.wall_time_s, ref.setup_time_s, None, None])
    for run in study.runs:
        r = run.result
        rows.append([run.label, r.terms, run.solves, r.wall_time_s, r.setup_time_s,
                     run.max_error("mean"), run.max_error("std")])
    note = ("Wall time of the propagation itself; setup (symbolic derivation, kernel "
            "generation) is measured apart and excluded. Deterministic solves: Monte Carlo "
            "runs, or quadrature nodes of a PCE method (the intrusive methods iterate on "
            "them). Errors: the largest over every quantity and level.")
    return Table("times", "Computation times", note, headers, rows)


def study_tables(study) -> list:
    """Every table of a study: values and errors per level, then times."""
    tables = []
    for level in study.levels:
        tables.append(values_table(study, level))
        tables.append(errors_table(study, level))
    tables.append(times_table(study))
    return tables
