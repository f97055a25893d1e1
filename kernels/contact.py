"""Wheel–ground contact on the smooth envelope of the particle terrain, with an
elasto-plastic friction anchor per contact.

One thread per (rollout, wheel).

**The surface a wheel feels.** Every grid node k has a rest height h_k (the scene's
heightfield) and, if its particle is integrated in this rollout's corridor, a
displacement u_k = q_k − rest_q_k. The contact surface is

    h(x, y) = CR[h_rest](x, y) + B[g_k · u_k](x, y)

where CR is the Catmull-Rom bicubic of the height model (``kernels.heightfield``: at rest
the surface *is* the scene's heightfield) and B the uniform cubic B-spline of the nodes'
height changes; g_k = (−∂h/∂x, −∂h/∂y, 1) at node k turns a displacement into the height
change of the displaced surface to first order (a particle pushed along the slope leaves a
plane unchanged). The terrain step writes g_k · u_k of every window cell it steps
(``particle_dh``), so a tap reads one number. Nodes outside the corridor are static at
rest, so the ground exists
everywhere: a rollout that leaves its corridor rolls on rigid ground. Nodes outside the
map repeat the edge heights (clamped indices).

Why a B-spline for the displacement: its weights are non-negative and Σ w² varies by only
±8% over a cell, so the soil's stiffness under a load is nearly uniform over the grid
(with Catmull-Rom weights it varies 2.4×, a washboard at the grid pitch: measured at
28°/μ 0.5, summed load std/mean 0.062 and chassis acceleration std 1.8 m/s², against
0.007 and 0.19 with the B-spline).

**Contact points.** Each wheel is ``slices`` discs across its width (centred in equal
bands). Each disc finds its deepest point against the local tangent plane (two fixed-point
iterations on the normal), with penetration (h − z)·n_z. The normal force is
visco-elastic and never pulls. The force on the wheel acts at that point; its reaction
is spread over the 4 × 4 nodes with the same B-spline weights (they sum to 1, so action =
reaction; nodes outside the corridor are static and absorb their share).

The bottom point of a disc cannot see a step face or a ditch wall ahead of it: the wheel
would drive into the face until its bottom point reached the ramp. So a rim scan of the
middle disc (6 bilinear taps at 40–80° from the ground normal, which a smooth slope never
reaches) looks for ground near the rim in front and behind; where it finds some, each
slice searches its deepest rim point between 30° and 85° and, if that is a separate
contact (more than about 25° from the bottom one, the rim clear between them), adds it
with its own automaton slot (``kernels.types.SLICE_CONTACTS``).

**Friction: an elasto-plastic anchor per (rollout, wheel, slot)**, δ (world frame, kept
in the tangent plane):

- NONE: no contact (δ = 0).
- each step in contact: δ ← δ + v_t·dt, with v_t the tangential velocity of the wheel's
  contact point relative to the surface material (B-spline of the node velocities).
  The GRIP stiffness is k_t = max(``tangent_ke``, F_n / ``grip_length``), so every
  contact of a patch reaches μ·F_n at the same displacement μ·grip_length.
- GRIP: F_t = −k_t·δ − c_t·v_t, capped at μ·F_n.
- SLIDE: when |k_t·δ| > μ·F_n, δ is projected back onto the friction circle and
  F_t = −k_t·δ: exactly μ·F_n, along δ. δ is a low-pass of the slip direction, so a
  small lateral velocity that flips sign every step no longer tilts the friction off the
  slide line, and no damping acts (no Nyquist chatter). A slip that reverses shrinks δ
  back inside the circle: the return to GRIP needs no threshold.
"""

import warp as wp

from .heightfield import _cr_dw, _cr_w, height_normal_at
from .lanes import vec8
from .types import FIRST_WHEEL, LANES, ContactState

wp.set_module_options({"enable_backward": False})


