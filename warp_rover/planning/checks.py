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
from ..vehicle.placement import Placer
from .segments import Segment, sample_segments

__all__ = ["geometric_check", "goal_connected", "roughness"]

# Fewer wheels than this on the ground is a lifted wheel: a rigid chassis on three axles
# rests on at least two of them, so this only happens past a roll limit.
_MIN_WHEELS_ON = 4


def geometric_check(
    placer: Placer, params: PlannerParams, candidates: list[list[Segment]]
) -> list[str]:
    """For each candidate (a list of segments): '' when the rover placed every 0.25 m
    along it passes, else the reason it fails. All candidates are placed in one batch."""
    p = params
    samples = [sample_segments(c, 0.25)[1:] for c in candidates]
    counts = [len(s) for s in samples]
    pl = placer.place(np.concatenate(samples))
    out = []
    k = 0
    tilt_max = math.radians(p.static_tilt_max_deg)
    for n in counts:
        sl = slice(k, k + n)
        k += n
        reason = ""
        if not pl.inside[sl].all():
            reason = "outside the map"
        elif pl.keep_out[sl].any():
            reason = "keep-out zone"
        elif (np.abs(pl.roll[sl]) > tilt_max).any() or (np.abs(pl.pitch[sl]) > tilt_max).any():
            reason = "static tilt"
        elif (pl.stability_deg[sl] < p.min_stability_deg).any():
            reason = "tip-over margin"
        elif (pl.clearance[sl] < p.min_clearance).any():
            reason = "ground clearance"
        elif (pl.wheels_on[sl] < _MIN_WHEELS_ON).any():
            reason = "fewer than four wheels on the ground"
        out.append(reason)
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
