"""The ``mbuq`` command line.

Each subcommand is a pair ``_add_<name>(subparsers)`` / ``_cmd_<name>(args)``.
Exit status: 0 success, 2 invalid input (bad flags, invalid problem file),
3 an analysis failed (no assembly, no convergence, singular configuration).
"""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .errors import MbuqError

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_FAILED = 3


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2 too; keep its behaviour, our wording
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"mbuq: error: {message}\n")


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="a small polynomial chaos demonstration")
    p.add_argument("--order", type=int, default=4, help="PCE order (default 4)")
    p.set_defaults(handler=_cmd_demo)


def _cmd_demo(args) -> int:
    from .studies.demo import run_demo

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
    import json

    from .io import load
    from .io.summary import describe_derivation, describe_problem, describe_solution

    problem = load(args.file)
    result = problem.solve()
    if args.json:
        print(json.dumps(result.to_dict(), indent=1))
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
    if not result.all_ok:
        print(f"mbuq: error: nominal solution failed: {result.failures}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


_COMMANDS = [_add_demo, _add_check]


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


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return args.handler(args)
    except MbuqError as exc:
        print(f"mbuq: error: {exc}", file=sys.stderr)
        return EXIT_USAGE if isinstance(exc, ValueError) else EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