@wp.struct
class ContactParams:
    """Settings of ``wheel_contact``: the grid, the wheel's shape and the contact laws.

    The gains are those of one contact slice: the simulator divides each wheel's
    parameters (``SimulationParams``) by ``slices``, so a wheel standing on all its slices
    has the wheel's stiffness and damping.
    """

    spacing: float  # grid spacing [m]
    wheel_radius: float  # [m]
    wheel_half_width: float  # half the wheel width [m]
    slices: int  # contact discs across the wheel's width
    contact_ke: float  # normal stiffness of one slice [N/m]
    contact_kd: float  # normal damping of one slice [N·s/m]
    tangent_ke: float  # least GRIP stiffness of one slice [N/m]
    grip_length: float  # GRIP displacement at the friction limit per unit μ [m]
    tangent_kd: float  # GRIP damping of one slice [N·s/m]
    dt: float  # time step [s]
    window: wp.vec2i  # (rows, cells per row) of the batch's particle windows
    map_size: wp.vec2i  # (nx, ny) nodes of the map's particle grid
    height_margin: int  # nodes of the height windows around the particle windows
    map_spacing: float  # sample spacing of the map's height model [m]
    map_origin: wp.vec2  # (x, y) of the height model's sample (0, 0) [m]


@wp.func
def _bs_w(t: float, k: int) -> float:
    """Uniform cubic B-spline weight of tap k (offsets -1, 0, 1, 2) at fraction t."""
    s = 1.0 - t
    if k == 0:
        return s * s * s / 6.0
    if k == 1:
        return (3.0 * t * t * t - 6.0 * t * t + 4.0) / 6.0
    if k == 2:
        return (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0) / 6.0
    return t * t * t / 6.0


@wp.func
def _bs_dw(t: float, k: int) -> float:
    """Derivative of ``_bs_w`` with respect to t."""
    s = 1.0 - t
    if k == 0:
        return -0.5 * s * s
    if k == 1:
        return 0.5 * (3.0 * t * t - 4.0 * t)
    if k == 2:
        return 0.5 * (-3.0 * t * t + 2.0 * t + 1.0)
    return 0.5 * t * t


@wp.func
def _cell(v: float, spacing: float, offset: int, n: int) -> wp.vec2:
    """(first cell index, fraction) on an n-node axis of coordinate v [m] in a rollout's
    frame, whose origin is node ``offset`` of the axis (clamped to the map). The index
    is found in the frame and offset as an integer, so a node 3 km from the map's
    corner costs no float32 precision."""
    g = v / spacing
    il = int(wp.floor(g))
    t = g - float(il)
    i = il + offset
    if i < 0:
        i = 0
        t = 0.0
    if i > n - 2:
        i = wp.max(n - 2, 0)
        t = 1.0
    return wp.vec2(float(i), t)


@wp.func
def _window_cell(
    window_origin: wp.vec2i,
    window: wp.vec2i,
    i: int,
    j: int,
    nx: int,
    ny: int,
) -> int:
    """Cell of node (i, j) in a rollout's window (``kernels.terrain``: rows of ``window[1]``
    cells), or -1 outside the window or the map (static ground). A window cell outside
    the corridor holds its rest state, so it reads as static ground too."""
    if i < 0 or j < 0 or i >= nx or j >= ny:
        return -1
    li = i - window_origin[0]
    lj = j - window_origin[1]
    if li < 0 or lj < 0 or lj >= window[0] or li >= window[1]:
        return -1
    return lj * window[1] + li


@wp.func
def _cell_vec3(a: wp.array3d[vec8], b: int, cell: int) -> wp.vec3:
    """The (x, y, z) of window cell ``cell`` of rollout b in a (B, 3, NB) block array."""
    k = 1 + cell / LANES
    lane = cell - (k - 1) * LANES
    return wp.vec3(a[b, 0, k][lane], a[b, 1, k][lane], a[b, 2, k][lane])


@wp.func
def _cell_float(a: wp.array2d[vec8], b: int, cell: int) -> float:
    """The value of window cell ``cell`` of rollout b in a (B, NB) block array."""
    k = 1 + cell / LANES
    return a[b, k][cell - (k - 1) * LANES]


@wp.func
def _cell_add(a_out: wp.array3d[vec8], b: int, cell: int, v: wp.vec3):
    """Adds ``v`` to window cell ``cell`` of rollout b (atomically: the wheels of a
    rollout run on different threads)."""
    k = 1 + cell / LANES
    lane = cell - (k - 1) * LANES
    a_out[b, 0, k][lane] += v[0]
    a_out[b, 1, k][lane] += v[1]
    a_out[b, 2, k][lane] += v[2]


