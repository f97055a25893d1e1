"""Geometric placement: the full configuration of the rover resting on the terrain.

One thread per configuration q = (x, y, θ). Each wheel, tilted with its axle, rests
where the contact model's slices touch the surface at their deepest points, lowered by
its static sink under the nominal load (contact and soil compliance); each axle takes
the mean height (less the wheel joints' static stretch) and the roll of its two wheels;
the chassis rests on the upper support line of the three axle heights (so on convex
ground the middle axle carries it and one end axle hangs), rolls by the mean of the axle
rolls (equal centring springs), pitches with the line, and sits above it by the
suspension's static extension: a placed rover starts where it settles. From that pose
come the force-angle stability margin over the support polygon of the four corner
wheels, the chassis ground clearance, the largest wheel gap, and whether the footprint
is inside the map and outside the keep-out zones.
"""

import warp as wp

from .heightfield import height_normal_at
from .types import AXLE_COUNT, BODY_COUNT, FIRST_AXLE, FIRST_WHEEL, WHEEL_COUNT

wp.set_module_options({"enable_backward": False})

# A wheel farther than this above the ground does not count as touching it [m].
WHEEL_CONTACT_GAP = wp.constant(0.05)
# Footprint samples for the map and keep-out tests: along the rover and across it.
FOOTPRINT_U = wp.constant(9)
FOOTPRINT_V = wp.constant(6)


@wp.func
def wheel_rest_height(
    heights: wp.array2d[float],
    spacing: float,
    origin: wp.vec2,
    p: wp.vec2,
    axis: wp.vec3,
    radius: float,
    half_width: float,
    slices: int,
) -> float:
    """Lowest wheel-centre height [m] at which the wheel clears the surface.

    The wheel at horizontal position ``p`` turns about ``axis`` (world frame; tilted with
    its axle's roll and the chassis pitch). As in ``kernels.contact``, each of ``slices``
    discs across the width touches at its deepest point against the local tangent plane
    (fixed-point iterations on the normal); the wheel rests on the highest demand.
    """
    best = float(-1.0e30)
    for k in range(slices):
        off = (2.0 * (float(k) + 0.5) / float(slices) - 1.0) * half_width
        c = wp.vec2(p[0] + off * axis[0], p[1] + off * axis[1])
        hn = height_normal_at(heights, spacing, origin, c[0], c[1])
        n = wp.vec3(hn[0], hn[1], hn[2])
        zc = float(0.0)
        for _it in range(3):
            d = wp.normalize(n - wp.dot(n, axis) * axis)
            q = wp.vec2(c[0] - radius * d[0], c[1] - radius * d[1])
            hn = height_normal_at(heights, spacing, origin, q[0], q[1])
            n = wp.vec3(hn[0], hn[1], hn[2])
            # The disc centre sits radius·d_z above its contact point, the slice centre
            # off·axis_z above the wheel centre.
            zc = hn[3] + radius * d[2] - off * axis[2]
        best = wp.max(best, zc)
    return best


@wp.func
def tilt_angle(rise: float, span: float, it: int) -> float:
    """Tilt [rad] of a rigid span whose ends differ in height by ``rise``.

    In the first pass the ends were sampled ``span`` apart horizontally (atan); in the
    second, at the tilted positions, so the span itself is the hypotenuse (asin).
    """
    if it == 0:
        return wp.atan2(rise, span)
    return wp.asin(wp.clamp(rise / span, -1.0, 1.0))


@wp.func
def edge_stability(a: wp.vec3, b: wp.vec3, com: wp.vec3) -> float:
    """Force-angle stability [rad] of the tip-over axis a→b (support polygon CCW from
    above): the angle gravity must turn, about the axis, to pass over it."""
    e = wp.normalize(b - a)
    rel = a - com
    l = rel - wp.dot(rel, e) * e
    g = wp.vec3(0.0, 0.0, -1.0)
    gp = g - wp.dot(g, e) * e
    return wp.atan2(-wp.dot(wp.cross(gp, l), e), wp.dot(gp, l))


