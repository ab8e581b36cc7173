"""Intrusive Galerkin against NISP and chaospy, one configuration and over motions (#15).

Run:  python benchmarks/bench_galerkin.py [--quick]

For each case and each backend (``numpy``; ``numba`` when numba is installed) it prints
the best warm ``wall_time_s`` (kernels prepared beforehand with
:func:`mbuq.engine.prepare`, compiled code loaded by a first run, one process) of
``galerkin``, ``projected-newton`` and ``nisp`` at the same order (same default Gauss
grid, ``2p + 1`` nodes per variable), and the time of chaospy's whole NISP pipeline on the
same problem: chaospy distributions, ``chaospy.generate_expansion``,
``chaospy.generate_quadrature`` with the same node count, mbuq's batched deterministic
solve at the nodes (``KinematicChain.solve``, or ``solve_compiled`` in the numba table:
the same node solver the intrusive runs use) and ``chaospy.fit_quadrature`` with the mean
and std. With ``backend="numba"`` a kinematic chain's nodes (and the probes of the
support) are solved by the compiled kernel and the Galerkin iteration evaluates its
kernels compiled. The four-bar also gets a closed-form numpy NISP (circle intersection,
hand-derived rates, projected with numpy on the same Gauss grid), the fastest possible
pseudo-spectral answer there. The intrusive schemes are also timed on their per-time-step
reference path (the schemes before #15, ``kinematic_galerkin._PER_STEP``, numpy) in the
same run: before/after on one machine state. The control problems' Galerkin state system
(nominal setting) is timed with its right-hand side on numpy and compiled.

Cases: the thesis's four-bar (2 random lengths, order 3, one configuration); a five-bar
(3 random variables, with bodies: forces and reactions too; 31 times, order 4); the
slider-crank over its motion (order 3); the SCARA's kinematics over its motion (order 2);
a chain of 7 four-bar loops (6 random lengths, order 2, one configuration).

Targets (#15): four-bar galerkin <= 5x the closed-form numpy NISP and <= 0.5 ms; every
case galerkin <= 2x mbuq's NISP and >= 5x faster than chaospy's pipeline. chaospy is a
benchmark-only dependency (``pip install chaospy``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the closed-form reference of the tests
sys.path.insert(0, str(ROOT / "benchmarks"))

import mbuq  # noqa: E402
import mbuq.compiled  # noqa: E402
from bench_many_parameters import chain_problem  # noqa: E402
from mbuq.engine import prepare, propagate  # noqa: E402
from mbuq.models import KinematicChain, kinematic_galerkin  # noqa: E402
from mbuq.pce.distributions import Normal, Uniform  # noqa: E402
from reference.fourbar import fourbar  # noqa: E402

#: The five-bar parallel robot of examples/fivebar_ctc.toml as a kinematic problem: the
#: cranks driven, the distal links dependent, bodies with a random payload mass (so the
#: driving forces and reactions are quantities too), 31 output times.
FIVEBAR = """
name = "five-bar, driven cranks, 3 random variables"

[parameters]
d = 0.25
a1 = 0.2
a2 = 0.2
b1 = { distribution = "uniform", low = 0.298, high = 0.302 }
b2 = { distribution = "uniform", low = 0.298, high = 0.302 }
m_crank = 0.5
m_distal = 0.4
mp = { distribution = "uniform", low = 0.3, high = 0.5 }

[coordinates]
theta1 = { driven = true, value = "2.0 + 0.3*sin(pi*t)" }
theta2 = { guess = "46 deg" }
theta3 = { guess = "134 deg" }
theta4 = { driven = true, value = "1.1416 + 0.3*cos(pi*t)" }

[constraints]
close_x = "a1*cos(theta1) + b1*cos(theta2) - d - a2*cos(theta4) - b2*cos(theta3)"
close_y = "a1*sin(theta1) + b1*sin(theta2) - a2*sin(theta4) - b2*sin(theta3)"

[outputs]
tool_x = "a1*cos(theta1) + b1*cos(theta2)"
tool_y = "a1*sin(theta1) + b1*sin(theta2)"

