"""Quantiles and exceedance probabilities: what they cost beside the propagation itself.

Run from the repository root:

    python benchmarks/bench_quantiles.py [--quick]

Rows, each timed in this process (best of ``--repeat`` runs, default 3):

- *from an expansion*: ``galerkin`` on the thesis four-bar (``examples/fourbar_1d.toml``,
  order 6, 12 quantities over three levels) for one configuration and driven over a
  31-step motion, then quantiles (0.01, 0.5, 0.99 of every quantity, every time) and one
  exceedance at 10⁵ and 10⁶ draws, and one exceedance alone. ``answers`` is
  ``extra["answers"]["time_s"]``: drawing, evaluating in memory-bounded blocks,
  selecting the order statistics, counting;
- *Monte Carlo*: the same problems, ``wall_time_s`` of the numpy path without answers,
  counting one exceedance per block (no storage), and keeping every sample's values for
  quantiles, then the quantiles' own ``answers`` time; the compiled (numba) path without
  answers, when installed, for reference (answers run on numpy: the kernel keeps no
  values).

Other load on the machine slows every row alike; compare rows of one run. ``--quick``
uses 10⁵ draws and fewer samples only.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import mbuq
from mbuq.compiled import available as numba_available

ROOT = Path(__file__).resolve().parents[1]
PROBABILITIES = (0.01, 0.5, 0.99)


def motion_problem():
    """examples/fourbar_1d.toml driven over a 31-step motion, theta1 = 40 deg + 40 deg * t."""
    text = (ROOT / "examples" / "fourbar_1d.toml").read_text()
    old = 'theta1 = { driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }'
    assert old in text, "the example changed: update this benchmark"
    text = text.replace(old, f'theta1 = {{ driven = true, value = "40 deg + '
                             f'{math.radians(40.0)!r}*t" }}')
    text = text.replace("[analysis]", "[motion]\nt = { start = 0.0, stop = 1.0, steps = 31 }"
                                      "\n\n[analysis]")
    return mbuq.loads(text, source="fourbar_motion.toml")


def best(repeat, run):
    """The run with the smallest wall plus answers time."""
    results = [run() for _ in range(repeat)]
    return min(results, key=lambda r: r.wall_time_s + r.extra.get("answers", {}).get(
        "time_s", 0.0))


def row(label, result, note=""):
    answers = result.extra.get("answers", {}).get("time_s")
    cost = "" if answers is None else f"{answers:11.3f}  {answers / result.wall_time_s:7.1f}x"
    print(f"  {label:<54}{result.wall_time_s:9.3f}  {cost:<22}  {note}".rstrip())


def header(title):
    print(f"\n{title}")
    print(f"  {'run':<54}{'wall (s)':>9}  {'answers (s)':>11}  {'/ wall':>8}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    draw_counts = (10**5,) if args.quick else (10**5, 10**6)
    point = mbuq.load(ROOT / "examples" / "fourbar_1d.toml")
    motion = motion_problem()
    mbuq.propagate(point, "galerkin", order=2, quantiles=[0.5])  # warm-up: imports, caches
    start = time.perf_counter()
    for name, problem, spec, samples in (("one configuration", point, "theta3>1.14", 200_000),
                                         ("31-step motion", motion, "theta2>0.33", 20_000)):
        if args.quick:
            samples //= 10
        header(f"{name}: galerkin order 6, 12 quantities")
        row("propagation alone", best(args.repeat, lambda p=problem: mbuq.propagate(
            p, "galerkin", order=6)))
        for draws in draw_counts:
            row(f"+ quantiles {PROBABILITIES}, 1 exceedance, {draws:.0e} draws"
                .replace("e+0", "e"),
                best(args.repeat, lambda p=problem, d=draws, s=spec: mbuq.propagate(
                    p, "galerkin", order=6, quantiles=PROBABILITIES, exceed=[s], draws=d)))
            row(f"+ 1 exceedance alone, {draws:.0e} draws".replace("e+0", "e"),
                best(args.repeat, lambda p=problem, d=draws, s=spec: mbuq.propagate(
                    p, "galerkin", order=6, exceed=[s], draws=d)))
        header(f"{name}: monte-carlo, {samples:,} samples")
        if numba_available():
            row("numba, no answers", best(args.repeat, lambda p=problem, n=samples:
                                         mbuq.propagate(p, "monte-carlo", samples=n, seed=1,
                                                        backend="numba")),
                "(compiled kernel)")
        base = best(args.repeat, lambda p=problem, n=samples: mbuq.propagate(
            p, "monte-carlo", samples=n, seed=1, backend="numpy"))
        row("numpy, no answers", base)
        counted = best(args.repeat, lambda p=problem, n=samples, s=spec: mbuq.propagate(
            p, "monte-carlo", samples=n, seed=1, backend="numpy", exceed=[s]))
        row("numpy, 1 exceedance (counted per block)", counted,
            f"counting overhead {counted.wall_time_s / base.wall_time_s - 1:+.0%}")
        kept = best(args.repeat, lambda p=problem, n=samples, s=spec: mbuq.propagate(
            p, "monte-carlo", samples=n, seed=1, backend="numpy", exceed=[s],
            quantiles=PROBABILITIES))
        values = sum(a.size for names in kept.sample_values.values() for a in names.values())
        row("numpy, + quantiles (every value kept)", kept,
            f"retention overhead {kept.wall_time_s / base.wall_time_s - 1:+.0%}, "
            f"{values * 8 / 1e6:.0f} MB kept")
    print(f"\nbenchmark time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
