"""A numpy twin of ``kernels.terrain.terrain_step`` and a small driver for the kernel.

:class:`TerrainReference` is the same step as the Warp kernel written as plain vectorised
numpy, in float64 or float32: the trusted reference the kernel is tested against, and the
baseline of the terrain benchmark. :class:`TerrainBatch` allocates the kernel's arrays for
a list of corridors, records the launch once for each parity of the double-buffered state
and replays it; with ``threads=2`` the batch is split in two halves, each with its own
arrays, stepped by its own host thread (a Warp CPU launch releases the GIL, so the two
halves run on two cores).
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from .kernels import terrain as kt
from .terrain import TerrainModel, neighbor_offsets, rest_lengths

__all__ = ["TerrainBatch", "TerrainReference", "pack_corridors", "terrain_step_reference"]

_NONE = -2
_BODY_COUNT = 10


def pack_corridors(model: TerrainModel, corridors: list[np.ndarray], capacity: int = 0):
    """Batch tables of a list of corridors, padded to ``capacity`` particles per rollout.

    Args:
        model: the terrain.
        corridors: sorted global particle ids of each rollout's corridor.
        capacity: particles per rollout, at least the largest corridor (0: the largest).

    Returns:
        (particle_gid (B, P) int32, particle_neighbor (B, P, 8) int32,
        particle_rest_length (B, P, 8) float64 [m], particle_count (B,) int32,
        particle_q (B, P, 3) float64 at rest [m]). Padding slots have gid 0 and no
        neighbours.
    """
    count = np.array([len(c) for c in corridors], dtype=np.int32)
    P = max(int(capacity), int(count.max(initial=0)), 1)
    B = len(corridors)
    gid = np.zeros((B, P), np.int32)
    nbr = np.full((B, P, 8), _NONE, np.int32)
    rest_length = np.zeros((B, P, 8), np.float64)
    q = np.zeros((B, P, 3), np.float64)
    for b, ids in enumerate(corridors):
        ids = np.asarray(ids, dtype=np.int64)
        m = len(ids)
        gid[b, :m] = ids
        nbr[b, :m] = model.local_neighbors(ids)
        rest_length[b, :m] = rest_lengths(model, ids, nbr[b, :m])
        q[b, :m] = model.rest_q[ids]
    return gid, nbr, rest_length, count, q


class TerrainReference:
    """``terrain_step`` in numpy for a whole batch, with the same inputs as the kernel.

    The static gathers (rest positions of each particle and of its neighbours, masks) are
    done once here; :meth:`step` does the per-step work only.

    Args:
        rest_q: rest positions of the whole map [m], shape (ny·nx, 3).
        grid_nx: particles per grid row.
        particle_mass: [kg]. anchor_ke, neighbor_ke: [N/m]. anchor_kd, neighbor_kd:
            [N·s/m]. dt: time step [s].
        particle_gid, particle_neighbor, particle_rest_length, particle_count,
            rollout_active: the kernel's batch tables, shapes (B, P), (B, P, 8),
            (B, P, 8) [m], (B,), (B,).
        wake_radius: sleeping radius [m] around the wheels; <= 0 integrates every particle.
        dtype: np.float64 (reference) or np.float32 (the kernel's precision).
    """

    def __init__(
        self,
        rest_q,
        grid_nx,
        particle_mass,
        anchor_ke,
        anchor_kd,
        neighbor_ke,
        neighbor_kd,
        dt,
        particle_gid,
        particle_neighbor,
        particle_rest_length,
        particle_count,
        rollout_active,
        *,
        wake_radius: float = 0.0,
        dtype=np.float64,
    ):
        self.dtype = np.dtype(dtype)
        c = self.dtype.type
        self.mass, self.dt = c(particle_mass), c(dt)
        self.anchor_ke, self.anchor_kd = c(anchor_ke), c(anchor_kd)
        self.neighbor_ke, self.neighbor_kd = c(neighbor_ke), c(neighbor_kd)
        self.wake_radius = c(wake_radius)
        rest_q = np.asarray(rest_q, dtype=self.dtype)
        gid = np.asarray(particle_gid, dtype=np.int64)
        nbr = np.asarray(particle_neighbor, dtype=np.int64)
        count = np.asarray(particle_count, dtype=np.int64)
        active = np.asarray(rollout_active) != 0
        B, P = gid.shape
        live = np.arange(P)[None, :] < count[:, None]
        # Particles the kernel updates; it writes nothing for padding slots or inactive
        # rollouts (their output buffer keeps its old contents; here: the input).
        self.update = live & active[:, None]
        di, dj = neighbor_offsets()
        nb_gid = (gid // grid_nx)[..., None] + dj
        nb_gid = nb_gid * grid_nx + (gid % grid_nx)[..., None] + di
        self.exists = (nbr != _NONE) & live[..., None]
        self.moving = (nbr >= 0) & self.exists
        self.x0 = rest_q[gid]
        self.xr = rest_q[np.where(self.exists & ~self.moving, nb_gid, 0)]
        self.rest_length = np.asarray(particle_rest_length, dtype=self.dtype)
        self.rows = np.arange(B)[:, None, None]
        self.nbr = np.where(self.moving, nbr, 0)

    def _awake(self, x, v, body_x):
        """Particles integrated this step when sleeping is on (see kernels.terrain)."""
        t = self.dtype.type
        awake = (v**2).sum(-1) > t(kt.SLEEP_SPEED) ** 2
        awake |= ((x - self.x0) ** 2).sum(-1) > t(kt.SLEEP_OFFSET) ** 2
        body_x = np.asarray(body_x, dtype=self.dtype)
        # The kernel tests the wheels only within wake_radius + ROVER_REACH of the chassis.
        far = self.wake_radius + t(kt.ROVER_REACH)
        near_chassis = ((body_x[:, None, 0, :2] - x[..., :2]) ** 2).sum(-1) < far * far
        dxy = body_x[:, None, 4:10, :2] - x[:, :, None, :2]
        awake |= near_chassis & ((dxy**2).sum(-1) < self.wake_radius**2).any(-1)
        return awake

    def step(self, particle_q, particle_qd, particle_f, body_x=None):
        """One step from (q, qd) under the external forces ``particle_f`` [N], (B, P, 3).

        ``body_x`` (B, ≥10, 3): body positions [m], wheels at 4..9; needed only when
        sleeping is on. Returns (q_out, qd_out), each (B, P, 3). Clears ``particle_f`` in
        place where the kernel does (live particles of active rollouts). Entries the
        kernel does not write (padding slots) are copied from the input.
        """
        t = self.dtype
        x = np.asarray(particle_q, dtype=t)
        v = np.asarray(particle_qd, dtype=t)
        f = np.asarray(particle_f, dtype=t) - self.anchor_ke * (x - self.x0) - self.anchor_kd * v
        moving = self.moving[..., None]
        xj = np.where(moving, x[self.rows, self.nbr], self.xr)
        vj = np.where(moving, v[self.rows, self.nbr], t.type(0))
        d = xj - x[:, :, None]
        length = np.sqrt(np.einsum("bpkc,bpkc->bpk", d, d))
        ok = self.exists & (length > 1.0e-9)
        safe = np.where(ok, length, t.type(1))
        u = d / safe[..., None]
        rel = np.einsum("bpkc,bpkc->bpk", vj - v[:, :, None], u)
        mag = self.neighbor_ke * (length - self.rest_length) + self.neighbor_kd * rel
        f = f + np.einsum("bpkc,bpk->bpc", u, np.where(ok, mag, t.type(0)))
        v_new = v + f * (self.dt / self.mass)
        x_new = x + v_new * self.dt
        upd = self.update
        if self.wake_radius > 0.0:
            if body_x is None:
                raise ValueError("body_x is needed when wake_radius > 0")
            upd = upd & self._awake(x, v, body_x)
        if isinstance(particle_f, np.ndarray):
            particle_f[self.update] = 0.0
        upd = upd[..., None]
        return np.where(upd, x_new, x), np.where(upd, v_new, v)


def terrain_step_reference(
    rest_q,
    grid_nx,
    particle_mass,
    anchor_ke,
    anchor_kd,
    neighbor_ke,
    neighbor_kd,
    dt,
    particle_gid,
    particle_neighbor,
    particle_rest_length,
    particle_count,
    rollout_active,
    body_x,
    wake_radius,
    particle_q,
    particle_qd,
    particle_f,
    *,
    dtype=np.float64,
):
    """One ``terrain_step`` in numpy, arguments in the kernel's order (see
    :class:`TerrainReference`). Returns (q_out, qd_out); clears ``particle_f`` in place."""
    ref = TerrainReference(
        rest_q, grid_nx, particle_mass, anchor_ke, anchor_kd, neighbor_ke, neighbor_kd, dt,
        particle_gid, particle_neighbor, particle_rest_length, particle_count,
        rollout_active, wake_radius=wake_radius, dtype=dtype,
    )  # fmt: skip
    return ref.step(particle_q, particle_qd, particle_f, body_x)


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
        self.body_x = wp.zeros((B, _BODY_COUNT), dtype=wp.vec3, device=d)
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
        x = np.broadcast_to(np.asarray(body_x, np.float32), (self.rollout_count, _BODY_COUNT, 3))
        for s, (lo, hi) in zip(self.slices, self._ranges):
            s.body_x.assign(np.ascontiguousarray(x[lo:hi]))

    def set_wheels(self, wheel_x: np.ndarray) -> None:
        """Wheel centres [m], shape (B, 6, 3) or broadcastable; the chassis is put at
        their mean and the axles at the origin (the kernel reads neither's axles)."""
        w = np.broadcast_to(np.asarray(wheel_x, np.float64), (self.rollout_count, 6, 3))
        x = np.zeros((self.rollout_count, _BODY_COUNT, 3))
        x[:, 0] = w.mean(axis=1)
        x[:, 4:10] = w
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