@wp.struct
class PlacementParams:
    """Settings of ``place_configurations``: the grid, the rover's shape and limits."""

    spacing: float  # height grid spacing [m]
    origin: wp.vec2  # (x, y) of the height grid's sample (0, 0) [m]
    map_size: wp.vec2  # the map spans [0, map_size[0]] x [0, map_size[1]] [m]
    node_spacing: float  # particle grid spacing [m] (the keep-out raster's nodes)
    node_count: wp.vec2i  # (nx, ny) nodes of the particle grid
    keep_origin: wp.vec2i  # particle node (i, j) of the keep-out raster's (0, 0)
    chassis_size: wp.vec3  # chassis box (length, width, height) [m]
    wheel_radius: float  # [m]
    wheel_half_width: float  # half the wheel width [m]
    roll_limit: float  # axle roll-joint limit [rad]
    susp_travel: float  # suspension travel each way [m]
    map_margin: float  # the footprint must stay this far inside the map [m]
    slices: int  # contact discs across each wheel (``kernels.contact``)
    wheel_load: float  # nominal load of one wheel, m·g / 6 [N]
    sink_per_newton: float  # static sink of a wheel per newton of load [m/N]
    joint_ke: float  # point-pair connector stiffness [N/m]
    susp_ke: float  # suspension stiffness of each pivot point [N/m]
    susp_preload: float  # suspension preload of each pivot point [N]


