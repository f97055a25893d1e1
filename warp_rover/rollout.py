"""Batched edge rollouts: the physical planning level.

``rollout_edges`` takes B candidate edges, each a stored full simulated state and a
nominal path to a sub-goal (one or more segments: arcs and straights, forward or
reverse), gathers each edge's corridor particles (the swept wheel footprints plus a
margin), resets the contact automata, and simulates all of them in one batch split over
the host threads. Each rollout ends on success (inside the sub-goal's neighbourhood) or
on the first failure: ``slip``, ``tipover``, ``contact_lost``, ``diverged`` or
``timeout``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dubins import advance_pose
from .simulator import RolloutResult, RolloutSpec
from .state import VehicleState

__all__ = [
    "Edge",
    "Segment",
    "edge_corridor",
    "nominal_duration",
    "rollout_edges",
    "sample_segments",
    "segment_end",
]


@dataclass(frozen=True)
class Segment:
    """A nominal segment: from vehicle pose ``start`` (x, y, θ), travel ``length`` [m]
    along a circle of curvature ``kappa`` [1/m] (dθ/ds, 0 for a straight), forwards
    (``direction`` +1) or in reverse (-1)."""

    start: tuple[float, float, float]
    kappa: float
    length: float
    direction: int = 1

    def as_tuple(self):
        return (tuple(self.start), self.kappa, self.length, self.direction)


@dataclass
class Edge:
    """A candidate motion: from ``state`` along ``segments`` to the last segment's end."""

    state: VehicleState
    segments: list[Segment]


def segment_end(seg: Segment) -> tuple[float, float, float]:
    x, y, th = advance_pose(*seg.start, seg.kappa, seg.length * seg.direction)
    return (float(x), float(y), float(th))


def sample_segments(segments, ds: float = 0.1) -> np.ndarray:
    """Vehicle poses every ``ds`` [m] along the segments, (N, 3), both ends included."""
    out = []
    for seg in segments:
        n = max(2, int(math.ceil(seg.length / ds)) + 1)
        travel = np.linspace(0.0, seg.length, n) * seg.direction
        out.append(np.stack(advance_pose(*seg.start, seg.kappa, travel), axis=-1))
    return np.concatenate(out).reshape(-1, 3) if out else np.zeros((0, 3))


def nominal_duration(segments, cruise: float, accel: float = 1.0) -> float:
    """Time [s] to drive the segments at the cruise speed, with the ramp from rest."""
    length = sum(s.length for s in segments)
    return length / cruise + cruise / (2.0 * accel)


def edge_corridor(world, segments, margin: float | None = None) -> np.ndarray:
    """Particles the wheels can reach along the segments, widened by ``margin`` [m]
    (default: the slip threshold d_max plus 0.1 m, so a rover that drifts up to the
    failure limit still rolls on integrated particles)."""
    if margin is None:
        margin = world.scene.planner.d_max + 0.1
    return world.footprint_corridor(sample_segments(segments, 0.1), margin)


def edge_spec(world, edge: Edge, *, record: bool = True) -> RolloutSpec:
    p = world.scene.planner
    cruise = min(p.cruise_speed, world.vehicle.params.max_speed)
    limit = p.timeout_factor * nominal_duration(edge.segments, cruise) + 1.0
    return RolloutSpec(
        state=edge.state,
        mode="track",
        duration=limit,
        corridor=edge_corridor(world, edge.segments),
        segments=[s.as_tuple() for s in edge.segments],
        tilt_limit_deg=p.max_tilt_deg,
        check_contact=True,
    )


def rollout_edges(
    world, edges: list[Edge], *, batch_size: int | None = None
) -> list[RolloutResult]:
    """Simulate every edge; results in order. See the module docstring."""
    specs = [edge_spec(world, e) for e in edges]
    return world.simulator.run(specs, batch_size=batch_size)
