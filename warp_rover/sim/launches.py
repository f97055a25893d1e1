"""One thin launch function per simulator kernel, and the settings structs they take.

A step is five launches over the whole batch, in this order::

    launch_control(...)     # programs, monitors, wheel targets, recording
    launch_active_set(...)  # the terrain's active set, rebuilt as the wheels advance
    launch_contact(...)     # wheel-ground forces and the friction anchors of every contact
    launch_terrain(...)     # the active set's particles, double-buffered (reads ``cur``)
    launch_vehicle(...)     # joints, motors, brakes and Newton-Euler integration

A quasi-static relaxation adds ``launch_kinetic_damping`` after each step. On a CPU,
``launch_step_loop`` runs many whole steps (the five, and the damping) in one launch
(``kernels.step_loop``).
``launch_sample_surface`` evaluates the contact surface at given points (tests, tools).

Each function takes the settings struct and the array groups its kernel touches, passes
the arrays the kernel only reads as ``inputs=`` and those it writes as ``outputs=``, and
launches on the arrays' device. With ``record_cmd=True`` it returns the recorded
``wp.Launch`` for replaying (``launch.launch()``), else None. The ``*_params`` functions
build the structs from the scene's models and parameters.
"""

from __future__ import annotations

import math

import warp as wp

from ..kernels import bodies as kernels_bodies
from ..kernels import contact as kernels_contact
from ..kernels import control as kernels_control
from ..kernels import step_loop as kernels_step_loop
from ..kernels import terrain as kernels_terrain
from ..kernels.types import LANES, WHEEL_COUNT
from ..params import PlannerParams, SimulationParams, TrackingGains, cruise_speed, pivot_rate
from ..terrain.model import TerrainModel
from ..vehicle.model import GRAVITY, VehicleModel
from .arrays import (
    BodyArrays,
    ContactArrays,
    ControllerArrays,
    FrameArrays,
    MetricArrays,
    ParticleArrays,
    ProgramArrays,
    StaticArrays,
    StatusArrays,
    WheelArrays,
)
from .types import record_every
from .windows import window_blocks

TIP_TIME = 0.5
"""A statically unstable rover (force-angle margin < 0) for this long has tipped [s]. A
shorter time (0.1 s) gave false tip-overs while a front wheel bounced off a 20 cm step."""

ACTIVE_MARGIN = 0.1
"""How far a wheel may move [m] before the terrain's active set is rebuilt: the set
reaches this much beyond the sleeping radius (one grid cell at the default spacing; at
1 m/s, 67 steps of 1.5 ms). A larger margin steps more blocks, a smaller one rebuilds
more often."""

ACTIVE_PERIOD = 64
"""Steps between rebuilds of the active set at most, so that particles left at rest
behind the wheels drop out of it even when the rover stands still."""

THREADS_PER_ROLLOUT_CPU = 4
"""Kernel threads of ``terrain_step`` per rollout on a CPU, each stepping a contiguous
part of the rollout's listed blocks (a Warp CPU task has a fixed cost; on a GPU each
thread steps one block)."""

__all__ = [
    "ACTIVE_MARGIN",
    "ACTIVE_PERIOD",
    "GRAVITY",
    "TIP_TIME",
    "active_set_params",
    "body_params",
    "contact_params",
    "control_params",
    "launch_active_set",
    "launch_contact",
    "launch_control",
    "launch_kinetic_damping",
    "launch_sample_surface",
    "launch_step_loop",
    "launch_terrain",
    "launch_vehicle",
    "set_step_loop",
    "step_loop_params",
    "terrain_params",
]


# ---------------------------------------------------------------------------- settings


