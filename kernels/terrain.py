"""Particle terrain: connector forces, gravity and semi-implicit Euler over a batch.

Each rollout b owns up to ``P`` corridor particles. Particle p of rollout b is linked to
its rest position (the soil below) and to each of its 8 grid neighbours by spring–dampers.
A neighbour outside the corridor is held at its rest position; a neighbour outside the map
does not exist. Rest lengths come from the rest positions (precomputed per connector), and
the anchor carries the particle's weight, so the rest configuration is an equilibrium under
gravity.

Sleeping: with ``wake_radius`` > 0, a particle farther than that from every wheel centre
(horizontally), within 20 µm of its rest position and slower than 1 mm/s keeps its state
without being integrated. The anchor is ten times stiffer than a neighbour connector, so
a wheel's load decays by about 20× per cell and such a particle would not move.
"""

import warp as wp

from .types import (
    CHASSIS,
    FIRST_WHEEL,
    NEIGHBOR_COUNT,
    NEIGHBOR_NONE,
    NEIGHBOR_OFFSETS,
    WHEEL_COUNT,
)

wp.set_module_options({"enable_backward": False})

# Neighbour offsets (di, dj) as vectors a kernel can index by k.
_vec8i = wp.types.vector(length=NEIGHBOR_COUNT, dtype=wp.int32)
NEIGHBOR_DI = wp.constant(_vec8i(*(di for di, _ in NEIGHBOR_OFFSETS)))
NEIGHBOR_DJ = wp.constant(_vec8i(*(dj for _, dj in NEIGHBOR_OFFSETS)))

# Sleeping thresholds: a particle this close to rest and this slow, far from every wheel,
# is not integrated (its motion would be below float32 resolution of the map anyway).
SLEEP_OFFSET = wp.constant(2.0e-5)
SLEEP_SPEED = wp.constant(1.0e-3)
# Horizontal reach of the wheel centres from the chassis centre [m], with a margin for a
# tilted chassis (the six-wheel preset's is 0.89 m).
ROVER_REACH = wp.constant(1.5)

# Launch dim is (B, ceil(P / PARTICLES_PER_THREAD)).
PARTICLES_PER_THREAD = wp.constant(4)


@wp.struct
class TerrainParams:
    """Settings of ``terrain_step``: the particle model and the sleeping radius."""

    grid_nx: int  # particles per grid row
    particle_mass: float  # [kg]
    anchor_ke: float  # spring to the rest position [N/m]
    anchor_kd: float  # [N·s/m]
    neighbor_ke: float  # spring to each grid neighbour [N/m]
    neighbor_kd: float  # [N·s/m]
    dt: float  # time step [s]
    wake_radius: float  # sleeping radius around the wheels [m]; <= 0 integrates every particle


@wp.func
def _step_particle(
    b: int,
    p: int,
    # Model:
    params: TerrainParams,
    rest_q: wp.array[wp.vec3],
    # Batch:
    particle_gid: wp.array2d[wp.int32],
    particle_neighbor: wp.array3d[wp.int32],
    particle_rest_length: wp.array3d[float],
    particle_count: wp.array[wp.int32],
    rollout_active: wp.array[wp.int32],
    # In (where the wheels are, for sleeping):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array2d[wp.vec3],
    particle_qd_in: wp.array2d[wp.vec3],
    # In/out (contact reactions, cleared here after use):
    particle_f: wp.array2d[wp.vec3],
    # State out:
    particle_q_out: wp.array2d[wp.vec3],
    particle_qd_out: wp.array2d[wp.vec3],
):
    if p >= particle_count[b]:
        return
    # A finished rollout's particles stay as they are in the buffer last written (the
    # host reads that one), so masked rollouts cost nothing here.
    if rollout_active[b] == 0:
        return
    x = particle_q_in[b, p]
    v = particle_qd_in[b, p]
    gid = particle_gid[b, p]
    x0 = rest_q[gid]
    if params.wake_radius > 0.0:
        # A particle far from every wheel and at rest stays asleep: it would not move.
        awake = int(0)
        if wp.length_sq(v) > SLEEP_SPEED * SLEEP_SPEED:
            awake = 1
        if wp.length_sq(x - x0) > SLEEP_OFFSET * SLEEP_OFFSET:
            awake = 1
        r2 = params.wake_radius * params.wake_radius
        # One test against a circle around the chassis rules out most far particles.
        cc = body_x[b, CHASSIS]
        far = params.wake_radius + ROVER_REACH
        if (cc[0] - x[0]) * (cc[0] - x[0]) + (cc[1] - x[1]) * (cc[1] - x[1]) < far * far:
            for w in range(WHEEL_COUNT):
                c = body_x[b, FIRST_WHEEL + w]
                dx = c[0] - x[0]
                dy = c[1] - x[1]
                if dx * dx + dy * dy < r2:
                    awake = 1
        if awake == 0:
            particle_q_out[b, p] = x
            particle_qd_out[b, p] = v
            particle_f[b, p] = wp.vec3(0.0)
            return
    # Gravity (-m g z) and the anchor's preload (+m g z: the soil below carries the
    # weight) cancel exactly at every position, so neither is written out.
    f = particle_f[b, p] - params.anchor_ke * (x - x0) - params.anchor_kd * v
    particle_f[b, p] = wp.vec3(0.0)
    gi = gid % params.grid_nx
    gj = gid / params.grid_nx
    for k in range(NEIGHBOR_COUNT):
        j = particle_neighbor[b, p, k]
        if j == NEIGHBOR_NONE:
            continue
        xj = wp.vec3(0.0)
        vj = wp.vec3(0.0)
        if j >= 0:
            xj = particle_q_in[b, j]
            vj = particle_qd_in[b, j]
        else:
            xj = rest_q[(gj + NEIGHBOR_DJ[k]) * params.grid_nx + gi + NEIGHBOR_DI[k]]
        d = xj - x
        length = wp.length(d)
        rest_length = particle_rest_length[b, p, k]
        if length > 1.0e-9:
            u = d / length
            f += u * (
                params.neighbor_ke * (length - rest_length) + params.neighbor_kd * wp.dot(vj - v, u)
            )
    v = v + f * (params.dt / params.particle_mass)
    particle_qd_out[b, p] = v
    particle_q_out[b, p] = x + v * params.dt


@wp.kernel
def terrain_step(
    # Model:
    params: TerrainParams,
    rest_q: wp.array[wp.vec3],
    # Batch:
    particle_gid: wp.array2d[wp.int32],
    particle_neighbor: wp.array3d[wp.int32],
    particle_rest_length: wp.array3d[float],
    particle_count: wp.array[wp.int32],
    rollout_active: wp.array[wp.int32],
    # In (where the wheels are, for sleeping):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array2d[wp.vec3],
    particle_qd_in: wp.array2d[wp.vec3],
    # In/out (contact reactions, cleared here after use):
    particle_f: wp.array2d[wp.vec3],
    # State out:
    particle_q_out: wp.array2d[wp.vec3],
    particle_qd_out: wp.array2d[wp.vec3],
):
    """One step for ``PARTICLES_PER_THREAD`` consecutive particles of rollout b: a
    Warp CPU task has a fixed cost that one particle does not amortise."""
    b, t = wp.tid()
    for k in range(PARTICLES_PER_THREAD):
        _step_particle(
            b,
            t * PARTICLES_PER_THREAD + k,
            params,
            rest_q,
            particle_gid,
            particle_neighbor,
            particle_rest_length,
            particle_count,
            rollout_active,
            body_x,
            particle_q_in,
            particle_qd_in,
            particle_f,
            particle_q_out,
            particle_qd_out,
        )
