"""The planner's 2-D cost-to-go on whole real DEMs, as JSON: a 300 m route across the
whole Jezero DTM (3.8 x 3.8 km at 3.7 m) and a 200 m route on the whole BC lidar DTM
(800 x 450 m at 1 m), both at the default 0.1 m particle spacing, no crop.

    flock /tmp/quiet.lock env PYTHONPATH=. python3 tools/heuristic_scale.py

For each route: the build time of ``build_cost_to_go`` (the band round the start–goal
segment, its growths included) and of ``goal_connected``, the band's half width, cell,
cells and bounding box, whether the start reaches the goal inside it, the start's h
against the straight-line bound, the particles the build made (none: friction comes
from the patches), the cost-to-go's arrays [bytes] and the process's peak RSS.

The routes were chosen on the DEMs' slope (central differences of the DEM at its own
resolution): the steepest cell within 15 m of each route is reported as
``max_slope_deg``. Exits 0 with a "skipped" line when ``../shared/terrain`` (from the
repository root; or ``$WARP_ROVER_TERRAIN``) holds no DEM.
"""

from __future__ import annotations

import json
import math
import os
import resource
import sys
import time
from pathlib import Path

TERRAIN = Path(
    os.environ.get(
        "WARP_ROVER_TERRAIN", str(Path(__file__).resolve().parents[1] / ".." / "shared" / "terrain")
    )
)

# (name, DEM file, start (x, y, θ), goal (x, y, θ)) in scene metres from the map's
# south-west corner, 30° north of east: on Jezero, ground whose steepest DEM cell within
# 15 m of the route is under 10° (median 5°); on the BC lidar the flattest such route
# a 10 m search found (steepest cell 12.4°, median 2.8°).
ROUTES = (
    (
        "jezero-300m",
        "mars_jezero_hirise_3p7m.npy",
        (300.0, 900.0, math.radians(30.0)),
        (300.0 + 300.0 * math.cos(math.radians(30.0)), 1050.0, math.radians(30.0)),
    ),
    (
        "bc-lidar-200m",
        "earth_bc_als_dtm_1m.npy",
        (30.0, 160.0, math.radians(30.0)),
        (30.0 + 200.0 * math.cos(math.radians(30.0)), 260.0, math.radians(30.0)),
    ),
)


def _max_slope_deg(hf, start, goal, half_width: float = 15.0) -> float:
    """Steepest DEM cell [deg] within ``half_width`` [m] of the segment start–goal."""
    import numpy as np

    gy, gx = np.gradient(hf.heights, hf.spacing)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    ny, nx = slope.shape
    x = hf.origin[0] + np.arange(nx) * hf.spacing
    y = hf.origin[1] + np.arange(ny) * hf.spacing
    xx, yy = np.meshgrid(x, y)
    a, b = np.asarray(start[:2]), np.asarray(goal[:2])
    ab = b - a
    pts = np.stack([xx.ravel(), yy.ravel()], axis=-1)
    t = np.clip(((pts - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    d = np.linalg.norm(pts - (a + t[:, None] * ab), axis=1).reshape(ny, nx)
    return float(slope[d <= half_width].max())


def measure(name: str, dem: Path, start, goal) -> dict:
    import numpy as np

    from warp_rover.params import cruise_speed
    from warp_rover.planning.checks import goal_connected
    from warp_rover.planning.heuristics import build_cost_to_go
    from warp_rover.scene import parse_scene
    from warp_rover.world import World

    doc = {
        "name": name,
        "terrain": {"source": "dem", "spacing": 0.1, "default_mu": 0.7, "dem": {"path": str(dem)}},
        "start": {"pose": list(start)},
        "goal": {"pose": list(goal), "tolerance": [0.7, 30.0]},
    }
    t0 = time.perf_counter()
    world = World(parse_scene(doc, "<heuristic_scale>", Path(".")))
    setup_s = time.perf_counter() - t0
    sc, t = world.scene, world.terrain
    p = sc.planner
    v = world.vehicle.params
    cruise = cruise_speed(p, v)
    built = t.particles_built
    t0 = time.perf_counter()
    connected = goal_connected(t, sc.start, sc.goal, half_width=0.5 * (v.track + v.wheel_width))
    connected_s = time.perf_counter() - t0
    c = build_cost_to_go(
        world.terrain, world.vehicle, world.placer, p, sc.goal[:2], sc.goal_tolerance[0],
        cruise, start_xy=tuple(sc.start[:2]), threads=sc.simulation.threads,
    )  # fmt: skip
    straight = (math.dist(sc.start[:2], sc.goal[:2]) - sc.goal_tolerance[0]) / cruise
    arrays = (c.cost, c.rate, c.blocked, c.hold_ratio, c.multiplier, c.base_rate, c.predecessor)
    inside = c.inside_mask()
    return {
        "route": name,
        "map_m": [round(v, 1) for v in t.heightfield.size],
        "particle_grid_nodes": t.particle_count,
        "route_m": round(math.dist(sc.start[:2], sc.goal[:2]), 1),
        "max_slope_deg": round(_max_slope_deg(t.heightfield, sc.start, sc.goal), 2),
        "setup_s": round(setup_s, 2),
        "goal_connected": connected,
        "goal_connected_s": round(connected_s, 3),
        "build_s": round(c.build_s, 3),
        "region": c.region,
        "cell_m": round(c.cell, 3),
        "box_shape_xy": list(c.cost.shape[::-1]),
        "placements": c.placements,
        "blocked_cells": int(c.blocked.sum()),
        "free_cells_reaching_goal": int((np.isfinite(c.cost) & inside).sum()),
        "start_h_s": round(c.at(*sc.start[:2]), 2),
        "straight_line_s": round(straight, 2),
        "particles_built_by_heuristic": t.particles_built - built,
        "arrays_bytes": int(sum(a.nbytes for a in arrays)),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "threads": sc.simulation.threads,
    }


def main() -> int:
    dems = [(n, TERRAIN / f, s, g) for n, f, s, g in ROUTES]
    missing = [str(d) for _, d, _, _ in dems if not d.exists()]
    if missing:
        print(json.dumps({"skipped": f"no DEM at {', '.join(missing)}"}))
        return 0
    import warp as wp

    # Before Warp initialises: keep its banner off stdout, which holds the JSON.
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
    json.dump([measure(*r) for r in dems], sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
