"""The ``mbuq`` command line.

Each subcommand is a pair ``_add_<name>(subparsers)`` / ``_cmd_<name>(args)``.
Exit status: 0 success, 2 invalid input (bad flags, invalid problem file),
3 an analysis failed (no assembly, no convergence, singular configuration).
"""

from __future__ import annotations

import argparse
import decimal
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .dynamics import simulate
from .engine import DEFAULT_METHOD, METHODS, propagate
from .engine.budget import LongRunWarning
from .engine.methods import accepts
from .engine.model import model_for
from .errors import MbuqError
from .io import load
from .io.atomic import check_output_path, prepare_output_dir, write_atomically
from .kinematics import solve_samples
from .model.options import BACKENDS, DESIGNS, OPTIONS, SELECTORS, TRUNCATIONS
from .report.control import plot_control
from .report.distributions import plot_distributions
from .report.reproduce import reproduce
from .report.study_output import headline_table, write_study
from .report.summary import (
    describe_closed_loop,
    describe_control,
    describe_derivation,
    describe_dynamics,
    describe_frames,
    describe_problem,
    describe_robot,
    describe_solution,
)
from .report.tables import format_result
from .status import Status
from .studies.demo import run_demo
from .studies.study import PCE_METHODS, run_study
from .version import __version__

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_FAILED = 3
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2 too; keep its behaviour, our wording
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"mbuq: error: {message}\n")


def _whole_number(text: str) -> int:
    """An integer flag that may be written ``1e6``: exactly an integer, else an error."""
    try:
        value = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        value = None
    if value is None or not value.is_finite() or value != value.to_integral_value():
        raise argparse.ArgumentTypeError(f"expected an integer such as 10000 or 1e4, got "
                                         f"{text!r}")
    if value.adjusted() > 100:
        raise argparse.ArgumentTypeError(f"expected an integer of at most 100 digits, got "
                                         f"{text!r}")
    return int(value)


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="a small polynomial chaos demonstration")
    p.add_argument("--order", type=int, default=4, help="PCE order (default 4)")
    p.set_defaults(handler=_cmd_demo)


def _cmd_demo(args) -> int:
    print(run_demo(order=args.order))
    return EXIT_OK


def _add_check(sub) -> None:
    p = sub.add_parser(
        "check",
        help="validate a problem file and solve it at the nominal parameters",
        description="Print the parsed problem, its degrees of freedom, the derived "
        "Jacobians and the nominal solution at position, velocity and acceleration level. "
        "Exit status 2 if the file is invalid, 3 if the nominal configuration cannot be solved.",
    )
    p.add_argument("file", help="TOML problem file (format: docs/problem-files.md)")
    p.add_argument("--json", action="store_true",
                   help="print the nominal solution as JSON instead of text")
    p.set_defaults(handler=_cmd_check)


