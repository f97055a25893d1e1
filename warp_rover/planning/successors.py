"""Successors of a node: the motion primitives, the analytic (Dubins) shot at the goal, and
the lattice cell a pose falls in.

The primitives are circular arcs and straights of curvature {-κmax, -κmax/2, 0, κmax/2,
κmax} (κmax = 1 / ``min_turn_radius``) over ``primitive_length``, forwards or in reverse,
started from the node's pose. The lattice only decides which nodes count as the same cell
(``best_g``, duplicate pruning); successors start from the simulated pose, off the lattice.
"""

from __future__ import annotations

import math

from ..params import PlannerParams
from .dubins import dubins_shortest
from .segments import Segment, path_segments
from .types import Candidate, Node

__all__ = ["SHOT", "analytic_shot", "dubins_segments", "lattice_key", "primitives"]

SHOT = "shot:dubins"
"""The primitive name of an analytic shot in plan.json."""

# Curvatures of the primitives as fractions of κmax, in the order they are tried (the
# order of the candidates in a batch, and so of the edges in plan.json).
_CURVATURE_FRACTIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)


def lattice_key(pose, params: PlannerParams) -> tuple[int, int, int]:
    """The lattice cell of vehicle pose ``pose`` (x [m], y [m], θ [rad]): x and y in
    ``cell_size`` squares, θ in ``heading_bins`` bins centred on multiples of the bin."""
    cs = params.cell_size
    heading_bin = 2 * math.pi / params.heading_bins
    return (
        int(math.floor(pose[0] / cs)),
        int(math.floor(pose[1] / cs)),
        int(round(pose[2] / heading_bin)) % params.heading_bins,
    )


def primitives(node: Node, direction: int, params: PlannerParams) -> list[Candidate]:
    """The five arcs and straights from ``node``, forwards (``direction`` +1) or in
    reverse (-1)."""
    kmax = 1.0 / params.min_turn_radius
    L = params.primitive_length
    out = []
    for f in _CURVATURE_FRACTIONS:
        k = f * kmax
        name = f"{'fwd' if direction > 0 else 'rev'} k={k:+.3f} L={L:g}"
        out.append(
            Candidate(node, [Segment(tuple(node.pose), k, L, direction)], name, direction < 0)
        )
    return out


def dubins_segments(
    start, goal, min_turn_radius: float, *, csc_only: bool = False
) -> list[Segment]:
    """The shortest Dubins path from pose ``start`` to pose ``goal`` (x [m], y [m],
    θ [rad]) with turning radius ``min_turn_radius`` [m], as segments; with ``csc_only``
    the shortest arc-straight-arc path (the form of the controller's re-hypothesis)."""
    path = dubins_shortest(tuple(start), tuple(goal), min_turn_radius, csc_only=csc_only)
    return path_segments(start, path)


def analytic_shot(node: Node, goal, min_turn_radius: float) -> Candidate | None:
    """The Dubins shot from ``node`` to the ``goal`` pose, as in Hybrid A*; None when the
    node already is at the goal pose (the path has no length)."""
    segs = dubins_segments(node.pose, goal, min_turn_radius)
    return Candidate(node, segs, SHOT, False) if segs else None
