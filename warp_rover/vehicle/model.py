"""The rover's physical model: bodies, inertias and the joint connector network.

Body order (used by every kernel and output): 0 chassis; 1..3 axles front, middle, rear;
4..9 wheels FL, FR, ML, MR, RL, RR. The chassis frame has x forward, y left, z up; the
axle line lies ``chassis_height`` below the chassis centre.

Suspension: the two point pairs of each axle pivot are soft along the chassis z axis
(``suspension_stiffness`` per point, ``suspension_travel`` each way, preloaded so the
chassis sits at zero deflection at rest), stiff in the other directions. With
``bogie`` (the default) the middle and rear axles hang from a balance beam: their pivots
carry equal forces, set by the beam pivot's deflection, and their height difference is
free up to ``bogie_travel`` each way (``kernels.bodies``).

Connector gains and the time step: each rotoid joint is two point pairs ``pair_spacing``
apart on its axis, tied by spring–dampers of stiffness k = ``joint_stiffness`` and damping
c = ``joint_damping``. The stiffest mode is a wheel (8 kg) against its axle (15 kg):
ω = sqrt(2k / m_red) with m_red = 5.2 kg, 392 rad/s at k = 4e5 N/m, so ω·dt = 0.59 at the
default dt = 1.5 ms, well inside semi-implicit Euler's stability limit of 2 (2 ms
diverges once the contacts and the GRIP springs add their stiffness). Explicit damping
must also stay small against the smallest inertias: c·dt / m_red < 0.1 here, and each
axle carries ``axle_armature`` about its own axis for the same reason. Under a nominal
wheel load of 446 N the two pairs of a wheel joint stretch by 446 / (2k) = 0.56 mm
(0.46 mm measured), inside the 2 mm bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import VehicleParams

__all__ = [
    "BODY_NAMES",
    "GRAVITY",
    "WHEEL_NAMES",
    "VehicleModel",
    "build_vehicle",
]

GRAVITY = 9.81
"""Gravitational acceleration [m/s²], along -z (the simulator, placement and rest state
use this one value)."""

BODY_NAMES = (
    "chassis",
    "axle_front",
    "axle_middle",
    "axle_rear",
    "wheel_fl",
    "wheel_fr",
    "wheel_ml",
    "wheel_mr",
    "wheel_rl",
    "wheel_rr",
)
WHEEL_NAMES = ("FL", "FR", "ML", "MR", "RL", "RR")


@dataclass
class VehicleModel:
    """Static arrays of the rover, in SI units.

    Attributes:
        params: the parameter set it was built from.
        body_mass: masses [kg], shape (10,).
        body_inertia: principal inertias about the body axes [kg·m²], shape (10, 3).
        body_offset: body origins in the chassis frame at zero joint angles [m], (10, 3).
        connector_a, connector_b: body indices of each point pair, shape (C,).
        connector_pa, connector_pb: the pair's points in each body's frame [m], (C, 3).
        pair_spacing: distance between the two pairs of a rotoid joint [m].
    """

    params: VehicleParams
    body_mass: np.ndarray
    body_inertia: np.ndarray
    body_offset: np.ndarray
    connector_a: np.ndarray
    connector_b: np.ndarray
    connector_pa: np.ndarray
    connector_pb: np.ndarray
    pair_spacing: float

    @property
    def total_mass(self) -> float:
        return float(self.body_mass.sum())

    @property
    def axle_x(self) -> np.ndarray:
        """x of the front, middle and rear axles in the chassis frame [m]."""
        return self.body_offset[1:4, 0].copy()

    @property
    def wheel_offset(self) -> np.ndarray:
        """Wheel centres in the chassis frame [m], shape (6, 3)."""
        return self.body_offset[4:].copy()

    def body_shapes(self) -> list[dict]:
        """Shapes for export, body-local and centred at each body origin."""
        p = self.params
        shapes = [{"kind": "box", "size": list(p.chassis_size)}]
        shapes += [
            {"kind": "cylinder", "radius": p.axle_radius, "height": p.axle_length, "axis": "Y"}
        ] * 3
        shapes += [
            {"kind": "cylinder", "radius": p.wheel_radius, "height": p.wheel_width, "axis": "Y"}
        ] * 6
        return shapes

    def com_height_above_axles(self) -> float:
        """Height of the centre of mass above the axle line [m]."""
        return float(
            (self.body_mass * (self.body_offset[:, 2] - self.body_offset[1, 2])).sum()
            / self.total_mass
        )

    def suspension_preload(self, gravity: float) -> float:
        """Force [N] each of the six axle pivot points carries at rest: the chassis
        weight shared equally, so the suspension sits at zero deflection."""
        return float(self.params.chassis_mass * gravity / 6.0)

    def static_tip_angle_deg(self) -> float:
        """Side-slope angle at which the rover tips over statically on rigid ground."""
        # The rover pivots on the outer rims of its downhill wheels.
        h = self.params.wheel_radius + self.com_height_above_axles()
        return math.degrees(math.atan2(0.5 * (self.params.track + self.params.wheel_width), h))

    def static_pitch_tip_angle_deg(self) -> float:
        """Slope angle along the heading at which the rover tips over statically on rigid
        ground: it pivots on the contact line of its downhill (end) axle, half the
        wheelbase from the centre of mass, which sits h = wheel radius + CoM height above
        the axles over the ground (CoM assumed over the middle axle)."""
        h = self.params.wheel_radius + self.com_height_above_axles()
        return math.degrees(math.atan2(self.params.axle_spacing, h))


def _box_inertia(m, sx, sy, sz):
    return m / 12.0 * np.array([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy])


def _cylinder_y_inertia(m, r, h):
    """Solid cylinder with its axis along y."""
    across = m * (3.0 * r * r + h * h) / 12.0
    return np.array([across, 0.5 * m * r * r, across])


def build_vehicle(params: VehicleParams) -> VehicleModel:
    p = params
    h = p.chassis_height
    ax = np.array([p.axle_spacing, 0.0, -p.axle_spacing])
    half = 0.5 * p.track
    mass = [p.chassis_mass] + [p.axle_mass] * 3 + [p.wheel_mass] * 6
    inertia = [_box_inertia(p.chassis_mass, *p.chassis_size)]
    axle = _cylinder_y_inertia(p.axle_mass, p.axle_radius, p.axle_length)
    axle[1] += p.axle_armature
    inertia += [axle] * 3
    inertia += [_cylinder_y_inertia(p.wheel_mass, p.wheel_radius, p.wheel_width)] * 6
    offset = [np.zeros(3)] + [np.array([x, 0.0, -h]) for x in ax]
    for x in ax:
        offset += [np.array([x, half, -h]), np.array([x, -half, -h])]
    offset = np.array(offset)

    # Roll joints: point pairs 0.6 m apart along x, so a braked axle barely pitches under
    # its brake torque (axle pitch stiffness 7.2e4 N·m/rad, against 8e3 at the 0.2 m of a
    # first sizing).
    pair = min(0.6, 0.5 * p.chassis_size[0])
    wheel_pair = p.wheel_width  # wheel joints: pairs one wheel width apart along y
    ca, cb, pa, pb = [], [], [], []
    for k in range(3):  # chassis (a) – axle (b), rotoid about the chassis x axis
        for s in (-0.5, 0.5):
            ca.append(0)
            cb.append(1 + k)
            pa.append(offset[1 + k] + np.array([s * pair, 0.0, 0.0]))
            pb.append(np.array([s * pair, 0.0, 0.0]))
    for w in range(6):  # axle (a) – wheel (b), rotoid about the axle y axis
        axle = 1 + w // 2
        rel = offset[4 + w] - offset[axle]
        for s in (-0.5, 0.5):
            ca.append(axle)
            cb.append(4 + w)
            pa.append(rel + np.array([0.0, s * wheel_pair, 0.0]))
            pb.append(np.array([0.0, s * wheel_pair, 0.0]))
    return VehicleModel(
        params=p,
        body_mass=np.array(mass, dtype=np.float64),
        body_inertia=np.array(inertia, dtype=np.float64),
        body_offset=offset,
        connector_a=np.array(ca, dtype=np.int32),
        connector_b=np.array(cb, dtype=np.int32),
        connector_pa=np.array(pa, dtype=np.float64),
        connector_pb=np.array(pb, dtype=np.float64),
        pair_spacing=pair,
    )
