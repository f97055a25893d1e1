"""Batch-32 rollout throughput (vehicle-s per wall-s) on the bench scene, 1 and 2 threads.

The rollout part of ``warp-rover bench`` at B = 32 only (best of ``--repeats`` passes
after a warm-up), so a kernel change can be costed in about a minute. Time it on an idle
machine and quote the command with the figures.

Usage: ``python tools/bench32.py [--repeats N] [--threads 1 2]``.
"""

from __future__ import annotations

import argparse
import json

import warp as wp

from warp_rover.bench.rollouts import _measure_row, bench_edges, bench_worlds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    a = ap.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    worlds = bench_worlds(tuple(a.threads))
    world = worlds[min(worlds)]
    edges = bench_edges(world, 32)
    out = {}
    for t in sorted(worlds):
        row, _results, _ = _measure_row(worlds[t], edges, 32, t, a.repeats)
        out[t] = {
            "vehicle_s_per_wall_s": round(row["vehicle_seconds_per_wall_s"], 2),
            "cpu_s_per_wall_s": round(row["cpu_s_per_wall_s"], 2),
            "wall_s": round(row["wall_s"], 3),
            "outcomes": row["outcomes"],
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
