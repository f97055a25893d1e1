"""Particle terrain: connector forces, gravity and semi-implicit Euler, on the active set.

**The model.** Each rollout b integrates the particles of its corridor. A particle is
linked to its rest position (the soil below) and to each of its 8 grid neighbours by
spring–dampers; a neighbour outside the corridor is held at its rest position, one
outside the map does not exist. Rest lengths come from the rest positions (precomputed
per connector), and the anchor carries the particle's weight, so the rest configuration
is an equilibrium under gravity.

**The layout.** A rollout's particles live in its grid *window*: the corridor's bounding
box with a one-cell halo, ``window_rows`` rows of ``window_blocks_x`` blocks of ``LANES``
cells (``kernels.types.LANES``; a block is one ``vec8`` per quantity, see
``kernels.lanes``). Every window cell holds a state; a cell outside the corridor holds its
rest position and zero velocity and is never integrated, so a corridor particle reads
each neighbour from a fixed offset (±1 lane, ± one row of blocks) with no neighbour
table, and the halo means a corridor particle's neighbours are always in the window.
Arrays are (B, component, block); block 0 and the last one are padding.

**Sleeping** (with ``wake_radius`` > 0): a particle farther than that from every wheel
centre (horizontally), within 20 µm of its rest position and slower than 1 mm/s keeps its
state without being integrated. The anchor is ten times stiffer than a neighbour
connector, so a wheel's load decays by about 20× per cell and such a particle would not
move.

**The active set** pays only for the soil that can move. ``terrain_active_set`` (one
thread per rollout, every step) keeps a compact list of the window's blocks that hold a
corridor particle that is awake or may wake before the list is rebuilt: one within
``wake_radius + margin`` of a wheel, or not at rest. It rebuilds the list when a wheel
has moved more than ``margin`` (horizontally) since the last rebuild, or after
``period`` steps (particles left at rest behind the wheels drop out). ``terrain_step``
steps the listed blocks only. A particle outside the set is at rest and farther than
``wake_radius`` from every wheel at every step until the next rebuild, so the sleeping
rule above would keep it exactly as it is: stepping the set gives bit for bit what
stepping every block gives. A block leaving the set has its state copied into the other
buffer (both buffers then hold the frozen state), and the contact reactions that landed
outside the set are cleared, as the sleeping rule drops them.
"""

import warp as wp

from .lanes import (
    SIMD_CPU_FLAGS,
    lanes_and,
    lanes_any,
    lanes_greater,
    lanes_less,
    lanes_next,
    lanes_or,
    lanes_prev,
    lanes_sqrt,
    lanes_where,
    vec8,
)
from .types import FIRST_WHEEL, NEIGHBOR_COUNT, NEIGHBOR_OFFSETS, WHEEL_COUNT

wp.set_module_options({"enable_backward": False, "cpu_compiler_flags": SIMD_CPU_FLAGS})

# Neighbour offsets (di, dj) as vectors a kernel can index by k.
_vec8i = wp.types.vector(length=NEIGHBOR_COUNT, dtype=wp.int32)
NEIGHBOR_DI = wp.constant(_vec8i(*(di for di, _ in NEIGHBOR_OFFSETS)))
NEIGHBOR_DJ = wp.constant(_vec8i(*(dj for _, dj in NEIGHBOR_OFFSETS)))

# Sleeping thresholds: a particle this close to rest and this slow, far from every wheel,
# is not integrated (its motion would be below float32 resolution of the map anyway).
SLEEP_OFFSET = wp.constant(2.0e-5)
SLEEP_SPEED = wp.constant(1.0e-3)
# Extra reach of the active set over wake_radius + margin [m]: float rounding of the
# distances cannot then put a particle that the sleeping rule wakes outside the set.
SET_SLACK = wp.constant(1.0e-3)


@wp.struct
class TerrainParams:
    """Settings of ``terrain_step``: the particle model, the sleeping radius, the window."""

    particle_mass: float  # [kg]
    anchor_ke: float  # spring to the rest position [N/m]
    anchor_kd: float  # [N·s/m]
    neighbor_ke: float  # spring to each grid neighbour [N/m]
    neighbor_kd: float  # [N·s/m]
    dt: float  # time step [s]
    wake_radius: float  # sleeping radius around the wheels [m]; <= 0 integrates every particle
    window_blocks_x: int  # blocks per window row
    threads_per_rollout: int  # kernel threads sharing a rollout's list (CPU: a few, GPU: NB)


