"""The full simulated state of one rover, as stored in an A* node.

Poses and velocities of all ten bodies, the motor controllers' internal state, and the
state of the soil under the wheels (particle displacements and the contact automaton),
so an edge that starts from a stored state continues the motion that ended there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .placement import Placer, body_poses
from .quat import quat_heading

__all__ = ["VehicleState", "rest_state"]


@dataclass
class VehicleState:
    """Attributes:
    body_x: body positions [m], (10, 3).
    body_quat: body orientations (x, y, z, w), (10, 4).
    body_v: linear velocities [m/s], (10, 3).
    body_w: angular velocities [rad/s], world frame, (10, 3).
    wheel_angle_error: motor PD angle error [rad], (6,).
    yaw_int: yaw-rate PI integrator [rad/s].
    speed_ref: reference speed of the tracking controller [m/s].
    particle_gid, particle_q, particle_qd: soil particles near the wheels (ids, positions
        [m] (n, 3), velocities [m/s] (n, 3)); others are at rest.
    contact_state, contact_delta, contact_owner: automaton state (n,), grip
        displacement [m] (n, 3) and the wheel (0..5) that holds each of those contacts.
    """

    body_x: np.ndarray
    body_quat: np.ndarray
    body_v: np.ndarray
    body_w: np.ndarray
    wheel_angle_error: np.ndarray = field(default_factory=lambda: np.zeros(6))
    yaw_int: float = 0.0
    speed_ref: float = 0.0
    particle_gid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    particle_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    particle_qd: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_state: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    contact_delta: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_owner: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad]) of the chassis."""
        return (
            float(self.body_x[0, 0]),
            float(self.body_x[0, 1]),
            float(quat_heading(self.body_quat[0])),
        )

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.body_v[0]))

    def copy(self) -> VehicleState:
        return VehicleState(**{k: np.copy(v) for k, v in self.__dict__.items()})


def rest_state(terrain, vehicle, pose, *, lift: float = 0.0, placer: Placer | None = None):
    """The rover placed at ``pose`` = (x, y, θ) on the terrain, at rest.

    The placement is on the true surface; the sphere envelope lies up to the covering
    error below it, so the rover settles by a few millimetres when simulated.
    """
    placer = placer or Placer(terrain, vehicle)
    pl = placer.place(np.asarray(pose, dtype=np.float64).reshape(1, 3))
    poses = body_poses(vehicle, pl, lift=lift)[0]
    z = np.zeros((10, 3))
    return VehicleState(poses[:, :3].copy(), poses[:, 3:].copy(), z.copy(), z.copy())
