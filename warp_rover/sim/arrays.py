"""Device arrays of the batched simulator: a scene's static arrays and a batch's state.

:class:`StaticArrays` holds the model arrays every batch of a scene shares (rest
heights and positions, the surface gradients, friction, body masses and inertias, joint
connectors). :class:`BatchArrays`
holds one batch's arrays in named groups, one per kind of data the kernels exchange:
``bodies``, ``wheels``, ``particles``, ``contacts``, ``program``, ``controller``,
``status``, ``metrics`` and ``frames``. Field names are the kernels' parameter names
(without their ``_out`` suffix), so a launch reads as a mapping of one onto the other.

Shapes use B (rollouts, the batch capacity), P (particles per rollout), S (segments per
rollout), F (frames per rollout), (wy, wx) (the grid window of a corridor), NB (its
blocks of ``LANES`` cells, ``sim.windows``) and K (contact
slots per wheel, ``SLICE_CONTACTS`` × the contact slices); bodies and wheels follow the
layout of ``kernels.types``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
import warp as wp

from ..kernels.lanes import vec8
from ..kernels.types import BODY_COUNT, NEIGHBOR_COUNT, WHEEL_COUNT
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from .windows import node_window, window_blocks

__all__ = [
    "BatchArrays",
    "BatchShape",
    "BodyArrays",
    "ContactArrays",
    "ControllerArrays",
    "FrameArrays",
    "MetricArrays",
    "ParticleArrays",
    "ProgramArrays",
    "StaticArrays",
    "StatusArrays",
    "WheelArrays",
    "zeros",
]


def zeros(shape: int | tuple[int, ...], dtype, device: str) -> wp.array:
    """A zero-filled Warp array of ``dtype`` on ``device``."""
    return wp.zeros(shape, dtype=dtype, device=device)


def _to_device(values: np.ndarray, dtype, device: str) -> wp.array:
    """A Warp array holding ``values`` (float data as float32)."""
    if np.issubdtype(values.dtype, np.floating):
        values = values.astype(np.float32)
    return wp.array(values, dtype=dtype, device=device)


class _Group:
    """A named group of arrays of one batch (a dataclass of ``wp.array`` fields, or of
    pairs of them for double-buffered state)."""

    def numpy(self):
        """A host copy: the same group with every field as a numpy array (pairs as
        pairs)."""
        copies = {}
        for f in fields(self):
            value = getattr(self, f.name)
            copies[f.name] = (
                tuple(a.numpy() for a in value) if isinstance(value, tuple) else value.numpy()
            )
        return replace(self, **copies)

    def zero(self) -> None:
        """Zero every array of the group."""
        for f in fields(self):
            value = getattr(self, f.name)
            for array in value if isinstance(value, tuple) else (value,):
                array.zero_()


@dataclass(frozen=True)
class StaticArrays:
    """Model arrays shared by every batch of a scene: the map's height model and the
    vehicle's (the terrain's node data travel with each batch, in its windows:
    ``ContactArrays``, ``ParticleArrays``).

    Attributes:
        map_height: the map's height model at its own resolution [m] (a DEM's cells, or
            the particle nodes of a generated map), (rows, cols): the ground past the
            node windows.
        body_mass: body masses [kg], (BODY_COUNT,).
        body_inertia: principal inertias about the body axes [kg·m²], (BODY_COUNT,) vec3.
        connector_a, connector_b: body indices of each joint point pair, (C,) int32.
        connector_pa, connector_pb: the pair's points in each body's frame [m], (C,) vec3.
    """

    map_height: wp.array
    body_mass: wp.array
    body_inertia: wp.array
    connector_a: wp.array
    connector_b: wp.array
    connector_pa: wp.array
    connector_pb: wp.array

    @classmethod
    def from_models(cls, terrain: TerrainModel, vehicle: VehicleModel, device: str) -> StaticArrays:
        """The arrays of ``terrain``'s height model and of ``vehicle`` on ``device`` (the
        particle nodes' data are built on demand, per batch)."""
        return cls(
            map_height=_to_device(terrain.heightfield.heights, float, device),
            body_mass=_to_device(vehicle.body_mass, float, device),
            body_inertia=_to_device(vehicle.body_inertia, wp.vec3, device),
            connector_a=_to_device(vehicle.connector_a, wp.int32, device),
            connector_b=_to_device(vehicle.connector_b, wp.int32, device),
            connector_pa=_to_device(vehicle.connector_pa, wp.vec3, device),
            connector_pb=_to_device(vehicle.connector_pb, wp.vec3, device),
        )


