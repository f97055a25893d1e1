"""Nominal segments and edges: the geometric motions the physical level tracks.

A :class:`Segment` is an arc or a straight from a vehicle pose, forwards or in reverse;
an :class:`Edge` is a stored full state and the segments to track from it. Analytic paths
(Dubins, Reeds–Shepp) become segments with :func:`path_segments`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vehicle.state import VehicleState
from .dubins import NominalPath, advance_pose

__all__ = [
    "MAX_SEGMENT_TURN",
    "Edge",
    "Segment",
    "nominal_duration",
    "path_segments",
    "sample_segments",
    "segment_end",
]


@dataclass(frozen=True)
class Segment:
    """A nominal segment: from vehicle pose ``start`` (x [m], y [m], θ [rad]), travel
    ``length`` [m] along a circle of curvature ``kappa`` [1/m] (dθ/ds, 0 for a
    straight), forwards (``direction`` +1) or in reverse (-1)."""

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
    """Vehicle pose (x [m], y [m], θ [rad]) at the end of a segment."""
    x, y, th = advance_pose(*seg.start, seg.kappa, seg.length * seg.direction)
    return (float(x), float(y), float(th))


# The longest turn of one tracked segment [rad]: the TRACK controller fails an arc of
# more than half a circle at its first step (its projection on the arc is ambiguous), so
# analytic paths are cut into arcs of at most a quarter circle.
MAX_SEGMENT_TURN = 0.5 * math.pi


def path_segments(start, path: NominalPath) -> list[Segment]:
    """The pieces of an analytic path from pose ``start``, chained end to start; pieces
    shorter than 1 µm are dropped, and an arc turning more than ``MAX_SEGMENT_TURN`` is
    cut into equal arcs that do not. Reverse pieces (negative ``direction`` of a
    Reeds–Shepp piece) keep their direction."""
    segs: list[Segment] = []
    cur = tuple(start)
    for piece in path.segments:
        if piece.length < 1e-6:
            continue
        turn = abs(piece.curvature) * piece.length
        n = max(1, int(math.ceil(turn / MAX_SEGMENT_TURN - 1e-9)))
        for _ in range(n):
            seg = Segment(cur, piece.curvature, piece.length / n, piece.direction)
            segs.append(seg)
            cur = segment_end(seg)
    return segs


def sample_segments(segments, ds: float = 0.1) -> np.ndarray:
    """Vehicle poses every ``ds`` [m] along the segments, (N, 3), both ends included."""
    out = []
    for seg in segments:
        n = max(2, int(math.ceil(seg.length / ds)) + 1)
        travel = np.linspace(0.0, seg.length, n) * seg.direction
        out.append(np.stack(advance_pose(*seg.start, seg.kappa, travel), axis=-1))
    return np.concatenate(out).reshape(-1, 3) if out else np.zeros((0, 3))


def nominal_duration(segments, cruise: float, accel: float) -> float:
    """Time [s] to drive the segments at the ``cruise`` speed [m/s], with the ramp from
    rest at ``accel`` [m/s²]."""
    length = sum(s.length for s in segments)
    return length / cruise + cruise / (2.0 * accel)
