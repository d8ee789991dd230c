"""What every command shares: the option types, --out and the common options.

An option type raises ``argparse.ArgumentTypeError`` with what was expected; the parser turns
it into one line naming the option (see :class:`oed.cli.OneLineParser`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

OUT_HELP = "output folder (created; an earlier output of the same command there is replaced whole)"


def common() -> argparse.ArgumentParser:
    """Options every subcommand takes after its name too: -v (SUPPRESS keeps the global value
    when it is not given there)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="log what the library does (each solver start, each round of the loop)")
    return common


def check_out(args: argparse.Namespace, command: str) -> str | None:
    """--out checked before any work (see :func:`oed.reports.output.check_output_folder`)."""
    from oed.reports.output import check_output_folder

    return check_output_folder(Path(args.out), command, args.force)


def check_log_out(name: str, force: bool) -> None:
    """``--out NAME`` of a command that writes a log, checked before any work: an existing NAME.csv
    or NAME.yaml (perhaps a measured log) is replaced only with --force."""
    from oed.errors import OedError
    from oed.identify.logs import log_paths

    existing = [str(p) for p in log_paths(name) if p.exists()]
    if existing and not force:
        verb = "exists" if len(existing) == 1 else "exist"
        raise OedError(f"--out {name}: {' and '.join(existing)} already {verb}; "
                       "choose another NAME, or --force to replace it")


def wrote(args: argparse.Namespace, replacing: str | None) -> None:
    """The last line of a command that wrote --out."""
    print(f"wrote {args.out}/" + (f" ({replacing})" if replacing else ""), file=sys.stderr)


def number(low: float | None = None, strict: bool = False):
    """An option type: a finite number, ≥ ``low`` (> with ``strict``) when given."""
    bound = "" if low is None else f" {'>' if strict else '≥'} {low:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or (low is not None and (value <= low if strict else value < low)):
            raise argparse.ArgumentTypeError(f"expected a number{bound}, got {text!r}")
        return value

    return parse


def integer(low: int):
    """An option type: an integer ≥ ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer ≥ {low}, got {text!r}")
        return value

    return parse


#: The option types the commands share.
positive_int, non_negative_int, positive_float = integer(1), integer(0), number(0.0, strict=True)


def fraction(text: str) -> float:
    """An option type: a fraction in [0, 1)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {text!r}")
    return value


def numbers(*counts: int):
    """An option type: comma-separated finite numbers, as many as one of ``counts``."""
    expected = " or ".join(str(c) for c in counts)

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) not in counts or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"expected {expected} comma-separated numbers, got {text!r}")
        return values

    return parse
