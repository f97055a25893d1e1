"""One thin launch function per simulator kernel, and the settings structs they take.

A step is four launches over the whole batch, in this order::

    launch_control(...)   # programs, monitors, wheel targets, recording
    launch_contact(...)   # wheel-terrain forces and the NONE/GRIP/SLIDE automaton
    launch_terrain(...)   # corridor particles, double-buffered (reads ``cur``)
    launch_vehicle(...)   # joints, motors and Newton-Euler integration of the bodies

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
from ..kernels import terrain as kernels_terrain
from ..kernels.types import WHEEL_COUNT
from ..params import PlannerParams, SimulationParams, TrackingGains, cruise_speed
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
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

__all__ = [
    "GRAVITY",
    "body_params",
    "contact_params",
    "control_params",
    "launch_contact",
    "launch_control",
    "launch_terrain",
    "launch_vehicle",
    "terrain_params",
]

GRAVITY = 9.81
"""Gravitational acceleration [m/s²], along -z."""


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
    params.replan_period = planner.replan_period
    params.replan_min_remaining = gains.replan_min_remaining
    params.d_max = planner.d_max
    params.heading_dev_max = math.radians(planner.heading_dev_max_deg)
    params.subgoal_tolerance = planner.subgoal_tolerance
    params.subgoal_heading = math.radians(planner.subgoal_heading_deg)
    params.contact_lost_s = planner.contact_lost_s
    params.speed_bound = sim.max_speed_bound
    params.spin_bound = sim.max_speed_bound / v.wheel_radius * 2.0
    params.record_every = record_every(sim)
    params.frame_capacity = frame_capacity
    return params


def contact_params(
    terrain: TerrainModel, vehicle: VehicleModel, sim: SimulationParams
) -> kernels_contact.ContactParams:
    """Settings of ``wheel_contact``."""
    v = vehicle.params
    params = kernels_contact.ContactParams()
    params.grid_nx = terrain.nx
    params.grid_ny = terrain.ny
    params.spacing = float(terrain.spacing)
    params.sphere_radius = float(terrain.sphere_radius)
    params.wheel_radius = float(v.wheel_radius)
    params.wheel_half_width = 0.5 * float(v.wheel_width)
    params.contact_ke = sim.contact_stiffness
    params.contact_kd = sim.contact_damping
    params.tangent_ke = sim.tangential_stiffness
    params.grip_length = sim.grip_length
    params.tangent_kd = sim.tangential_damping
    params.regrip_speed = sim.regrip_speed
    params.dt = sim.dt
    return params


def terrain_params(
    terrain: TerrainModel, *, dt: float, wake_radius: float
) -> kernels_terrain.TerrainParams:
    """Settings of ``terrain_step`` at time step ``dt`` [s] with sleeping radius
    ``wake_radius`` [m] (0: every particle is integrated)."""
    params = kernels_terrain.TerrainParams()
    params.grid_nx = terrain.nx
    params.particle_mass = float(terrain.particle_mass)
    params.anchor_ke = float(terrain.anchor_ke)
    params.anchor_kd = float(terrain.anchor_kd)
    params.neighbor_ke = float(terrain.neighbor_ke)
    params.neighbor_kd = float(terrain.neighbor_kd)
    params.dt = float(dt)
    params.wake_radius = float(wake_radius)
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
    params.roll_ke = v.roll_stiffness
    params.roll_kd = v.roll_damping
    params.roll_limit = math.radians(v.roll_limit_deg)
    params.roll_limit_ke = v.roll_limit_stiffness
    params.roll_locked = int(roll_locked)
    params.motor_kp = v.motor_kp
    params.motor_kd = v.motor_kd
    params.brake_kp = v.brake_kp
    params.motor_limit = v.motor_torque_limit
    params.brake_limit = v.brake_torque_limit
    params.gravity = GRAVITY
    params.dt = sim.dt
    return params


# ---------------------------------------------------------------------------- launches


def launch_control(
    params: kernels_control.ControlParams,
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
    """``control_step``, one thread per rollout: reads the program, the bodies and the
    wheels' contact results; writes the controller, status, wheel targets, metrics and
    frames."""
    return wp.launch(
        kernels_control.control_step,
        dim=status.rollout_active.shape[0],
        inputs=[
            params,
            program.ctrl_mode,
            program.program_start,
            program.drive_cmd,
            program.seg_start,
            program.seg_shape,
            program.seg_count,
            program.time_limit,
            program.tilt_limit,
            program.contact_check,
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
    particle_mu: wp.array,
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
    updates the contact automaton, adds the reactions to ``particle_f`` and writes the
    wheels' forces, loads and states."""
    return wp.launch(
        kernels_contact.wheel_contact,
        dim=(status.rollout_active.shape[0], WHEEL_COUNT),
        inputs=[
            params,
            particle_mu,
            status.rollout_active,
            contacts.window_origin,
            contacts.window_slot,
            particles.particle_gid,
            bodies.body_x,
            bodies.body_quat,
            bodies.body_v,
            bodies.body_w,
            particles.particle_q[cur],
            particles.particle_qd[cur],
        ],
        outputs=[
            contacts.contact_state,
            contacts.contact_delta,
            contacts.contact_owner,
            particles.particle_f,
            wheels.wheel_f,
            wheels.wheel_t,
            wheels.wheel_load,
            wheels.wheel_state,
        ],
        device=status.rollout_active.device,
        record_cmd=record_cmd,
    )


def launch_terrain(
    params: kernels_terrain.TerrainParams,
    rest_q: wp.array,
    particles: ParticleArrays,
    rollout_active: wp.array,
    body_x: wp.array,
    *,
    cur: int,
    record_cmd: bool = False,
) -> wp.Launch | None:
    """``terrain_step`` from particle buffer ``cur`` into ``1 - cur``, consuming (and
    clearing) the contact reactions; ``body_x`` (B, BODY_COUNT) says where particles
    wake. One thread per ``PARTICLES_PER_THREAD`` particles of a rollout."""
    rollouts, capacity = particles.particle_gid.shape
    nxt = 1 - cur
    return wp.launch(
        kernels_terrain.terrain_step,
        dim=(rollouts, -(-capacity // kernels_terrain.PARTICLES_PER_THREAD)),
        inputs=[
            params,
            rest_q,
            particles.particle_gid,
            particles.particle_neighbor,
            particles.particle_rest_length,
            particles.particle_count,
            rollout_active,
            body_x,
            particles.particle_q[cur],
            particles.particle_qd[cur],
        ],
        outputs=[
            particles.particle_f,
            particles.particle_q[nxt],
            particles.particle_qd[nxt],
        ],
        device=particles.particle_gid.device,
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
