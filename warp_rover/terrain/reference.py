"""A numpy twin of ``kernels.terrain.terrain_step`` and the corridor batch tables.

:class:`TerrainReference` is the same step as the Warp kernel written as plain vectorised
numpy, in float64 or float32: the trusted reference the kernel is tested against, and the
baseline of the terrain benchmark. :func:`pack_corridors` builds the batch tables (ids,
neighbours, rest lengths) of a list of corridors, for both.
"""

from __future__ import annotations

import numpy as np

from ..kernels import terrain as kt
from ..kernels.types import FIRST_WHEEL, NEIGHBOR_NONE, WHEEL_COUNT
from .model import TerrainModel, neighbor_offsets, rest_lengths

__all__ = ["TerrainReference", "pack_corridors"]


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
    nbr = np.full((B, P, 8), NEIGHBOR_NONE, np.int32)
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

    @classmethod
    def for_corridors(
        cls,
        model: TerrainModel,
        corridors: list[np.ndarray],
        dt: float,
        *,
        wake_radius: float = 0.0,
        dtype=np.float64,
    ) -> tuple[TerrainReference, np.ndarray]:
        """The reference for ``model``'s particle settings on a list of corridors (sorted
        global ids), every rollout active. Returns it with the rest positions of the
        packed batch [m], (B, P, 3): the usual initial state."""
        gid, nbr, rest_length, count, q = pack_corridors(model, corridors)
        ref = cls(
            model.rest_q, model.nx, model.particle_mass, model.anchor_ke, model.anchor_kd,
            model.neighbor_ke, model.neighbor_kd, dt, gid, nbr, rest_length, count,
            np.ones(len(corridors), np.int32), wake_radius=wake_radius, dtype=dtype,
        )  # fmt: skip
        return ref, q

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
        self.exists = (nbr != NEIGHBOR_NONE) & live[..., None]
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
        dxy = body_x[:, None, FIRST_WHEEL : FIRST_WHEEL + WHEEL_COUNT, :2] - x[:, :, None, :2]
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