[bodies]
crank1  = { mass = "m_crank", com = ["a1/2*cos(theta1)", "a1/2*sin(theta1)"], angle = "theta1", inertia = "m_crank*a1**2/12" }
crank2  = { mass = "m_crank", com = ["d + a2/2*cos(theta4)", "a2/2*sin(theta4)"], angle = "theta4", inertia = "m_crank*a2**2/12" }
distal1 = { mass = "m_distal", com = ["a1*cos(theta1) + b1/2*cos(theta2)", "a1*sin(theta1) + b1/2*sin(theta2)"], angle = "theta2", inertia = "m_distal*b1**2/12" }
distal2 = { mass = "m_distal", com = ["d + a2*cos(theta4) + b2/2*cos(theta3)", "a2*sin(theta4) + b2/2*sin(theta3)"], angle = "theta3", inertia = "m_distal*b2**2/12" }
payload = { mass = "mp", com = ["a1*cos(theta1) + b1*cos(theta2)", "a1*sin(theta1) + b1*sin(theta2)"], angle = 0, inertia = 0 }

[dynamics]
gravity = [0.0, -9.81]

[motion]
t = { start = 0.0, stop = 0.5, steps = 31 }
"""  # noqa: E501

#: Random lengths of the seven-loop chain: its tensor grid (5^6 nodes at order 2) stays
#: below the Smolyak switch, so every method integrates on the same grid.
CHAIN_RANDOM = 6


def best_wall(problem, method, order, repeat, per_step=False, **options):
    """Best ``wall_time_s`` (s) of ``repeat`` warm runs, and the last result;
    ``per_step``: the intrusive schemes' per-time-step reference path (before #15)."""
    times, result = [], None
    kinematic_galerkin._PER_STEP = per_step
    try:
        propagate(problem, method, order=order, **options)  # compiled kernels loaded
        for _ in range(repeat):
            result = propagate(problem, method, order=order, **options)
            times.append(result.wall_time_s)
    finally:
        kinematic_galerkin._PER_STEP = False
    return min(times), result


def best_of(func, repeat):
    """Best wall-clock time (s) of ``repeat`` calls of ``func``."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def closed_form_nisp(order):
    """NISP of the closed-form four-bar (θ2, θ3 at all three levels) on the (2p+1)²
    Gauss–Legendre grid, total-order Legendre basis; returns means and stds."""
    n = 2 * order + 1
    x, w = np.polynomial.legendre.leggauss(n)
    X1, X2 = np.meshgrid(x, x, indexing="ij")
    W = np.outer(w, w).ravel() / 4.0
    L1, L2 = 2.0 + 0.2 * X1.ravel(), 6.0 + 0.25 * X2.ravel()
    values = np.stack([v for pair in fourbar(L1, L2) for v in pair], axis=1)
    P1 = np.polynomial.legendre.legvander(X1.ravel(), order)
    P2 = np.polynomial.legendre.legvander(X2.ravel(), order)
    cols = [(i, d - i) for d in range(order + 1) for i in range(d, -1, -1)]
    design = np.stack([P1[:, i] * P2[:, j] for i, j in cols], axis=1)
    norms = np.array([1.0 / ((2 * i + 1) * (2 * j + 1)) for i, j in cols])
    coefficients = (design * W[:, None]).T @ values / norms[:, None]
    return coefficients[0], np.sqrt(norms[1:] @ coefficients[1:] ** 2)


def chaospy_distribution(chaospy, distribution):
    """The chaospy counterpart of an mbuq distribution."""
    if isinstance(distribution, Uniform):
        return chaospy.Uniform(distribution.low, distribution.high)
    if isinstance(distribution, Normal):
        return chaospy.Normal(distribution.mean, distribution.std)
    raise TypeError(f"no chaospy counterpart for {distribution!r}")


def chaospy_pipeline(chaospy, problem, solve, order):
    """chaospy's NISP of every quantity at every level and time: expansion, Gauss
    quadrature with 2p+1 nodes per variable, mbuq's batched solve at the nodes (``solve``:
    a :class:`KinematicChain`'s numpy or compiled solve), fit."""
    joint = chaospy.J(*(chaospy_distribution(chaospy, d) for d in problem.distributions))
    expansion = chaospy.generate_expansion(order, joint)
    nodes, weights = chaospy.generate_quadrature(2 * order, joint, rule="gaussian")
    solution = solve(np.atleast_2d(nodes))
    evals = np.concatenate([v.reshape(-1, v.shape[-1]) for v in solution.values.values()])
    fitted = chaospy.fit_quadrature(expansion, nodes, weights, evals.T)
    return chaospy.E(fitted, joint), chaospy.Std(fitted, joint)