@wp.func
def _node_value(
    values: wp.array3d[float], params: ContactParams, org: wp.vec2i, b: int, i: int, j: int
) -> float:
    """Map node (i, j)'s value in rollout b's node window ``values`` (B, rows, cols): the
    window of ``params.height_margin`` nodes around the particle window at ``org``. The
    indices are clamped to the map (its edge values repeat past it), then to the window
    (a point beyond it reads the window's edge)."""
    ic = wp.clamp(i, 0, params.map_size[0] - 1)
    jc = wp.clamp(j, 0, params.map_size[1] - 1)
    li = wp.clamp(ic - org[0] + params.height_margin, 0, values.shape[2] - 1)
    lj = wp.clamp(jc - org[1] + params.height_margin, 0, values.shape[1] - 1)
    return values[b, lj, li]


@wp.func
def _map_surface(
    map_height: wp.array2d[float],
    params: ContactParams,
    org: wp.vec2i,
    frame_z: float,
    x: float,
    y: float,
) -> wp.vec4:
    """(unit normal, height [m]) of the map's height model at (x, y) of a rollout's
    frame (origin: node ``org`` at height ``frame_z``), for points past its node window."""
    gx = x + float(org[0]) * params.spacing
    gy = y + float(org[1]) * params.spacing
    hn = height_normal_at(map_height, params.map_spacing, params.map_origin, gx, gy)
    return wp.vec4(hn[0], hn[1], hn[2], hn[3] - frame_z)


@wp.func
def _in_node_window(
    values: wp.array3d[float], params: ContactParams, org: wp.vec2i, i0: int, j0: int, k: int
) -> int:
    """1 when the nodes i0 - 1 .. i0 + k, j0 - 1 .. j0 + k (clamped to the map) all lie in
    the rollout's node window ``values`` (``_node_value``), else 0."""
    nx = params.map_size[0]
    ny = params.map_size[1]
    m = params.height_margin
    lo_i = wp.clamp(i0 - 1, 0, nx - 1) - org[0] + m
    hi_i = wp.clamp(i0 + k, 0, nx - 1) - org[0] + m
    lo_j = wp.clamp(j0 - 1, 0, ny - 1) - org[1] + m
    hi_j = wp.clamp(j0 + k, 0, ny - 1) - org[1] + m
    if lo_i < 0 or lo_j < 0 or hi_i >= values.shape[2] or hi_j >= values.shape[1]:
        return 0
    return 1


@wp.func
def _weights4(t: float):
    """Catmull-Rom and B-spline tap weights and their derivatives at fraction t."""
    return (
        wp.vec4(_cr_w(t, 0), _cr_w(t, 1), _cr_w(t, 2), _cr_w(t, 3)),
        wp.vec4(_cr_dw(t, 0), _cr_dw(t, 1), _cr_dw(t, 2), _cr_dw(t, 3)),
        wp.vec4(_bs_w(t, 0), _bs_w(t, 1), _bs_w(t, 2), _bs_w(t, 3)),
        wp.vec4(_bs_dw(t, 0), _bs_dw(t, 1), _bs_dw(t, 2), _bs_dw(t, 3)),
    )