@wp.kernel
def place_configurations(
    # Model:
    params: PlacementParams,
    heights: wp.array2d[float],
    keep_out_mask: wp.array2d[wp.int32],
    body_mass: wp.array[float],
    body_offset: wp.array[wp.vec3],
    # In:
    config: wp.array[wp.vec3],
    # Out:
    chassis_x_out: wp.array[wp.vec3],
    chassis_q_out: wp.array[wp.quat],
    axle_roll_out: wp.array[wp.vec3],
    stability_out: wp.array[float],
    clearance_out: wp.array[float],
    wheel_gap_out: wp.array[float],
    wheels_on_out: wp.array[wp.int32],
    inside_out: wp.array[wp.int32],
    keep_out_hit_out: wp.array[wp.int32],
):
    """The rover resting at configuration n = (x [m], y [m], θ [rad]): chassis pose, axle
    rolls relative to the chassis [rad], force-angle stability [deg], ground clearance
    [m], largest wheel gap [m], wheels touching, inside the map, keep-out hit."""
    spacing = params.spacing
    origin = params.origin
    chassis_size = params.chassis_size
    wheel_radius = params.wheel_radius
    wheel_half_width = params.wheel_half_width
    n = wp.tid()
    q = config[n]
    c = wp.cos(q[2])
    s = wp.sin(q[2])
    fwd = wp.vec2(c, s)
    left = wp.vec2(-s, c)
    centre = wp.vec2(q[0], q[1])
    track = body_offset[FIRST_WHEEL][1] - body_offset[FIRST_WHEEL + 1][1]
    hc = -body_offset[FIRST_AXLE][2]
    rot = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), q[2])
    x = wp.vec3(q[0], q[1], 0.0)
    zw = wp.vector(length=WHEEL_COUNT, dtype=float)
    max_gap = float(0.0)
    rel = wp.vec3(0.0)
    zc_up = float(1.0)
    pitch_prev = float(0.0)
    ext = float(0.0)
    # Three passes: the wheels sit under the *tilted* chassis, so their horizontal
    # positions depend on the tilt found in the previous pass (14 cm on a 35° slope), and
    # each wheel is tilted with its axle (a vertical disc on a 20° side slope would rest
    # 2 cm too high).
    for it in range(3):
        # Wheel centre heights, then per-axle height and world roll.
        for w in range(WHEEL_COUNT):
            ow = wp.quat_rotate(rot, body_offset[FIRST_WHEEL + w])
            p = centre + wp.vec2(ow[0], ow[1])
            ra = rot * wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), rel[w / 2])
            axis = wp.quat_rotate(ra, wp.vec3(0.0, 1.0, 0.0))
            zg = wheel_rest_height(
                heights, spacing, origin, p, axis, wheel_radius, wheel_half_width, params.slices
            )
            # Static sink under the nominal load (contact and soil compliance).
            nz = height_normal_at(heights, spacing, origin, p[0], p[1])[2]
            zw[w] = zg - params.sink_per_newton * params.wheel_load * nz
        # The axle bodies sit below their wheel centres by the wheel joints' static
        # stretch; the chassis above its axles by the suspension's static extension.
        stretch = params.wheel_load * zc_up / (2.0 * params.joint_ke)
        ext = wp.clamp(
            params.susp_preload * (1.0 - zc_up) / params.susp_ke,
            -params.susp_travel,
            params.susp_travel,
        )
        za = wp.vec3(
            0.5 * (zw[0] + zw[1]) - stretch,
            0.5 * (zw[2] + zw[3]) - stretch,
            0.5 * (zw[4] + zw[5]) - stretch,
        )
        # The left-right rise of a pitched chassis is track·cos(pitch)·sin(roll).
        span = track * wp.cos(pitch_prev)
        phi = wp.vec3(
            tilt_angle(zw[0] - zw[1], span, it),
            tilt_angle(zw[2] - zw[3], span, it),
            tilt_angle(zw[4] - zw[5], span, it),
        )
        # Upper support line through the axle heights at x_f > x_m > x_r (chassis frame).
        xf = body_offset[FIRST_AXLE][0]
        xm = body_offset[FIRST_AXLE + 1][0]
        xr = body_offset[FIRST_AXLE + 2][0]
        slope = (za[0] - za[2]) / (xf - xr)
        z0 = za[2] + slope * (0.0 - xr)
        gaps = wp.vec3(0.0)
        zmid = za[2] + slope * (xm - xr)
        if za[1] > zmid:
            # Convex: rest on the middle axle and whichever end keeps the line above.
            slope_f = (za[0] - za[1]) / (xf - xm)
            at_r = za[1] + slope_f * (xr - xm)
            if at_r >= za[2]:
                slope = slope_f
                gaps = wp.vec3(0.0, 0.0, at_r - za[2])
            else:
                slope = (za[1] - za[2]) / (xm - xr)
                gaps = wp.vec3(za[1] + slope * (xf - xm) - za[0], 0.0, 0.0)
            z0 = za[1] + slope * (0.0 - xm)
        else:
            gaps = wp.vec3(0.0, zmid - za[1], 0.0)
        pitch = tilt_angle(slope, 1.0, it)
        pitch_prev = pitch
        roll_c = (phi[0] + phi[1] + phi[2]) / 3.0
        rel = phi - wp.vec3(roll_c)
        max_gap = 0.0
        wheels_on = int(6)
        for k in range(AXLE_COUNT):
            # Past its roll limit an axle cannot follow: its high wheel lifts off.
            excess = wp.max(wp.abs(rel[k]) - params.roll_limit, 0.0)
            # The suspension takes up to its travel of a gap under a hanging axle.
            hang = wp.max(gaps[k] - params.susp_travel, 0.0)
            lift = track * wp.sin(excess)
            max_gap = wp.max(max_gap, hang + lift)
            if hang > WHEEL_CONTACT_GAP:
                wheels_on -= 2
            elif lift > WHEEL_CONTACT_GAP:
                wheels_on -= 1
            rel[k] = wp.clamp(rel[k], -params.roll_limit, params.roll_limit)
        rot = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), q[2])
        rot = rot * wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), -pitch)
        rot = rot * wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), roll_c)
        # The chassis centre sits h_c (plus the suspension extension) above the axle
        # line's midpoint along its own z.
        up = wp.quat_rotate(rot, wp.vec3(0.0, 0.0, hc + ext))
        x = wp.vec3(q[0], q[1], z0 + up[2])
        zc_up = wp.quat_rotate(rot, wp.vec3(0.0, 0.0, 1.0))[2]
    chassis_x_out[n] = x
    chassis_q_out[n] = rot
    axle_roll_out[n] = rel
    wheel_gap_out[n] = max_gap
    wheels_on_out[n] = wheels_on
    # Centre of mass and the support polygon of the corner wheels (FL, RL, RR, FR: CCW).
    com = wp.vec3(0.0)
    mass = float(0.0)
    for i in range(BODY_COUNT):
        com += body_mass[i] * (x + wp.quat_rotate(rot, body_offset[i]))
        mass += body_mass[i]
    com = com / mass
    corner = wp.vec4i(0, 4, 5, 1)  # wheel indices FL, RL, RR, FR
    margin = float(1.0e9)
    for e in range(4):
        wa = corner[e]
        wb = corner[(e + 1) % 4]
        pa = x + wp.quat_rotate(rot, body_offset[FIRST_WHEEL + wa])
        pb = x + wp.quat_rotate(rot, body_offset[FIRST_WHEEL + wb])
        pa = wp.vec3(pa[0], pa[1], zw[wa] - wheel_radius)
        pb = wp.vec3(pb[0], pb[1], zw[wb] - wheel_radius)
        margin = wp.min(margin, edge_stability(pa, pb, com))
    stability_out[n] = wp.degrees(margin)
    # Ground clearance under the chassis bottom face.
    clear = float(1.0e9)
    for ix in range(5):
        for iy in range(3):
            local = wp.vec3(
                (float(ix) / 4.0 - 0.5) * chassis_size[0],
                (float(iy) / 2.0 - 0.5) * chassis_size[1],
                -0.5 * chassis_size[2],
            )
            pw = x + wp.quat_rotate(rot, local)
            ground = height_normal_at(heights, spacing, origin, pw[0], pw[1])[3]
            clear = wp.min(clear, pw[2] - ground)
    clearance_out[n] = clear
    # Map bounds and keep-out zones over the footprint (chassis and wheels), sampled on a
    # FOOTPRINT_U x FOOTPRINT_V grid no coarser than 0.25 m for the default rover (2.1 m x
    # 1.3 m), so that a keep-out wall thinner than the rover cannot pass between samples.
    w_map = params.map_size[0]
    h_map = params.map_size[1]
    nx = params.node_count[0]
    ny = params.node_count[1]
    inside = int(1)
    hit = int(0)
    half_l = 0.5 * chassis_size[0]
    half_w = 0.5 * track + wheel_half_width
    for k in range(FOOTPRINT_U * FOOTPRINT_V):
        u = float(k % FOOTPRINT_U) / float(FOOTPRINT_U - 1) - 0.5
        v = float(k / FOOTPRINT_U) / float(FOOTPRINT_V - 1) - 0.5
        p = centre + (2.0 * u * (half_l + wheel_radius)) * fwd + (2.0 * v * half_w) * left
        if p[0] < params.map_margin or p[1] < params.map_margin or p[0] > w_map - params.map_margin:
            inside = 0
        if p[1] > h_map - params.map_margin:
            inside = 0
        # The nearest particle node; the raster covers the zones' nodes only.
        i = wp.clamp(int(wp.round(p[0] / params.node_spacing)), 0, nx - 1) - params.keep_origin[0]
        j = wp.clamp(int(wp.round(p[1] / params.node_spacing)), 0, ny - 1) - params.keep_origin[1]
        if i >= 0 and j >= 0 and j < keep_out_mask.shape[0] and i < keep_out_mask.shape[1]:
            if keep_out_mask[j, i] != 0:
                hit = 1
    inside_out[n] = inside
    keep_out_hit_out[n] = hit
