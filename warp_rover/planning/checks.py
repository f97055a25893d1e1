"""Checks before any physics: the geometric filter of candidate edges, the reachability of
the goal, and the roughness of the ground along an edge.

A candidate fails the geometric check, with outcome ``geometry``, when the rover placed on
the terrain along it leaves the map, touches a keep-out zone, tilts past the static limit,
loses its stability margin or its ground clearance, or lifts a wheel.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import PlannerParams
from ..terrain.heightfield import HeightField
from ..terrain.model import TerrainModel
from ..vehicle.placement import Placement, Placer
from .segments import Segment, sample_segments

__all__ = [
    "FAILURE_REASONS",
    "geometric_check",
    "goal_connected",
    "placement_failures",
    "roughness",
]

# Fewer wheels than this on the ground is a lifted wheel: a rigid chassis on three axles
# rests on at least two of them, so this only happens past a roll limit.
_MIN_WHEELS_ON = 4


# The reasons a placed configuration fails, in the order they take precedence: an edge
# fails with the first of them that any of its samples shows.
FAILURE_REASONS = (
    "",
    "outside the map",
    "keep-out zone",
    "static tilt",
    "tip-over margin",
    "ground clearance",
    "fewer than four wheels on the ground",
    "blocked region",
)
"""``placement_failures`` codes: index into this tuple ("" is 0, a pass)."""


def placement_failures(pl: Placement, params: PlannerParams, discs=None) -> np.ndarray:
    """Failure code of each placed configuration (N,) int: 0 passes, else the index in
    ``FAILURE_REASONS`` of the first check it fails. ``discs``: extra blocked regions,
    (M, 3) of (x [m], y [m], radius [m]), against the chassis centre (the two-stage
    baseline's blocks)."""
    p = params
    tilt_max = math.radians(p.static_tilt_max_deg)
    tests = [
        ~pl.inside,
        pl.keep_out,
        (np.abs(pl.roll) > tilt_max) | (np.abs(pl.pitch) > tilt_max),
        pl.stability_deg < p.min_stability_deg,
        pl.clearance < p.min_clearance,
        pl.wheels_on < _MIN_WHEELS_ON,
    ]
    if discs is not None and len(discs):
        d = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
        xy = pl.chassis_x[:, None, :2]
        tests.append((np.linalg.norm(xy - d[None, :, :2], axis=-1) < d[None, :, 2]).any(axis=1))
    code = np.zeros(len(pl.inside), dtype=np.int64)
    for k in range(len(tests), 0, -1):  # the lowest failing code wins
        code[tests[k - 1]] = k
    return code


def geometric_check(
    placer: Placer, params: PlannerParams, candidates: list[list[Segment]], discs=None
) -> list[str]:
    """For each candidate (a list of segments): '' when the rover placed every 0.25 m
    along it passes, else the reason it fails (the first of ``FAILURE_REASONS`` that any
    sample fails). All candidates are placed in one batch; ``discs`` as in
    ``placement_failures``."""
    samples = [sample_segments(c, 0.25)[1:] for c in candidates]
    counts = [len(s) for s in samples]
    codes = placement_failures(placer.place(np.concatenate(samples)), params, discs)
    out = []
    k = 0
    for n in counts:
        worst = codes[k : k + n]
        k += n
        failed = worst[worst > 0]
        out.append(FAILURE_REASONS[int(failed.min())] if len(failed) else "")
    return out


def roughness(heightfield: HeightField, segments) -> float:
    """Std of the terrain height's deviation from a straight chord along the edge [m]."""
    xy = sample_segments(segments, 0.2)[:, :2]
    z, _ = heightfield.height_at(xy[:, 0], xy[:, 1])
    s = np.linspace(0.0, 1.0, len(z))
    return float(np.std(z - (z[0] + (z[-1] - z[0]) * s)))


def _blocked_cells(terrain: TerrainModel, half_width: float) -> tuple[np.ndarray, float]:
    """Cells of about 0.2 m where the rover's centre cannot be: keep-out zones and the map
    border, grown by ``half_width`` [m]; and the cell size [m]."""
    s = terrain.spacing
    step = max(1, int(round(0.2 / s)))
    blocked = terrain.keep_out[::step, ::step].copy()
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    cell = s * step
    r = int((half_width - 1e-6) // cell)
    if r > 0:
        by, bx = np.nonzero(blocked)
        grown = blocked.copy()
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                if dx * dx + dy * dy <= r * r:
                    yy = np.clip(by + dy, 0, blocked.shape[0] - 1)
                    xx = np.clip(bx + dx, 0, blocked.shape[1] - 1)
                    grown[yy, xx] = True
        blocked = grown
    return blocked, cell


def goal_connected(terrain: TerrainModel, start_pose, goal_pose, *, half_width: float) -> bool:
    """Necessary condition for a path: the start and goal cells are connected in the
    free space (keep-out zones and the map border grown by ``half_width`` [m], half the
    rover's width, which its footprint always covers). Lets an unreachable goal fail at
    once."""
    blocked, cell = _blocked_cells(terrain, half_width)
    ny, nx = blocked.shape

    def idx(pose):
        return (
            min(max(int(round(pose[1] / cell)), 0), ny - 1),
            min(max(int(round(pose[0] / cell)), 0), nx - 1),
        )

    a, g = idx(start_pose), idx(goal_pose)
    if blocked[g]:
        return False
    # A 4-connected flood fill from the start, one ring per pass, stopped at the goal.
    seen = np.zeros_like(blocked)
    seen[a] = True
    frontier = seen.copy()
    free = ~blocked
    while frontier.any():
        nxt = np.zeros_like(frontier)
        nxt[1:, :] |= frontier[:-1, :]
        nxt[:-1, :] |= frontier[1:, :]
        nxt[:, 1:] |= frontier[:, :-1]
        nxt[:, :-1] |= frontier[:, 1:]
        frontier = nxt & free & ~seen
        seen |= frontier
        if seen[g]:
            return True
    return bool(seen[g])
