"""Rollout programs: the tracking controller, failure monitors and trajectory recording.

One thread per rollout, run at the start of every step, before contact and integration.

Programs (``ctrl_mode``): HOLD (brakes on every wheel), DRIVE (chassis speed v and yaw
rate ω for a time, then HOLD), TRACK (follow a list of nominal segments), FREE (motors
off), TORQUE (fixed wheel torques in ``wheel_target``).

TRACK follows the paper's local motion scheme: towards the current segment's sub-goal it
hypothesises a nominal sub-path, the shortest CSC Dubins curve from the rover's actual
simulated pose, and tracks it; every ``replan_period`` it hypothesises again from where
the rover really is. A reference point moves along the sub-path at the cruise speed
(ramped by ``accel``, and slowed so it never asks for more than ``yaw_rate_max``);
Kanayama's law turns the pose error into (v, ω); a yaw-rate PI
loop corrects ω, because a skid-steered rover turns only at a fraction of the kinematic
rate; skid steering turns (v, ω) into left and right wheel speed targets, which the motor
PD of ``kernels.bodies`` turns into saturated torques. Reverse segments are tracked as a
forward rover with its heading flipped by π.

Failure codes (``rollout_status``): 1 OK, 2 SLIP (deviation from the nominal segment above
``d_max`` or heading error above the limit, or a missed sub-goal), 3 TIPOVER, 4
CONTACT_LOST, 5 DIVERGED, 6 TIMEOUT. 0 is still running.
"""

import warp as wp

from .dubins import dubins_csc, dubins_pose
from .types import (
    BODY_COUNT,
    CHASSIS,
    FIRST_AXLE,
    FIRST_WHEEL,
    WHEEL_COUNT,
    Mode,
    Outcome,
    WheelMode,
)

wp.set_module_options({"enable_backward": False})

PI = wp.constant(3.141592653589793)


@wp.struct
class ControlParams:
    dt: float
    wheel_radius: float
    track: float
    max_wheel_speed: float
    cruise_speed: float
    accel: float
    k_x: float
    k_y: float
    k_theta: float
    yaw_ff: float
    yaw_kp: float
    yaw_ki: float
    yaw_int_max: float
    yaw_rate_max: float
    replan_period: float
    replan_min_remaining: float
    d_max: float
    heading_dev_max: float
    subgoal_tolerance: float
    subgoal_heading: float
    contact_lost_s: float
    speed_bound: float
    spin_bound: float
    record_every: int
    frame_capacity: int


@wp.func
def wrap_angle(a: float) -> float:
    return a - 2.0 * PI * wp.floor((a + PI) / (2.0 * PI))


@wp.func
def segment_deviation(p: wp.vec2, start: wp.vec3, shape: wp.vec3) -> wp.vec2:
    """Distance [m] from p to a nominal segment, and the segment's heading [rad] there.

    ``start`` = (x, y, θ) of the vehicle at the segment start; ``shape`` = (κ [1/m] as
    dθ/ds along the vehicle's travel, length [m], direction +1 forward / -1 reverse).
    """
    kappa = shape[0]
    length = shape[1]
    dirn = shape[2]
    p0 = wp.vec2(start[0], start[1])
    th0 = start[2]
    h = wp.vec2(wp.cos(th0), wp.sin(th0))
    result = wp.vec2(0.0, th0)
    if wp.abs(kappa) < 1.0e-6:
        t = wp.clamp(wp.dot(p - p0, h) * dirn, 0.0, length)
        result = wp.vec2(wp.length(p - (p0 + (t * dirn) * h)), th0)
    else:
        rho = 1.0 / kappa  # signed radius: centre to the left for kappa > 0
        c = p0 + rho * wp.vec2(-h[1], h[0])
        r0 = p0 - c
        rp = p - c
        phi0 = wp.atan2(r0[1], r0[0])
        phip = wp.atan2(rp[1], rp[0])
        total = kappa * dirn * length  # signed angle swept around the centre
        delta = wrap_angle(phip - phi0)
        lo = wp.min(0.0, total)
        hi = wp.max(0.0, total)
        if delta >= lo and delta <= hi:
            result = wp.vec2(wp.abs(wp.length(rp) - wp.abs(rho)), th0 + delta)
        else:
            phi1 = phi0 + total
            p1 = c + wp.abs(rho) * wp.vec2(wp.cos(phi1), wp.sin(phi1))
            d0 = wp.length(p - p0)
            d1 = wp.length(p - p1)
            if d0 < d1:
                result = wp.vec2(d0, th0)
            else:
                result = wp.vec2(d1, th0 + total)
    return result