@wp.func
def _surface(
    map_height: wp.array2d[float],
    heights: wp.array3d[float],
    particle_dh: wp.array2d[vec8],
    particle_qd: wp.array3d[vec8],
    org: wp.vec2i,
    frame_z: float,
    params: ContactParams,
    b: int,
    spacing: float,
    x: float,
    y: float,
    full: int,
):
    """(unit normal, height [m]) of rollout b's contact surface at (x, y) [m], and the
    surface material's velocity there [m/s]. ``full`` 0: the rest surface only (the
    heightfield, no velocity); 1: with the particle displacements; 2: also the velocity.
    One pass computes the Catmull-Rom and B-spline weights of every tap once.

    The rest heights come from the rollout's node window; a point whose taps leave it
    (far past the corridor: the particles there are at rest) reads the map's height
    model ``map_height`` instead, so there is ground everywhere."""
    nx = params.map_size[0]
    ny = params.map_size[1]
    window = params.window
    cx = _cell(x, spacing, org[0], nx)
    cy = _cell(y, spacing, org[1], ny)
    i0 = int(cx[0])
    j0 = int(cy[0])
    if _in_node_window(heights, params, org, i0, j0, 2) == 0:
        return _map_surface(map_height, params, org, frame_z, x, y), wp.vec3(0.0)
    wxc, dwxc, wxb, dwxb = _weights4(cx[1])
    wyc, dwyc, wyb, dwyb = _weights4(cy[1])
    h = float(0.0)
    hx = float(0.0)
    hy = float(0.0)
    vs = wp.vec3(0.0)
    for r in range(4):
        jj = j0 + r - 1
        for q in range(4):
            ii = i0 + q - 1
            h0 = _node_value(heights, params, org, b, ii, jj)
            h += wyc[r] * wxc[q] * h0
            hx += wyc[r] * dwxc[q] * h0
            hy += dwyc[r] * wxc[q] * h0
            if full != 0:
                cell = _window_cell(org, window, ii, jj, nx, ny)
                if cell >= 0:
                    dh = _cell_float(particle_dh, b, cell)
                    h += wyb[r] * wxb[q] * dh
                    hx += wyb[r] * dwxb[q] * dh
                    hy += dwyb[r] * wxb[q] * dh
                    if full == 2:
                        vs += (wyb[r] * wxb[q]) * _cell_vec3(particle_qd, b, cell)
    n = wp.normalize(wp.vec3(-hx / spacing, -hy / spacing, 1.0))
    return wp.vec4(n[0], n[1], n[2], h), vs


@wp.func
def _bilinear(
    map_height: wp.array2d[float],
    heights: wp.array3d[float],
    params: ContactParams,
    org: wp.vec2i,
    frame_z: float,
    b: int,
    x: float,
    y: float,
) -> float:
    """Rest height [m] by bilinear interpolation (the cheap test of the rim scan); the
    map's height model past the node window (as ``_surface``)."""
    nx = params.map_size[0]
    ny = params.map_size[1]
    cx = _cell(x, params.spacing, org[0], nx)
    cy = _cell(y, params.spacing, org[1], ny)
    i0 = int(cx[0])
    j0 = int(cy[0])
    if _in_node_window(heights, params, org, i0 + 1, j0 + 1, 0) == 0:
        return _map_surface(map_height, params, org, frame_z, x, y)[3]
    i1 = wp.min(i0 + 1, nx - 1)
    j1 = wp.min(j0 + 1, ny - 1)
    a = _node_value(heights, params, org, b, i0, j0) * (1.0 - cx[1])
    a += _node_value(heights, params, org, b, i1, j0) * cx[1]
    c = _node_value(heights, params, org, b, i0, j1) * (1.0 - cx[1])
    c += _node_value(heights, params, org, b, i1, j1) * cx[1]
    return a * (1.0 - cy[1]) + c * cy[1]


@wp.func
def _add_contact(
    res: wp.vec4,
    arm: wp.vec3,
    f_sum: wp.vec3,
    t_sum: wp.vec3,
    load: float,
    load_grip: float,
    load_slide: float,
):
    """The wheel's sums with one more contact: ``res`` as ``_contact`` returns it, ``arm``
    the contact point less the wheel centre [m]. Returns (force [N], torque [N·m], load,
    load in grip, load in slide [N])."""
    f = wp.vec3(res[0], res[1], res[2])
    grip = load_grip
    slide = load_slide
    if res[3] > 0.0:
        grip = load_grip + res[3]
    else:
        slide = load_slide - res[3]
    return f_sum + f, t_sum + wp.cross(arm, f), load + wp.abs(res[3]), grip, slide