def control_cases(quick):
    """The nominal setting's Galerkin state system, numpy right-hand side (before) against
    the compiled one (after), same run."""
    if not mbuq.compiled.available():
        print("\ncontrol, nominal setting: numba is not installed, no compiled state system")
        return
    print("\ncontrol, nominal setting, Galerkin state system: right-hand side on numpy -> "
          "compiled (backend='numba'), same run:")
    for name, order in (("two_link_ctc.toml", 3), ("scara_ctc.toml", 2), ("scara_ctc.toml", 3)):
        problem = mbuq.load(ROOT / "examples" / name)
        prepare(problem)
        times = {}
        for backend in ("numpy", "numba"):
            times[backend], result = best_wall(problem, "galerkin", order, 1 if quick else 2,
                                               controller_model="nominal", backend=backend)
        label = f"{problem.name[:40]}, order {order}"
        print(f"  {label:<52} {times['numpy'] * 1e3:8.1f} -> {times['numba'] * 1e3:8.1f} ms "
              f"({times['numpy'] / times['numba']:4.1f}x), {result.extra['nfev']} evaluations "
              f"of {result.nodes} nodes")


def cases(quick):
    """(label, problem, order, repeats) of every case."""
    fourbar_2d = mbuq.load(ROOT / "examples" / "fourbar_2d.toml")
    fivebar = mbuq.loads(FIVEBAR, source="fivebar_kinematic.toml")
    slider = mbuq.load(ROOT / "examples" / "slider_crank.toml")
    scara = mbuq.load(ROOT / "examples" / "scara_kinematics.toml")
    chain = mbuq.loads(chain_problem(CHAIN_RANDOM), source="chain.toml")
    scale = 1 if quick else 3
    return [
        ("four-bar, 2 RV, order 3, 1 configuration", fourbar_2d, 3, 100 * scale),
        (f"five-bar, 3 RV, order 4, {fivebar.time.size} times", fivebar, 4, 3 * scale),
        (f"slider-crank, 1 RV, order 3, {slider.time.size} times", slider, 3, 4 * scale),
        (f"SCARA, 4 RV, order 2, {scara.time.size} times", scara, 2, 3 * scale),
        (f"7-loop chain, {CHAIN_RANDOM} RV, order 2, 1 configuration", chain, 2, scale),
    ]