@wp.struct
class ActiveSetParams:
    """Settings of ``terrain_active_set``."""

    wake_radius: float  # sleeping radius around the wheels [m]; <= 0: every corridor block
    margin: float  # how far a wheel may move before the set is rebuilt [m]
    period: int  # steps between rebuilds at most
    window_rows: int  # rows of the window
    window_blocks_x: int  # blocks per window row


@wp.func
def _neighbor(a: wp.array3d[vec8], b: int, c: int, k: int, di: int) -> vec8:
    """Component c of the neighbours at lane offset ``di`` (-1, 0, 1) of block k."""
    if di == 0:
        return a[b, c, k]
    if di > 0:
        return lanes_next(a[b, c, k], a[b, c, k + 1])
    return lanes_prev(a[b, c, k - 1], a[b, c, k])


@wp.func
def _near_wheels(body_x: wp.array2d[wp.vec3], b: int, x: vec8, y: vec8, radius: float) -> vec8:
    """Mask of the lanes whose particle (x, y) lies within ``radius`` [m] of a wheel centre
    (horizontally)."""
    r2 = radius * radius
    near = vec8(0.0)
    for w in range(WHEEL_COUNT):
        c = body_x[b, FIRST_WHEEL + w]
        dx = vec8(c[0]) - x
        dy = vec8(c[1]) - y
        near = lanes_or(near, lanes_less(wp.cw_mul(dx, dx) + wp.cw_mul(dy, dy), r2))
    return near


@wp.func
def _moving(x: vec8, y: vec8, z: vec8, rx: vec8, ry: vec8, rz: vec8, vx: vec8, vy: vec8, vz: vec8):
    """Mask of the lanes not at rest: faster than SLEEP_SPEED or farther than SLEEP_OFFSET
    from their rest position (rx, ry, rz)."""
    ox = x - rx
    oy = y - ry
    oz = z - rz
    offset2 = wp.cw_mul(ox, ox) + wp.cw_mul(oy, oy) + wp.cw_mul(oz, oz)
    speed2 = wp.cw_mul(vx, vx) + wp.cw_mul(vy, vy) + wp.cw_mul(vz, vz)
    return lanes_or(
        lanes_greater(speed2, SLEEP_SPEED * SLEEP_SPEED),
        lanes_greater(offset2, SLEEP_OFFSET * SLEEP_OFFSET),
    )