def control_params(
    sim: SimulationParams,
    planner: PlannerParams,
    vehicle: VehicleModel,
    gains: TrackingGains,
    *,
    frame_capacity: int,
) -> kernels_control.ControlParams:
    """Settings of ``control_step`` for batches recording up to ``frame_capacity``
    frames per rollout."""
    v = vehicle.params
    params = kernels_control.ControlParams()
    params.dt = sim.dt
    params.wheel_radius = v.wheel_radius
    params.track = v.track
    params.max_wheel_speed = 2.0 * v.max_speed / v.wheel_radius
    params.cruise_speed = cruise_speed(planner, v)
    params.min_turn_radius = planner.min_turn_radius
    params.accel = gains.accel
    params.k_x = gains.k_x
    params.k_y = gains.k_y
    params.k_theta = gains.k_theta
    params.yaw_ff = gains.yaw_ff
    params.yaw_kp = gains.yaw_kp
    params.yaw_ki = gains.yaw_ki
    params.yaw_int_max = gains.yaw_int_max
    params.yaw_rate_max = gains.yaw_rate_max
    params.pivot_rate = pivot_rate(gains, v)
    params.pivot_accel = gains.pivot_accel
    params.pivot_k_heading = gains.pivot_k_heading
    params.pivot_k_hold = gains.pivot_k_hold
    params.pivot_hold_speed = gains.pivot_hold_speed
    params.pivot_stop_speed = gains.pivot_stop_speed
    params.pivot_tolerance = math.radians(gains.pivot_tolerance_deg)
    params.replan_period = planner.replan_period
    params.replan_min_remaining = gains.replan_min_remaining
    params.d_max = planner.d_max
    params.heading_dev_max = math.radians(planner.heading_dev_max_deg)
    params.subgoal_tolerance = planner.subgoal_tolerance
    params.subgoal_heading = math.radians(planner.subgoal_heading_deg)
    params.contact_lost_s = planner.contact_lost_s
    params.side_tip = math.radians(vehicle.static_tip_angle_deg())
    params.pitch_tip = math.radians(vehicle.static_pitch_tip_angle_deg())
    params.tip_time = TIP_TIME
    params.speed_bound = sim.max_speed_bound
    params.spin_bound = sim.max_speed_bound / v.wheel_radius * 2.0
    params.record_every = record_every(sim)
    params.frame_capacity = frame_capacity
    return params


def contact_params(
    terrain: TerrainModel,
    vehicle: VehicleModel,
    sim: SimulationParams,
    *,
    window: tuple[int, int],
    node_margin: int,
) -> kernels_contact.ContactParams:
    """Settings of ``wheel_contact`` (and ``sample_surface``) on particle windows of
    ``window`` (wy, wx) cells inside node windows ``node_margin`` nodes wider on each
    side: the wheel's contact gains (``SimulationParams``, per wheel) shared equally by
    its ``contact_slices``."""
    v = vehicle.params
    slices = int(sim.contact_slices)
    params = kernels_contact.ContactParams()
    params.spacing = float(terrain.spacing)
    params.wheel_radius = float(v.wheel_radius)
    params.wheel_half_width = 0.5 * float(v.wheel_width)
    params.slices = slices
    params.contact_ke = sim.contact_stiffness / slices
    params.contact_kd = sim.contact_damping / slices
    params.tangent_ke = sim.tangential_stiffness / slices
    params.grip_length = sim.grip_length
    params.tangent_kd = sim.tangential_damping / slices
    params.dt = sim.dt
    params.window = wp.vec2i(int(window[0]), int(window[1]))
    params.map_size = wp.vec2i(int(terrain.nx), int(terrain.ny))
    params.height_margin = int(node_margin)
    hf = terrain.heightfield
    params.map_spacing = float(hf.spacing)
    params.map_origin = wp.vec2(float(hf.origin[0]), float(hf.origin[1]))
    return params


def terrain_params(
    terrain: TerrainModel,
    *,
    dt: float,
    wake_radius: float,
    window: tuple[int, int],
    device: str = "cpu",
) -> kernels_terrain.TerrainParams:
    """Settings of ``terrain_step`` at time step ``dt`` [s] with sleeping radius
    ``wake_radius`` [m] (0: every particle is integrated) on particle windows of
    ``window`` (wy, wx) cells."""
    params = kernels_terrain.TerrainParams()
    params.particle_mass = float(terrain.particle_mass)
    params.anchor_ke = float(terrain.anchor_ke)
    params.anchor_kd = float(terrain.anchor_kd)
    params.neighbor_ke = float(terrain.neighbor_ke)
    params.neighbor_kd = float(terrain.neighbor_kd)
    params.dt = float(dt)
    params.wake_radius = float(wake_radius)
    params.window_blocks_x = int(window[1]) // LANES
    blocks = window_blocks(window)
    params.threads_per_rollout = THREADS_PER_ROLLOUT_CPU if wp.get_device(device).is_cpu else blocks
    return params


def active_set_params(
    *,
    wake_radius: float,
    window: tuple[int, int],
    margin: float = ACTIVE_MARGIN,
    period: int = ACTIVE_PERIOD,
) -> kernels_terrain.ActiveSetParams:
    """Settings of ``terrain_active_set`` for sleeping radius ``wake_radius`` [m] on
    windows of ``window`` (wy, wx) cells: rebuilt when a wheel moved ``margin`` [m], or
    after ``period`` steps."""
    params = kernels_terrain.ActiveSetParams()
    params.wake_radius = float(wake_radius)
    params.margin = float(margin)
    params.period = int(period)
    params.window_rows = int(window[0])
    params.window_blocks_x = int(window[1]) // LANES
    return params


