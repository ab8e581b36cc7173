"""Measured inputs of problem files: ``distribution = "data"`` tables (format:
``docs/problem-files.md``, "Measured inputs").

``{ distribution = "data", file = "lengths.csv", column = "L1" }`` reads one column of a
CSV file, ``{ distribution = "data", samples = [1.01, 0.99, ...] }`` takes the values
inline; either becomes an :class:`~mbuq.pce.Empirical` (arbitrary polynomial chaos on the
empirical measure of the values). A relative ``file`` is found from the problem file's
directory, as a robot's ``urdf`` is: the directory of the loader's ``source`` when that is a
path (:func:`mbuq.io.load`, or :func:`mbuq.io.loads` given ``source="dir/p.toml"``), the
current directory for a plain string (``source="<string>"``).

The CSV file: one record per line, comma separated; the first line that is not blank and
not a comment is the header of column names; every following line that is not blank or a
comment (``#`` as its first non-blank character) is a row with as many cells as the
header. Only the chosen column is read, so the others may hold anything (part numbers,
dates). Its cells must be finite numbers (Python float syntax: ``1.5``, ``-2e-3``).
Every problem is a :class:`~mbuq.errors.ProblemFileError` naming the problem file, the
key and what was expected.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..errors import DistributionError, ProblemFileError
from ..pce.distributions import Empirical
from .text_file import read_text

__all__ = ["measured", "MAX_DATA_BYTES", "MAX_DATA_SAMPLES"]

#: Largest data file read: far above any table of measurements (10⁶ rows of 20 columns
#: of numbers are ~100 MB; a column of 10⁶ values ~10 MB).
MAX_DATA_BYTES = 64 * 2**20
#: Most samples a data distribution takes: its moments are then known to ~1e-3, far
#: beyond what any expansion resolves, and the recurrence of 10⁶ distinct values takes ~2 s.
MAX_DATA_SAMPLES = 10**6

_FILE_KEYS = ("distribution", "file", "column")
_INLINE_KEYS = ("distribution", "samples")


def measured(loader, key: str, spec: dict, names=None) -> Empirical:
    """The data distribution of the table ``spec`` at ``key`` (e.g. ``parameters.L1``).

    Parameters
    ----------
    loader : mbuq.io.problem_file._Loader
        The problem file's loader: its ``err``, ``constant`` and ``source``.
    key : str
        Where the table is, for messages.
    spec : dict
        The table: ``distribution = "data"`` and either ``file`` (and ``column``) or
        ``samples``.
    names : dict, optional
        Named constants inline samples may use (a robot's ``nominal``).

    Raises
    ------
    ProblemFileError
        Both or neither of ``file`` and ``samples``, unknown keys, an unreadable file,
        an unknown column, a cell that is not a finite number, too many samples, fewer
        than 2 distinct values.
    """
    has_file, has_samples = "file" in spec, "samples" in spec
    if has_file and has_samples:
        raise loader.err(key, None, "a data distribution takes either 'file' (and 'column') "
                                    "or 'samples', not both")
    if not has_file and not has_samples:
        raise loader.err(key, None, "a data distribution needs file = \"....csv\" (and "
                                    "column = \"...\") or samples = [...]")
    allowed = _FILE_KEYS if has_file else _INLINE_KEYS
    extra = [k for k in spec if k not in allowed]
    if extra:
        raise loader.err(f"{key}.{extra[0]}", None, "unknown key for a data distribution "
                         f"{'from a file' if has_file else 'given inline'}; expected "
                         f"{list(allowed)}")
    if has_file:
        values, source = _from_file(loader, key, spec)
    else:
        values, source = _inline(loader, key, spec["samples"], names), None
    try:
        return Empirical(values, source=source)
    except DistributionError as exc:
        raise loader.err(key, None, str(exc)) from None


def _inline(loader, key: str, raw, names) -> np.ndarray:
    where = f"{key}.samples"
    if not isinstance(raw, list) or not raw:
        raise loader.err(where, _short(raw), "expected a non-empty array of numbers (or "
                                             "constant expressions)")
    if len(raw) > MAX_DATA_SAMPLES:
        raise loader.err(where, None, f"{len(raw)} samples; a data distribution takes at "
                                      f"most {MAX_DATA_SAMPLES}")
    out = np.empty(len(raw))
    for i, value in enumerate(raw):
        # Plain floats skip the expression parser (a measured array is mostly floats);
        # everything else (integers, "2 mm"-free constant expressions) goes through it.
        if isinstance(value, float) and math.isfinite(value):
            out[i] = value
        else:
            out[i] = loader.constant(f"{where}[{i}]", value, names)
    return out


def _from_file(loader, key: str, spec: dict) -> tuple[np.ndarray, str]:
    name, column = spec["file"], spec.get("column")
    if not isinstance(name, str) or not name.strip():
        raise loader.err(f"{key}.file", name, "expected a file name (a string), relative to "
                                              "the problem file's directory")
    if column is not None and (not isinstance(column, str) or not column.strip()):
        raise loader.err(f"{key}.column", column, "expected a column name (a string) of the "
                                                  "file's header row")
    source = Path(loader.source)
    base = source.parent if source.name and not loader.source.startswith("<") else Path()
    path = base / name  # an absolute name stays absolute
    shown = str(path)
    try:
        text = read_text(path, shown, "data file (CSV)", MAX_DATA_BYTES)
    except ProblemFileError as exc:
        raise loader.err(f"{key}.file", name, str(exc)) from None
    rows = [(number, line) for number, line in enumerate(text.lstrip("\ufeff").splitlines(), 1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise loader.err(f"{key}.file", name, f"{shown} has no header row (it is empty, or "
                                              "only blank and comment lines)")
    records = csv.reader([line for _, line in rows], strict=True)
    try:
        header = [cell.strip() for cell in next(records)]
        cells = [next(records) for _ in rows[1:]]
    except csv.Error as exc:
        raise loader.err(f"{key}.file", name, f"{shown} is not a CSV file ({exc})") from None
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated or "" in header:
        raise loader.err(f"{key}.file", name, f"{shown} line {rows[0][0]}: the header row "
                         f"{header} has {'repeated' if repeated else 'empty'} column names "
                         f"{repeated if repeated else ''}".rstrip())
    if column is None:
        if len(header) != 1:
            raise loader.err(key, None, f"{shown} has {len(header)} columns {header}: name "
                                        "one with column = \"...\"")
        column = header[0]
    if column.strip() not in header:
        raise loader.err(f"{key}.column", column, f"no such column in {shown}; its columns "
                                                  f"are {header}")
    index = header.index(column.strip())
    if not cells:
        raise loader.err(f"{key}.file", name, f"{shown} has a header row but no data rows")
    if len(cells) > MAX_DATA_SAMPLES:
        raise loader.err(f"{key}.file", name, f"{shown} has {len(cells)} data rows; a data "
                                              f"distribution takes at most {MAX_DATA_SAMPLES}")
    for (number, _), row in zip(rows[1:], cells):
        if len(row) != len(header):
            raise loader.err(f"{key}.file", name, f"{shown} line {number}: {len(row)} "
                             f"cell(s) {row} but the header has {len(header)} columns")
    texts = [row[index].strip() for row in cells]
    try:
        values = np.array(texts, dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
    except ValueError:
        values, bad = None, None
    if bad is None or bad.size:
        for position, ((number, _), cell) in enumerate(zip(rows[1:], texts)):
            try:
                ok = math.isfinite(float(cell))
            except ValueError:
                ok = False
            if not ok:
                what = "an empty cell" if not cell else f"{cell!r} is not a finite number"
                raise loader.err(f"{key}.column", column, f"{shown} line {number} (data row "
                                 f"{position + 1}): {what}; every row needs a measured value "
                                 "in this column")
    return values, f"{name}, column {column.strip()}"


def _short(value):
    text = repr(value)
    return value if len(text) <= 60 else text[:57] + "..."
