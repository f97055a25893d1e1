"""Terrain step throughput as JSON: Warp on 1 and 2 host threads against numpy.

    python tools/bench_terrain.py            # 1e4, 1e5 and 1e6 particles
    python tools/bench_terrain.py --quick    # small sizes, a CI smoke run

See ``warp_rover.bench.terrain.measure_terrain`` for what is measured.
"""

from __future__ import annotations

import argparse
import json
import sys

import warp as wp


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (CI smoke run)")
    parser.add_argument("--device", default="cpu", help="Warp device (default: cpu)")
    parser.add_argument("--seed", type=int, default=0, help="corridor placement seed")
    args = parser.parse_args(argv)
    # Before Warp initialises: keep its banner off stdout, which holds the JSON.
    if wp.config.log_level < wp.LOG_WARNING:
        wp.config.log_level = wp.LOG_WARNING
    from warp_rover.bench.terrain import measure_terrain

    result = measure_terrain(args.quick, device=args.device, seed=args.seed)
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
