"""Sparse adaptive PCE against Monte Carlo and Smolyak PCE: accuracy against wall time.

Run from the repository root::

    python benchmarks/bench_sparse.py                  # a few minutes on 2 cores
    python benchmarks/bench_sparse.py --quick          # about a minute
    python benchmarks/bench_sparse.py --figure         # also writes the docs' figure

Two problems with many random parameters:

- **chain**: the chain of seven four-bar loops of ``benchmarks/bench_many_parameters.py``
  with all 21 of its moving links' lengths uniform within ±2 % (the ground links stay
  fixed); quantity: the last rocker's angular velocity ``theta3_7`` (rad/s). Reference:
  ``nisp`` at order 3 on the level-3 Smolyak grid (13 329 nodes, 3 s), whose estimated std
  error (printed) is far below every error measured — and which the level-4 grid (145 293
  nodes, 32 s) changes by 6e-8 — cross-checked against Monte Carlo with 10⁵ samples (its
  standard error printed beside). Monte Carlo with 10⁵ samples is no reference here: its
  standard error of the std, 2e-3, is above most errors measured.
- **arm**: the planar 25-link arm of ``tests/reference/planar_chain.py``, joints in
  series, 25 normal lengths (std 1 %) and 25 normal joint offsets (std 0.02 rad): 50
  random parameters; quantity: the tool point's ``x`` (m). Reference: its closed-form
  moments.

Per method and setting: the deterministic solves (design points, samples, quadrature
nodes: what a costlier model would pay for), the propagation time (``wall_time_s``;
deriving the equations and compiling kernels is setup, done once before), the relative
errors of the mean (relative to the std) and of the std against the reference, and for PCE
methods the estimated relative error of the std the result reports. Methods: ``sparse``
(LARS, order 3) at several design sizes, Monte Carlo (numba when installed) at several
sample counts, and the Smolyak PCE methods — ``galerkin`` (which integrates on a Smolyak
grid of level P + 1 beyond 20 000 tensor nodes) and ``nisp`` with ``quadrature="smolyak"``
(level P) — at orders 1 and 2 where they fit. ``--out DIR`` writes the table and the figure
(accuracy against wall time and against solves); ``--figure`` writes the figure into
docs/figures too.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from tests.reference.planar_chain import arm, moments, problem_text  # noqa: E402

import mbuq  # noqa: E402
import mbuq.engine  # noqa: E402
from bench_many_parameters import LOOPS, chain_problem  # noqa: E402

FIGURE = ROOT / "docs" / "figures" / "sparse_accuracy_vs_time.png"


def chain_case(quick: bool) -> dict:
    """The 7-loop chain, every moving link's length random (21 variables)."""
    text = chain_problem(3 * LOOPS)
    problem = mbuq.loads(text)
    start = time.perf_counter()
    mbuq.engine.prepare(problem)
    setup = time.perf_counter() - start
    level, name = "velocity", f"theta3_{LOOPS}"
    reference = mbuq.propagate(problem, "nisp", order=3, quadrature="smolyak")
    q = reference[level, name]
    mc = mbuq.propagate(problem, "monte-carlo", samples=10**5, seed=98)[level, name]
    note = (f"reference: nisp, order 3, Smolyak level 3, {reference.nodes} nodes (its "
            f"estimated std error {q.error_estimate.std / q.std:.1e} relative); Monte Carlo "
            f"1e5 differs by {abs(mc.std - q.std) / q.std:.1e} (its standard error "
            f"{mc.stderr_std / mc.std:.1e})")
    return {"label": f"chain of {LOOPS} four-bar loops, 21 random lengths, std of {name} "
                     f"({level})",
            "problem": problem, "level": level, "quantity": name, "mean": float(q.mean),
            "std": float(q.std), "setup": setup, "note": note,
            "sparse": [100, 200, 400] if quick else [100, 200, 400, 800, 1600],
            "mc": [10**3, 10**4] if quick else [10**3, 10**4, 10**5, 10**6],
            "smolyak": [("galerkin", 1), ("galerkin", 2), ("nisp", 1), ("nisp", 2)]}


