"""Wheel–terrain contact: hierarchical detection and the NONE/GRIP/SLIDE automaton.

One thread per (rollout, wheel). Candidate particles are the corridor particles of the
grid cells under the wheel; each is tested first against the wheel's bounding sphere,
then against the exact cylinder (radius R, width W) for penetration depth, normal and
contact point. The normal force is visco-elastic on the penetration and never pulls.
The tangential force follows one automaton state per (rollout, particle):

- NONE: no contact.
- GRIP: a visco-elastic spring on the tangential displacement accumulated since grip
  began (the anchor); it is the displacement of the wheel's contact point relative to
  the particle, so a wheel that rolls without slipping does not stretch it. Its
  stiffness is F_n / ``grip_length`` (at least ``tangent_ke``), so all contacts of a
  patch reach the friction limit together.
- SLIDE: Coulomb friction μ·F_n against the sliding velocity. Entered when the grip
  force exceeds μ·F_n; left for GRIP, with the anchor placed so the spring carries the
  current friction force, when the sliding speed falls below ``regrip_speed`` or the
  sliding velocity reverses within a step (it passed through zero: without this test an
  explicit Coulomb step chatters, flipping the velocity every step, and never regrips).
- Back to NONE when the shells separate.

The opposite force acts on the particle (action = reaction).
"""

import warp as wp

from .types import FIRST_WHEEL, ContactState

wp.set_module_options({"enable_backward": False})


@wp.struct
class ContactParams:
    """Settings of ``wheel_contact``: the grid, the wheel's shape and the contact laws."""

    grid_nx: int  # particles per grid row
    grid_ny: int  # grid rows
    spacing: float  # grid spacing [m]
    sphere_radius: float  # particle shell radius [m]
    wheel_radius: float  # [m]
    wheel_half_width: float  # half the wheel width [m]
    contact_ke: float  # normal stiffness [N/m]
    contact_kd: float  # normal damping [N·s/m]
    tangent_ke: float  # least GRIP stiffness [N/m]
    grip_length: float  # GRIP displacement at the friction limit per unit μ [m]
    tangent_kd: float  # GRIP damping [N·s/m]
    regrip_speed: float  # SLIDE -> GRIP below this sliding speed [m/s]
    dt: float  # time step [s]


