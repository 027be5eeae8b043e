"""``python -m rnc``: the ``rnc`` command (:mod:`rnc.cli`)."""

import sys

from .cli import get_argument_parser, main

__all__ = ["get_argument_parser", "main"]

if __name__ == "__main__":
    sys.exit(main())
