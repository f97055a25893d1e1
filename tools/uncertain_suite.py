#!/usr/bin/env python3
"""The uncertain planning suite: each scene planned nominal, worst-case and robust, each
plan scored on fresh truths drawn from the scene's declared map error.

    python tools/uncertain_suite.py [--suite 30] [--seed 0] [--truths 20]
        [--indices 0 1 ...] [--out docs/results/uncertain-suite-30-seed0.json]

Prints a progress line per scene on stderr and writes one JSON document (the rows, the
summary, and a provenance header). See ``warp_rover.bench.uncertain``.
"""

from __future__ import annotations

import argparse
import json
import sys

from warp_rover.bench.machine import provenance
from warp_rover.bench.uncertain import run_uncertain_suite
from warp_rover.io.atomic import write_json


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", type=int, default=30, help="scenes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truths", type=int, default=20)
    ap.add_argument("--indices", type=int, nargs="+")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    command = " ".join(["python tools/uncertain_suite.py", *sys.argv[1:]])

    def save(report: dict) -> None:
        # After every scene, atomically: a run stopped after an hour keeps its rows.
        if a.out:
            write_json(a.out, {"provenance": provenance(command), **report})

    report = run_uncertain_suite(
        a.suite,
        a.seed,
        truths=a.truths,
        indices=a.indices,
        log=lambda m: print(m, file=sys.stderr),
        partial=save,
    )
    save(report)
    print(json.dumps(report["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