@wp.func
def _step_block(
    b: int,
    k: int,
    # Model:
    params: TerrainParams,
    # Batch:
    particle_rest: wp.array3d[vec8],
    particle_g: wp.array3d[vec8],
    particle_rest_length: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    # In (where the wheels are, for sleeping):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array3d[vec8],
    particle_qd_in: wp.array3d[vec8],
    # In/out (contact reactions, cleared here after use):
    particle_f: wp.array3d[vec8],
    # State out:
    particle_q_out: wp.array3d[vec8],
    particle_qd_out: wp.array3d[vec8],
    particle_dh_out: wp.array2d[vec8],
):
    """One step of the 8 cells of block k of rollout b (see the module docstring)."""
    x = particle_q_in[b, 0, k]
    y = particle_q_in[b, 1, k]
    z = particle_q_in[b, 2, k]
    vx = particle_qd_in[b, 0, k]
    vy = particle_qd_in[b, 1, k]
    vz = particle_qd_in[b, 2, k]
    rx = particle_rest[b, 0, k]
    ry = particle_rest[b, 1, k]
    rz = particle_rest[b, 2, k]
    awake = particle_corridor[b, k]
    if params.wake_radius > 0.0:
        # A particle far from every wheel and at rest stays asleep: it would not move.
        near = _near_wheels(body_x, b, x, y, params.wake_radius)
        awake = lanes_and(awake, lanes_or(near, _moving(x, y, z, rx, ry, rz, vx, vy, vz)))
    # Gravity (-m g z) and the anchor's preload (+m g z: the soil below carries the
    # weight) cancel exactly at every position, so neither is written out.
    fx = particle_f[b, 0, k] - params.anchor_ke * (x - rx) - params.anchor_kd * vx
    fy = particle_f[b, 1, k] - params.anchor_ke * (y - ry) - params.anchor_kd * vy
    fz = particle_f[b, 2, k] - params.anchor_ke * (z - rz) - params.anchor_kd * vz
    for n in range(NEIGHBOR_COUNT):
        di = NEIGHBOR_DI[n]
        kn = k + NEIGHBOR_DJ[n] * params.window_blocks_x
        dx = _neighbor(particle_q_in, b, 0, kn, di) - x
        dy = _neighbor(particle_q_in, b, 1, kn, di) - y
        dz = _neighbor(particle_q_in, b, 2, kn, di) - z
        dvx = _neighbor(particle_qd_in, b, 0, kn, di) - vx
        dvy = _neighbor(particle_qd_in, b, 1, kn, di) - vy
        dvz = _neighbor(particle_qd_in, b, 2, kn, di) - vz
        rest_length = particle_rest_length[b, n, k]
        length = lanes_sqrt(wp.cw_mul(dx, dx) + wp.cw_mul(dy, dy) + wp.cw_mul(dz, dz))
        ux = wp.cw_div(dx, length)
        uy = wp.cw_div(dy, length)
        uz = wp.cw_div(dz, length)
        s = params.neighbor_ke * (length - rest_length) + params.neighbor_kd * (
            wp.cw_mul(dvx, ux) + wp.cw_mul(dvy, uy) + wp.cw_mul(dvz, uz)
        )
        # A connector exists where its rest length is set (>= 0; -1: the neighbour is off
        # the map); a degenerate one (length ~ 0) has no direction and pulls nothing.
        on = lanes_and(lanes_greater(rest_length, -0.5), lanes_greater(length, 1.0e-9))
        fx += lanes_where(on, wp.cw_mul(ux, s), vec8(0.0))
        fy += lanes_where(on, wp.cw_mul(uy, s), vec8(0.0))
        fz += lanes_where(on, wp.cw_mul(uz, s), vec8(0.0))
    # Cleared after the neighbours' loads: a store before them would keep the compiler
    # from sharing loads between connectors (the arrays might alias). 8% of the step.
    particle_f[b, 0, k] = vec8(0.0)
    particle_f[b, 1, k] = vec8(0.0)
    particle_f[b, 2, k] = vec8(0.0)
    h = params.dt / params.particle_mass
    nvx = vx + fx * h
    nvy = vy + fy * h
    nvz = vz + fz * h
    particle_qd_out[b, 0, k] = lanes_where(awake, nvx, vx)
    particle_qd_out[b, 1, k] = lanes_where(awake, nvy, vy)
    particle_qd_out[b, 2, k] = lanes_where(awake, nvz, vz)
    qx = lanes_where(awake, x + nvx * params.dt, x)
    qy = lanes_where(awake, y + nvy * params.dt, y)
    qz = lanes_where(awake, z + nvz * params.dt, z)
    particle_q_out[b, 0, k] = qx
    particle_q_out[b, 1, k] = qy
    particle_q_out[b, 2, k] = qz
    # The height change of the displaced surface, for the next step's contact: g · u in
    # the order wp.dot takes it, so the value is the one the contact computed from q.
    particle_dh_out[b, k] = (
        wp.cw_mul(particle_g[b, 0, k], qx - rx)
        + wp.cw_mul(particle_g[b, 1, k], qy - ry)
        + wp.cw_mul(particle_g[b, 2, k], qz - rz)
    )


