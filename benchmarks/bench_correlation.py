"""Correlated inputs: accuracy and cost of the Nataf map, measured in one run.

Run from the repository root::

    python benchmarks/bench_correlation.py           # about half a minute
    python benchmarks/bench_correlation.py --quick

The thesis's four-bar with both lengths random (L1 ~ N(2, 0.05), L2 ~ N(6, 0.1)), at the
correlations ρ = 0 (independent), 0.6 and −0.9 of a Gaussian copula, and with non-normal
marginals (L1 uniform, L2 beta) at ρ = 0.6. Per case and method: the propagation time
(``wall_time_s``, best of the repeats, equations derived beforehand) and the relative
errors of θ2's mean and std against tensor Gauss–Hermite quadrature (60 × 60 nodes) of the
closed form over the copula's definition (tests/reference/fourbar.py; scipy's marginals).
The time ratio to the independent problem is the cost of the map.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np
from scipy import stats

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT))

from tests.reference.fourbar import fourbar  # noqa: E402

import mbuq  # noqa: E402
import mbuq.engine  # noqa: E402

TEXT = """
[parameters]
L1 = {L1}
L2 = {L2}
L0 = 5.0
L3 = 4.0
{correlation}
[coordinates]
theta1 = {{ driven = true, value = "60 deg" }}
theta2 = {{ guess = "20 deg" }}
theta3 = {{ guess = "65 deg" }}
[constraints]
x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
"""
NORMAL = ('{ distribution = "normal", mean = 2.0, std = 0.05 }',
          '{ distribution = "normal", mean = 6.0, std = 0.1 }',
          [stats.norm(2.0, 0.05), stats.norm(6.0, 0.1)])
OTHER = ('{ distribution = "uniform", low = 1.9, high = 2.1 }',
         '{ distribution = "beta", alpha = 2.0, beta = 3.0, low = 5.8, high = 6.2 }',
         [stats.uniform(1.9, 0.2), stats.beta(2.0, 3.0, loc=5.8, scale=0.4)])


def problem(marginals, rho):
    correlation = "" if rho == 0 else (
        f'[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, {rho}], [{rho}, 1.0]]')
    return mbuq.loads(TEXT.format(L1=marginals[0], L2=marginals[1], correlation=correlation))


def reference(marginals, rho, n=60):
    x, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    g1, g2 = (a.ravel() for a in np.meshgrid(x, x, indexing="ij"))
    weights = np.outer(w, w).ravel()
    z2 = rho * g1 + np.sqrt(1 - rho**2) * g2
    L1 = marginals[2][0].ppf(stats.norm.cdf(g1))
    L2 = marginals[2][1].ppf(stats.norm.cdf(z2))
    with np.errstate(invalid="ignore", divide="ignore"):
        (t2, _), _, _ = fourbar(L1, L2)
    # Nodes ~10 standard deviations out may not assemble; their weight is negligible.
    finite = np.isfinite(t2)
    weights, t2 = weights[finite] / weights[finite].sum(), t2[finite]
    mean = weights @ t2
    return mean, np.sqrt(weights @ (t2 - mean) ** 2)


def best(p, method, repeats, **options):
    runs = [mbuq.propagate(p, method, **options) for _ in range(repeats + 1)][1:]  # warm
    return min(runs, key=lambda r: r.wall_time_s)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 7
    samples = 20_000 if args.quick else 100_000
    cases = [("normal", NORMAL, 0.0), ("normal", NORMAL, 0.6), ("normal", NORMAL, -0.9),
             ("uniform+beta", OTHER, 0.0), ("uniform+beta", OTHER, 0.6)]
    print(f"{'marginals':13s} {'rho':>5s} {'method':18s} {'wall ms':>9s} {'x indep.':>8s} "
          f"{'err mean':>9s} {'err std':>9s}")
    baseline = {}
    for label, marginals, rho in cases:
        p = problem(marginals, rho)
        mbuq.engine.prepare(p)
        mean, std = reference(marginals, rho)
        for method, options in (("galerkin", {"order": 4}), ("nisp", {"order": 4}),
                                ("nisp", {"order": 8}),
                                ("monte-carlo", {"samples": samples, "seed": 1})):
            r = best(p, method, 2 if method == "monte-carlo" else repeats, **options)
            name = f"{method} " + (f"p={options['order']}" if "order" in options
                                   else f"n={samples:.0e}")
            key = (label, name)
            if rho == 0:
                baseline[key] = r.wall_time_s
            q = r["theta2"]
            print(f"{label:13s} {rho:5.1f} {name:18s} {1e3 * r.wall_time_s:9.2f} "
                  f"{r.wall_time_s / baseline[key]:8.2f} {abs(q.mean - mean) / std:9.1e} "
                  f"{abs(q.std - std) / std:9.1e}")
    print("errors relative to the reference std; 'x indep.': time over the same marginals at "
          "rho = 0")


if __name__ == "__main__":
    main()
