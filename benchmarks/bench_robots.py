"""URDF robots: the issue's three speed goals, measured in one run.

Run from the repository root::

    python benchmarks/bench_robots.py            # about a minute
    python benchmarks/bench_robots.py --quick    # fewer repeats

Measures, in-process, every kernel generated beforehand (setup reported apart):

1. UR5 tool point (``examples/ur5_tolerances.toml``: 4 random variables, 101 times),
   ``galerkin`` at order 3, warm (goal ≤ 0.2 s), against chaospy's NISP pipeline over
   Pinocchio at the same order: Gauss quadrature (4 nodes per variable, 256 nodes),
   Pinocchio's forward kinematics at every node and time (joint placements set in the
   model, no re-parsing), ``chaospy.fit_quadrature``. chaospy runs on standardised germs
   mapped to the physical values (on the physical distributions its polynomials of a
   0.03-degree normal lose the std to 8 %, shown too). Accuracy of both: the largest
   error of the tool point's mean and std against direct Gauss quadrature over Pinocchio
   with 6 nodes per variable (1296 nodes). Goal: galerkin ≥ 5x faster.
2. Panda plant-setting torques (``examples/panda_payload_ctc.toml``: 10 random inertial
   parameters, 201 steps), ``galerkin`` at order 2 (goal ≤ 1 s), and its error against
   NISP on a Smolyak grid (the torques are linear in the payload and link masses, and
   quadratic with the payload's centre: order 2 is exact).
3. Monte Carlo of the UR5 (numpy backend): samples per second for one configuration
   (t = 0.7 s of the same motion) and for the whole 101-point motion (goal ≥ 1e5
   samples/s per core).

Pinocchio (``pip install pin``) and chaospy are needed for part 1's comparison; without
them it is skipped.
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
from mbuq.engine import prepare  # noqa: E402

UR5 = ROOT / "examples" / "ur5_tolerances.toml"
PANDA = ROOT / "examples" / "panda_payload_ctc.toml"
AXES = ("x", "y", "z")


def best_of(repeats, func):
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - start)
    return min(times), out


def ur5_motion(t, dq2, dq3):
    """The joint motion of examples/ur5_tolerances.toml, (len(t), 6)."""
    s = np.sin(np.pi * t / 2)
    return np.stack([-0.6 + 1.2 * (1 - np.cos(np.pi * t / 2)) / 2, -1.2 + 0.3 * s + dq2,
                     1.4 - 0.4 * s + dq3, -1.77 + 0.1 * s, np.full_like(t, -np.pi / 2),
                     0.5 * t], axis=1)


class PinocchioUR5:
    """Pinocchio's UR5 with the example's uncertain origins set per evaluation."""

    def __init__(self, pinocchio):
        self.pin = pinocchio
        self.model = pinocchio.buildModelFromUrdf(str(ROOT / "examples" / "robots" / "ur5.urdf"))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId("tool0")
        self.elbow = self.model.getJointId("elbow_joint")
        self.wrist = self.model.getJointId("wrist_1_joint")

    def tool_points(self, times, x) -> np.ndarray:
        """(len(times), 3) tool positions at physical values x = (dq2, dq3, z_elbow,
        z_wrist)."""
        pin, model, data = self.pin, self.model, self.data
        model.jointPlacements[self.elbow].translation[2] = x[2]
        model.jointPlacements[self.wrist].translation[2] = x[3]
        out = np.empty((times.size, 3))
        for k, q in enumerate(ur5_motion(times, x[0], x[1])):
            pin.framesForwardKinematics(model, data, q)
            out[k] = data.oMf[self.frame].translation
        return out


def ur5_part(problem, repeats: int) -> None:
    print("1. UR5 tool point: 4 random variables, 101 times, order 3")
    propagate(problem, "galerkin", order=3)
    t_pce, pce = best_of(repeats, lambda: propagate(problem, "galerkin", order=3))
    print(f"   mbuq galerkin (warm):       {t_pce:.3f} s   (goal <= 0.2 s)")
    try:
        import chaospy
        import pinocchio
    except ImportError as exc:
        print(f"   chaospy/Pinocchio comparison skipped ({exc})")
        return
    times = problem.time
    robot = PinocchioUR5(pinocchio)
    dists = problem.distributions
    # The physical value of each germ: normal mean + std * z, uniform mid + half * z.
    def physical(z):
        out = []
        for d, zj in zip(dists, z):
            if type(d).__name__ == "Normal":
                out.append(d.mean + d.std * zj)
            else:
                out.append((d.low + d.high) / 2 + (d.high - d.low) / 2 * zj)
        return out

    germs = chaospy.J(*[chaospy.Normal(0, 1) if type(d).__name__ == "Normal"
                        else chaospy.Uniform(-1, 1) for d in dists])
    raw = chaospy.J(*[chaospy.Normal(d.mean, d.std) if type(d).__name__ == "Normal"
                      else chaospy.Uniform(d.low, d.high) for d in dists])

    def chaospy_nisp(dist, to_physical):
        nodes, weights = chaospy.generate_quadrature(3, dist, rule="gaussian")
        expansion = chaospy.generate_expansion(3, dist)
        evals = np.array([robot.tool_points(times, to_physical(z)).ravel() for z in nodes.T])
        fitted = chaospy.fit_quadrature(expansion, nodes, weights, evals)
        with np.errstate(invalid="ignore"):
            return (chaospy.E(fitted, dist).reshape(-1, 3),
                    chaospy.Std(fitted, dist).reshape(-1, 3))

    chaospy_nisp(germs, physical)
    t_cp, (cp_mean, cp_std) = best_of(repeats, lambda: chaospy_nisp(germs, physical))
    _, (raw_mean, raw_std) = best_of(1, lambda: chaospy_nisp(raw, lambda z: z))

    # Reference: direct Gauss quadrature over Pinocchio, 6 nodes per variable.
    rules = []
    for d in dists:
        if type(d).__name__ == "Normal":
            z, w = np.polynomial.hermite_e.hermegauss(6)
            rules.append((z, w / np.sqrt(2 * np.pi)))
        else:
            z, w = np.polynomial.legendre.leggauss(6)
            rules.append((z, w / 2))
    grids = np.meshgrid(*[r[0] for r in rules], indexing="ij")
    weights = np.prod(np.meshgrid(*[r[1] for r in rules], indexing="ij"), axis=0).ravel()
    evals = np.array([robot.tool_points(times, physical(z))
                      for z in np.stack([g.ravel() for g in grids], axis=1)])
    ref_mean = np.tensordot(weights, evals, axes=1)
    ref_std = np.sqrt(np.tensordot(weights, (evals - ref_mean) ** 2, axes=1))
    ours_mean = np.stack([pce["position"][f"tool0_{a}"].mean for a in AXES], axis=1)
    ours_std = np.stack([pce["position"][f"tool0_{a}"].std for a in AXES], axis=1)

    def errors(mean, std):
        return (float(np.abs(mean - ref_mean).max()),
                float((np.abs(std - ref_std) / ref_std.max(axis=0)).max()))

    print(f"   chaospy NISP over Pinocchio: {t_cp:.3f} s   (256 nodes x 101 times)")
    print(f"   ratio chaospy / galerkin:    {t_cp / t_pce:.1f}x   (goal >= 5x)")
    for label, (m, s) in (("mbuq galerkin", (ours_mean, ours_std)),
                          ("chaospy (germs)", (cp_mean, cp_std)),
                          ("chaospy (physical dists)", (raw_mean, raw_std))):
        e_mean, e_std = errors(m, s)
        print(f"   error vs 1296-node quadrature, {label:<25} mean {e_mean:.1e} m, "
              f"std {e_std:.1e} (relative)")


def panda_part(repeats: int) -> None:
    print("2. Panda plant-setting torques: 10 random inertial parameters, 201 steps, order 2")
    start = time.perf_counter()
    problem = mbuq.load(PANDA)
    prepare(problem)
    print(f"   setup (load, URDF, kernels): {time.perf_counter() - start:.3f} s")
    propagate(problem, "galerkin", order=2)
    t_pce, pce = best_of(repeats, lambda: propagate(problem, "galerkin", order=2))
    ref = propagate(problem, "nisp", order=2, quadrature="smolyak", level=3)
    error = max(float(np.abs(np.asarray(pce["force"][j].std) - ref["force"][j].std).max()
                      / np.max(ref["force"][j].std)) for j in problem.coordinate_names)
    print(f"   galerkin (warm): {t_pce:.3f} s   (goal <= 1 s); torque std vs NISP "
          f"(Smolyak level 3): {error:.1e} relative")


def monte_carlo_part(problem, repeats: int) -> None:
    print("3. Monte Carlo of the UR5 (numpy backend), per core")
    single = mbuq.loads(UR5.read_text().replace(
        "[motion]\nt = { start = 0.0, stop = 2.0, steps = 101 }\n", "").replace(
        '"0.5*t"', '"0.35"').replace("t/2", "0.35"), source=str(UR5))
    samples = 200_000
    propagate(single, "monte-carlo", samples=1000, seed=1, backend="numpy")
    t_one, _ = best_of(repeats, lambda: propagate(single, "monte-carlo", samples=samples,
                                                  seed=1, backend="numpy"))
    print(f"   one configuration: {samples / t_one:,.0f} samples/s   (goal >= 1e5)")
    motion = 5_000
    t_motion, _ = best_of(repeats, lambda: propagate(problem, "monte-carlo", samples=motion,
                                                     seed=1, backend="numpy"))
    print(f"   101-point motion:  {motion / t_motion:,.0f} samples/s "
          f"({motion * 101 / t_motion:,.0f} configurations/s)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 7
    print(f"machine: {platform.machine()} {platform.system()}, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    start = time.perf_counter()
    problem = mbuq.load(UR5)
    prepare(problem)
    print(f"setup (load, URDF, kernels): {time.perf_counter() - start:.3f} s\n")
    ur5_part(problem, repeats)
    print()
    panda_part(repeats)
    print()
    monte_carlo_part(problem, repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
