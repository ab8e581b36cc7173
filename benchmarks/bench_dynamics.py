"""Bodies, driving forces and closed-chain control: timings measured in one run.

Run from the repository root::

    python benchmarks/bench_dynamics.py            # about two minutes
    python benchmarks/bench_dynamics.py --quick    # fewer repeats, smaller Monte Carlo

Measures, in-process, every kernel generated beforehand (setup reported apart; the
propagation times are the results' ``wall_time_s``, best of the repeats):

1. Four-bar crank torque (``examples/fourbar_torque.toml``: 3 random variables, 101 times,
   order 3; issue goal ≤ 0.1 s warm) by galerkin, projected Newton and NISP, beside the
   same file without its bodies (kinematics only): the cost of the driving forces and
   reactions on top of the motion. Accuracy: the torque's mean and std against NISP at
   order 8 (9 Gauss nodes per variable).
2. Monte Carlo of the four-bar torque: samples per second over the 101-point motion.
3. Five-bar parallel robot under computed torque (``examples/fivebar_ctc.toml``: 3 random
   variables, 101 output times): galerkin at order 2 in the nominal setting (the
   Galerkin state system), Monte Carlo per sample, and the plant setting.
"""

from __future__ import annotations

import argparse
import pathlib
import platform
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

import mbuq  # noqa: E402
from mbuq import propagate  # noqa: E402

FOURBAR = ROOT / "examples" / "fourbar_torque.toml"
FIVEBAR = ROOT / "examples" / "fivebar_ctc.toml"


def best(repeats, func):
    results = [func() for _ in range(repeats)]
    return min(r.wall_time_s for r in results), results[-1]


def without_bodies(path):
    """The file's text without ``[bodies]`` and ``[dynamics]``: its kinematics alone."""
    lines, skip = [], False
    for line in path.read_text().splitlines():
        if line.startswith("["):
            skip = line.split("]")[0].strip("[ ") in ("bodies", "dynamics")
        if not skip:
            lines.append(line)
    return mbuq.loads("\n".join(lines), source=path.name)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else 5
    print(f"machine: {platform.machine()}, {platform.python_version()}, "
          f"numpy {np.__version__}")

    problem = mbuq.load(FOURBAR)
    kinematic = without_bodies(FOURBAR)
    reference = propagate(problem, "nisp", order=8)
    exact = reference["force"]["theta1"]
    print("\n1. four-bar crank torque, 3 random variables, 101 times, order 3 (goal <= 0.1 s)")
    print(f"   {'method':<18} {'with bodies':>12} {'kinematics':>12} {'ratio':>7} "
          f"{'err mean':>9} {'err std':>9}")
    for method in ("galerkin", "projected-newton", "nisp"):
        propagate(problem, method, order=3)          # warm: kernels generated, caches filled
        propagate(kinematic, method, order=3)
        with_time, result = best(repeats, lambda m=method: propagate(problem, m, order=3))
        kin_time, _ = best(repeats, lambda m=method: propagate(kinematic, m, order=3))
        torque = result["force"]["theta1"]
        err_mean = np.max(np.abs(torque.mean - exact.mean)) / np.max(np.abs(exact.mean))
        err_std = np.max(np.abs(torque.std - exact.std)) / np.max(exact.std)
        print(f"   {method:<18} {with_time:>10.3f} s {kin_time:>10.3f} s "
              f"{with_time / kin_time:>7.2f} {err_mean:>9.1e} {err_std:>9.1e}")

    samples = 2000 if args.quick else 20000
    propagate(problem, "monte-carlo", samples=200, seed=1)
    mc = propagate(problem, "monte-carlo", samples=samples, seed=1)
    print(f"\n2. four-bar torque, Monte Carlo ({mc.extra.get('backend', 'numpy')}): "
          f"{samples} samples x 101 times in {mc.wall_time_s:.2f} s = "
          f"{samples / mc.wall_time_s:.3g} samples/s")

    fivebar = mbuq.load(FIVEBAR)
    start = time.perf_counter()
    nominal = propagate(fivebar, "galerkin", order=2)
    print(f"\n3. five-bar CTC, 3 random variables, 101 times (setup "
          f"{nominal.setup_time_s:.2f} s, first run {time.perf_counter() - start:.1f} s)")
    print(f"   galerkin order 2, nominal controller: {nominal.wall_time_s:.2f} s "
          f"({nominal.extra.get('nfev')} right-hand sides on {nominal.nodes} nodes)")
    n_mc = 100 if args.quick else 400
    mc = propagate(fivebar, "monte-carlo", samples=n_mc, seed=3)
    print(f"   Monte Carlo, nominal controller: {n_mc} samples in {mc.wall_time_s:.2f} s "
          f"= {mc.wall_time_s / n_mc * 1e3:.1f} ms per closed loop")
    tool = nominal["error"]["tool_y"]
    check = mc["error"]["tool_y"]
    worst = np.max(np.abs(tool.std - check.std)[1:] / check.stderr_std[1:])
    print(f"   tool_y error std, galerkin vs Monte Carlo: at most {worst:.1f} MC standard "
          "errors apart")
    plant = propagate(fivebar, "galerkin", order=2, controller_model="plant")
    print(f"   galerkin order 2, plant controller: {plant.wall_time_s:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
