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


_COMMANDS = [_add_demo]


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
