"""Batched edge rollouts: the physical planning level.

``rollout_edges`` takes B candidate edges, each a stored full simulated state and a
nominal path to a sub-goal (one or more segments: arcs and straights, forward or
reverse), gathers each edge's corridor particles (the swept wheel footprints plus a
margin), resets the contact automata, and simulates all of them in one batch split over
the host threads. Each rollout ends on success (inside the sub-goal's neighbourhood) or
on the first failure: ``slip``, ``tipover`` (the rover really tips), ``tilt_limit`` (roll
or pitch past the planner's ``max_tilt_deg``), ``contact_lost``, ``diverged`` or
``timeout``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..params import cruise_speed
from ..sim.types import RolloutResult, RolloutSpec
from .segments import Edge, nominal_duration, sample_segments

if TYPE_CHECKING:
    from ..world import World

__all__ = ["edge_corridor", "edge_spec", "rollout_edges"]


def edge_corridor(world: World, segments, margin: float | None = None) -> np.ndarray:
    """Particles the wheels can reach along the segments, widened by ``margin`` [m]
    (default: the slip threshold d_max plus 0.1 m, so a rover that drifts up to the
    failure limit still rolls on integrated particles)."""
    if margin is None:
        margin = world.scene.planner.d_max + 0.1
    return world.footprint_corridor(sample_segments(segments, 0.1), margin)


def edge_spec(world: World, edge: Edge, *, slack_s: float = 1.0) -> RolloutSpec:
    """The TRACK rollout of an edge: its corridor, the planner's failure limits, and a
    time limit of ``timeout_factor`` × the nominal duration plus ``slack_s`` [s]."""
    p = world.scene.planner
    cruise = cruise_speed(p, world.vehicle.params)
    nominal = nominal_duration(edge.segments, cruise, world.simulator.gains.accel)
    return RolloutSpec(
        state=edge.state,
        mode="track",
        duration=p.timeout_factor * nominal + slack_s,
        corridor=edge_corridor(world, edge.segments),
        segments=[s.as_tuple() for s in edge.segments],
        tilt_limit_deg=p.max_tilt_deg,
        check_contact=True,
    )


def rollout_edges(
    world: World, edges: list[Edge], *, batch_size: int | None = None
) -> list[RolloutResult]:
    """Simulate every edge; results in order. See the module docstring."""
    specs = [edge_spec(world, e) for e in edges]
    return world.simulator.run(specs, batch_size=batch_size)
