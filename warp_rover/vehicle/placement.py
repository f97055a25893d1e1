"""Geometric placement of the rover on the terrain, for many configurations at once.

``Placer(terrain, vehicle).place(configs)`` runs ``kernels.placement.place_configurations``
over an array of q = (x, y, θ) and returns the full configuration Q of each (chassis pose,
axle roll angles) with the geometric safety measures the planner filters on.
``body_poses`` turns a placement into the poses of all ten bodies, the rover's initial
simulated state. The placement matches the contact model (``Placer(..., sim=)``): the
wheels touch with its slices and sink by their static compliance under the nominal load,
and the joints carry their static deflections, so a placed rover starts where it settles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels import placement as kp
from ..kernels.types import AXLE_COUNT, BODY_COUNT, FIRST_AXLE, FIRST_WHEEL, WHEEL_COUNT
from ..params import SimulationParams
from ..terrain.interp import bspline_weights
from .model import GRAVITY
from .quat import quat_mul, quat_rotate, roll_pitch

__all__ = ["Placement", "Placer", "body_poses", "place", "soil_compliance"]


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
        wheel_stretch: static stretch of the wheel joints under the nominal load [m],
            (N,): each wheel sits that far above its rigid position on its axle.
        susp_extension: static extension of the suspension [m], (N,): the axles sit that
            far below their rigid positions on the chassis (along the chassis z axis).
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
    wheel_stretch: np.ndarray | None = None
    susp_extension: np.ndarray | None = None


def soil_compliance(terrain, slices: int, half_width: float) -> float:
    """Static normal compliance [m/N] of the soil under one wheel whose load is shared
    equally by ``slices`` contact points across its width (``kernels.contact``).

    The load spreads to the nodes with B-spline weights, each node's anchor takes its
    share (the neighbour links, perpendicular to a normal displacement, add nothing to
    first order), and the surface at each slice sinks by the same weights. Averaged over
    the grid phase (it varies by about ±8%), for a wheel axis along a grid axis.
    """
    s = terrain.spacing
    offs = (2.0 * (np.arange(slices) + 0.5) / slices - 1.0) * half_width / s
    total = 0.0
    phases = np.linspace(0.0, 1.0, 16, endpoint=False)
    for px in phases:
        wx = bspline_weights(px)
        ax = float(wx @ wx)
        for py in phases:
            gy = py + offs
            j0 = np.floor(gy).astype(int)
            lo = j0.min() - 1
            rows = np.zeros((slices, j0.max() - lo + 3))
            for k in range(slices):
                rows[k, j0[k] - 1 - lo : j0[k] + 3 - lo] = bspline_weights(gy[k] - j0[k])
            a = rows @ rows.T  # Σ_k w_k(p_j) w_k(p_c) along y, for every pair of slices
            total += ax * a.sum() / slices**2
    return total / len(phases) ** 2 / terrain.anchor_ke


class Placer:
    """Runs the placement kernel against one terrain and vehicle (arrays kept on device).

    ``sim`` (default: the default simulation parameters) gives the contact model the
    placement matches: the slices across each wheel, and each wheel's static sink under
    its nominal load (contact and soil compliance), so a placed rover starts where it
    settles.
    """

    def __init__(
        self,
        terrain,
        vehicle,
        *,
        device: str = "cpu",
        map_margin: float = 0.3,
        sim: SimulationParams | None = None,
    ):
        sim = sim if sim is not None else SimulationParams()
        self.device = device
        # The map's height model at its own resolution (a DEM's cells), and the keep-out
        # zones rastered on the particle nodes of their bounding box.
        hf = terrain.heightfield
        self.heights = wp.array(hf.heights.astype(np.float32), dtype=float, device=device)
        keep, keep_origin = terrain.keep_out_raster()
        self.keep = wp.array(keep.astype(np.int32), dtype=wp.int32, device=device)
        self.mass = wp.array(vehicle.body_mass.astype(np.float32), dtype=float, device=device)
        self.offset = wp.array(vehicle.body_offset.astype(np.float32), dtype=wp.vec3, device=device)
        p = vehicle.params
        self.params = kp.PlacementParams()
        self.params.spacing = float(hf.spacing)
        self.params.origin = wp.vec2(float(hf.origin[0]), float(hf.origin[1]))
        # The particle grid's extent, as float32 products (nodes - 1) x spacing.
        f32 = np.float32
        self.params.map_size = wp.vec2(
            float(f32(terrain.nx - 1) * f32(terrain.spacing)),
            float(f32(terrain.ny - 1) * f32(terrain.spacing)),
        )
        self.params.node_spacing = float(terrain.spacing)
        self.params.node_count = wp.vec2i(int(terrain.nx), int(terrain.ny))
        self.params.keep_origin = wp.vec2i(int(keep_origin[0]), int(keep_origin[1]))
        self.params.chassis_size = wp.vec3(*p.chassis_size)
        self.params.wheel_radius = float(p.wheel_radius)
        self.params.wheel_half_width = 0.5 * float(p.wheel_width)
        self.params.roll_limit = math.radians(p.roll_limit_deg)
        self.params.susp_travel = float(p.suspension_travel)
        self.params.map_margin = float(map_margin)
        self.params.slices = int(sim.contact_slices)
        self.params.wheel_load = float(vehicle.total_mass * GRAVITY / WHEEL_COUNT)
        self.params.sink_per_newton = 1.0 / float(sim.contact_stiffness) + soil_compliance(
            terrain, int(sim.contact_slices), 0.5 * float(p.wheel_width)
        )
        self.params.joint_ke = float(p.joint_stiffness)
        self.params.susp_ke = float(p.suspension_stiffness)
        self.params.susp_preload = float(vehicle.suspension_preload(GRAVITY))
        # Host copies of the deflection gains (float64), for the deflections of place().
        self._wheel_load = float(vehicle.total_mass * GRAVITY / WHEEL_COUNT)
        self._joint_ke = float(p.joint_stiffness)
        self._susp_ke = float(p.suspension_stiffness)
        self._susp_preload = float(vehicle.suspension_preload(GRAVITY))
        self._susp_travel = float(p.suspension_travel)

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
        # The same static deflections as the kernel (from the chassis z axis).
        zc_up = quat_rotate(q, np.array([0.0, 0.0, 1.0]))[..., 2] if n else np.zeros(0)
        stretch = self._wheel_load * zc_up / (2.0 * self._joint_ke)
        ext = np.clip(
            self._susp_preload * (1.0 - zc_up) / self._susp_ke,
            -self._susp_travel,
            self._susp_travel,
        )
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
            wheel_stretch=stretch,
            susp_extension=ext,
        )


def place(
    terrain,
    vehicle,
    configs: np.ndarray,
    *,
    device: str = "cpu",
    sim: SimulationParams | None = None,
) -> Placement:
    """Place the rover at each configuration (N, 3) = (x [m], y [m], θ [rad])."""
    return Placer(terrain, vehicle, device=device, sim=sim).place(configs)


def body_poses(vehicle, placement: Placement, *, lift: float = 0.0) -> np.ndarray:
    """Poses of the ten bodies, (N, 10, 7) as (x, y, z, qx, qy, qz, qw).

    Axles carry their relative roll; wheels share their axle's orientation (zero spin
    angle). The joints carry the placement's static deflections (suspension extension,
    wheel-joint stretch), so the rover starts at rest under its own weight. ``lift`` [m]
    raises the whole rover, e.g. to drop it onto the terrain (then without deflections:
    it is unloaded).
    """
    n = len(placement.chassis_x)
    qc = placement.chassis_q
    xc = placement.chassis_x + np.array([0.0, 0.0, lift])
    out = np.zeros((n, BODY_COUNT, 7))
    out[:, 0, :3] = xc
    out[:, 0, 3:] = qc
    off = vehicle.body_offset
    ext = placement.susp_extension if placement.susp_extension is not None else np.zeros(n)
    stretch = placement.wheel_stretch if placement.wheel_stretch is not None else np.zeros(n)
    if lift > 0.0:
        ext, stretch = np.zeros(n), np.zeros(n)
    z = np.array([0.0, 0.0, 1.0])
    for k in range(AXLE_COUNT):
        half = 0.5 * placement.axle_roll[:, k]
        qrel = np.stack([np.sin(half), 0 * half, 0 * half, np.cos(half)], axis=-1)
        qa = quat_mul(qc, qrel)
        xa = xc + quat_rotate(qc, off[FIRST_AXLE + k] - ext[:, None] * z)
        out[:, FIRST_AXLE + k, :3] = xa
        out[:, FIRST_AXLE + k, 3:] = qa
        for side in range(2):
            w = 2 * k + side
            rel = off[FIRST_WHEEL + w] - off[FIRST_AXLE + k]
            out[:, FIRST_WHEEL + w, :3] = xa + quat_rotate(qa, rel + stretch[:, None] * z)
            out[:, FIRST_WHEEL + w, 3:] = qa
    return out
