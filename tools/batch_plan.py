"""Plan many start/goal queries on Dask workers (``warp-rover batch``).

    python tools/batch_plan.py scenes/ --out out/batch
    python tools/batch_plan.py slippery-patch --queries queries.csv --out out/q --workers 2
    python tools/batch_plan.py scenes/ --out out/batch --scheduler tcp://HOST:8786

Outputs go under ``OUT/<scene>/<query>/``, with ``summary.csv`` and ``summary.json`` in
OUT. Exit code 0 when every query found a plan, 1 otherwise, 2 for bad input. See
``warp_rover.batch`` for the query file formats, resume and timeouts.
"""

from __future__ import annotations

import argparse
import sys

from warp_rover.batch import add_arguments, run_from_args
from warp_rover.errors import InputError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: bad usage is bad input
        return 2 if e.code not in (0, None) else 0
    try:
        return run_from_args(args)
    except InputError as e:
        print(f"batch_plan: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # the LocalCluster's spawned workers re-import this file
    sys.exit(main())
