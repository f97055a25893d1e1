"""Many steps of a batch in one CPU launch: the five step kernels fused, per host thread.

A Warp CPU launch costs about 6–8 µs of Python and ctypes before its kernel runs, and that
part holds the GIL. Replaying the five recorded launches of a step costs each host thread
about 40 µs a step, and two threads queue for the GIL between launches. ``step_loop``
runs ``steps`` whole steps in one launch (one kernel thread): each step takes the
rollouts one after the other and calls, for each, the same per-rollout functions the
five kernels call
(``kernels.control.control_rollout``, ``kernels.terrain.active_set_rollout``,
``kernels.contact.contact_wheel``, ``kernels.terrain.terrain_part``,
``kernels.bodies.vehicle_rollout``, and with ``damping`` ``kernels.bodies.damping_rollout``),
in the kernels' order. Each function reads and writes only its own rollout's entries,
so a rollout's step sees exactly the inputs it sees under the separate launches, and the
results are the same bit for bit; one rollout's state stays in the cache for its step.

It is a CPU path: one kernel thread steps a host thread's rollouts one after the other,
where a GPU runs the separate launches with a thread per rollout, wheel or block. The
particle state is double-buffered; step ``first_step + k`` reads buffer ``(first_step +
k) & 1`` and writes the other, as the recorded launches do.
"""

import warp as wp

from .bodies import BodyParams, damping_rollout, vehicle_rollout
from .contact import ContactParams, contact_wheel
from .control import ControlParams, control_rollout
from .lanes import SIMD_CPU_FLAGS, vec8
from .terrain import ActiveSetParams, TerrainParams, active_set_rollout, terrain_part
from .types import WHEEL_COUNT

# The terrain's vec8 code is compiled into this module: the same flags as kernels.terrain.
wp.set_module_options({"enable_backward": False, "cpu_compiler_flags": SIMD_CPU_FLAGS})


@wp.struct
class LoopParams:
    """What one ``step_loop`` launch steps."""

    first_step: int  # the step count of the first step (its parity picks the buffers)
    steps: int  # steps to take
    lo: int  # first rollout
    hi: int  # one past the last rollout
    damping: int  # 1: kinetic damping after every step


