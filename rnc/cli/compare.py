"""``rnc compare``: every registered controller on one arm; a table, JSON, CSV, a figure."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ._options import add_run_options, check_out_dir, robot_from_args, spec_from_args


def add_parser(commands: Any) -> None:
    """Register the subcommand."""
    parser = commands.add_parser(
        "compare", help="every controller on the same arm, reference and disturbances")
    add_run_options(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Compare, save, print the table."""
    from ..comparison import compare

    robot = robot_from_args(args)
    spec = spec_from_args(args)
    check_out_dir(args.out)
    comparison = compare(robot, spec, progress=not args.quiet)
    title = None if args.no_figures else f"{robot.name}: {args.reference} reference"
    written = comparison.save(args.out, figure_title=None if comparison.interrupted else title)
    print(comparison.table())
    if comparison.interrupted:
        from .._signals import exit_status

        print(f"error: {comparison.interrupted}; partial results in {args.out}",
              file=sys.stderr)
        return exit_status(comparison.interrupted)
    print(f"wrote {args.out}/" + ", ".join(n for n in written if not n.endswith(".npz")))
    return 0