@dataclass(frozen=True)
class BatchShape:
    """Sizes of a batch: what it was allocated for, or what a list of rollouts needs.

    Attributes:
        capacity: B, rollouts.
        particle_capacity: P, corridor particles per rollout.
        window: (wy, wx), grid cells of the particle window around a corridor (its
            bounding box and a halo, ``sim.windows``; wx a multiple of ``LANES``).
        segment_capacity: S, nominal segments per rollout.
        frame_capacity: F, recorded frames per rollout.
    """

    capacity: int
    particle_capacity: int
    window: tuple[int, int]
    segment_capacity: int
    frame_capacity: int

    def fits(self, need: BatchShape) -> bool:
        """Whether a batch of this shape can hold rollouts that need ``need``."""
        return (
            need.capacity <= self.capacity
            and need.particle_capacity <= self.particle_capacity
            and need.window[0] <= self.window[0]
            and need.window[1] <= self.window[1]
            and need.segment_capacity <= self.segment_capacity
            and need.frame_capacity <= self.frame_capacity
        )


@dataclass
class BodyArrays(_Group):
    """Rigid-body state, each (B, BODY_COUNT).

    Attributes:
        body_x: positions [m], vec3.
        body_quat: orientations (x, y, z, w), quat.
        body_v: linear velocities [m/s], vec3.
        body_w: angular velocities in world frame [rad/s], vec3.
        body_f: total force on each body in the last step [N], vec3 (``vehicle_step``).
        body_t: total torque on each body in the last step [N·m], vec3.
    """

    body_x: wp.array
    body_quat: wp.array
    body_v: wp.array
    body_w: wp.array
    body_f: wp.array
    body_t: wp.array

    @classmethod
    def allocate(cls, rollouts: int, device: str) -> BodyArrays:
        dims = (rollouts, BODY_COUNT)
        return cls(
            body_x=zeros(dims, wp.vec3, device),
            body_quat=zeros(dims, wp.quat, device),
            body_v=zeros(dims, wp.vec3, device),
            body_w=zeros(dims, wp.vec3, device),
            body_f=zeros(dims, wp.vec3, device),
            body_t=zeros(dims, wp.vec3, device),
        )


@dataclass
class WheelArrays(_Group):
    """Per-wheel contact results, motor commands and motor state, each (B, WHEEL_COUNT).

    Attributes:
        wheel_f: terrain force on the wheel [N], vec3 (``wheel_contact``).
        wheel_t: terrain torque about the wheel centre [N·m], vec3.
        wheel_load: normal load [N].
        wheel_state: dominant contact state (``ContactState``), int32.
        wheel_target: speed [rad/s] or torque [N·m] target (``control_step``).
        wheel_mode: what the motor does (``WheelMode``), int32.
        wheel_angle_error: integrated speed error of the motor PD [rad].
        wheel_torque: motor torque applied in the last step [N·m] (``vehicle_step``).
    """

    wheel_f: wp.array
    wheel_t: wp.array
    wheel_load: wp.array
    wheel_state: wp.array
    wheel_target: wp.array
    wheel_mode: wp.array
    wheel_angle_error: wp.array
    wheel_torque: wp.array

    @classmethod
    def allocate(cls, rollouts: int, device: str) -> WheelArrays:
        dims = (rollouts, WHEEL_COUNT)
        return cls(
            wheel_f=zeros(dims, wp.vec3, device),
            wheel_t=zeros(dims, wp.vec3, device),
            wheel_load=zeros(dims, float, device),
            wheel_state=zeros(dims, wp.int32, device),
            wheel_target=zeros(dims, float, device),
            wheel_mode=zeros(dims, wp.int32, device),
            wheel_angle_error=zeros(dims, float, device),
            wheel_torque=zeros(dims, float, device),
        )