@wp.func
def terrain_part(
    b: int,
    t: int,
    # Model:
    params: TerrainParams,
    # Batch (the window of each rollout and its active set):
    particle_rest: wp.array3d[vec8],
    particle_g: wp.array3d[vec8],
    particle_rest_length: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    rollout_active: wp.array[wp.int32],
    active_block: wp.array2d[wp.int32],
    active_block_count: wp.array[wp.int32],
    # In (where the wheels are, for sleeping):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array3d[vec8],
    particle_qd_in: wp.array3d[vec8],
    # In/out (contact reactions, cleared here after use):
    particle_f: wp.array3d[vec8],
    # State out:
    particle_q_out: wp.array3d[vec8],
    particle_qd_out: wp.array3d[vec8],
    particle_dh_out: wp.array2d[vec8],
):
    """One step of the t-th of ``threads_per_rollout`` contiguous parts of rollout b's
    list of blocks. On a CPU a few threads per rollout amortise a Warp task's fixed cost
    over many blocks, and keep the threads of a rollout that another host thread owns
    (they return at once) few; on a GPU each thread steps one block.

    ``particle_rest`` (B, 3, NB) rest positions [m] of the window cells; ``particle_g``
    (B, 3, NB) their (−∂h/∂x, −∂h/∂y, 1); ``particle_rest_length`` (B, 8, NB) rest
    length [m] of each neighbour connector, -1 where the neighbour is off the map;
    ``particle_corridor`` (B, NB) 1.0 for the cells of the corridor; ``active_block``
    (B, NB) the listed blocks, ``active_block_count`` (B,) how many; ``body_x`` (B,
    BODY_COUNT) body positions [m]. State: positions [m] and velocities [m/s], (B, 3, NB)
    each; ``particle_f`` (B, 3, NB) contact reactions
    [N]. Writes the new state and ``particle_dh_out`` (B, NB), g · (q − rest) of each
    stepped cell [m], which ``wheel_contact`` reads. A finished rollout is left as it is
    (the host reads its last written buffer).
    """
    if rollout_active[b] == 0:
        return
    count = active_block_count[b]
    part = (count + params.threads_per_rollout - 1) / params.threads_per_rollout
    lo = t * part
    hi = wp.min(lo + part, count)
    for i in range(lo, hi):
        _step_block(
            b,
            active_block[b, i],
            params,
            particle_rest,
            particle_g,
            particle_rest_length,
            particle_corridor,
            body_x,
            particle_q_in,
            particle_qd_in,
            particle_f,
            particle_q_out,
            particle_qd_out,
            particle_dh_out,
        )


@wp.kernel
def terrain_step(
    # Model:
    params: TerrainParams,
    # Batch (the window of each rollout and its active set):
    particle_rest: wp.array3d[vec8],
    particle_g: wp.array3d[vec8],
    particle_rest_length: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    rollout_active: wp.array[wp.int32],
    active_block: wp.array2d[wp.int32],
    active_block_count: wp.array[wp.int32],
    # In (where the wheels are, for sleeping):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array3d[vec8],
    particle_qd_in: wp.array3d[vec8],
    # In/out (contact reactions, cleared here after use):
    particle_f: wp.array3d[vec8],
    # State out:
    particle_q_out: wp.array3d[vec8],
    particle_qd_out: wp.array3d[vec8],
    particle_dh_out: wp.array2d[vec8],
):
    """``terrain_part``, one thread per (rollout, part)."""
    b, t = wp.tid()
    terrain_part(
        b,
        t,
        params,
        particle_rest,
        particle_g,
        particle_rest_length,
        particle_corridor,
        rollout_active,
        active_block,
        active_block_count,
        body_x,
        particle_q_in,
        particle_qd_in,
        particle_f,
        particle_q_out,
        particle_qd_out,
        particle_dh_out,
    )


