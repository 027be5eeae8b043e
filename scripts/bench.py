#!/usr/bin/env python3
"""Benchmarks of rnc (same as ``rnc bench``): python scripts/bench.py [--json] [--robots ...]."""

import sys

from rnc.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
