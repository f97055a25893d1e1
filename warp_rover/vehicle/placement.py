"""Geometric placement of the rover on the terrain, for many configurations at once.

``Placer(terrain, vehicle).place(configs)`` runs ``kernels.placement.place_configurations``
over an array of q = (x, y, θ) and returns the full configuration Q of each (chassis pose,
axle roll angles) with the geometric safety measures the planner filters on. ``body_poses`` turns a
placement into the poses of all ten bodies, the rover's initial simulated state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels import placement as kp
from .quat import quat_mul, quat_rotate, roll_pitch

__all__ = ["Placement", "Placer", "body_poses", "place"]


@dataclass
class Placement:
    """Placed configurations; arrays over N configurations.

    Attributes:
        chassis_x: chassis centre [m], (N, 3).
        chassis_q: chassis orientation (x, y, z, w), (N, 4).
        axle_roll: roll of each axle relative to the chassis [rad], (N, 3).
        roll, pitch: chassis roll and nose-up pitch [rad], (N,).
        stability_deg: force-angle stability margin [deg], (N,).
        clearance: chassis ground clearance [m], (N,).
        wheel_gap: largest gap between a wheel and the ground [m], (N,).
        wheels_on: wheels within 5 cm of the ground (N,); a rigid chassis on three axles
            always rests on at least two of them, so below 4 only past a roll limit.
        inside: footprint inside the map, (N,) bool.
        keep_out: footprint touches a keep-out zone, (N,) bool.
    """

    chassis_x: np.ndarray
    chassis_q: np.ndarray
    axle_roll: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    stability_deg: np.ndarray
    clearance: np.ndarray
    wheel_gap: np.ndarray
    wheels_on: np.ndarray
    inside: np.ndarray
    keep_out: np.ndarray


class Placer:
    """Runs the placement kernel against one terrain and vehicle (arrays kept on device)."""

    def __init__(self, terrain, vehicle, *, device: str = "cpu", map_margin: float = 0.3):
        self.device = device
        hf = terrain.heightfield
        self.heights = wp.array(hf.heights.astype(np.float32), dtype=float, device=device)
        self.keep = wp.array(terrain.keep_out.astype(np.int32), dtype=wp.int32, device=device)
        self.mass = wp.array(vehicle.body_mass.astype(np.float32), dtype=float, device=device)
        self.offset = wp.array(vehicle.body_offset.astype(np.float32), dtype=wp.vec3, device=device)
        p = vehicle.params
        self.params = kp.PlacementParams()
        self.params.spacing = float(hf.spacing)
        self.params.chassis_size = wp.vec3(*p.chassis_size)
        self.params.wheel_radius = float(p.wheel_radius)
        self.params.wheel_half_width = 0.5 * float(p.wheel_width)
        self.params.roll_limit = math.radians(p.roll_limit_deg)
        self.params.susp_travel = float(p.suspension_travel)
        self.params.map_margin = float(map_margin)

    def place(self, configs: np.ndarray) -> Placement:
        configs = np.asarray(configs, dtype=np.float32).reshape(-1, 3)
        n = len(configs)
        d = self.device
        cfg = wp.array(configs, dtype=wp.vec3, device=d)
        outs = [
            wp.empty(n, dtype=wp.vec3, device=d),
            wp.empty(n, dtype=wp.quat, device=d),
            wp.empty(n, dtype=wp.vec3, device=d),
            wp.empty(n, dtype=float, device=d),
            wp.empty(n, dtype=float, device=d),
            wp.empty(n, dtype=float, device=d),
            wp.empty(n, dtype=wp.int32, device=d),
            wp.empty(n, dtype=wp.int32, device=d),
            wp.empty(n, dtype=wp.int32, device=d),
        ]
        if n:
            wp.launch(
                kp.place_configurations,
                dim=n,
                inputs=[self.params, self.heights, self.keep, self.mass, self.offset, cfg],
                outputs=outs,
                device=d,
            )
        x, q, axle, stab, clear, gap, on, inside, keep = (
            o.numpy().astype(np.float64) for o in outs
        )
        roll, pitch = roll_pitch(q)
        return Placement(
            chassis_x=x,
            chassis_q=q,
            axle_roll=axle,
            roll=roll,
            pitch=pitch,
            stability_deg=stab,
            clearance=clear,
            wheel_gap=gap,
            wheels_on=on.astype(np.int64),
            inside=inside.astype(bool),
            keep_out=keep.astype(bool),
        )


def place(terrain, vehicle, configs: np.ndarray, *, device: str = "cpu") -> Placement:
    """Place the rover at each configuration (N, 3) = (x [m], y [m], θ [rad])."""
    return Placer(terrain, vehicle, device=device).place(configs)


def body_poses(vehicle, placement: Placement, *, lift: float = 0.0) -> np.ndarray:
    """Poses of the ten bodies, (N, 10, 7) as (x, y, z, qx, qy, qz, qw).

    Axles carry their relative roll; wheels share their axle's orientation (zero spin
    angle). ``lift`` [m] raises the whole rover, e.g. to drop it onto the terrain.
    """
    n = len(placement.chassis_x)
    qc = placement.chassis_q
    xc = placement.chassis_x + np.array([0.0, 0.0, lift])
    out = np.zeros((n, 10, 7))
    out[:, 0, :3] = xc
    out[:, 0, 3:] = qc
    off = vehicle.body_offset
    for k in range(3):
        half = 0.5 * placement.axle_roll[:, k]
        qrel = np.stack([np.sin(half), 0 * half, 0 * half, np.cos(half)], axis=-1)
        qa = quat_mul(qc, qrel)
        xa = xc + quat_rotate(qc, off[1 + k])
        out[:, 1 + k, :3] = xa
        out[:, 1 + k, 3:] = qa
        for side in range(2):
            w = 2 * k + side
            rel = off[4 + w] - off[1 + k]
            out[:, 4 + w, :3] = xa + quat_rotate(qa, rel)
            out[:, 4 + w, 3:] = qa
    return out
