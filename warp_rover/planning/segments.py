"""Nominal segments and edges: the geometric motions the physical level tracks.

A :class:`Segment` is an arc or a straight from a vehicle pose, forwards or in reverse,
or a pivot (a turn on the spot by a signed angle, ``Segment.pivot``); an :class:`Edge` is
a stored full state and the segments to track from it. Analytic paths (Dubins,
Reeds–Shepp) become segments with :func:`path_segments`.

The TRACK program's encoding (``Segment.as_tuple``, ``seg_shape`` in the kernels) is
(κ, length, direction ±1) for an arc or straight and (Δψ, 0, 0) for a pivot: direction 0
marks the pivot, whose κ slot holds the turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vehicle.state import VehicleState
from .dubins import NominalPath, advance_pose

__all__ = [
    "MAX_SEGMENT_TURN",
    "PIVOT",
    "Edge",
    "Segment",
    "nominal_duration",
    "path_segments",
    "pivot_time",
    "sample_segments",
    "segment_end",
]


PIVOT = 0
"""``Segment.direction`` of a pivot (a turn on the spot)."""


@dataclass(frozen=True)
class Segment:
    """A nominal segment: from vehicle pose ``start`` (x [m], y [m], θ [rad]), travel
    ``length`` [m] along a circle of curvature ``kappa`` [1/m] (dθ/ds, 0 for a
    straight), forwards (``direction`` +1) or in reverse (-1); or, with ``direction``
    ``PIVOT`` (0), turn on the spot by ``turn`` [rad] (signed, counter-clockwise
    positive; length and κ 0)."""

    start: tuple[float, float, float]
    kappa: float
    length: float
    direction: int = 1
    turn: float = 0.0

    @classmethod
    def pivot(cls, start, turn: float) -> Segment:
        """A turn on the spot by ``turn`` [rad] at vehicle pose ``start``."""
        return cls(tuple(float(v) for v in start), 0.0, 0.0, PIVOT, float(turn))

    @property
    def is_pivot(self) -> bool:
        return self.direction == PIVOT

    @property
    def kind(self) -> str:
        """ "pivot", "straight" or "arc" (plan.json's segment kind)."""
        if self.is_pivot:
            return "pivot"
        return "straight" if abs(self.kappa) < 1e-9 else "arc"

    def as_tuple(self):
        """(start, κ, length, direction) as the TRACK program encodes it: a pivot is
        (start, Δψ, 0, 0)."""
        if self.is_pivot:
            return (tuple(self.start), self.turn, 0.0, PIVOT)
        return (tuple(self.start), self.kappa, self.length, self.direction)


@dataclass
class Edge:
    """A candidate motion: from ``state`` along ``segments`` to the last segment's end."""

    state: VehicleState
    segments: list[Segment]


def segment_end(seg: Segment) -> tuple[float, float, float]:
    """Vehicle pose (x [m], y [m], θ [rad]) at the end of a segment."""
    if seg.is_pivot:
        x, y, th = seg.start
        return (float(x), float(y), float(th + seg.turn))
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


# A pivot is sampled every this much turn [rad]: the wheels' outer corners, 1.15 m from
# the chassis centre, sweep 0.18 m between two samples, under the corridor's 0.4 m margin.
PIVOT_SAMPLE_TURN = math.radians(9.0)


def sample_segments(segments, ds: float = 0.1) -> np.ndarray:
    """Vehicle poses every ``ds`` [m] along the segments, (N, 3), both ends included; a
    pivot every ``PIVOT_SAMPLE_TURN`` of its turn, all at its position (the footprints
    sweep the rover's disc)."""
    out = []
    for seg in segments:
        if seg.is_pivot:
            n = max(2, int(math.ceil(abs(seg.turn) / PIVOT_SAMPLE_TURN)) + 1)
            x, y, th = seg.start
            heading = th + np.linspace(0.0, seg.turn, n)
            out.append(np.stack([np.full(n, x), np.full(n, y), heading], axis=-1))
            continue
        n = max(2, int(math.ceil(seg.length / ds)) + 1)
        travel = np.linspace(0.0, seg.length, n) * seg.direction
        out.append(np.stack(advance_pose(*seg.start, seg.kappa, travel), axis=-1))
    return np.concatenate(out).reshape(-1, 3) if out else np.zeros((0, 3))


def pivot_time(turn: float, rate: float, accel: float) -> float:
    """Time [s] of a turn on the spot by ``turn`` [rad] at yaw ``rate`` [rad/s], ramped
    at ``accel`` [rad/s²] from rest and back to rest (the TRACK program's reference)."""
    a = abs(turn)
    if a * accel >= rate * rate:
        return a / rate + rate / accel
    return 2.0 * math.sqrt(a / accel)


def nominal_duration(
    segments, cruise: float, accel: float, *, pivot_rate: float = 0.4, pivot_accel: float = 1.0
) -> float:
    """Time [s] to drive the segments at the ``cruise`` speed [m/s], with the ramp from
    rest at ``accel`` [m/s²], plus each pivot's ``pivot_time`` at ``pivot_rate``
    [rad/s] and ``pivot_accel`` [rad/s²]."""
    length = sum(s.length for s in segments)
    pivots = sum(pivot_time(s.turn, pivot_rate, pivot_accel) for s in segments if s.is_pivot)
    if length <= 0.0:
        return pivots
    return length / cruise + cruise / (2.0 * accel) + pivots