def _cmd_check(args) -> int:

    problem = load(args.file)
    if problem.is_control:
        return _check_control(problem, args)
    if problem.kind == "robot":
        return _check_robot(problem, args)
    result = solve_samples(problem)
    dynamics = _nominal_dynamics(problem) if problem.has_dynamics else None
    if args.json:
        out = result.to_dict()
        if dynamics is not None:
            model, solution = dynamics
            names = model.quantities
            for level, shown in (("force", model.quantity_set.forces),
                                 ("reaction", model.quantity_set.reactions)):
                if shown:
                    out[level] = {n: solution.values[level][names.index(n), :, 0].tolist()
                                  for n in shown}
        print(json.dumps(out, indent=1))
    else:
        print(describe_problem(problem))
        print()
        print(describe_derivation(problem))
        print()
        print(describe_solution(result, 0))
        if result.time is not None:
            ok = int(result.ok.sum())
            print(f"\nOver the motion: {ok} of {result.status.size} time points solved "
                  f"(at most {int(result.iterations.max())} Newton-Raphson iterations); "
                  "final point:")
            print(describe_solution(result, result.time.size - 1))
        if dynamics is not None:
            print()
            print(describe_dynamics(*dynamics))
    if not result.all_ok:
        bad = np.flatnonzero(~np.atleast_1d(result.ok))
        reason = Status(int(np.atleast_1d(result.status)[bad[0]])).reason
        when = f" at t={result.time[bad[0]]:.6g} s" if result.time is not None else ""
        values = ", ".join(f"{n}={v:.6g}" for n, v in
                           zip(problem.parameter_names, problem.nominal_parameters))
        print(f"mbuq: error: the nominal solution fails{when}: {reason} "
              f"({result.failures}); nominal parameters: {values}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _nominal_dynamics(problem):
    """The kinematic model and its nominal solve (forces and reactions)."""
    model = model_for(problem)
    model.prepare()
    return model, model.solve(problem.nominal_random[:, None])


def _check_robot(problem, args) -> int:
    model = model_for(problem)
    model.prepare()
    solution = model.solve(problem.nominal_random[:, None])
    if args.json:
        times = None if model.times is None else model.times.tolist()
        print(json.dumps({"time": times, "quantities": list(model.quantities),
                          **{level: solution.values[level][..., 0].tolist()
                             for level in model.levels}}, indent=1))
    else:
        print(describe_problem(problem))
        print()
        print(describe_robot(problem))
        print()
        print(describe_frames(model, solution))
    if np.any(solution.status != Status.OK):
        print("mbuq: error: the nominal frames are not finite", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _check_control(problem, args) -> int:

    loop = simulate(problem, problem.nominal_parameters)
    finite = all(np.all(np.isfinite(a)) for a in (loop.q, loop.qd, loop.force))
    if args.json:
        out = {"time": loop.time.tolist(), "q": loop.q[0].tolist(),
               "qd": loop.qd[0].tolist(), "error": loop.error[0].tolist(),
               "force": loop.force[0].tolist(), "coordinates": list(problem.driven_names)}
        if loop.dependent is not None:
            out["dependent"] = {"names": list(problem.dependent_names),
                                "outputs": list(problem.output_names),
                                **{k: v[0].tolist() for k, v in loop.dependent.items()}}
        print(json.dumps(out, indent=1))
    else:
        print(describe_problem(problem))
        print()
        print(describe_control(problem))
        print()
        print(describe_closed_loop(problem, loop))
    if not finite:
        print("mbuq: error: the nominal closed loop is not finite", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _add_run(sub) -> None:
    def doc(name):
        return OPTIONS[name].doc

    p = sub.add_parser(
        "run",
        help="propagate the uncertainty of a problem file (PCE or Monte Carlo)",
        description="Propagate the random parameters of a problem file to the quantities of "
        "its model (kinematic chains: positions, velocities and accelerations of coordinates "
        "and outputs; closed loops: motion, tracking error and driving forces) and print the "
        "mean and standard deviation of each (SI units). Defaults come from the file's "
        "[analysis] table; flags override them; a flag the method does not take is an error. "
        "Exit status 2 for invalid flags or files, 3 when the analysis fails (e.g. the "
        "mechanism cannot be assembled for some parameter values).",
    )
    p.add_argument("file", help="TOML problem file (format: docs/problem-files.md)")
    p.add_argument("--method", choices=sorted(METHODS),
                   help=f"propagation method (default: the file's, else {DEFAULT_METHOD})")
    p.add_argument("--order", type=int, help=doc("order") + " (default: the file's, else "
                   f"{OPTIONS['order'].default})")
    p.add_argument("--truncation", choices=TRUNCATIONS, help=doc("truncation"))
    p.add_argument("--q", type=float, metavar="Q", help=doc("q"))
    p.add_argument("--samples", type=_whole_number, help=doc("samples") + " (default: the "
                   f"file's, else {OPTIONS['samples'].default} for Monte Carlo; 1e6 is "
                   "accepted)")
    p.add_argument("--seed", type=int, help=doc("seed"))
    p.add_argument("--grid", action="store_true", default=None, help=doc("grid"))
    p.add_argument("--drop-failed", action="store_true", default=None, help=doc("drop_failed"))
    p.add_argument("--backend", choices=BACKENDS, help=doc("backend"))
    p.add_argument("--design", choices=DESIGNS, help=doc("design"))
    p.add_argument("--selector", choices=SELECTORS, help=doc("selector"))
    p.add_argument("--executor", metavar="local|dask|dask://HOST:PORT", help=doc("executor"))
    p.add_argument("--workers", type=int, help=doc("workers"))
    p.add_argument("--quantiles", metavar="P,P,...",
                   help=doc("quantiles") + "; from the expansion's draws (PCE methods) or "
                   "the samples (Monte Carlo), with 95 %% intervals in the JSON")
    p.add_argument("--exceed", metavar="NAME>VALUE", action="append",
                   help=doc("exceed") + " (repeatable; NAME as in the table, LEVEL.NAME "
                   "for another level; VALUE in SI units or e.g. '70 deg')")
    p.add_argument("--draws", type=_whole_number, help=doc("draws") + " (default 1e6; "
                   "exponent notation is accepted)")
    p.add_argument("--json", metavar="PATH|-",
                   help="write the result as JSON to PATH, or to stdout with '-' (no table)")
    p.add_argument("--quiet", action="store_true",
                   help="no table and no progress bar")
    p.add_argument("--report", metavar="DIR",
                   help="write figures into DIR: control problems their trajectories, force "
                   "and tracking-error bands; others the density of each quantity (one "
                   "configuration) or its quantile bands over the motion, one file per level")
    p.set_defaults(handler=_cmd_run)


#: ``mbuq run`` flags that are propagation options, by option name.
_RUN_OPTIONS = ("order", "truncation", "q", "samples", "seed", "grid", "drop_failed",
                "backend", "executor", "workers", "quantiles", "exceed", "draws", "design",
                "selector")


def _cmd_run(args) -> int:

    if args.json not in (None, "-"):
        check_output_path(args.json, inputs=[args.file])  # before the run, not after it
    if args.report is not None:
        prepare_output_dir(args.report)  # likewise: a long run must not fail at its figures
    start = time.perf_counter()
    problem = load(args.file)
    loaded = time.perf_counter() - start
    options = {name: getattr(args, name) for name in _RUN_OPTIONS
               if getattr(args, name) is not None}
    if args.quiet and accepts(problem, args.method, "progress"):
        options["progress"] = False
    result = propagate(problem, args.method, **options)
    result.setup_time_s += loaded
    if result.dropped:
        reasons = result.extra.get("failures", {})
        print(f"mbuq: dropped {result.dropped} of {result.samples} samples that failed to "
              f"solve ({reasons}); statistics use the other {result.samples - result.dropped}",
              file=sys.stderr)
    document = json.dumps(result.to_dict(), allow_nan=False)
    if args.json == "-":
        sys.stdout.write(document + "\n")
        for warning in result.warnings:  # the table is not printed: say them on stderr
            print(f"mbuq: warning: {warning}", file=sys.stderr)
    else:
        if args.json is not None:
            write_atomically(args.json, document + "\n")
        if not args.quiet:
            print(format_result(result))
    if args.report is not None:
        if problem.is_control:
            for path in plot_control(result, args.report, problem):
                print(f"mbuq: wrote {path}", file=sys.stderr)
        else:
            if result.basis is None and result.sample_values is None:
                print("mbuq: note: Monte Carlo keeps its samples only with --quantiles: the "
                      "figures show the normal density with the sample mean and std (one "
                      "configuration) or ±σ bands (a motion)", file=sys.stderr)
            for path in plot_distributions(result, args.report):
                print(f"mbuq: wrote {path}", file=sys.stderr)
    return EXIT_OK


def _add_study(sub) -> None:
    p = sub.add_parser(
        "study",
        help="convergence and efficiency study: every PCE order and MC count on one problem",
        description="Run the PCE method at every order and Monte Carlo at every count, compute "
        "relative errors of mean and std of every quantity at every level against a reference, "
        "and write study.json, tables (Markdown, CSV) and PNG figures to --out.",
    )
    p.add_argument("file", help="TOML problem file (format: docs/problem-files.md)")
    p.add_argument("--orders", default="1,2,3,4",
                   help="PCE orders, comma-separated (default 1,2,3,4)")
    p.add_argument("--samples", default="1e4,1e5,1e6",
                   help="Monte Carlo counts, comma-separated, e.g. 1e4,1e5 (per variable with "
                   "--grid); 'none' for no Monte Carlo (default 1e4,1e5,1e6)")
    p.add_argument("--grid", action="store_true",
                   help="the thesis's design: n values per variable, all n^N combinations")
    p.add_argument("--method", default=DEFAULT_METHOD, choices=PCE_METHODS,
                   help=f"PCE method (default {DEFAULT_METHOD})")
    p.add_argument("--reference", default="exact",
                   help="'exact' (high-order tensor Gauss NISP) or METHOD:ARG, e.g. "
                   "monte-carlo:1e7 or nisp:12 (default exact)")
    p.add_argument("--seed", type=int, default=2016, help="base Monte Carlo seed (default 2016)")
    p.add_argument("--out", default="out/study", help="output directory (default out/study)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(handler=_cmd_study)


def _cmd_study(args) -> int:

    problem = load(args.file)
    # Before the study, which may run for hours: an unwritable --out fails now.
    Path(args.out).mkdir(parents=True, exist_ok=True)
    study = run_study(problem, args.orders, args.samples, method=args.method, grid=args.grid,
                      reference=args.reference, seed=args.seed,
                      progress=sys.stderr.isatty(), log=lambda line: print(line, file=sys.stderr))
    written = write_study(study, args.out, figures=not args.no_figures)
    print(f"{study.problem}\nreference: {study.reference.description}\n")
    print(headline_table(study))
    print(f"wrote {written['json']}, {written['tables']}, {len(written['csv'])} CSV tables, "
          f"{len(written['figures'])} figures")
    return EXIT_OK


def _add_reproduce(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="every study of the thesis into one report.md with figures",
        description="The thesis's studies (four-bar with 1 and 2 random lengths, SCARA "
        "kinematics with 4, SCARA computed torque control), their tables and figures, and a "
        "comparison with the thesis's reported times, in --out/report.md.",
    )
    p.add_argument("--out", default="out/reproduce",
                   help="output directory (default out/reproduce)")
    p.add_argument("--quick", action="store_true",
                   help="smaller Monte Carlo counts (about a minute on 2 cores)")
    p.add_argument("--smoke", action="store_true", help=argparse.SUPPRESS)  # the tests' tiny run
    p.add_argument("--examples", default=None,
                   help="directory of the problem files (default ./examples)")
    p.set_defaults(handler=_cmd_reproduce)


def _cmd_reproduce(args) -> int:
    mode = "smoke" if args.smoke else "quick" if args.quick else "full"
    done = reproduce(args.out, mode, examples=args.examples,
                     log=lambda line: print(line, file=sys.stderr))
    print(f"wrote {done['report']} ({len(done['studies'])} studies) in {done['time_s']:.1f} s")
    return EXIT_OK


_COMMANDS = [_add_demo, _add_check, _add_run, _add_study, _add_reproduce]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mbuq",
        description="Uncertainty propagation through multibody systems with polynomial chaos.",
    )
    parser.add_argument("--version", action="version", version=f"mbuq {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add in _COMMANDS:
        add(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Notes (a run expected to take more than a day) as one ``mbuq: note:`` line on
    stderr; other warnings as Python prints them."""
    if issubclass(category, LongRunWarning):
        print(f"mbuq: note: {message}", file=sys.stderr, flush=True)
        return
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", LongRunWarning)
            warnings.showwarning = _show_warning
            return args.handler(args)
    except MbuqError as exc:
        print(f"mbuq: error: {exc}", file=sys.stderr)
        # A missing optional dependency is a usage problem (install it or pick another option).
        return EXIT_USAGE if isinstance(exc, (ValueError, ImportError)) else EXIT_FAILED
    except KeyboardInterrupt:
        # Ctrl-C: no traceback; --json PATH is written only after a complete run, so no
        # partial file is left. 128 + SIGINT, as shells report it.
        print("\nmbuq: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (e.g. `mbuq run ... | head`): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:
        # An output path that cannot be written (--out, --report, --json): a usage error,
        # stated without a traceback.
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"mbuq: error: file system error on{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