@dataclass
class ParticleArrays(_Group):
    """The particle windows of a batch (``kernels.terrain``): tables, double-buffered
    state and the active set. NB is the window's block count (``sim.windows``); a
    (B, C, NB) array of ``vec8`` holds component c of the 8 cells of each block.

    Attributes:
        particle_rest: rest positions of the window cells [m], (B, 3, NB) vec8.
        particle_g: the cells' (−∂h/∂x, −∂h/∂y, 1) (``StaticArrays.node_g``), (B, 3, NB)
            vec8.
        particle_rest_length: rest length of each neighbour connector [m], (B, 8, NB)
            vec8; -1 where there is none (neighbour off the map, cell off the corridor).
        particle_corridor: 1.0 for the corridor's cells, (B, NB) vec8.
        particle_count: corridor size of each rollout, (B,) int32.
        particle_q: positions [m], two buffers of (B, 3, NB) vec8; a step reads buffer
            ``cur`` and writes ``1 - cur``.
        particle_qd: velocities [m/s], two buffers like ``particle_q``.
        particle_f: contact reactions of this step [N], (B, 3, NB) vec8 (cleared by
            ``terrain_step`` after use).
        particle_dh: the height change of the displaced surface at each cell [m], g ·
            (q − rest) of the latest state (both buffers agree outside the active set),
            (B, NB) vec8: written by ``terrain_step``, read by ``wheel_contact``.
        active_block: the blocks of the active set, (B, NB) int32, the first
            ``active_block_count`` of each row.
        active_block_count: (B,) int32.
        active_flag: 1 for a block in the set, (B, NB) int32.
        active_age: steps since the set was rebuilt, (B,) int32; -1 rebuilds it now.
        active_anchor: wheel centres at the last rebuild [m], (B, WHEEL_COUNT) vec3.
    """

    particle_rest: wp.array
    particle_g: wp.array
    particle_rest_length: wp.array
    particle_corridor: wp.array
    particle_count: wp.array
    particle_q: tuple[wp.array, wp.array]
    particle_qd: tuple[wp.array, wp.array]
    particle_f: wp.array
    particle_dh: wp.array
    active_block: wp.array
    active_block_count: wp.array
    active_flag: wp.array
    active_age: wp.array
    active_anchor: wp.array

    @classmethod
    def allocate(cls, rollouts: int, window: tuple[int, int], device: str) -> ParticleArrays:
        """Zeroed arrays for ``rollouts`` windows of (wy, wx) cells."""
        nb = window_blocks(window)

        def state():
            return zeros((rollouts, 3, nb), vec8, device)

        return cls(
            particle_rest=state(),
            particle_g=state(),
            particle_rest_length=zeros((rollouts, NEIGHBOR_COUNT, nb), vec8, device),
            particle_corridor=zeros((rollouts, nb), vec8, device),
            particle_count=zeros(rollouts, wp.int32, device),
            particle_q=(state(), state()),
            particle_qd=(state(), state()),
            particle_f=state(),
            particle_dh=zeros((rollouts, nb), vec8, device),
            active_block=zeros((rollouts, nb), wp.int32, device),
            active_block_count=zeros(rollouts, wp.int32, device),
            active_flag=zeros((rollouts, nb), wp.int32, device),
            active_age=zeros(rollouts, wp.int32, device),
            active_anchor=zeros((rollouts, WHEEL_COUNT), wp.vec3, device),
        )


@dataclass
class ContactArrays(_Group):
    """The friction anchor of every contact slot of every wheel, and where each rollout's
    particle window lies on the grid.

    Attributes:
        contact_state: ``ContactState`` of each (wheel, slot), (B, WHEEL_COUNT, K) int32.
        contact_delta: elasto-plastic anchor displacement [m], world frame,
            (B, WHEEL_COUNT, K) vec3.
        window_origin: grid cell (i, j) of the particle window's cell (0, 0), (B,) vec2i.
        node_height: rest heights [m] of the map nodes of each rollout's node window
            (``sim.windows``: the particle window and a margin around it), (B, rows,
            cols).
        node_mu: friction coefficients of the same nodes, (B, rows, cols).
        frame_z: height [m] of each rollout's frame origin (``sim.windows``), (B,): the
            node heights are relative to it.
    """

    contact_state: wp.array
    contact_delta: wp.array
    window_origin: wp.array
    node_height: wp.array
    node_mu: wp.array
    frame_z: wp.array

    @classmethod
    def allocate(
        cls, shape: BatchShape, contact_slots: int, device: str, node_window: tuple[int, int]
    ) -> ContactArrays:
        dims = (shape.capacity, WHEEL_COUNT, contact_slots)
        nodes = (shape.capacity, int(node_window[0]), int(node_window[1]))
        return cls(
            contact_state=zeros(dims, wp.int32, device),
            contact_delta=zeros(dims, wp.vec3, device),
            window_origin=zeros(shape.capacity, wp.vec2i, device),
            node_height=zeros(nodes, float, device),
            node_mu=zeros(nodes, float, device),
            frame_z=zeros(shape.capacity, float, device),
        )