@wp.kernel
def step_loop(
    # Settings:
    loop: LoopParams,
    control: ControlParams,
    active_set: ActiveSetParams,
    contact: ContactParams,
    terrain: TerrainParams,
    vehicle: BodyParams,
    # Static (the scene's):
    body_mass: wp.array[float],
    body_inertia: wp.array[wp.vec3],
    connector_a: wp.array[wp.int32],
    connector_b: wp.array[wp.int32],
    connector_pa: wp.array[wp.vec3],
    connector_pb: wp.array[wp.vec3],
    map_height: wp.array2d[float],
    # Program:
    ctrl_mode: wp.array[wp.int32],
    program_start: wp.array[float],
    drive_cmd: wp.array[wp.vec3],
    seg_start: wp.array2d[wp.vec3],
    seg_shape: wp.array2d[wp.vec3],
    seg_count: wp.array[wp.int32],
    time_limit: wp.array[float],
    tilt_limit: wp.array[float],
    contact_check: wp.array[wp.int32],
    tip_check: wp.array[wp.int32],
    # Batch (each rollout's windows):
    node_height: wp.array3d[float],
    node_mu: wp.array3d[float],
    window_origin: wp.array[wp.vec2i],
    frame_z: wp.array[float],
    particle_rest: wp.array3d[vec8],
    particle_g: wp.array3d[vec8],
    particle_rest_length: wp.array3d[vec8],
    particle_corridor: wp.array2d[vec8],
    # Status in/out (a rollout leaving RUNNING is deactivated):
    rollout_active: wp.array[wp.int32],
    rollout_status: wp.array[wp.int32],
    # Bodies in/out:
    body_x: wp.array2d[wp.vec3],
    body_quat: wp.array2d[wp.quat],
    body_v: wp.array2d[wp.vec3],
    body_w: wp.array2d[wp.vec3],
    body_f: wp.array2d[wp.vec3],
    body_t: wp.array2d[wp.vec3],
    # Wheels in/out:
    wheel_f: wp.array2d[wp.vec3],
    wheel_t: wp.array2d[wp.vec3],
    wheel_load: wp.array2d[float],
    wheel_state: wp.array2d[wp.int32],
    wheel_torque: wp.array2d[float],
    wheel_target: wp.array2d[float],
    wheel_mode: wp.array2d[wp.int32],
    wheel_angle_error: wp.array2d[float],
    # Controller in/out:
    sim_time: wp.array[float],
    sim_step: wp.array[wp.int32],
    track_seg: wp.array[wp.int32],
    dub_origin: wp.array[wp.vec3],
    dub_path: wp.array[wp.vec4],
    dub_radius: wp.array[float],
    dub_s: wp.array[float],
    replan_time: wp.array[float],
    v_ref: wp.array[float],
    yaw_int: wp.array[float],
    low_contact_time: wp.array[float],
    unstable_time: wp.array[float],
    ke_prev: wp.array[float],
    # Metrics in/out:
    metric_max_dev: wp.array[float],
    metric_max_heading_dev: wp.array[float],
    metric_max_roll: wp.array[float],
    metric_max_pitch: wp.array[float],
    metric_slip_sum: wp.array[float],
    metric_slip_count: wp.array[float],
    rollout_work: wp.array[float],
    # Frames in/out:
    frame_count: wp.array[wp.int32],
    frame_time: wp.array2d[float],
    frame_body_x: wp.array3d[wp.vec3],
    frame_body_quat: wp.array3d[wp.quat],
    frame_velocity: wp.array2d[wp.vec3],
    frame_wheel_state: wp.array3d[wp.int32],
    frame_wheel_slip: wp.array3d[float],
    frame_wheel_torque: wp.array3d[float],
    frame_wheel_load: wp.array3d[float],
    frame_segment: wp.array2d[wp.int32],
    # Contacts in/out (the friction anchors):
    contact_state: wp.array3d[wp.int32],
    contact_delta: wp.array3d[wp.vec3],
    # Particles in/out (the active set and both state buffers):
    particle_dh: wp.array2d[vec8],
    particle_f: wp.array3d[vec8],
    active_age: wp.array[wp.int32],
    active_anchor: wp.array2d[wp.vec3],
    active_flag: wp.array2d[wp.int32],
    active_block: wp.array2d[wp.int32],
    active_block_count: wp.array[wp.int32],
    q0: wp.array3d[vec8],
    qd0: wp.array3d[vec8],
    q1: wp.array3d[vec8],
    qd1: wp.array3d[vec8],
):
    """``loop.steps`` steps from step ``loop.first_step`` of rollouts ``loop.lo`` to
    ``loop.hi`` - 1 (those still set in ``rollout_active`` (B,)), one kernel thread;
    with ``loop.damping`` != 0 kinetic damping after each step (a quasi-static
    relaxation). Array shapes and units are those of the five kernels
    (``kernels.control``, ``terrain``, ``contact``, ``bodies``)."""
    parts = terrain.threads_per_rollout
    for k in range(loop.steps):
        even = ((loop.first_step + k) & 1) == 0
        for b in range(loop.lo, loop.hi):
            control_rollout(
                b, control, body_mass, ctrl_mode, program_start, drive_cmd, seg_start,
                seg_shape, seg_count, time_limit, tilt_limit, contact_check, tip_check,
                body_x, body_quat, body_v, body_w, wheel_load, wheel_state, wheel_torque,
                sim_time, sim_step, track_seg, dub_origin, dub_path, dub_radius, dub_s,
                replan_time, v_ref, yaw_int, low_contact_time, unstable_time, rollout_active,
                metric_max_dev, metric_max_heading_dev, metric_max_roll, metric_max_pitch,
                metric_slip_sum, metric_slip_count, frame_count, rollout_status,
                wheel_target, wheel_mode, frame_time, frame_body_x, frame_body_quat,
                frame_velocity, frame_wheel_state, frame_wheel_slip, frame_wheel_torque,
                frame_wheel_load, frame_segment,
            )  # fmt: skip
            if even:
                active_set_rollout(
                    b, active_set, particle_rest, particle_corridor, rollout_active, body_x,
                    q0, qd0, active_age, active_anchor, active_flag, active_block,
                    active_block_count, q1, qd1, particle_f,
                )  # fmt: skip
            else:
                active_set_rollout(
                    b, active_set, particle_rest, particle_corridor, rollout_active, body_x,
                    q1, qd1, active_age, active_anchor, active_flag, active_block,
                    active_block_count, q0, qd0, particle_f,
                )  # fmt: skip
            for w in range(WHEEL_COUNT):
                if even:
                    contact_wheel(
                        b, w, contact, map_height, node_height, node_mu, rollout_active,
                        window_origin, frame_z, body_x, body_quat, body_v, body_w,
                        particle_dh, qd0, contact_state, contact_delta, particle_f,
                        wheel_f, wheel_t, wheel_load, wheel_state,
                    )  # fmt: skip
                else:
                    contact_wheel(
                        b, w, contact, map_height, node_height, node_mu, rollout_active,
                        window_origin, frame_z, body_x, body_quat, body_v, body_w,
                        particle_dh, qd1, contact_state, contact_delta, particle_f,
                        wheel_f, wheel_t, wheel_load, wheel_state,
                    )  # fmt: skip
            for t in range(parts):
                if even:
                    terrain_part(
                        b, t, terrain, particle_rest, particle_g, particle_rest_length,
                        particle_corridor, rollout_active, active_block, active_block_count,
                        body_x, q0, qd0, particle_f, q1, qd1, particle_dh,
                    )  # fmt: skip
                else:
                    terrain_part(
                        b, t, terrain, particle_rest, particle_g, particle_rest_length,
                        particle_corridor, rollout_active, active_block, active_block_count,
                        body_x, q1, qd1, particle_f, q0, qd0, particle_dh,
                    )  # fmt: skip
            vehicle_rollout(
                b, vehicle, body_mass, body_inertia, connector_a, connector_b, connector_pa,
                connector_pb, rollout_active, wheel_f, wheel_t, wheel_target, wheel_mode,
                body_x, body_quat, body_v, body_w, wheel_angle_error, rollout_work, body_f,
                body_t, wheel_torque,
            )  # fmt: skip
            if loop.damping != 0:
                damping_rollout(
                    b, body_mass, body_inertia, rollout_active, body_quat, body_v, body_w,
                    ke_prev, qd0, qd1,
                )  # fmt: skip
