#!/usr/bin/env python3
"""Closed-loop drives on the 40 m scenes of the uncertain suite: each scene planned
robustly (its ``[uncertainty]`` table, the defaults) and driven with replanning and
learning on a truth outside its declared error (every μ at ``--mismatch`` of the map's,
each patch's edge moved 1 m outward or inward, as ``bench --closed-loop`` draws them).

    python tools/drive_uncertain.py --seed 21 --indices 0 1 3 [--mismatch 0.55]
        [--out docs/results/drive_uncertain_seed21.json]

Prints one JSON row per drive (reached, replans, why it ended, the first plan's and each
replan's wall time) and writes them, with a provenance header and their summary
(``bench.closed_loop.drive_figures``), after every drive.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from warp_rover.bench.closed_loop import closed_loop_truth, drive_figures
from warp_rover.bench.machine import provenance
from warp_rover.bench.suite import _scenes_dir
from warp_rover.bench.uncertain import generate_uncertain_scene
from warp_rover.driving.loop import drive
from warp_rover.io.atomic import write_json
from warp_rover.scene import parse_scene
from warp_rover.world import World


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=21, help="the uncertain suite's seed")
    ap.add_argument("--indices", type=int, nargs="+", required=True, help="its scenes")
    ap.add_argument("--mismatch", type=float, default=0.55, help="truth μ over the map's")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    command = " ".join(["python tools/drive_uncertain.py", *(argv or sys.argv[1:])])
    rows = []
    for index in a.indices:
        doc = generate_uncertain_scene(a.seed, index)
        scene = parse_scene(doc, f"<{doc['name']}>", _scenes_dir())
        world = World(scene)
        key = a.seed * 1000 + index
        truth = World(scene, map_error=closed_loop_truth(scene, a.mismatch, key))
        t0 = time.perf_counter()
        res = drive(world, truth, quiet=True)
        row = {
            "scene": doc["name"],
            "kind": doc["description"].split(",")[1].split(":")[0].strip(),
            "mismatch": a.mismatch,
            "reached": res.reached,
            "replans": res.replans,
            "ended": res.ended,
            "first_plan_wall_s": round(res.legs[0].plan_wall_s, 3),
            "replan_wall_s": [round(leg.plan_wall_s, 3) for leg in res.legs[1:]],
            "distance_m": round(res.distance_m, 2),
            "wall_s": round(time.perf_counter() - t0, 1),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.out:
            write_json(
                a.out,
                {"provenance": provenance(command), "rows": rows, "summary": drive_figures(rows)},
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