def arm_case(quick: bool) -> dict:
    """The 25-link arm, 50 random parameters, closed-form moments."""
    a = arm(25, "normal", length_spread=0.01, sigma=0.02)
    problem = mbuq.loads(problem_text(a))
    start = time.perf_counter()
    mbuq.engine.prepare(problem)
    setup = time.perf_counter() - start
    mean, std = moments(a)["x"]
    return {"label": "planar arm of 25 links in series, 50 random parameters, std of x "
                     "(position)",
            "problem": problem, "level": "position", "quantity": "x", "mean": mean,
            "std": std, "setup": setup, "note": "reference: closed form",
            "sparse": [200, 500] if quick else [200, 500, 1000, 2000],
            "mc": [10**3, 10**4] if quick else [10**3, 10**4, 10**5, 10**6],
            # galerkin order 2 would integrate on the level-3 Smolyak grid: 171 901 nodes
            # x 1 326 terms (1.8 GB of design matrix); nisp's level-2 grid has 5 101.
            "smolyak": [("galerkin", 1), ("nisp", 1), ("nisp", 2)]}


def measure(case: dict) -> list:
    """Rows ``(method, setting, wall s, mean error, std error, estimated std error,
    solves)``."""
    problem, level, name = case["problem"], case["level"], case["quantity"]
    rows = []

    def row(method, setting, result):
        q = result[level, name]
        estimate = None if q.error_estimate is None else \
            float(q.error_estimate.std) / case["std"]
        solves = result.samples if result.samples is not None else result.nodes
        rows.append((method, setting, result.wall_time_s,
                     abs(float(q.mean) - case["mean"]) / case["std"],
                     abs(float(q.std) - case["std"]) / case["std"], estimate, int(solves)))
        print(format_row(rows[-1]), flush=True)

    for n in case["sparse"]:
        row("sparse", f"N={n}", mbuq.propagate(problem, "sparse", order=3, samples=n, seed=1))
    mbuq.propagate(problem, "monte-carlo", samples=1000, seed=0)  # warm the kernel
    for n in case["mc"]:
        row("monte-carlo", f"N={n:.0e}", mbuq.propagate(problem, "monte-carlo", samples=n,
                                                         seed=2))
    for method, order in case["smolyak"]:
        options = {"quadrature": "smolyak"} if method == "nisp" else {}
        result = mbuq.propagate(problem, method, order=order, **options)
        row(f"{method} (Smolyak)", f"P={order}", result)
    return rows


HEADER = (f"{'method':<18} {'setting':<9} {'solves':>8} {'wall [s]':>9} {'mean err':>9} "
          f"{'std err':>9} {'est. std':>9}")


def format_row(r) -> str:
    estimate = "-" if r[5] is None else f"{r[5]:.1e}"
    return (f"{r[0]:<18} {r[1]:<9} {r[6]:>8} {r[2]:>9.3f} {r[3]:>9.1e} {r[4]:>9.1e} "
            f"{estimate:>9}")


def plot(results, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(results), figsize=(6 * len(results), 8.5), squeeze=False)
    for column, (case, rows) in enumerate(results):
        for ax, x_index, x_label in ((axes[0, column], 2, "propagation wall time [s]"),
                                     (axes[1, column], 6, "deterministic solves")):
            for method, marker in (("sparse", "o-"), ("monte-carlo", "s--"),
                                   ("galerkin (Smolyak)", "^:"), ("nisp (Smolyak)", "v:")):
                points = sorted((r[x_index], max(r[4], 1e-16)) for r in rows
                                if r[0] == method)
                if points:
                    x, e = zip(*points)
                    ax.loglog(x, e, marker, label=method)
            ax.set_xlabel(x_label)
            ax.set_ylabel("relative error of the std")
            ax.set_title(case["label"].split(", std")[0], fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer and smaller runs")
    parser.add_argument("--out", default="out/bench_sparse",
                        help="directory of the table and figure (default out/bench_sparse)")
    parser.add_argument("--figure", action="store_true",
                        help=f"also write {FIGURE.relative_to(ROOT)}")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    results, lines = [], []
    for build in (chain_case, arm_case):
        case = build(args.quick)
        head = [case["label"], f"setup (derivation, kernels) {case['setup']:.1f} s; "
                f"{case['note']}", HEADER, "-" * len(HEADER)]
        print("\n".join([""] + head), flush=True)
        rows = measure(case)
        lines += [""] + head + [format_row(r) for r in rows]
        results.append((case, rows))
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_sparse.txt").write_text("\n".join(lines).lstrip() + "\n")
    plot(results, out / "sparse_accuracy_vs_time.png")
    if args.figure:
        plot(results, FIGURE)


if __name__ == "__main__":
    main()