@dataclass
class ProgramArrays(_Group):
    """What each rollout is asked to do (written by the host only).

    Attributes:
        ctrl_mode: the program (``Mode``), (B,) int32.
        program_start: time the program starts, after settling [s], (B,).
        drive_cmd: DRIVE's (v [m/s], ω [rad/s], seconds), (B,) vec3.
        seg_start: TRACK segment start poses (x [m], y [m], θ [rad]), (B, S) vec3.
        seg_shape: TRACK segment (κ [1/m], length [m], direction ±1), (B, S) vec3.
        seg_count: segments of each rollout, (B,) int32.
        time_limit: simulated time at which the rollout ends [s], (B,).
        tilt_limit: roll or pitch of the planner's TILT_LIMIT [rad], (B,).
        contact_check: 1 to fail with CONTACT_LOST, (B,) int32.
        tip_check: 1 to fail with TIPOVER when the rover really tips, (B,) int32.
    """

    ctrl_mode: wp.array
    program_start: wp.array
    drive_cmd: wp.array
    seg_start: wp.array
    seg_shape: wp.array
    seg_count: wp.array
    time_limit: wp.array
    tilt_limit: wp.array
    contact_check: wp.array
    tip_check: wp.array

    @classmethod
    def allocate(cls, shape: BatchShape, device: str) -> ProgramArrays:
        rollouts = shape.capacity
        segments = (rollouts, shape.segment_capacity)
        return cls(
            ctrl_mode=zeros(rollouts, wp.int32, device),
            program_start=zeros(rollouts, float, device),
            drive_cmd=zeros(rollouts, wp.vec3, device),
            seg_start=zeros(segments, wp.vec3, device),
            seg_shape=zeros(segments, wp.vec3, device),
            seg_count=zeros(rollouts, wp.int32, device),
            time_limit=zeros(rollouts, float, device),
            tilt_limit=zeros(rollouts, float, device),
            contact_check=zeros(rollouts, wp.int32, device),
            tip_check=zeros(rollouts, wp.int32, device),
        )


@dataclass
class ControllerArrays(_Group):
    """The clock and the memory of the rollout programs, each (B,).

    Attributes:
        sim_time: simulated time [s].
        sim_step: steps taken, int32.
        track_seg: TRACK's current segment, int32.
        dub_origin: start pose (x, y, θ) of the current Dubins sub-path, vec3.
        dub_path: the sub-path (``kernels.dubins`` encoding), vec4.
        dub_radius: its turning radius [m].
        dub_s: arc length of the reference point along it [m].
        replan_time: time of the last (re-)hypothesis [s]; -1 on a new segment.
        v_ref: reference speed [m/s].
        yaw_int: yaw-rate PI integrator [rad/s].
        low_contact_time: time with fewer than four wheels in contact [s].
        unstable_time: time statically unstable (force-angle margin < 0) [s].
        ke_prev: the bodies' kinetic energy at the previous step of a relaxation [J]
            (``kinetic_damping``).
    """

    sim_time: wp.array
    sim_step: wp.array
    track_seg: wp.array
    dub_origin: wp.array
    dub_path: wp.array
    dub_radius: wp.array
    dub_s: wp.array
    replan_time: wp.array
    v_ref: wp.array
    yaw_int: wp.array
    low_contact_time: wp.array
    unstable_time: wp.array
    ke_prev: wp.array

    @classmethod
    def allocate(cls, rollouts: int, device: str) -> ControllerArrays:
        return cls(
            sim_time=zeros(rollouts, float, device),
            sim_step=zeros(rollouts, wp.int32, device),
            track_seg=zeros(rollouts, wp.int32, device),
            dub_origin=zeros(rollouts, wp.vec3, device),
            dub_path=zeros(rollouts, wp.vec4, device),
            dub_radius=zeros(rollouts, float, device),
            dub_s=zeros(rollouts, float, device),
            replan_time=zeros(rollouts, float, device),
            v_ref=zeros(rollouts, float, device),
            yaw_int=zeros(rollouts, float, device),
            low_contact_time=zeros(rollouts, float, device),
            unstable_time=zeros(rollouts, float, device),
            ke_prev=zeros(rollouts, float, device),
        )


@dataclass
class StatusArrays(_Group):
    """Whether each rollout still runs, and how it ended, each (B,) int32.

    Attributes:
        rollout_active: 1 while the rollout runs; every kernel skips an inactive one.
        rollout_status: its ``Outcome`` (RUNNING while active).
    """

    rollout_active: wp.array
    rollout_status: wp.array

    @classmethod
    def allocate(cls, rollouts: int, device: str) -> StatusArrays:
        return cls(
            rollout_active=zeros(rollouts, wp.int32, device),
            rollout_status=zeros(rollouts, wp.int32, device),
        )