def body_params(
    vehicle: VehicleModel, sim: SimulationParams, *, roll_locked: bool = False
) -> kernels_bodies.BodyParams:
    """Settings of ``vehicle_step``; ``roll_locked`` holds every roll joint at its stop
    stiffness (no articulation)."""
    v = vehicle.params
    params = kernels_bodies.BodyParams()
    params.joint_ke = v.joint_stiffness
    params.joint_kd = v.joint_damping
    params.joint_angular_kd = v.joint_angular_damping
    params.susp_ke = v.suspension_stiffness
    params.susp_kd = v.suspension_damping
    params.susp_preload = vehicle.suspension_preload(GRAVITY)
    params.susp_travel = v.suspension_travel
    params.bogie = int(v.bogie)
    params.bogie_travel = v.bogie_travel
    params.roll_ke = v.roll_stiffness
    params.roll_kd = v.roll_damping
    params.roll_limit = math.radians(v.roll_limit_deg)
    params.roll_limit_ke = v.roll_limit_stiffness
    params.roll_locked = int(roll_locked)
    params.motor_kp = v.motor_kp
    params.motor_kd = v.motor_kd
    params.motor_limit = v.motor_torque_limit
    params.brake_limit = v.brake_torque_limit
    params.gravity = GRAVITY
    params.dt = sim.dt
    return params


# ---------------------------------------------------------------------------- launches


