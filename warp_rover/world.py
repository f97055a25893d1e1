"""A scene's models, built once: terrain, vehicle, placement and the batched simulator."""

from __future__ import annotations

import numpy as np
import warp as wp

from .device import init_warp
from .scene import Scene, load_scene
from .sim.simulator import Simulator
from .sim.types import RolloutSpec, wheel_reach
from .terrain.model import TerrainModel, build_terrain
from .vehicle.model import VehicleModel, build_vehicle
from .vehicle.placement import Placer
from .vehicle.state import VehicleState, rest_state

__all__ = ["World", "build_world"]

# Warp's module-load messages would interleave with the CLI's progress on stderr.
if wp.config.log_level < wp.LOG_WARNING:
    wp.config.log_level = wp.LOG_WARNING


class World:
    """Everything static about a scene, plus the simulator bound to it.

    Attributes:
        scene: the validated scene.
        terrain: particle terrain model.
        vehicle: rover model.
        placer: geometric placement on this terrain.
        simulator: batched simulator (threads from ``scene.simulation.threads``).
    """

    def __init__(
        self,
        scene: Scene,
        *,
        device: str = "cpu",
        threads: int | None = None,
        roll_locked: bool = False,
    ):
        init_warp(device)  # before any array: quiet on a CPU machine
        self.scene = scene
        self.device = device
        self.terrain: TerrainModel = build_terrain(scene, device=device)
        self.vehicle: VehicleModel = build_vehicle(scene.vehicle)
        self.placer = Placer(self.terrain, self.vehicle, device=device)
        self.simulator = Simulator(
            self.terrain,
            self.vehicle,
            scene.simulation,
            scene.planner,
            device=device,
            threads=threads,
            roll_locked=roll_locked,
        )

    def rest_state(self, pose, *, lift: float = 0.0) -> VehicleState:
        return rest_state(self.terrain, self.vehicle, pose, lift=lift, placer=self.placer)

    def wheel_reach(self) -> float:
        """Radius [m] around a wheel centre whose particles the wheel can touch."""
        return wheel_reach(self.terrain, self.vehicle)

    def footprint_corridor(self, poses: np.ndarray, margin: float) -> np.ndarray:
        """Corridor of particles under the six wheels at each chassis pose (N, 3)."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        off = self.vehicle.wheel_offset[:, :2]
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        wx = poses[:, None, 0] + c[:, None] * off[None, :, 0] - s[:, None] * off[None, :, 1]
        wy = poses[:, None, 1] + s[:, None] * off[None, :, 0] + c[:, None] * off[None, :, 1]
        pts = np.stack([wx.ravel(), wy.ravel()], axis=-1)
        return self.terrain.corridor(pts, self.wheel_reach() + margin)

    def drive_corridor(self, pose, v: float, omega: float, seconds: float, margin: float = 0.6):
        """Corridor under the wheels along the kinematic arc of a constant (v, ω) drive.

        A skid-steered rover turns slower than commanded, so the arc is widened by
        ``margin`` [m] and also covers the turn at half the commanded yaw rate.
        """
        t = np.linspace(0.0, max(seconds, 0.0), max(2, int(abs(v) * seconds / 0.1) + 2))
        poses = [np.asarray(pose, dtype=np.float64).reshape(1, 3)]
        for k in (1.0, 0.5):
            th = pose[2] + k * omega * t
            if abs(omega) > 1e-9:
                x = pose[0] + v / (k * omega) * (np.sin(th) - np.sin(pose[2]))
                y = pose[1] - v / (k * omega) * (np.cos(th) - np.cos(pose[2]))
            else:
                x = pose[0] + v * t * np.cos(th)
                y = pose[1] + v * t * np.sin(th)
            poses.append(np.stack([x, y, th], axis=-1))
        return self.footprint_corridor(np.concatenate(poses), margin)

    def settled_state(self, pose, *, seconds: float | None = None) -> VehicleState:
        """The rover placed at ``pose`` and settled on the particle terrain, brakes on."""
        t = self.scene.simulation.settle_s if seconds is None else seconds
        st = self.rest_state(pose)
        if t <= 0:
            return st
        spec = RolloutSpec(
            state=st, mode="hold", duration=t, corridor=self.footprint_corridor(pose, 0.3)
        )
        res = self.simulator.run([spec])[0]
        end = res.end_state
        # A settled rover is at rest by definition; clear the residual jitter.
        end.body_v[:] = 0.0
        end.body_w[:] = 0.0
        end.particle_qd[:] = 0.0
        return end


def build_world(scene_or_name, **kw) -> World:
    scene = scene_or_name if isinstance(scene_or_name, Scene) else load_scene(scene_or_name)
    return World(scene, **kw)