@dataclass
class MetricArrays(_Group):
    """Running maxima and sums the results are made of, each (B,).

    Attributes:
        metric_max_dev: largest deviation from the nominal segments [m].
        metric_max_heading_dev: largest heading error against them [rad].
        metric_max_roll, metric_max_pitch: largest |roll|, |pitch| of the chassis [rad].
        metric_slip_sum: sum over steps of the mean |slip ratio| of the wheels in contact.
        metric_slip_count: steps in that sum.
        rollout_work: motor work [J].
    """

    metric_max_dev: wp.array
    metric_max_heading_dev: wp.array
    metric_max_roll: wp.array
    metric_max_pitch: wp.array
    metric_slip_sum: wp.array
    metric_slip_count: wp.array
    rollout_work: wp.array

    @classmethod
    def allocate(cls, rollouts: int, device: str) -> MetricArrays:
        return cls(
            metric_max_dev=zeros(rollouts, float, device),
            metric_max_heading_dev=zeros(rollouts, float, device),
            metric_max_roll=zeros(rollouts, float, device),
            metric_max_pitch=zeros(rollouts, float, device),
            metric_slip_sum=zeros(rollouts, float, device),
            metric_slip_count=zeros(rollouts, float, device),
            rollout_work=zeros(rollouts, float, device),
        )


@dataclass
class FrameArrays(_Group):
    """The recorded trajectory of each rollout, F frames.

    Attributes:
        frame_count: frames recorded, (B,) int32.
        frame_time: time of each frame [s], (B, F).
        frame_body_x: body positions [m], (B, F, BODY_COUNT) vec3.
        frame_body_quat: body orientations, (B, F, BODY_COUNT) quat.
        frame_velocity: chassis velocity [m/s], (B, F) vec3.
        frame_wheel_state: dominant contact state per wheel, (B, F, WHEEL_COUNT) int32.
        frame_wheel_slip: slip ratio per wheel [-], (B, F, WHEEL_COUNT).
        frame_wheel_torque: motor torque per wheel [N·m], (B, F, WHEEL_COUNT).
        frame_wheel_load: normal load per wheel [N], (B, F, WHEEL_COUNT).
        frame_segment: tracked segment, (B, F) int32.
    """

    frame_count: wp.array
    frame_time: wp.array
    frame_body_x: wp.array
    frame_body_quat: wp.array
    frame_velocity: wp.array
    frame_wheel_state: wp.array
    frame_wheel_slip: wp.array
    frame_wheel_torque: wp.array
    frame_wheel_load: wp.array
    frame_segment: wp.array

    @classmethod
    def allocate(cls, shape: BatchShape, device: str) -> FrameArrays:
        frames = (shape.capacity, shape.frame_capacity)
        bodies = (*frames, BODY_COUNT)
        wheels = (*frames, WHEEL_COUNT)
        return cls(
            frame_count=zeros(shape.capacity, wp.int32, device),
            frame_time=zeros(frames, float, device),
            frame_body_x=zeros(bodies, wp.vec3, device),
            frame_body_quat=zeros(bodies, wp.quat, device),
            frame_velocity=zeros(frames, wp.vec3, device),
            frame_wheel_state=zeros(wheels, wp.int32, device),
            frame_wheel_slip=zeros(wheels, float, device),
            frame_wheel_torque=zeros(wheels, float, device),
            frame_wheel_load=zeros(wheels, float, device),
            frame_segment=zeros(frames, wp.int32, device),
        )


@dataclass
class BatchArrays:
    """Every device array of one batch of ``shape``, in named groups."""

    shape: BatchShape
    bodies: BodyArrays
    wheels: WheelArrays
    particles: ParticleArrays
    contacts: ContactArrays
    program: ProgramArrays
    controller: ControllerArrays
    status: StatusArrays
    metrics: MetricArrays
    frames: FrameArrays

    @classmethod
    def allocate(
        cls, shape: BatchShape, device: str, *, contact_slots: int, node_margin: int = 0
    ) -> BatchArrays:
        """Zero-filled arrays for a batch of ``shape`` on ``device``, with
        ``contact_slots`` friction anchors per wheel (``SLICE_CONTACTS`` × slices) and
        node windows ``node_margin`` nodes wider than the particle windows on each side."""
        rollouts = shape.capacity
        return cls(
            shape=shape,
            bodies=BodyArrays.allocate(rollouts, device),
            wheels=WheelArrays.allocate(rollouts, device),
            particles=ParticleArrays.allocate(rollouts, shape.window, device),
            contacts=ContactArrays.allocate(
                shape,
                contact_slots,
                device,
                node_window(shape.window, node_margin),
            ),
            program=ProgramArrays.allocate(shape, device),
            controller=ControllerArrays.allocate(rollouts, device),
            status=StatusArrays.allocate(rollouts, device),
            metrics=MetricArrays.allocate(rollouts, device),
            frames=FrameArrays.allocate(shape, device),
        )