def launch_control(
    params: kernels_control.ControlParams,
    body_mass: wp.array,
    program: ProgramArrays,
    bodies: BodyArrays,
    wheels: WheelArrays,
    controller: ControllerArrays,
    status: StatusArrays,
    metrics: MetricArrays,
    frames: FrameArrays,
    *,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``control_step``, one thread per rollout: reads the program, the bodies (and their
    masses, ``body_mass`` (BODY_COUNT,) [kg], for the tip-over check) and the wheels'
    contact results; writes the controller, status, wheel targets, metrics and frames."""
    return wp.launch(
        kernels_control.control_step,
        dim=status.rollout_active.shape[0],
        inputs=[
            params,
            body_mass,
            program.ctrl_mode,
            program.program_start,
            program.drive_cmd,
            program.seg_start,
            program.seg_shape,
            program.seg_count,
            program.time_limit,
            program.tilt_limit,
            program.contact_check,
            program.tip_check,
            bodies.body_x,
            bodies.body_quat,
            bodies.body_v,
            bodies.body_w,
            wheels.wheel_load,
            wheels.wheel_state,
            wheels.wheel_torque,
        ],
        outputs=[
            controller.sim_time,
            controller.sim_step,
            controller.track_seg,
            controller.dub_origin,
            controller.dub_path,
            controller.dub_radius,
            controller.dub_s,
            controller.replan_time,
            controller.v_ref,
            controller.yaw_int,
            controller.low_contact_time,
            controller.unstable_time,
            status.rollout_active,
            metrics.metric_max_dev,
            metrics.metric_max_heading_dev,
            metrics.metric_max_roll,
            metrics.metric_max_pitch,
            metrics.metric_slip_sum,
            metrics.metric_slip_count,
            frames.frame_count,
            status.rollout_status,
            wheels.wheel_target,
            wheels.wheel_mode,
            frames.frame_time,
            frames.frame_body_x,
            frames.frame_body_quat,
            frames.frame_velocity,
            frames.frame_wheel_state,
            frames.frame_wheel_slip,
            frames.frame_wheel_torque,
            frames.frame_wheel_load,
            frames.frame_segment,
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_contact(
    params: kernels_contact.ContactParams,
    static: StaticArrays,
    status: StatusArrays,
    bodies: BodyArrays,
    particles: ParticleArrays,
    contacts: ContactArrays,
    wheels: WheelArrays,
    *,
    cur: int,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``wheel_contact``, one thread per (rollout, wheel), on particle buffer ``cur``:
    updates the friction anchors, adds the reactions to ``particle_f`` and writes the
    wheels' forces, loads and states. The surface comes from ``static`` (rest heights,
    friction: the node windows) and the particle windows."""
    return wp.launch(
        kernels_contact.wheel_contact,
        dim=(status.rollout_active.shape[0], WHEEL_COUNT),
        inputs=[
            params,
            static.map_height,
            contacts.node_height,
            contacts.node_mu,
            status.rollout_active,
            contacts.window_origin,
            contacts.frame_z,
            bodies.body_x,
            bodies.body_quat,
            bodies.body_v,
            bodies.body_w,
            particles.particle_dh,
            particles.particle_qd[cur],
        ],
        outputs=[
            contacts.contact_state,
            contacts.contact_delta,
            particles.particle_f,
            wheels.wheel_f,
            wheels.wheel_t,
            wheels.wheel_load,
            wheels.wheel_state,
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_active_set(
    params: kernels_terrain.ActiveSetParams,
    particles: ParticleArrays,
    rollout_active: wp.array,
    body_x: wp.array,
    *,
    cur: int,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``terrain_active_set``, one thread per rollout, before the step's contact and
    terrain launches on particle buffer ``cur``: rebuilds the active set of each rollout
    whose wheels (``body_x`` (B, BODY_COUNT)) moved past the margin or whose set is
    ``period`` steps old; a block leaving the set is copied into buffer ``1 - cur``."""
    nxt = 1 - cur
    return wp.launch(
        kernels_terrain.terrain_active_set,
        dim=rollout_active.shape[0],
        inputs=[
            params,
            particles.particle_rest,
            particles.particle_corridor,
            rollout_active,
            body_x,
            particles.particle_q[cur],
            particles.particle_qd[cur],
        ],
        outputs=[
            particles.active_age,
            particles.active_anchor,
            particles.active_flag,
            particles.active_block,
            particles.active_block_count,
            particles.particle_q[nxt],
            particles.particle_qd[nxt],
            particles.particle_f,
        ],
        device=rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_terrain(
    params: kernels_terrain.TerrainParams,
    particles: ParticleArrays,
    rollout_active: wp.array,
    body_x: wp.array,
    *,
    cur: int,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``terrain_step`` of each rollout's active set from particle buffer ``cur`` into
    ``1 - cur``, consuming (and clearing) the contact reactions; ``body_x`` (B,
    BODY_COUNT) says where particles wake. ``threads_per_rollout`` threads per rollout."""
    rollouts = particles.active_block.shape[0]
    nxt = 1 - cur
    return wp.launch(
        kernels_terrain.terrain_step,
        dim=(rollouts, params.threads_per_rollout),
        inputs=[
            params,
            particles.particle_rest,
            particles.particle_g,
            particles.particle_rest_length,
            particles.particle_corridor,
            rollout_active,
            particles.active_block,
            particles.active_block_count,
            body_x,
            particles.particle_q[cur],
            particles.particle_qd[cur],
        ],
        outputs=[
            particles.particle_f,
            particles.particle_q[nxt],
            particles.particle_qd[nxt],
            particles.particle_dh,
        ],
        device=rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_vehicle(
    params: kernels_bodies.BodyParams,
    static: StaticArrays,
    status: StatusArrays,
    wheels: WheelArrays,
    bodies: BodyArrays,
    metrics: MetricArrays,
    *,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``vehicle_step``, one thread per rollout: joint, motor and contact forces, then one
    semi-implicit Euler step of every body; adds the motor work to ``rollout_work``."""
    return wp.launch(
        kernels_bodies.vehicle_step,
        dim=status.rollout_active.shape[0],
        inputs=[
            params,
            static.body_mass,
            static.body_inertia,
            static.connector_a,
            static.connector_b,
            static.connector_pa,
            static.connector_pb,
            status.rollout_active,
            wheels.wheel_f,
            wheels.wheel_t,
            wheels.wheel_target,
            wheels.wheel_mode,
        ],
        outputs=[
            bodies.body_x,
            bodies.body_quat,
            bodies.body_v,
            bodies.body_w,
            wheels.wheel_angle_error,
            metrics.rollout_work,
            bodies.body_f,
            bodies.body_t,
            wheels.wheel_torque,
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_kinetic_damping(
    static: StaticArrays,
    status: StatusArrays,
    particles: ParticleArrays,
    bodies: BodyArrays,
    controller: ControllerArrays,
    *,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``kinetic_damping`` after a step, one thread per rollout: stops every body and
    particle (both buffers) of a rollout whose kinetic energy fell since the last step
    (``controller.ke_prev``)."""
    return wp.launch(
        kernels_bodies.kinetic_damping,
        dim=status.rollout_active.shape[0],
        inputs=[
            static.body_mass,
            static.body_inertia,
            status.rollout_active,
            bodies.body_quat,
        ],
        outputs=[
            bodies.body_v,
            bodies.body_w,
            controller.ke_prev,
            particles.particle_qd[0],
            particles.particle_qd[1],
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )


def step_loop_params(first_step: int, steps: int, lo: int, hi: int, damping: bool = False):
    """What a ``step_loop`` launch steps: ``steps`` steps from step ``first_step`` of
    rollouts ``lo`` to ``hi`` - 1, with kinetic damping after each if ``damping``."""
    loop = kernels_step_loop.LoopParams()
    loop.first_step, loop.steps, loop.lo, loop.hi = first_step, steps, lo, hi
    loop.damping = int(damping)
    return loop


def launch_step_loop(
    params,
    loop: kernels_step_loop.LoopParams,
    static: StaticArrays,
    program: ProgramArrays,
    status: StatusArrays,
    bodies: BodyArrays,
    wheels: WheelArrays,
    controller: ControllerArrays,
    metrics: MetricArrays,
    frames: FrameArrays,
    contacts: ContactArrays,
    particles: ParticleArrays,
    *,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``step_loop``: the steps and rollouts ``loop`` says (``step_loop_params``) in one
    launch on one CPU thread; ``params`` the five kernels' settings
    (``sim.rollout_batch.StepParams``). A recorded launch takes a new ``loop`` through
    ``set_step_loop``."""
    return wp.launch(
        kernels_step_loop.step_loop,
        dim=1,
        inputs=[
            loop, params.control, params.active_set, params.contact, params.terrain,
            params.vehicle,
            static.body_mass, static.body_inertia, static.connector_a, static.connector_b,
            static.connector_pa, static.connector_pb, static.map_height,
            program.ctrl_mode, program.program_start, program.drive_cmd, program.seg_start,
            program.seg_shape, program.seg_count, program.time_limit, program.tilt_limit,
            program.contact_check, program.tip_check,
            contacts.node_height, contacts.node_mu, contacts.window_origin, contacts.frame_z,
            particles.particle_rest, particles.particle_g, particles.particle_rest_length,
            particles.particle_corridor,
        ],
        outputs=[
            status.rollout_active, status.rollout_status,
            bodies.body_x, bodies.body_quat, bodies.body_v, bodies.body_w, bodies.body_f,
            bodies.body_t,
            wheels.wheel_f, wheels.wheel_t, wheels.wheel_load, wheels.wheel_state,
            wheels.wheel_torque, wheels.wheel_target, wheels.wheel_mode,
            wheels.wheel_angle_error,
            controller.sim_time, controller.sim_step, controller.track_seg,
            controller.dub_origin, controller.dub_path, controller.dub_radius,
            controller.dub_s, controller.replan_time, controller.v_ref, controller.yaw_int,
            controller.low_contact_time, controller.unstable_time, controller.ke_prev,
            metrics.metric_max_dev, metrics.metric_max_heading_dev, metrics.metric_max_roll,
            metrics.metric_max_pitch, metrics.metric_slip_sum, metrics.metric_slip_count,
            metrics.rollout_work,
            frames.frame_count, frames.frame_time, frames.frame_body_x, frames.frame_body_quat,
            frames.frame_velocity, frames.frame_wheel_state, frames.frame_wheel_slip,
            frames.frame_wheel_torque, frames.frame_wheel_load, frames.frame_segment,
            contacts.contact_state, contacts.contact_delta,
            particles.particle_dh, particles.particle_f,
            particles.active_age, particles.active_anchor, particles.active_flag,
            particles.active_block, particles.active_block_count,
            particles.particle_q[0], particles.particle_qd[0],
            particles.particle_q[1], particles.particle_qd[1],
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )  # fmt: skip


def set_step_loop(cmd: wp.Launch, loop: kernels_step_loop.LoopParams) -> None:
    """Points a recorded ``step_loop`` launch at ``loop`` (``step_loop_params``)."""
    cmd.set_param_at_index(0, loop)


def launch_sample_surface(
    params: kernels_contact.ContactParams,
    static: StaticArrays,
    particles: ParticleArrays,
    contacts: ContactArrays,
    xy: wp.array,
    *,
    rollout: int,
    cur: int = 0,
) -> wp.array:
    """The contact surface of ``rollout`` at the points ``xy`` ((N,) vec2 [m], in the
    rollout's frame: relative to its window's corner, ``sim.windows``) with its
    particles' latest displaced heights (``particle_dh``; ``cur`` the buffer of their
    velocities): (unit normal, height [m]) as ``wheel_contact`` sees it, (N,) vec4."""
    surface = wp.empty(xy.shape[0], dtype=wp.vec4, device=xy.device)
    wp.launch(
        kernels_contact.sample_surface,
        dim=xy.shape[0],
        inputs=[
            params,
            static.map_height,
            contacts.node_height,
            contacts.window_origin,
            contacts.frame_z,
            particles.particle_dh,
            particles.particle_qd[cur],
            rollout,
            xy,
        ],
        outputs=[surface],
        device=xy.device,
    )
    return surface
