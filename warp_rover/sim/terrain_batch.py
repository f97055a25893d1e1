"""A driver for the terrain kernel alone: corridors of B rollouts stepped by Warp.

:class:`TerrainBatch` allocates the kernel's arrays for a list of corridors, records the
launch once for each parity of the double-buffered state and replays it; with
``threads=2`` the batch is split in two halves, each with its own arrays, stepped by its
own host thread (a Warp CPU launch releases the GIL, so the two halves run on two cores).
It is what the terrain benchmark and the kernel-against-numpy tests drive.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from ..kernels import terrain as kt
from ..kernels.types import BODY_COUNT, FIRST_WHEEL, WHEEL_COUNT
from ..terrain.model import TerrainModel
from ..terrain.reference import pack_corridors

__all__ = ["TerrainBatch"]


class _Slice:
    """Kernel arrays and recorded launches of one contiguous part of the batch."""

    def __init__(self, model, rest_q, corridors, dt, wake_radius, device):
        gid, nbr, rest_length, count, q = pack_corridors(model, corridors)
        B, P = gid.shape
        self.count = count
        d = device
        self.particle_gid = wp.array(gid, dtype=wp.int32, device=d)
        self.particle_neighbor = wp.array(nbr, dtype=wp.int32, device=d)
        self.particle_rest_length = wp.array(rest_length.astype(np.float32), device=d)
        self.particle_count = wp.array(count, dtype=wp.int32, device=d)
        self.rollout_active = wp.array(np.ones(B, np.int32), dtype=wp.int32, device=d)
        # Chassis, three axles, six wheels (indices 4..9), as the simulator lays them out.
        self.body_x = wp.zeros((B, BODY_COUNT), dtype=wp.vec3, device=d)
        q32 = q.astype(np.float32)
        self.particle_q = [wp.array(q32, dtype=wp.vec3, device=d) for _ in range(2)]
        self.particle_qd = [wp.zeros((B, P), dtype=wp.vec3, device=d) for _ in range(2)]
        self.particle_f = wp.zeros((B, P), dtype=wp.vec3, device=d)
        self.cmds = []
        for cur in (0, 1):
            nxt = 1 - cur
            self.cmds.append(
                wp.launch(
                    kt.terrain_step,
                    dim=(B, -(-P // kt.PARTICLES_PER_THREAD)),
                    inputs=[
                        rest_q, model.nx, float(model.particle_mass), float(model.anchor_ke),
                        float(model.anchor_kd), float(model.neighbor_ke),
                        float(model.neighbor_kd), float(dt),
                        self.particle_gid, self.particle_neighbor, self.particle_rest_length,
                        self.particle_count, self.rollout_active, self.body_x,
                        float(wake_radius),
                        self.particle_q[cur], self.particle_qd[cur],
                        self.particle_f, self.particle_q[nxt], self.particle_qd[nxt],
                    ],
                    device=d,
                    record_cmd=True,
                )
            )  # fmt: skip
        self.cur = 0

    def run(self, steps: int) -> None:
        cmds = self.cmds
        cur = self.cur
        for _ in range(steps):
            cmds[cur].launch()
            cur ^= 1
        self.cur = cur


class TerrainBatch:
    """Corridor particles of B rollouts, stepped by the Warp ``terrain_step`` kernel.

    Args:
        model: the terrain.
        corridors: sorted global particle ids of each rollout's corridor (B arrays).
        dt: time step [s].
        wake_radius: particles farther than this [m] from every wheel (see
            :meth:`set_wheels`) and at rest sleep; 0 integrates every particle.
        threads: host threads; the batch is split into this many contiguous slices, each
            with its own arrays and recorded launches. 1 on a GPU device.
        device: Warp device of every array and launch.

    Attributes:
        particle_count: corridor sizes, shape (B,).
        particle_capacity: P, the padded particles per rollout of the whole batch.
    """

    def __init__(
        self,
        model: TerrainModel,
        corridors: list[np.ndarray],
        *,
        dt: float = 1.0e-3,
        wake_radius: float = 0.0,
        threads: int = 1,
        device: str = "cpu",
    ):
        if not corridors:
            raise ValueError("at least one corridor is needed")
        self.model = model
        self.device = device
        self.dt = float(dt)
        self.wake_radius = float(wake_radius)
        n_thr = max(1, min(int(threads), len(corridors)))
        if not wp.get_device(device).is_cpu:
            n_thr = 1  # one stream; the GPU parallelises the batch itself
        self.particle_count = np.array([len(c) for c in corridors], dtype=np.int32)
        self.particle_capacity = max(int(self.particle_count.max()), 1)
        self.rest_q = wp.array(model.rest_q.astype(np.float32), dtype=wp.vec3, device=device)
        bounds = np.linspace(0, len(corridors), n_thr + 1).round().astype(int)
        self._ranges = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self.slices = [
            _Slice(model, self.rest_q, corridors[a:b], self.dt, self.wake_radius, device)
            for a, b in self._ranges
        ]
        self._pool = ThreadPoolExecutor(n_thr) if n_thr > 1 else None

    @property
    def threads(self) -> int:
        return len(self.slices)

    @property
    def rollout_count(self) -> int:
        return len(self.particle_count)

    def close(self) -> None:
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def step(self, steps: int = 1) -> None:
        """Advance every rollout by ``steps`` time steps."""
        if self._pool is None:
            for s in self.slices:
                s.run(steps)
        else:
            for fut in [self._pool.submit(s.run, steps) for s in self.slices]:
                fut.result()
        wp.synchronize_device(self.device)

    def _gather(self, name: str) -> np.ndarray:
        out = np.zeros((self.rollout_count, self.particle_capacity, 3), np.float32)
        for s, (lo, hi) in zip(self.slices, self._ranges):
            v = getattr(s, name)[s.cur].numpy()
            out[lo:hi, : v.shape[1]] = v
        return out

    def positions(self) -> np.ndarray:
        """Particle positions [m], shape (B, P, 3); padding slots are zero."""
        return self._gather("particle_q")

    def velocities(self) -> np.ndarray:
        """Particle velocities [m/s], shape (B, P, 3); padding slots are zero."""
        return self._gather("particle_qd")

    def set_forces(self, force: np.ndarray) -> None:
        """External forces [N] for the next step only (the kernel clears them after use),
        shape (B, P, 3) or broadcastable to it."""
        f = np.broadcast_to(
            np.asarray(force, np.float32), (self.rollout_count, self.particle_capacity, 3)
        )
        for s, (lo, hi) in zip(self.slices, self._ranges):
            s.particle_f.assign(np.ascontiguousarray(f[lo:hi, : s.particle_f.shape[1]]))

    def set_bodies(self, body_x: np.ndarray) -> None:
        """Body positions [m], shape (B, 10, 3): chassis (0), axles (1..3), wheels (4..9),
        as the simulator lays them out. With sleeping on, they say where particles wake."""
        x = np.broadcast_to(np.asarray(body_x, np.float32), (self.rollout_count, BODY_COUNT, 3))
        for s, (lo, hi) in zip(self.slices, self._ranges):
            s.body_x.assign(np.ascontiguousarray(x[lo:hi]))

    def set_wheels(self, wheel_x: np.ndarray) -> None:
        """Wheel centres [m], shape (B, 6, 3) or broadcastable; the chassis is put at
        their mean and the axles at the origin (the kernel reads neither's axles)."""
        w = np.broadcast_to(np.asarray(wheel_x, np.float64), (self.rollout_count, 6, 3))
        x = np.zeros((self.rollout_count, BODY_COUNT, 3))
        x[:, 0] = w.mean(axis=1)
        x[:, FIRST_WHEEL : FIRST_WHEEL + WHEEL_COUNT] = w
        self.set_bodies(x)

    def reset(self) -> None:
        """Put every particle back at rest with zero velocity and force."""
        for s in self.slices:
            gid = s.particle_gid.numpy()
            q = self.model.rest_q[gid].astype(np.float32)
            for k in (0, 1):
                s.particle_q[k].assign(q)
                s.particle_qd[k].zero_()
            s.particle_f.zero_()
            s.cur = 0

    def static_bytes(self) -> int:
        """Bytes of the batch tables (gid, neighbour ids, rest lengths, counts, flags)."""
        total = 0
        for s in self.slices:
            tables = (s.particle_gid, s.particle_neighbor, s.particle_rest_length)
            total += sum(a.capacity for a in (*tables, s.particle_count, s.rollout_active))
        return total

    def state_bytes(self) -> int:
        """Bytes of the double-buffered state and the force input."""
        return sum(
            a.capacity for s in self.slices for a in (*s.particle_q, *s.particle_qd, s.particle_f)
        )
