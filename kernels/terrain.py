"""Particle terrain: connector forces, gravity and semi-implicit Euler over a batch.

Each rollout b owns up to ``P`` corridor particles. Particle p of rollout b is linked to
its rest position (the soil below) and to each of its 8 grid neighbours by spring–dampers.
A neighbour outside the corridor is held at its rest position; a neighbour outside the map
does not exist. Rest lengths come from the rest positions, and the anchor carries the
particle's weight, so the rest configuration is an equilibrium under gravity.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

# Neighbour offsets (di, dj) in grid order; index k of particle_neighbor.
vec8i = wp.types.vector(length=8, dtype=wp.int32)
NEIGHBOR_DI = wp.constant(vec8i(1, 1, 0, -1, -1, -1, 0, 1))
NEIGHBOR_DJ = wp.constant(vec8i(0, 1, 1, 1, 0, -1, -1, -1))

NEIGHBOR_AT_REST = wp.constant(-1)
NEIGHBOR_NONE = wp.constant(-2)


@wp.kernel
def terrain_step(
    # Model:
    rest_q: wp.array(dtype=wp.vec3),
    grid_nx: int,
    particle_mass: float,
    anchor_ke: float,
    anchor_kd: float,
    neighbor_ke: float,
    neighbor_kd: float,
    dt: float,
    # Batch:
    particle_gid: wp.array2d(dtype=wp.int32),
    particle_neighbor: wp.array3d(dtype=wp.int32),
    particle_count: wp.array(dtype=wp.int32),
    rollout_active: wp.array(dtype=wp.int32),
    # State in:
    particle_q_in: wp.array2d(dtype=wp.vec3),
    particle_qd_in: wp.array2d(dtype=wp.vec3),
    # In (contact reactions, cleared here after use):
    particle_f: wp.array2d(dtype=wp.vec3),
    # State out:
    particle_q_out: wp.array2d(dtype=wp.vec3),
    particle_qd_out: wp.array2d(dtype=wp.vec3),
):
    b, p = wp.tid()
    if p >= particle_count[b]:
        return
    x = particle_q_in[b, p]
    v = particle_qd_in[b, p]
    if rollout_active[b] == 0:
        particle_q_out[b, p] = x
        particle_qd_out[b, p] = v
        return
    gid = particle_gid[b, p]
    x0 = rest_q[gid]
    # Gravity (-m g z) and the anchor's preload (+m g z: the soil below carries the
    # weight) cancel exactly at every position, so neither is written out.
    f = particle_f[b, p] - anchor_ke * (x - x0) - anchor_kd * v
    particle_f[b, p] = wp.vec3(0.0)
    gi = gid % grid_nx
    gj = gid / grid_nx
    for k in range(8):
        j = particle_neighbor[b, p, k]
        if j == NEIGHBOR_NONE:
            continue
        nb_gid = (gj + NEIGHBOR_DJ[k]) * grid_nx + gi + NEIGHBOR_DI[k]
        xr = rest_q[nb_gid]
        xj = xr
        vj = wp.vec3(0.0)
        if j >= 0:
            xj = particle_q_in[b, j]
            vj = particle_qd_in[b, j]
        d = xj - x
        length = wp.length(d)
        rest_length = wp.length(xr - x0)
        if length > 1.0e-9:
            u = d / length
            f += u * (neighbor_ke * (length - rest_length) + neighbor_kd * wp.dot(vj - v, u))
    v = v + f * (dt / particle_mass)
    particle_qd_out[b, p] = v
    particle_q_out[b, p] = x + v * dt