@wp.func
def _contact(
    params: ContactParams,
    node_mu: wp.array3d[float],
    org: wp.vec2i,
    b: int,
    w: int,
    k: int,
    xw: wp.vec3,
    vw: wp.vec3,
    ww: wp.vec3,
    p: wp.vec3,
    n: wp.vec3,
    pen: float,
    vs: wp.vec3,
    # In/out (the friction anchor of slot k of wheel w):
    contact_state: wp.array3d[wp.int32],
    contact_delta: wp.array3d[wp.vec3],
    # Out (accumulated):
    particle_f_out: wp.array3d[vec8],
) -> wp.vec4:
    """One contact of wheel w (centre xw, velocity vw, spin ww) at its point p (normal n,
    penetration pen > 0 [m], surface material velocity vs), automaton slot k: normal
    force, friction, the reaction on the corridor nodes. Returns (force on the wheel [N],
    F_n [N]), F_n negative when the contact slides."""
    nx = params.map_size[0]
    ny = params.map_size[1]
    window = params.window
    vrel = vw + wp.cross(ww, p - xw) - vs
    vn = wp.dot(vrel, n)
    fn = wp.max(params.contact_ke * pen - params.contact_kd * vn, 0.0)
    vt = vrel - vn * n
    inv_s = 1.0 / params.spacing
    # The nearest node: found in the rollout's frame, offset to the map's indices.
    mi = int(wp.round(p[0] * inv_s)) + org[0]
    mj = int(wp.round(p[1] * inv_s)) + org[1]
    mu = _node_value(node_mu, params, org, b, mi, mj)
    state = contact_state[b, w, k]
    delta = contact_delta[b, w, k]
    if state == ContactState.NONE:
        delta = wp.vec3(0.0)
    # GRIP stiffness proportional to the normal force: every contact of a patch reaches
    # mu*F_n at the same displacement (mu * grip_length), so a wheel holds up to the
    # friction limit and slides as a whole past it.
    kt = wp.max(params.tangent_ke, fn / params.grip_length)
    limit = mu * fn
    ft = wp.vec3(0.0)
    # Elasto-plastic anchor: stretch it in the current tangent plane, then project it
    # back onto the friction circle if it left it.
    delta = delta - wp.dot(delta, n) * n + vt * params.dt
    el = kt * wp.length(delta)
    if el > limit:
        state = ContactState.SLIDE
        delta = delta * (limit / el)
        ft = -kt * delta
    else:
        state = ContactState.GRIP
        ft = -kt * delta - params.tangent_kd * vt
        mag = wp.length(ft)
        if mag > limit:
            ft = ft * (limit / mag)
    contact_state[b, w, k] = state
    contact_delta[b, w, k] = delta
    f = fn * n + ft
    # Reaction on the corridor nodes (static nodes absorb their share).
    cx = _cell(p[0], params.spacing, org[0], nx)
    cy = _cell(p[1], params.spacing, org[1], ny)
    i0 = int(cx[0])
    j0 = int(cy[0])
    wx = wp.vec4(_bs_w(cx[1], 0), _bs_w(cx[1], 1), _bs_w(cx[1], 2), _bs_w(cx[1], 3))
    wy = wp.vec4(_bs_w(cy[1], 0), _bs_w(cy[1], 1), _bs_w(cy[1], 2), _bs_w(cy[1], 3))
    for r in range(4):
        jj = j0 + r - 1
        for q in range(4):
            cell = _window_cell(org, window, i0 + q - 1, jj, nx, ny)
            if cell >= 0:
                _cell_add(particle_f_out, b, cell, -(wy[r] * wx[q]) * f)
    signed = fn
    if state == ContactState.SLIDE:
        signed = -fn
    return wp.vec4(f[0], f[1], f[2], signed)


@wp.func
def _rim(c: wp.vec3, up: wp.vec3, fwd: wp.vec3, radius: float, phi: float) -> wp.vec3:
    """Point of a disc's rim at angle phi [rad] from its lowest point toward ``fwd``."""
    return c + radius * (wp.sin(phi) * fwd - wp.cos(phi) * up)