@wp.kernel
def wheel_contact(
    # Model:
    params: ContactParams,
    particle_mu: wp.array[float],
    # Batch:
    rollout_active: wp.array[wp.int32],
    window_origin: wp.array[wp.vec2i],
    window_slot: wp.array3d[wp.int32],
    particle_gid: wp.array2d[wp.int32],
    # State in:
    body_x: wp.array2d[wp.vec3],
    body_quat: wp.array2d[wp.quat],
    body_v: wp.array2d[wp.vec3],
    body_w: wp.array2d[wp.vec3],
    particle_q: wp.array2d[wp.vec3],
    particle_qd: wp.array2d[wp.vec3],
    # State in/out (the automaton of each corridor particle):
    contact_state: wp.array2d[wp.int32],
    contact_delta: wp.array2d[wp.vec3],
    contact_owner: wp.array2d[wp.int32],
    # Out (particle_f_out accumulates: the terrain step clears it after use):
    particle_f_out: wp.array2d[wp.vec3],
    wheel_f_out: wp.array2d[wp.vec3],
    wheel_t_out: wp.array2d[wp.vec3],
    wheel_load_out: wp.array2d[float],
    wheel_state_out: wp.array2d[wp.int32],
):
    """Contact forces on wheel w of rollout b [N, N·m about the wheel centre], its normal
    load [N] and its dominant automaton state; the reactions go to the particles."""
    b, w = wp.tid()
    if rollout_active[b] == 0:
        return
    iw = FIRST_WHEEL + w
    xw = body_x[b, iw]
    qw = body_quat[b, iw]
    vw = body_v[b, iw]
    ww = body_w[b, iw]
    axis = wp.quat_rotate(qw, wp.vec3(0.0, 1.0, 0.0))
    bound = wp.sqrt(
        params.wheel_radius * params.wheel_radius
        + params.wheel_half_width * params.wheel_half_width
    )
    reach = bound + params.sphere_radius
    i0 = wp.max(int(wp.floor((xw[0] - reach) / params.spacing)), 0)
    i1 = wp.min(int(wp.ceil((xw[0] + reach) / params.spacing)), params.grid_nx - 1)
    j0 = wp.max(int(wp.floor((xw[1] - reach) / params.spacing)), 0)
    j1 = wp.min(int(wp.ceil((xw[1] + reach) / params.spacing)), params.grid_ny - 1)
    org = window_origin[b]
    wy = window_slot.shape[1]
    wx = window_slot.shape[2]
    f_sum = wp.vec3(0.0)
    t_sum = wp.vec3(0.0)
    load = float(0.0)
    load_grip = float(0.0)
    load_slide = float(0.0)
    for j in range(j0, j1 + 1):
        lj = j - org[1]
        if lj < 0 or lj >= wy:
            continue
        for i in range(i0, i1 + 1):
            li = i - org[0]
            if li < 0 or li >= wx:
                continue
            slot = window_slot[b, lj, li]
            if slot < 0:
                continue
            c = particle_q[b, slot]
            d = c - xw
            owner = contact_owner[b, slot]
            # Level 1: bounding sphere of the wheel against the particle's shell.
            if wp.length_sq(d) > reach * reach:
                # Out of this wheel's reach: clear only a contact this wheel owns (its
                # neighbours' boxes overlap on slopes; clearing theirs would reset
                # their anchors every step).
                if owner == w or owner < 0:
                    contact_state[b, slot] = ContactState.NONE
                    contact_owner[b, slot] = -1
                continue
            # Level 2: exact cylinder. Closest point q of the solid cylinder to c.
            a = wp.dot(d, axis)
            radial = d - a * axis
            rho = wp.length(radial)
            ac = wp.clamp(a, -params.wheel_half_width, params.wheel_half_width)
            rdir = wp.vec3(0.0, 0.0, -1.0)
            if rho > 1.0e-9:
                rdir = radial / rho
            pen = float(0.0)
            n = rdir  # from the wheel toward the particle
            qpt = xw + ac * axis + wp.min(rho, params.wheel_radius) * rdir
            if rho <= params.wheel_radius and wp.abs(a) <= params.wheel_half_width:
                # Centre inside the cylinder: push out radially.
                pen = params.sphere_radius + (params.wheel_radius - rho)
                qpt = xw + a * axis + params.wheel_radius * rdir
            else:
                gap = c - qpt
                dist = wp.length(gap)
                pen = params.sphere_radius - dist
                if dist > 1.0e-9:
                    n = gap / dist
            if pen <= 0.0:
                if owner == w or owner < 0:
                    contact_state[b, slot] = ContactState.NONE
                    contact_owner[b, slot] = -1
                continue
            ng = -n  # ground normal, pushing the wheel away from the particle
            vrel = vw + wp.cross(ww, qpt - xw) - particle_qd[b, slot]
            vn = wp.dot(vrel, ng)
            fn = wp.max(params.contact_ke * pen - params.contact_kd * vn, 0.0)
            vt = vrel - vn * ng
            mu = particle_mu[particle_gid[b, slot]]
            state = contact_state[b, slot]
            delta = contact_delta[b, slot]
            ft = wp.vec3(0.0)
            foreign = state != ContactState.NONE and owner >= 0 and owner != w
            if foreign:
                # Another wheel holds this particle's automaton (two wheels touching one
                # particle is rare): slide against it without touching that state.
                speed = wp.length(vt)
                if speed > 1.0e-9:
                    ft = -(wp.min(mu * fn, params.tangent_kd * speed) / speed) * vt
                f = fn * ng + ft
                f_sum += f
                t_sum += wp.cross(qpt - xw, f)
                wp.atomic_add(particle_f_out, b, slot, -f)
                load += fn
                load_slide += fn
                continue
            contact_owner[b, slot] = w
            if state == ContactState.NONE:
                state = ContactState.GRIP
                delta = wp.vec3(0.0)
            # GRIP stiffness proportional to the normal force: every contact of a patch
            # then reaches mu*F_n at the same displacement (mu * grip_length), so a wheel
            # holds up to the friction limit and slides as a whole past it.
            kt = wp.max(params.tangent_ke, fn / params.grip_length)
            if state == ContactState.SLIDE:
                speed = wp.length(vt)
                # delta holds friction / kt, so it points along the last sliding
                # velocity. A velocity that turned against it has passed through zero
                # within the step: the slide stopped, even if an explicit step overshot.
                if speed < params.regrip_speed or wp.dot(vt, delta) <= 0.0:
                    # New anchor: delta already holds the friction force / kt.
                    state = ContactState.GRIP
                else:
                    ft = -(mu * fn / speed) * vt
                    delta = -ft / kt
            if state == ContactState.GRIP:
                # Keep the anchor in the current tangent plane, then stretch it.
                delta = delta - wp.dot(delta, ng) * ng + vt * params.dt
                ft = -kt * delta - params.tangent_kd * vt
                limit = mu * fn
                mag = wp.length(ft)
                if mag > limit:
                    state = ContactState.SLIDE
                    speed = wp.length(vt)
                    if speed > 1.0e-9:
                        ft = -(limit / speed) * vt
                    else:
                        ft = ft * (limit / mag)
                    delta = -ft / kt
            contact_state[b, slot] = state
            contact_delta[b, slot] = delta
            f = fn * ng + ft
            f_sum += f
            t_sum += wp.cross(qpt - xw, f)
            wp.atomic_add(particle_f_out, b, slot, -f)
            load += fn
            if state == ContactState.GRIP:
                load_grip += fn
            else:
                load_slide += fn
    wheel_f_out[b, w] = f_sum
    wheel_t_out[b, w] = t_sum
    wheel_load_out[b, w] = load
    dominant = ContactState.NONE
    if load > 0.0:
        dominant = ContactState.GRIP
        if load_slide > load_grip:
            dominant = ContactState.SLIDE
    wheel_state_out[b, w] = dominant