@wp.func
def active_set_rollout(
    b: int,
    # Model:
    params: ActiveSetParams,
    # Batch:
    particle_rest: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    rollout_active: wp.array[wp.int32],
    # In (where the wheels are):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array3d[vec8],
    particle_qd_in: wp.array3d[vec8],
    # State in/out (the set of rollout b; one thread owns it):
    active_age: wp.array[wp.int32],
    active_anchor: wp.array2d[wp.vec3],
    active_flag: wp.array2d[wp.int32],
    # Out (the list, and the blocks leaving it):
    active_block_out: wp.array2d[wp.int32],
    active_block_count_out: wp.array[wp.int32],
    particle_q_out: wp.array3d[vec8],
    particle_qd_out: wp.array3d[vec8],
    particle_f_out: wp.array3d[vec8],
):
    """Keeps rollout b's active set (see the module docstring), one thread per rollout,
    before the contact and terrain launches of a step that reads buffer ``_in``.

    ``active_age`` (B,) steps since the last rebuild (< 0: rebuild now, as after a load);
    ``active_anchor`` (B, WHEEL_COUNT) the wheel centres [m] at that rebuild;
    ``active_flag`` (B, NB) 1 for the blocks in the set. On a rebuild it writes the list
    (``active_block_out`` (B, NB), ``active_block_count_out`` (B,)), copies each block
    leaving the set from buffer ``_in`` into ``particle_q_out``/``particle_qd_out`` (the
    other buffer) and clears ``particle_f_out`` outside the set.
    """
    if rollout_active[b] == 0:
        return
    age = active_age[b]
    rebuild = int(0)
    if age < 0 or age + 1 >= params.period:
        rebuild = 1
    m2 = params.margin * params.margin
    for w in range(WHEEL_COUNT):
        d = body_x[b, FIRST_WHEEL + w] - active_anchor[b, w]
        if d[0] * d[0] + d[1] * d[1] > m2:
            rebuild = 1
    if rebuild == 0:
        active_age[b] = age + 1
        return
    reach = params.wake_radius + params.margin + SET_SLACK
    bx = params.window_blocks_x
    count = int(0)
    # The first and last rows are the halo: no corridor cell there.
    for k in range(1 + bx, 1 + (params.window_rows - 1) * bx):
        corridor = particle_corridor[b, k]
        inside = int(0)
        if lanes_any(corridor) != 0:
            if params.wake_radius <= 0.0:
                inside = 1
            else:
                x = particle_q_in[b, 0, k]
                y = particle_q_in[b, 1, k]
                moving = _moving(
                    x, y, particle_q_in[b, 2, k],
                    particle_rest[b, 0, k], particle_rest[b, 1, k], particle_rest[b, 2, k],
                    particle_qd_in[b, 0, k], particle_qd_in[b, 1, k], particle_qd_in[b, 2, k],
                )  # fmt: skip
                near = _near_wheels(body_x, b, x, y, reach)
                inside = lanes_any(lanes_and(corridor, lanes_or(near, moving)))
        if inside != 0:
            active_block_out[b, count] = k
            count += 1
        else:
            if active_flag[b, k] != 0:
                # Leaving the set: both buffers hold the frozen state from now on.
                for c in range(3):
                    particle_q_out[b, c, k] = particle_q_in[b, c, k]
                    particle_qd_out[b, c, k] = particle_qd_in[b, c, k]
            for c in range(3):
                particle_f_out[b, c, k] = vec8(0.0)
        active_flag[b, k] = inside
    active_block_count_out[b] = count
    for w in range(WHEEL_COUNT):
        active_anchor[b, w] = body_x[b, FIRST_WHEEL + w]
    active_age[b] = 0


@wp.kernel
def terrain_active_set(
    # Model:
    params: ActiveSetParams,
    # Batch:
    particle_rest: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    rollout_active: wp.array[wp.int32],
    # In (where the wheels are):
    body_x: wp.array2d[wp.vec3],
    # State in:
    particle_q_in: wp.array3d[vec8],
    particle_qd_in: wp.array3d[vec8],
    # State in/out (the set of rollout b; one thread owns it):
    active_age: wp.array[wp.int32],
    active_anchor: wp.array2d[wp.vec3],
    active_flag: wp.array2d[wp.int32],
    # Out (the list, and the blocks leaving it):
    active_block_out: wp.array2d[wp.int32],
    active_block_count_out: wp.array[wp.int32],
    particle_q_out: wp.array3d[vec8],
    particle_qd_out: wp.array3d[vec8],
    particle_f_out: wp.array3d[vec8],
):
    """``active_set_rollout``, one thread per rollout."""
    b = wp.tid()
    active_set_rollout(
        b,
        params,
        particle_rest,
        particle_corridor,
        rollout_active,
        body_x,
        particle_q_in,
        particle_qd_in,
        active_age,
        active_anchor,
        active_flag,
        active_block_out,
        active_block_count_out,
        particle_q_out,
        particle_qd_out,
        particle_f_out,
    )
