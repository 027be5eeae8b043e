"""The ``rnc`` command: one module per subcommand, parsing and printing only.

Each subcommand module has ``add_parser(commands)`` and ``run(args) -> int``; the work is
done by the library (``rnc.paper``, ``rnc.runs``, ``rnc.comparison``, ``rnc.sweep``...).
"""

from __future__ import annotations

import argparse
import errno
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

from .. import _signals
from ..exceptions import RncError
from . import bench, compare, paper, replay, robots, run, sweep
from ._exit import INTERNAL_ERROR, TABLE, USER_ERROR

SUBCOMMANDS = (paper, robots, run, replay, sweep, bench, compare)

#: OS errors the user can act on, reported as user errors (exit 2).
USER_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
               errno.ENAMETOOLONG, errno.ENOTDIR, errno.EISDIR}


class _Parser(argparse.ArgumentParser):
    """Usage errors as one ``error:`` line (exit status 2), like every other user error."""

    def error(self, message: str) -> NoReturn:
        self.exit(USER_ERROR, f"error: {message} (see '{self.prog} --help')\n")


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``rnc`` command."""
    parser = _Parser(prog="rnc", description="Robust neural control for robot arms.",
                     epilog=TABLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``rnc`` command; returns the exit status.

    User errors (bad options, files, names) exit with 2 and one ``error:`` line; internal
    failures exit with 1 and a short report. ``--debug`` shows the traceback.
    """
    args = get_argument_parser().parse_args(argv)
    try:
        with _signals.handled(), _signals.deferred():
            return int(args.handler(args))
    except RncError as error:
        if args.debug:
            traceback.print_exc()
        print(f"error: {error}", file=sys.stderr)
        return USER_ERROR
    except OSError as error:
        if error.errno not in USER_ERRNOS:
            return _internal(error, args.debug)
        if args.debug:
            traceback.print_exc()
        # The machine said no (disk full, read-only, no permission): the user can act on it.
        print(f"error: {error.strerror}: {error.filename or ''}".rstrip(": "), file=sys.stderr)
        return USER_ERROR
    except KeyboardInterrupt as error:
        print(f"error: interrupted ({error or 'Ctrl-C'})", file=sys.stderr)
        return _signals.exit_status(error)
    except Exception as error:  # the CLI boundary: report instead of a bare traceback
        return _internal(error, args.debug)


def _internal(error: Exception, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    print(f"internal error: {type(error).__name__}: {error} (rerun with --debug for the "
          "traceback)", file=sys.stderr)
    return INTERNAL_ERROR
