"""Whether a start or goal pose lies on the map: a pose off the map is bad input.

A goal must have its centre on the map. A start must also have the rover's whole
footprint (chassis and wheels, as the placement kernel samples it) at least
:data:`MAP_MARGIN_M` inside the map: the planner's geometric check refuses every motion
from a start that is not, and a rover released there falls off the map's edge. Both are
plain numpy on the map's extent, so the CLI checks them before any kernel loads when the
scene file gives the extent, and again on the built map.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..params import VehicleParams

__all__ = ["MAP_MARGIN_M", "footprint_corners", "require_on_map"]

#: How far inside the map the start's footprint must lie [m] (the placement's margin).
MAP_MARGIN_M = 0.3


def footprint_corners(pose, vehicle: VehicleParams) -> np.ndarray:
    """Corners (4, 2) [m] of the rover's footprint at ``pose`` = (x, y, θ [rad]): the
    chassis length plus a wheel radius at each end, the track plus a wheel width."""
    half_l = 0.5 * vehicle.chassis_size[0] + vehicle.wheel_radius
    half_w = 0.5 * vehicle.track + 0.5 * vehicle.wheel_width
    c, s = math.cos(pose[2]), math.sin(pose[2])
    u = np.array([-half_l, half_l, half_l, -half_l])
    v = np.array([-half_w, -half_w, half_w, half_w])
    return np.stack([pose[0] + c * u - s * v, pose[1] + s * u + c * v], axis=-1)


def require_on_map(
    file: str,
    key: str,
    pose,
    extent: tuple[float, float],
    *,
    vehicle: VehicleParams | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> None:
    """Raise :class:`InputError` naming ``file`` and ``key`` unless the (x, y) [m] of
    ``pose`` lies on the map of ``extent`` (width, height) [m] from ``origin``; with
    ``vehicle``, unless the rover's footprint at ``pose`` (heading in radians) also lies
    :data:`MAP_MARGIN_M` inside it."""
    w, h = extent
    x, y = pose[0] - origin[0], pose[1] - origin[1]
    if not (0.0 <= x <= w and 0.0 <= y <= h):
        raise InputError(
            f"{file}: {key}: expected a pose inside the map "
            f"(0 <= x <= {w:g}, 0 <= y <= {h:g}), got [{pose[0]:.6g}, {pose[1]:.6g}]"
        )
    if vehicle is None:
        return
    corners = footprint_corners((x, y, pose[2]), vehicle)
    m = MAP_MARGIN_M
    if corners.min() < m or corners[:, 0].max() > w - m or corners[:, 1].max() > h - m:
        raise InputError(
            f"{file}: {key}: expected a start where the rover's footprint lies {m:g} m inside "
            f"the map (0 <= x <= {w:g}, 0 <= y <= {h:g}), got [{pose[0]:.6g}, {pose[1]:.6g}, "
            f"{math.degrees(pose[2]):.6g} deg], whose footprint reaches "
            f"x {corners[:, 0].min():.2f}..{corners[:, 0].max():.2f}, "
            f"y {corners[:, 1].min():.2f}..{corners[:, 1].max():.2f}"
        )