@wp.func
def contact_wheel(
    b: int,
    w: int,
    # Model:
    params: ContactParams,
    map_height: wp.array2d[float],
    # Batch (the node windows, and where each rollout's particle window lies):
    node_height: wp.array3d[float],
    node_mu: wp.array3d[float],
    rollout_active: wp.array[wp.int32],
    window_origin: wp.array[wp.vec2i],
    frame_z: wp.array[float],
    # State in:
    body_x: wp.array2d[wp.vec3],
    body_quat: wp.array2d[wp.quat],
    body_v: wp.array2d[wp.vec3],
    body_w: wp.array2d[wp.vec3],
    particle_dh: wp.array2d[vec8],
    particle_qd: wp.array3d[vec8],
    # State in/out (the friction anchor of every contact slot of every wheel):
    contact_state: wp.array3d[wp.int32],
    contact_delta: wp.array3d[wp.vec3],
    # Out (particle_f_out accumulates: the terrain step clears it after use):
    particle_f_out: wp.array3d[vec8],
    wheel_f_out: wp.array2d[wp.vec3],
    wheel_t_out: wp.array2d[wp.vec3],
    wheel_load_out: wp.array2d[float],
    wheel_state_out: wp.array2d[wp.int32],
):
    """Contact forces on wheel w of rollout b [N, N·m about the wheel centre], its normal
    load [N] and its dominant contact state; the reactions go to the corridor nodes.

    ``map_height`` the map's height model (``ContactParams.map_spacing``, ``map_origin``),
    read past the node windows; ``node_height`` (B, rows, cols) the rest heights [m] of
    the map nodes around each
    rollout's particle window (``_node_value``) and ``node_mu`` their friction
    coefficients; ``particle_dh`` (B, NB) the height change of the displaced surface at
    each window cell [m] (``kernels.terrain``) and ``particle_qd`` (B, 3, NB) the cells'
    velocities [m/s]. ``contact_state`` and ``contact_delta`` are (B, WHEEL_COUNT,
    SLICE_CONTACTS·slices): slot k is the bottom contact of slice k, slices + k its
    front and 2·slices + k its rear second contact (``kernels.types.SLICE_CONTACTS``).
    """
    if rollout_active[b] == 0:
        return
    slices = params.slices
    radius = params.wheel_radius
    spacing = params.spacing
    iw = FIRST_WHEEL + w
    xw = body_x[b, iw]
    qw = body_quat[b, iw]
    vw = body_v[b, iw]
    ww = body_w[b, iw]
    org = window_origin[b]
    fz = frame_z[b]
    axis = wp.quat_rotate(qw, wp.vec3(0.0, 1.0, 0.0))
    up = wp.normalize(wp.vec3(0.0, 0.0, 1.0) - axis[2] * axis)
    f_sum = wp.vec3(0.0)
    t_sum = wp.vec3(0.0)
    load = float(0.0)
    load_grip = float(0.0)
    load_slide = float(0.0)
    # The rest surface below the middle disc: its normal orients the rim scan and the
    # second contacts (angles from the ground normal, so smooth slopes never look like a
    # step), and the middle slice starts from it.
    mid_k = slices / 2
    c_mid = (
        xw + ((2.0 * (float(mid_k) + 0.5) / float(slices) - 1.0) * params.wheel_half_width) * axis
    )
    hn_mid, _vz = _surface(
        map_height, node_height, particle_dh, particle_qd, org, fz, params, b, spacing,
        c_mid[0] - radius * up[0], c_mid[1] - radius * up[1], 0,
    )  # fmt: skip
    nc = wp.vec3(hn_mid[0], hn_mid[1], hn_mid[2])
    up_n = wp.normalize(nc - wp.dot(nc, axis) * axis)
    fwd = wp.cross(axis, up_n)
    # Rim scan of the wheel centre's disc (rest surface, bilinear): is there ground in
    # front of or behind the wheel high enough to touch its rim (a step face, a wall)?
    near_front = int(0)
    near_back = int(0)
    for side in range(2):
        sg = 1.0 - 2.0 * float(side)
        for a in range(3):
            phi = sg * (0.7 + 0.35 * float(a))  # 40, 60 and 80 degrees
            r = _rim(xw, up_n, fwd, radius, phi)
            if r[2] < _bilinear(map_height, node_height, params, org, fz, b, r[0], r[1]) + 0.03:
                if side == 0:
                    near_front = 1
                else:
                    near_back = 1
    for k in range(slices):
        off = (2.0 * (float(k) + 0.5) / float(slices) - 1.0) * params.wheel_half_width
        c = xw + off * axis
        # Deepest point of the disc: the rest surface below the disc's lowest point gives
        # the normal; the point of the rim along it is evaluated on the full surface.
        p0 = c - radius * up
        hn = hn_mid
        if k != mid_k:
            hn, _vz = _surface(
                map_height, node_height, particle_dh, particle_qd, org, fz, params, b,
                spacing, p0[0], p0[1], 0,
            )  # fmt: skip
        n = wp.vec3(hn[0], hn[1], hn[2])
        pen0 = (hn[3] - p0[2]) * n[2]
        p = c - radius * wp.normalize(n - wp.dot(n, axis) * axis)
        hn, vs = _surface(
            map_height, node_height, particle_dh, particle_qd, org, fz, params, b, spacing,
            p[0], p[1], 2,
        )  # fmt: skip
        n = wp.vec3(hn[0], hn[1], hn[2])
        pen = (hn[3] - p[2]) * n[2]
        if pen0 > pen + 1.0e-3:
            # On a sharp convex edge (a step's lip) the normal below the centre points
            # far off and the fixed point jumps; the lowest point is then the deeper one.
            p = p0
            hn, vs = _surface(
                map_height, node_height, particle_dh, particle_qd, org, fz, params, b,
                spacing, p[0], p[1], 2,
            )  # fmt: skip
            n = wp.vec3(hn[0], hn[1], hn[2])
            pen = (hn[3] - p[2]) * n[2]
        if pen > 0.0:
            res = _contact(
                params, node_mu, org, b, w, k, xw, vw, ww, p, n,
                pen, vs, contact_state, contact_delta, particle_f_out,
            )  # fmt: skip
            f_sum, t_sum, load, load_grip, load_slide = _add_contact(
                res, p - xw, f_sum, t_sum, load, load_grip, load_slide
            )
        else:
            contact_state[b, w, k] = ContactState.NONE
            contact_delta[b, w, k] = wp.vec3(0.0)
        # Second contacts on the same disc, in front and behind (a concave corner: the
        # foot of a step, a ditch wall), where the rim scan found ground near the rim.
        for side in range(2):
            slot = (1 + side) * slices + k
            near = near_front
            if side == 1:
                near = near_back
            found = int(0)
            if near != 0:
                sg = 1.0 - 2.0 * float(side)
                # Deepest rim point between 30 and 85 degrees from the ground normal
                # (vertical gap), refined by a parabola through its neighbours.
                best = float(1.0e9)
                best_phi = float(0.0)
                for a in range(5):
                    phi = sg * (0.52 + 0.24 * float(a))
                    r = _rim(c, up_n, fwd, radius, phi)
                    hr, _vz = _surface(
                        map_height, node_height, particle_dh, particle_qd, org, fz, params,
                        b, spacing, r[0], r[1], 1,
                    )  # fmt: skip
                    g = r[2] - hr[3]
                    if g < best:
                        best = g
                        best_phi = phi
                if best < 0.0:
                    step = 0.12 * sg
                    r0 = _rim(c, up_n, fwd, radius, best_phi - step)
                    r2 = _rim(c, up_n, fwd, radius, best_phi + step)
                    h0, _vz = _surface(
                        map_height, node_height, particle_dh, particle_qd, org, fz, params,
                        b, spacing, r0[0], r0[1], 1,
                    )  # fmt: skip
                    h2, _vz = _surface(
                        map_height, node_height, particle_dh, particle_qd, org, fz, params,
                        b, spacing, r2[0], r2[1], 1,
                    )  # fmt: skip
                    g0 = r0[2] - h0[3]
                    g2 = r2[2] - h2[3]
                    curv = g0 - 2.0 * best + g2
                    shift = float(0.0)
                    if curv > 1.0e-9:
                        shift = wp.clamp(0.5 * (g0 - g2) / curv, -1.0, 1.0)
                    phi2 = best_phi + shift * step
                    q2 = _rim(c, up_n, fwd, radius, phi2)
                    # A separate contact only: well away from the bottom contact, with
                    # the rim clear of the ground between the two (a corner, not one
                    # patch).
                    sep = wp.dot(wp.normalize(q2 - c), wp.normalize(p - c))
                    mid = _rim(c, up_n, fwd, radius, 0.5 * phi2)
                    hm, _vz = _surface(
                        map_height, node_height, particle_dh, particle_qd, org, fz, params,
                        b, spacing, mid[0], mid[1], 1,
                    )  # fmt: skip
                    if pen <= 0.0 or (sep < 0.9 and mid[2] > hm[3]):
                        hn2, vs2 = _surface(
                            map_height, node_height, particle_dh, particle_qd, org,
                            fz, params, b, spacing, q2[0], q2[1], 2,
                        )  # fmt: skip
                        n2 = wp.vec3(hn2[0], hn2[1], hn2[2])
                        pen2 = (hn2[3] - q2[2]) * n2[2]
                        if pen2 > 0.0:
                            found = 1
                            res = _contact(
                                params, node_mu, org, b, w, slot,
                                xw, vw, ww, q2, n2, pen2, vs2, contact_state, contact_delta,
                                particle_f_out,
                            )  # fmt: skip
                            f_sum, t_sum, load, load_grip, load_slide = _add_contact(
                                res, q2 - xw, f_sum, t_sum, load, load_grip, load_slide
                            )
            if found == 0:
                contact_state[b, w, slot] = ContactState.NONE
                contact_delta[b, w, slot] = wp.vec3(0.0)
    wheel_f_out[b, w] = f_sum
    wheel_t_out[b, w] = t_sum
    wheel_load_out[b, w] = load
    dominant = ContactState.NONE
    if load > 0.0:
        dominant = ContactState.GRIP
        if load_slide > load_grip:
            dominant = ContactState.SLIDE
    wheel_state_out[b, w] = dominant