def run_case(chaospy, problem, order, repeat, backend):
    """Times (s) of one case on one backend: galerkin, projected-newton, nisp, chaospy's
    pipeline on the same node solver, and galerkin's last result."""
    galerkin, result = best_wall(problem, "galerkin", order, repeat, backend=backend)
    projected, _ = best_wall(problem, "projected-newton", order, repeat, backend=backend)
    nisp, _ = best_wall(problem, "nisp", order, repeat, backend=backend)
    chaos = float("nan")
    if chaospy is not None:
        model = KinematicChain(problem)
        model.prepare()
        solve = model.solve_compiled if result.extra.get("node_solves") == "numba" \
            else model.solve
        chaos = best_of(lambda: chaospy_pipeline(chaospy, problem, solve, order),
                        max(1, repeat // 4))
    return {"galerkin": galerkin, "projected": projected, "nisp": nisp, "chaospy": chaos,
            "result": result}


def print_table(title, rows):
    """One backend's table; returns its verdicts ``(label, <= 2x nisp, >= 5x chaospy)``."""
    print(f"\n{title}\n")
    header = (f"{'case':<44} {'galerkin':>10} {'proj-newton':>12} {'nisp':>9} "
              f"{'chaospy':>9} {'gal/nisp':>9} {'chaospy/gal':>12} {'newton its':>11}")
    print(header + "\n" + "-" * len(header))
    verdicts = []
    for label, t in rows:
        its = t["result"].extra.get("newton_iterations")
        its = f"{int(np.max(its))}" if its is not None else "-"
        g = t["galerkin"]
        print(f"{label:<44} {g * 1e3:8.2f}ms {t['projected'] * 1e3:10.2f}ms "
              f"{t['nisp'] * 1e3:7.2f}ms {t['chaospy'] * 1e3:7.1f}ms {g / t['nisp']:9.2f} "
              f"{t['chaospy'] / g:12.1f} {its:>11}")
        verdicts.append((label, g / t["nisp"] <= 2.0,
                         np.isnan(t["chaospy"]) or t["chaospy"] / g >= 5.0))
    return verdicts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    try:
        import chaospy
    except ImportError:
        chaospy = None
    backends = ("numpy", "numba") if mbuq.compiled.available() else ("numpy",)
    print("mbuq intrusive Galerkin benchmark (best warm wall_time_s, kernels prepared and "
          "compiled beforehand)")
    tables = {backend: [] for backend in backends}
    references = []
    for label, problem, order, repeat in cases(args.quick):
        prepare(problem)
        for backend in backends:
            tables[backend].append((label, run_case(chaospy, problem, order, repeat,
                                                    backend)))
        per_step = [best_wall(problem, m, order, repeat, per_step=True, backend="numpy")[0]
                    for m in ("galerkin", "projected-newton")]
        references.append((label, per_step))
    verdicts = {}
    for backend in backends:
        title = ("backend='numpy': numpy kernels, the numpy continuation at the nodes" if
                 backend == "numpy" else "backend='numba': compiled node solves and Galerkin "
                 "kernels (chaospy's pipeline on the same compiled node solves)")
        verdicts[backend] = print_table(title, tables[backend])
    print("\nthe same run, per-time-step reference path (the schemes before #15, numpy) -> "
          "batched:")
    for (label, (gal_ref, pn_ref)), *columns in zip(references, *tables.values()):
        after = "; ".join(f"{b} galerkin {c[1]['galerkin'] * 1e3:.2f} ms "
                          f"({gal_ref / c[1]['galerkin']:.1f}x), projected-newton "
                          f"{c[1]['projected'] * 1e3:.2f} ms ({pn_ref / c[1]['projected']:.1f}x)"
                          for b, c in zip(backends, columns))
        print(f"  {label:<44} before: galerkin {gal_ref * 1e3:.2f} ms, projected-newton "
              f"{pn_ref * 1e3:.2f} ms; {after}")
    closed = best_of(lambda: closed_form_nisp(3), 200)
    four = min(tables[b][0][1]["galerkin"] for b in backends)
    print(f"\nfour-bar closed-form numpy NISP (order 3, 7x7 Gauss grid): {closed * 1e3:.3f} ms")
    print(f"four-bar galerkin (faster backend) / closed-form numpy NISP: {four / closed:.1f}x")
    control_cases(args.quick)
    print("\ntargets (#15):")
    print(f"  four-bar galerkin <= 5x closed-form: {'met' if four <= 5 * closed else 'MISSED'}; "
          f"<= 0.5 ms: {'met' if four <= 5e-4 else 'MISSED'}")
    for backend in backends:
        for label, vs_nisp, vs_chaospy in verdicts[backend]:
            print(f"  {backend:<5} {label:<44} galerkin <= 2x nisp: "
                  f"{'met' if vs_nisp else 'MISSED'}; >= 5x faster than chaospy: "
                  f"{'met' if vs_chaospy else 'MISSED'}")


if __name__ == "__main__":
    main()