@wp.func
def segment_end(start: wp.vec3, shape: wp.vec3) -> wp.vec3:
    """Vehicle pose (x, y, θ) at the end of a nominal segment."""
    kappa = shape[0]
    travel = shape[1] * shape[2]
    half = 0.5 * kappa * travel
    sinc = 1.0 - half * half / 6.0
    if wp.abs(half) > 1.0e-3:
        sinc = wp.sin(half) / half
    chord = travel * sinc
    mid = start[2] + half
    return wp.vec3(
        start[0] + chord * wp.cos(mid), start[1] + chord * wp.sin(mid), start[2] + 2.0 * half
    )


@wp.func
def segment_radius(shape: wp.vec3, r_min: float) -> float:
    """Dubins radius for re-hypothesis: the segment's own radius for arcs, else r_min, so
    that from the segment's start the sub-path is the segment itself."""
    r = r_min
    if wp.abs(shape[0]) > 1.0e-6:
        r = wp.max(r_min, 1.0 / wp.abs(shape[0]))
    return r


@wp.kernel
def control_step(
    # Model:
    cp: ControlParams,
    r_min: float,
    # Program (per rollout):
    ctrl_mode: wp.array(dtype=wp.int32),
    program_start: wp.array(dtype=float),
    drive_cmd: wp.array(dtype=wp.vec3),
    seg_start: wp.array2d(dtype=wp.vec3),
    seg_shape: wp.array2d(dtype=wp.vec3),
    seg_count: wp.array(dtype=wp.int32),
    time_limit: wp.array(dtype=float),
    tilt_limit: wp.array(dtype=float),
    contact_check: wp.array(dtype=wp.int32),
    # State in:
    body_x: wp.array2d(dtype=wp.vec3),
    body_quat: wp.array2d(dtype=wp.quat),
    body_v: wp.array2d(dtype=wp.vec3),
    body_w: wp.array2d(dtype=wp.vec3),
    wheel_load: wp.array2d(dtype=float),
    wheel_state: wp.array2d(dtype=wp.int32),
    wheel_torque: wp.array2d(dtype=float),
    # Controller state (in/out):
    sim_time: wp.array(dtype=float),
    sim_step: wp.array(dtype=wp.int32),
    track_seg: wp.array(dtype=wp.int32),
    dub_origin: wp.array(dtype=wp.vec3),
    dub_path: wp.array(dtype=wp.vec4),
    dub_radius: wp.array(dtype=float),
    dub_s: wp.array(dtype=float),
    replan_time: wp.array(dtype=float),
    v_ref: wp.array(dtype=float),
    yaw_int: wp.array(dtype=float),
    low_contact_time: wp.array(dtype=float),
    # Out:
    rollout_active: wp.array(dtype=wp.int32),
    rollout_status: wp.array(dtype=wp.int32),
    wheel_target: wp.array2d(dtype=float),
    wheel_mode: wp.array2d(dtype=wp.int32),
    metric_max_dev: wp.array(dtype=float),
    metric_max_heading_dev: wp.array(dtype=float),
    metric_max_roll: wp.array(dtype=float),
    metric_max_pitch: wp.array(dtype=float),
    metric_slip_sum: wp.array(dtype=float),
    metric_slip_count: wp.array(dtype=float),
    # Recording out:
    frame_count: wp.array(dtype=wp.int32),
    frame_time: wp.array2d(dtype=float),
    frame_body_x: wp.array3d(dtype=wp.vec3),
    frame_body_quat: wp.array3d(dtype=wp.quat),
    frame_velocity: wp.array2d(dtype=wp.vec3),
    frame_wheel_state: wp.array3d(dtype=wp.int32),
    frame_wheel_slip: wp.array3d(dtype=float),
    frame_wheel_torque: wp.array3d(dtype=float),
    frame_wheel_load: wp.array3d(dtype=float),
    frame_segment: wp.array2d(dtype=wp.int32),
):
    b = wp.tid()
    if rollout_active[b] == 0:
        return
    t = sim_time[b]
    step = sim_step[b]
    xc = body_x[b, CHASSIS]
    qc = body_quat[b, CHASSIS]
    vc = body_v[b, CHASSIS]
    zc = wp.quat_rotate(qc, wp.vec3(0.0, 0.0, 1.0))
    xa = wp.quat_rotate(qc, wp.vec3(1.0, 0.0, 0.0))
    ya = wp.quat_rotate(qc, wp.vec3(0.0, 1.0, 0.0))
    pitch = wp.asin(wp.clamp(xa[2], -1.0, 1.0))
    roll = wp.asin(wp.clamp(ya[2], -1.0, 1.0))
    if zc[2] < 0.0:
        roll = PI / 2.0  # upside down counts as fully rolled over
    theta = wp.atan2(xa[1], xa[0])
    yaw_rate = wp.dot(body_w[b, CHASSIS], zc)

    # Per-wheel slip ratio: (surface speed - ground speed) / the larger of the two.
    slip_total = float(0.0)
    contacts = int(0)
    for w in range(WHEEL_COUNT):
        iw = FIRST_WHEEL + w
        ia = FIRST_AXLE + w / 2
        axis = wp.quat_rotate(body_quat[b, ia], wp.vec3(0.0, 1.0, 0.0))
        fwd = wp.cross(axis, wp.vec3(0.0, 0.0, 1.0))
        fl = wp.length(fwd)
        ground = float(0.0)
        if fl > 1.0e-6:
            ground = wp.dot(body_v[b, iw], fwd / fl)
        surface = wp.dot(body_w[b, iw] - body_w[b, ia], axis) * cp.wheel_radius
        denom = wp.max(wp.abs(surface), wp.abs(ground))
        slip = float(0.0)
        if denom > 0.02:
            slip = (surface - ground) / denom
        if wheel_load[b, w] > 0.0:
            contacts += 1
            slip_total += wp.abs(slip)
        if step % cp.record_every == 0:
            k = frame_count[b]
            if k < cp.frame_capacity:
                frame_wheel_slip[b, k, w] = slip
                frame_wheel_state[b, k, w] = wheel_state[b, w]
                frame_wheel_torque[b, k, w] = wheel_torque[b, w]
                frame_wheel_load[b, k, w] = wheel_load[b, w]

    status = Outcome.RUNNING
    # Divergence: NaN, or a body faster than physically plausible.
    bad = int(0)
    for i in range(BODY_COUNT):
        v = body_v[b, i]
        wv = body_w[b, i]
        s = wp.length(v)
        if not (s < cp.speed_bound) or not (wp.length(wv) < cp.spin_bound):
            bad = 1
        if wp.isnan(body_x[b, i][2]):
            bad = 1
    if bad != 0:
        status = Outcome.DIVERGED

    mode = ctrl_mode[b]
    t_prog = t - program_start[b]
    if t_prog < 0.0:
        mode = Mode.HOLD  # settling
    v_cmd = float(0.0)
    w_cmd = float(0.0)
    brake = int(0)
    free = int(0)
    if mode == Mode.HOLD:
        brake = 1
    elif mode == Mode.FREE:
        free = 1
    elif mode == Mode.DRIVE:
        cmd = drive_cmd[b]
        if t_prog < cmd[2]:
            v_cmd = cmd[0]
            w_cmd = cmd[1]
        else:
            brake = 1
    elif mode == Mode.TRACK and status == Outcome.RUNNING:
        k = track_seg[b]
        start = seg_start[b, k]
        shape = seg_shape[b, k]
        dirn = shape[2]
        goal = segment_end(start, shape)
        flip = float(0.0)
        if dirn < 0.0:
            flip = PI
        p = wp.vec2(xc[0], xc[1])
        # Deviation from the nominal segment (and the next one near the transition).
        dev = segment_deviation(p, start, shape)
        if k + 1 < seg_count[b]:
            dev_next = segment_deviation(p, seg_start[b, k + 1], seg_shape[b, k + 1])
            if dev_next[0] < dev[0]:
                dev = dev_next
        hdev = wp.abs(wrap_angle(theta - dev[1]))
        metric_max_dev[b] = wp.max(metric_max_dev[b], dev[0])
        metric_max_heading_dev[b] = wp.max(metric_max_heading_dev[b], hdev)
        if dev[0] > cp.d_max or hdev > cp.heading_dev_max:
            status = Outcome.SLIP
        # Re-hypothesise the CSC sub-path from the actual pose every replan period.
        r = dub_radius[b]
        path = dub_path[b]
        remaining = path[1] + path[2] + path[3] - dub_s[b]
        if replan_time[b] < 0.0:
            # A new segment: its own arc or straight is the first sub-path, taken from
            # the segment's start (in the flipped frame for reverse travel).
            r = segment_radius(shape, r_min)
            kv = shape[0] * dirn
            path = wp.vec4(0.0, 0.0, shape[1], 0.0)
            if kv > 1.0e-6:
                path = wp.vec4(0.0, shape[1], 0.0, 0.0)
            elif kv < -1.0e-6:
                path = wp.vec4(1.0, shape[1], 0.0, 0.0)
            origin = wp.vec3(start[0], start[1], start[2] + flip)
            if k > 0:
                # Later segments of a continuous run: hypothesise the sub-path from where
                # the rover really is, unless that needs a loop.
                th_v = theta + flip
                alt = dubins_csc(xc[0], xc[1], th_v, goal[0], goal[1], goal[2] + flip, r)
                if alt[1] + alt[2] + alt[3] < shape[1] + 0.5:
                    path = alt
                    origin = wp.vec3(xc[0], xc[1], th_v)
            dub_origin[b] = origin
            dub_path[b] = path
            dub_radius[b] = r
            dub_s[b] = 0.0
            replan_time[b] = t
        elif t - replan_time[b] >= cp.replan_period and remaining > cp.replan_min_remaining:
            r_new = segment_radius(shape, r_min)
            th_v = theta + flip
            new_path = dubins_csc(xc[0], xc[1], th_v, goal[0], goal[1], goal[2] + flip, r_new)
            new_len = new_path[1] + new_path[2] + new_path[3]
            # A loop (a sub-path much longer than what is left) is not a correction.
            if new_len < remaining + 0.5:
                dub_origin[b] = wp.vec3(xc[0], xc[1], th_v)
                dub_path[b] = new_path
                dub_radius[b] = r_new
                dub_s[b] = 0.0
                path = new_path
                r = r_new
            replan_time[b] = t
        length = path[1] + path[2] + path[3]
        # Slow down on tight nominal arcs: a skid-steered rover cannot yaw fast.
        o = dub_origin[b]
        v_cap = cp.cruise_speed
        if wp.abs(shape[0]) > 1.0e-6:
            v_cap = wp.min(v_cap, cp.yaw_rate_max / wp.abs(shape[0]))
        vr = wp.min(v_ref[b] + cp.accel * cp.dt, v_cap)
        s_new = dub_s[b] + vr * cp.dt
        if s_new >= length:
            # The reference waits at the sub-goal; its speed stays as feedforward so the
            # rover keeps moving through the sub-goal into the next segment.
            s_new = length
        v_ref[b] = vr
        dub_s[b] = s_new
        ref = dubins_pose(o[0], o[1], o[2], path, r, s_new)
        th_v = theta + flip
        dx = ref[0] - xc[0]
        dy = ref[1] - xc[1]
        ex = wp.cos(th_v) * dx + wp.sin(th_v) * dy
        ey = -wp.sin(th_v) * dx + wp.cos(th_v) * dy
        eth = wrap_angle(ref[2] - th_v)
        # Kanayama's tracking law, for the (possibly flipped) forward vehicle.
        vv = vr * wp.cos(eth) + cp.k_x * ex
        ww = vr * ref[3] + vr * (cp.k_y * ey + cp.k_theta * wp.sin(eth))
        v_cmd = vv
        if dirn < 0.0:
            v_cmd = -vv
        w_cmd = ww
        # Sub-goal reached: crossed its line, or the reference has stopped at it.
        gdir = wp.vec2(wp.cos(goal[2] + flip), wp.sin(goal[2] + flip))
        past = wp.dot(p - wp.vec2(goal[0], goal[1]), gdir)
        dist = wp.length(p - wp.vec2(goal[0], goal[1]))
        gh = wp.abs(wrap_angle(theta - goal[2]))
        if past >= 0.0 or (s_new >= length and dist < 0.5 * cp.subgoal_tolerance):
            if dist <= cp.subgoal_tolerance and gh <= cp.subgoal_heading:
                if k + 1 < seg_count[b]:
                    track_seg[b] = k + 1
                    replan_time[b] = -1.0
                    dub_s[b] = 0.0
                    if seg_shape[b, k + 1][2] != dirn:
                        v_ref[b] = 0.0  # a cusp: stop before driving the other way
                else:
                    status = Outcome.OK
            else:
                status = Outcome.SLIP

    # Monitors that apply to every program.
    metric_max_roll[b] = wp.max(metric_max_roll[b], wp.abs(roll))
    metric_max_pitch[b] = wp.max(metric_max_pitch[b], wp.abs(pitch))
    if status == Outcome.RUNNING and (
        wp.abs(roll) > tilt_limit[b] or wp.abs(pitch) > tilt_limit[b]
    ):
        status = Outcome.TIPOVER
    if contacts < 4 and contact_check[b] != 0 and t_prog >= 0.0:
        low_contact_time[b] = low_contact_time[b] + cp.dt
    else:
        low_contact_time[b] = 0.0
    if status == Outcome.RUNNING and low_contact_time[b] > cp.contact_lost_s:
        status = Outcome.CONTACT_LOST
    if status == Outcome.RUNNING and t >= time_limit[b]:
        status = Outcome.TIMEOUT
        if mode != Mode.TRACK:
            status = Outcome.OK  # open-loop programs simply end
    if t_prog >= 0.0 and contacts > 0:
        metric_slip_sum[b] = metric_slip_sum[b] + slip_total / float(contacts)
        metric_slip_count[b] = metric_slip_count[b] + 1.0

    # Skid steering with a yaw-rate PI loop; wheel speed targets for the motor PD.
    err = w_cmd - yaw_rate
    if brake != 0 or free != 0:
        yaw_int[b] = 0.0
        err = 0.0
    else:
        yaw_int[b] = wp.clamp(yaw_int[b] + cp.yaw_ki * err * cp.dt, -cp.yaw_int_max, cp.yaw_int_max)
    # Feedforward: a skid-steered rover yaws at only part of the kinematic rate.
    w_eff = cp.yaw_ff * w_cmd + cp.yaw_kp * err + yaw_int[b]
    half = 0.5 * cp.track
    for w in range(WHEEL_COUNT):
        side = float(1.0)  # left wheels (even index) are at +y
        if w % 2 == 1:
            side = -1.0
        target = (v_cmd - side * w_eff * half) / cp.wheel_radius
        if mode == Mode.TORQUE and t_prog >= 0.0:
            wheel_mode[b, w] = WheelMode.TORQUE
        elif free != 0:
            wheel_mode[b, w] = WheelMode.FREE
        elif brake != 0:
            wheel_mode[b, w] = WheelMode.BRAKE
            wheel_target[b, w] = 0.0
        else:
            wheel_mode[b, w] = WheelMode.SPEED
            wheel_target[b, w] = wp.clamp(target, -cp.max_wheel_speed, cp.max_wheel_speed)

    # Recording at the record rate (integer frame counter).
    if step % cp.record_every == 0:
        k = frame_count[b]
        if k < cp.frame_capacity:
            frame_time[b, k] = t
            for i in range(BODY_COUNT):
                frame_body_x[b, k, i] = body_x[b, i]
                frame_body_quat[b, k, i] = body_quat[b, i]
            frame_velocity[b, k] = vc
            frame_segment[b, k] = track_seg[b]
            frame_count[b] = k + 1
    if status != Outcome.RUNNING:
        rollout_status[b] = status
        rollout_active[b] = 0
    sim_time[b] = t + cp.dt
    sim_step[b] = step + 1
