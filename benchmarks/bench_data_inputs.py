"""Measured inputs (``distribution = "data"``): cost of the empirical measure's polynomials
and what measured inputs change in a propagation.

Run:  python benchmarks/bench_data_inputs.py      (about 10 s)

Prints

1. the time to build a data distribution (standardize, merge duplicates, the Stieltjes–
   Lanczos recurrence of up to 64 terms) and then its Gauss rules and polynomials for order
   6 (the 13-node rule of the default grid, the degree-6 polynomials at 10⁴ points), for
   N = 10³ and 10⁵ samples (best of 3);
2. for the thesis's four-bar with the crank length L1 measured (N values drawn from
   U[1.8, 2.2] m, seed 7): the error of NISP at orders 2 and 4 on the data against the exact
   moments of the data (the closed form of tests/reference/fourbar.py averaged over the N
   values), and beside it the error of the PCE that assumes L1 ~ U[1.8, 2.2] (the law the
   data came from) against the same moments: the latter is the sampling error of the data
   (~N^-1/2), which no order removes; the data's own expansion has only its truncation
   error.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the closed-form reference of the tests

import mbuq  # noqa: E402
from mbuq.pce import Empirical, polynomials  # noqa: E402
from reference.fourbar import fourbar  # noqa: E402

ORDER = 6
TEXT = (ROOT / "examples" / "fourbar_1d.toml").read_text()
UNIFORM_L1 = 'L1 = { distribution = "uniform", low = 1.8, high = 2.2 }'


def timed(func):
    start = time.perf_counter()
    value = func()
    return time.perf_counter() - start, value


def build_times():
    print(f"1. building a data distribution and its order-{ORDER} rules (best of 3)")
    print(f"{'N':>8} {'distribution':>14} {'rules+polys':>12}")
    rng = np.random.default_rng(1)
    for n in (1_000, 100_000):
        builds, rules = [], []
        for _ in range(3):
            # Fresh data each time: the rules of an equal family would come from the cache.
            data = rng.uniform(1.8, 2.2, n)
            seconds, d = timed(lambda data=data: Empirical(data))
            builds.append(seconds)
            z = d.to_germ(data[:10_000])

            def rule_set(d=d, z=z):
                for m in range(1, 2 * ORDER + 2):  # every rule up to the default grid's
                    polynomials.gauss(d.family, m)
                return polynomials.evaluate(d.family, ORDER, z)

            rules.append(timed(rule_set)[0])
        print(f"{n:>8} {min(builds) * 1e3:>11.1f} ms {min(rules) * 1e3:>9.2f} ms")


def exact(lengths):
    """Mean and population std of θ2 (rad) over the measured lengths (closed form)."""
    (t2, _), _, _ = fourbar(lengths, 6.0)
    return float(np.mean(t2)), float(np.std(t2))


def errors():
    print("\n2. four-bar, L1 measured: NISP, |error| of theta2's mean and std (rad) against the"
          "\n   exact moments of the data")
    print(f"{'':>7} {'data, order 2':>21}  {'data, order 4':>21}  {'assumed U, order 4':>21}")
    print(f"{'N':>7} " + "  ".join([f"{'mean':>10} {'std':>10}"] * 3))
    uniform = mbuq.propagate(mbuq.loads(TEXT), "nisp", order=4)["position"]["theta2"]
    rng = np.random.default_rng(7)
    for n in (10, 30, 100, 1_000, 10_000):
        lengths = rng.uniform(1.8, 2.2, n)
        table = ('{ distribution = "data", samples = ['
                 + ", ".join(repr(float(v)) for v in lengths) + "] }")
        problem = mbuq.loads(TEXT.replace(UNIFORM_L1, f"L1 = {table}"))
        mean, std = exact(lengths)
        cells = []
        for q in [mbuq.propagate(problem, "nisp", order=p)["position"]["theta2"]
                  for p in (2, 4)] + [uniform]:
            cells.append(f"{abs(float(q.mean) - mean):>10.1e} {abs(float(q.std) - std):>10.1e}")
        print(f"{n:>7} " + "  ".join(cells))


if __name__ == "__main__":
    build_times()
    errors()
