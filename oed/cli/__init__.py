"""The ``oed`` command line. The only package that knows about the terminal.

Each command is a module here with ``add_parser(commands)`` and ``run(args) -> int``, a few lines
over library functions that a notebook can call too.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading

from oed import __version__
from oed.cli import compare, design, diagnose, import_bag, simulate
from oed.errors import OedError


class UsageError(OedError):
    """A bad command line: an unknown option, a missing argument, a value of the wrong kind."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad command line is one line naming the option (exit 2), like every other
    bad input, instead of the usage text."""

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="oed",
        description="Optimal excitation design for the inertial parameters of a grasped object.",
    )
    parser.add_argument("--version", action="version", version=f"oed {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log what the library does (each solver start, each round of the loop)")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    design.add_parser(commands)
    compare.add_parser(commands)
    simulate.add_parser(commands)
    diagnose.add_parser(commands)
    import_bag.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    from oed import interrupt

    # Ipopt's linear algebra (MUMPS over CasADi's bundled OpenBLAS) works on small dense blocks,
    # where BLAS threads cost more than they save (measured 10-20 % slower on 2 cores), and
    # `oed compare` already runs one process per core. OpenBLAS reads this when CasADi loads it,
    # at the first solver; the command line decides it, not the library. Set it to override.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        args, extras = build_parser().parse_known_args(argv)
        if extras:  # named with the command they were given to, whose --help lists its options
            raise UsageError(f"unrecognized arguments: {' '.join(extras)} (see oed {args.command} --help)")
    except UsageError as exc:
        print(f"oed: error: {exc}", file=sys.stderr)
        return 2
    previous = interrupt.install() if threading.current_thread() is threading.main_thread() else None
    try:
        return _run(args)
    finally:
        interrupt.restore(previous)


def _run(args: argparse.Namespace) -> int:
    from oed import interrupt

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except OedError as exc:
        print(f"oed: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("oed: interrupted; nothing was written", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # CasADi wraps a Ctrl-C that arrives inside its own code
        if interrupt.requested() or "KeyboardInterrupt" in str(exc):
            print("oed: interrupted; nothing was written", file=sys.stderr)
            return 130
        raise