@wp.kernel
def wheel_contact(
    # Model:
    params: ContactParams,
    map_height: wp.array2d[float],
    # Batch (the node windows, and where each rollout's particle window lies):
    node_height: wp.array3d[float],
    node_mu: wp.array3d[float],
    rollout_active: wp.array[wp.int32],
    window_origin: wp.array[wp.vec2i],
    frame_z: wp.array[float],
    # State in:
    body_x: wp.array2d[wp.vec3],
    body_quat: wp.array2d[wp.quat],
    body_v: wp.array2d[wp.vec3],
    body_w: wp.array2d[wp.vec3],
    particle_dh: wp.array2d[vec8],
    particle_qd: wp.array3d[vec8],
    # State in/out (the friction anchor of every contact slot of every wheel):
    contact_state: wp.array3d[wp.int32],
    contact_delta: wp.array3d[wp.vec3],
    # Out (particle_f_out accumulates: the terrain step clears it after use):
    particle_f_out: wp.array3d[vec8],
    wheel_f_out: wp.array2d[wp.vec3],
    wheel_t_out: wp.array2d[wp.vec3],
    wheel_load_out: wp.array2d[float],
    wheel_state_out: wp.array2d[wp.int32],
):
    """``contact_wheel``, one thread per (rollout, wheel)."""
    b, w = wp.tid()
    contact_wheel(
        b,
        w,
        params,
        map_height,
        node_height,
        node_mu,
        rollout_active,
        window_origin,
        frame_z,
        body_x,
        body_quat,
        body_v,
        body_w,
        particle_dh,
        particle_qd,
        contact_state,
        contact_delta,
        particle_f_out,
        wheel_f_out,
        wheel_t_out,
        wheel_load_out,
        wheel_state_out,
    )


@wp.kernel
def sample_surface(
    params: ContactParams,
    map_height: wp.array2d[float],
    node_height: wp.array3d[float],
    window_origin: wp.array[wp.vec2i],
    frame_z: wp.array[float],
    particle_dh: wp.array2d[vec8],
    particle_qd: wp.array3d[vec8],
    rollout: int,
    xy: wp.array[wp.vec2],
    surface_out: wp.array[wp.vec4],
):
    """The contact surface of one rollout at points ``xy`` [m]: (unit normal, height [m])
    as ``wheel_contact`` sees it, with the rollout's particle displacements (for tests and
    the fidelity tool). One thread per point."""
    t = wp.tid()
    hn, _vs = _surface(
        map_height, node_height, particle_dh, particle_qd, window_origin[rollout],
        frame_z[rollout], params,
        rollout, params.spacing, xy[t][0], xy[t][1], 1,
    )  # fmt: skip
    surface_out[t] = hn
