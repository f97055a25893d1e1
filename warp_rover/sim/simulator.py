"""The batched simulator: B independent rollouts stepped together by Warp kernels.

Each rollout has its own rover bodies, corridor particles and contact automaton states.
A step is four launches, each covering the whole batch: ``control_step`` (programs,
monitors, recording), ``wheel_contact``, ``terrain_step`` and ``vehicle_step``. The
launches are recorded once (``record_cmd=True``) for the two particle buffers of the
double-buffered terrain state, so the step loop only replays them (about 6 µs each on the
CPU). Finished or failed rollouts are masked inside the kernels; the loop stops as soon
as every rollout is done.

``Simulator`` splits a batch over host threads. A Warp CPU launch runs on one thread and
releases the GIL, so each thread stepping its own slice of the batch uses its own core.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from ..kernels import bodies as kb
from ..kernels import contact as kc
from ..kernels import control as kctl
from ..kernels import terrain as kt
from ..kernels.types import Mode, Outcome
from ..params import PlannerParams, SimulationParams, TrackingGains, cruise_speed
from ..terrain.model import TerrainModel, rest_lengths
from ..vehicle.model import VehicleModel
from ..vehicle.quat import quat_x_axis
from ..vehicle.state import VehicleState
from .types import RolloutResult, RolloutSpec, Trajectory, record_every, record_rate_hz

__all__ = ["RolloutBatch", "Simulator", "static_arrays"]

GRAVITY = 9.81


def _round_up(n: int, q: int) -> int:
    return max(q, int(math.ceil(n / q)) * q)


class RolloutBatch:
    """Device arrays and recorded launches for up to ``capacity`` rollouts.

    Allocated once per shape (capacity, particle capacity, window, segments, frames) and
    reused for every batch that fits.
    """

    def __init__(
        self,
        terrain: TerrainModel,
        vehicle: VehicleModel,
        sim: SimulationParams,
        planner: PlannerParams,
        *,
        capacity: int,
        particle_capacity: int,
        window: tuple[int, int],
        segment_capacity: int,
        frame_capacity: int,
        device: str = "cpu",
        static: dict | None = None,
        roll_locked: bool = False,
        wake_radius: float | None = None,
        gains: TrackingGains | None = None,
    ):
        self.gains = gains if gains is not None else TrackingGains()
        self.terrain = terrain
        self.vehicle = vehicle
        self.sim = sim
        self.planner = planner
        self.device = device
        self.capacity = capacity
        self.particle_capacity = particle_capacity
        self.window = window
        self.segment_capacity = segment_capacity
        self.frame_capacity = frame_capacity
        self.roll_locked = roll_locked
        # Particles farther than this from every wheel, and at rest, sleep.
        self.wake_radius = (
            wake_radius
            if wake_radius is not None
            else float(
                0.6 * (vehicle.params.wheel_radius + terrain.sphere_radius)
                + 0.5 * vehicle.params.wheel_width
                + 0.2
            )
        )
        self.static = static if static is not None else static_arrays(terrain, vehicle, device)
        self._alloc()
        self._record()

    # ------------------------------------------------------------------ allocation
    def _alloc(self):
        B, P, S, F = (
            self.capacity,
            self.particle_capacity,
            self.segment_capacity,
            self.frame_capacity,
        )
        wy, wx = self.window
        d = self.device
        z = lambda shape, dt: wp.zeros(shape, dtype=dt, device=d)  # noqa: E731
        self.particle_q = [z((B, P), wp.vec3), z((B, P), wp.vec3)]
        self.particle_qd = [z((B, P), wp.vec3), z((B, P), wp.vec3)]
        self.particle_f = z((B, P), wp.vec3)
        self.particle_gid = z((B, P), wp.int32)
        self.particle_neighbor = z((B, P, 8), wp.int32)
        self.particle_rest_length = z((B, P, 8), float)
        self.particle_count = z(B, wp.int32)
        self.window_origin = z(B, wp.vec2i)
        self.window_slot = z((B, wy, wx), wp.int32)
        self.contact_state = z((B, P), wp.int32)
        self.contact_delta = z((B, P), wp.vec3)
        self.contact_owner = z((B, P), wp.int32)
        self.rollout_active = z(B, wp.int32)
        self.rollout_status = z(B, wp.int32)
        self.body_x = z((B, 10), wp.vec3)
        self.body_quat = z((B, 10), wp.quat)
        self.body_v = z((B, 10), wp.vec3)
        self.body_w = z((B, 10), wp.vec3)
        self.body_f = z((B, 10), wp.vec3)
        self.body_t = z((B, 10), wp.vec3)
        self.wheel_angle_error = z((B, 6), float)
        self.wheel_f = z((B, 6), wp.vec3)
        self.wheel_t = z((B, 6), wp.vec3)
        self.wheel_load = z((B, 6), float)
        self.wheel_state = z((B, 6), wp.int32)
        self.wheel_target = z((B, 6), float)
        self.wheel_mode = z((B, 6), wp.int32)
        self.wheel_torque = z((B, 6), float)
        self.work = z(B, float)
        self.ctrl_mode = z(B, wp.int32)
        self.program_start = z(B, float)
        self.drive_cmd = z(B, wp.vec3)
        self.seg_start = z((B, S), wp.vec3)
        self.seg_shape = z((B, S), wp.vec3)
        self.seg_count = z(B, wp.int32)
        self.time_limit = z(B, float)
        self.tilt_limit = z(B, float)
        self.contact_check = z(B, wp.int32)
        self.sim_time = z(B, float)
        self.sim_step = z(B, wp.int32)
        self.track_seg = z(B, wp.int32)
        self.dub_origin = z(B, wp.vec3)
        self.dub_path = z(B, wp.vec4)
        self.dub_radius = z(B, float)
        self.dub_s = z(B, float)
        self.replan_time = z(B, float)
        self.v_ref = z(B, float)
        self.yaw_int = z(B, float)
        self.low_contact_time = z(B, float)
        self.metric = {k: z(B, float) for k in ("dev", "hdev", "roll", "pitch", "slip", "slip_n")}
        self.frame_count = z(B, wp.int32)
        self.frame_time = z((B, F), float)
        self.frame_body_x = z((B, F, 10), wp.vec3)
        self.frame_body_quat = z((B, F, 10), wp.quat)
        self.frame_velocity = z((B, F), wp.vec3)
        self.frame_wheel_state = z((B, F, 6), wp.int32)
        self.frame_wheel_slip = z((B, F, 6), float)
        self.frame_wheel_torque = z((B, F, 6), float)
        self.frame_wheel_load = z((B, F, 6), float)
        self.frame_segment = z((B, F), wp.int32)

    def control_params(self) -> kctl.ControlParams:
        p, sim, v = self.planner, self.sim, self.vehicle.params
        cp = kctl.ControlParams()
        cp.dt = sim.dt
        cp.wheel_radius = v.wheel_radius
        cp.track = v.track
        cp.max_wheel_speed = 2.0 * v.max_speed / v.wheel_radius
        cp.cruise_speed = cruise_speed(p, v)
        g = self.gains
        cp.accel = g.accel
        cp.k_x = g.k_x
        cp.k_y = g.k_y
        cp.k_theta = g.k_theta
        cp.yaw_ff = g.yaw_ff
        cp.yaw_kp = g.yaw_kp
        cp.yaw_ki = g.yaw_ki
        cp.yaw_int_max = g.yaw_int_max
        cp.yaw_rate_max = g.yaw_rate_max
        cp.replan_period = p.replan_period
        cp.replan_min_remaining = g.replan_min_remaining
        cp.d_max = p.d_max
        cp.heading_dev_max = math.radians(p.heading_dev_max_deg)
        cp.subgoal_tolerance = p.subgoal_tolerance
        cp.subgoal_heading = math.radians(p.subgoal_heading_deg)
        cp.contact_lost_s = p.contact_lost_s
        cp.speed_bound = sim.max_speed_bound
        cp.spin_bound = sim.max_speed_bound / v.wheel_radius * 2.0
        cp.record_every = record_every(sim)
        cp.frame_capacity = self.frame_capacity
        return cp

    def _record(self):
        st = self.static
        B, P = self.capacity, self.particle_capacity
        t, v, sim = self.terrain, self.vehicle.params, self.sim
        d = self.device
        cp = self.control_params()
        self.record_every = cp.record_every
        r_min = self.planner.min_turn_radius
        self.cmds = []
        for cur in (0, 1):
            nxt = 1 - cur
            control = wp.launch(
                kctl.control_step,
                dim=B,
                inputs=[
                    cp,
                    r_min,
                    self.ctrl_mode,
                    self.program_start,
                    self.drive_cmd,
                    self.seg_start,
                    self.seg_shape,
                    self.seg_count,
                    self.time_limit,
                    self.tilt_limit,
                    self.contact_check,
                    self.body_x,
                    self.body_quat,
                    self.body_v,
                    self.body_w,
                    self.wheel_load,
                    self.wheel_state,
                    self.wheel_torque,
                    self.sim_time,
                    self.sim_step,
                    self.track_seg,
                    self.dub_origin,
                    self.dub_path,
                    self.dub_radius,
                    self.dub_s,
                    self.replan_time,
                    self.v_ref,
                    self.yaw_int,
                    self.low_contact_time,
                    self.rollout_active,
                    self.rollout_status,
                    self.wheel_target,
                    self.wheel_mode,
                    self.metric["dev"],
                    self.metric["hdev"],
                    self.metric["roll"],
                    self.metric["pitch"],
                    self.metric["slip"],
                    self.metric["slip_n"],
                    self.frame_count,
                    self.frame_time,
                    self.frame_body_x,
                    self.frame_body_quat,
                    self.frame_velocity,
                    self.frame_wheel_state,
                    self.frame_wheel_slip,
                    self.frame_wheel_torque,
                    self.frame_wheel_load,
                    self.frame_segment,
                ],
                device=d,
                record_cmd=True,
            )
            contact = wp.launch(
                kc.wheel_contact,
                dim=(B, 6),
                inputs=[
                    st["mu"],
                    t.nx,
                    t.ny,
                    float(t.spacing),
                    float(t.sphere_radius),
                    float(v.wheel_radius),
                    0.5 * float(v.wheel_width),
                    sim.contact_stiffness,
                    sim.contact_damping,
                    sim.tangential_stiffness,
                    sim.grip_length,
                    sim.tangential_damping,
                    sim.regrip_speed,
                    sim.dt,
                    self.rollout_active,
                    self.window_origin,
                    self.window_slot,
                    self.particle_gid,
                    self.body_x,
                    self.body_quat,
                    self.body_v,
                    self.body_w,
                    self.particle_q[cur],
                    self.particle_qd[cur],
                    self.contact_state,
                    self.contact_delta,
                    self.contact_owner,
                    self.particle_f,
                    self.wheel_f,
                    self.wheel_t,
                    self.wheel_load,
                    self.wheel_state,
                ],
                device=d,
                record_cmd=True,
            )
            terrain = wp.launch(
                kt.terrain_step,
                dim=(B, -(-P // kt.PARTICLES_PER_THREAD)),
                inputs=[
                    st["rest_q"],
                    t.nx,
                    float(t.particle_mass),
                    float(t.anchor_ke),
                    float(t.anchor_kd),
                    float(t.neighbor_ke),
                    float(t.neighbor_kd),
                    sim.dt,
                    self.particle_gid,
                    self.particle_neighbor,
                    self.particle_rest_length,
                    self.particle_count,
                    self.rollout_active,
                    self.body_x,
                    self.wake_radius,
                    self.particle_q[cur],
                    self.particle_qd[cur],
                    self.particle_f,
                    self.particle_q[nxt],
                    self.particle_qd[nxt],
                ],
                device=d,
                record_cmd=True,
            )
            vehicle = wp.launch(
                kb.vehicle_step,
                dim=B,
                inputs=[
                    st["body_mass"],
                    st["body_inertia"],
                    st["conn_a"],
                    st["conn_b"],
                    st["conn_pa"],
                    st["conn_pb"],
                    v.joint_stiffness,
                    v.joint_damping,
                    v.joint_angular_damping,
                    v.suspension_stiffness,
                    v.suspension_damping,
                    self.vehicle.suspension_preload(GRAVITY),
                    v.suspension_travel,
                    v.roll_stiffness,
                    v.roll_damping,
                    math.radians(v.roll_limit_deg),
                    v.roll_limit_stiffness,
                    int(self.roll_locked),
                    v.motor_kp,
                    v.motor_kd,
                    v.brake_kp,
                    v.motor_torque_limit,
                    v.brake_torque_limit,
                    GRAVITY,
                    sim.dt,
                    self.rollout_active,
                    self.wheel_f,
                    self.wheel_t,
                    self.wheel_target,
                    self.wheel_mode,
                    self.body_x,
                    self.body_quat,
                    self.body_v,
                    self.body_w,
                    self.wheel_angle_error,
                    self.body_f,
                    self.body_t,
                    self.wheel_torque,
                    self.work,
                ],
                device=d,
                record_cmd=True,
            )
            self.cmds.append((control, contact, terrain, vehicle))

    # ------------------------------------------------------------------ loading
    def fits(self, specs, P, window, S, F) -> bool:
        return (
            len(specs) <= self.capacity
            and P <= self.particle_capacity
            and window[0] <= self.window[0]
            and window[1] <= self.window[1]
            and S <= self.segment_capacity
            and F <= self.frame_capacity
        )

    def load(self, specs: list[RolloutSpec]) -> None:
        """Write the rollouts' initial states, corridors and programs to the device."""
        B, P, S = self.capacity, self.particle_capacity, self.segment_capacity
        wy, wx = self.window
        t = self.terrain
        n = len(specs)
        gid = np.zeros((B, P), np.int32)
        nbr = np.full((B, P, 8), -2, np.int32)
        rlen = np.zeros((B, P, 8), np.float32)
        count = np.zeros(B, np.int32)
        q = np.zeros((B, P, 3), np.float32)
        qd = np.zeros((B, P, 3), np.float32)
        cstate = np.zeros((B, P), np.int32)
        cdelta = np.zeros((B, P, 3), np.float32)
        cowner = np.full((B, P), -1, np.int32)
        origin = np.zeros((B, 2), np.int32)
        slot = np.full((B, wy, wx), -1, np.int32)
        bx = np.zeros((B, 10, 3), np.float32)
        br = np.tile(np.array([0, 0, 0, 1], np.float32), (B, 10, 1))
        bv = np.zeros((B, 10, 3), np.float32)
        bw = np.zeros((B, 10, 3), np.float32)
        wae = np.zeros((B, 6), np.float32)
        active = np.zeros(B, np.int32)
        mode = np.zeros(B, np.int32)
        start = np.zeros(B, np.float32)
        drive = np.zeros((B, 3), np.float32)
        seg_start = np.zeros((B, S, 3), np.float32)
        seg_shape = np.zeros((B, S, 3), np.float32)
        seg_count = np.zeros(B, np.int32)
        limit = np.zeros(B, np.float32)
        tilt = np.zeros(B, np.float32)
        ccheck = np.zeros(B, np.int32)
        yaw = np.zeros(B, np.float32)
        vref = np.zeros(B, np.float32)
        target = np.zeros((B, 6), np.float32)
        for b, s in enumerate(specs):
            ids = np.asarray(s.corridor, dtype=np.int64)
            m = len(ids)
            gid[b, :m] = ids
            nbr[b, :m] = t.local_neighbors(ids)
            rlen[b, :m] = rest_lengths(t, ids, nbr[b, :m])
            count[b] = m
            q[b, :m] = t.rest_q[ids]
            if len(s.state.particle_gid):
                pos = np.searchsorted(ids, s.state.particle_gid)
                pos = np.clip(pos, 0, max(m - 1, 0))
                ok = ids[pos] == s.state.particle_gid if m else np.zeros(0, bool)
                q[b, pos[ok]] = s.state.particle_q[ok]
                qd[b, pos[ok]] = s.state.particle_qd[ok]
                cstate[b, pos[ok]] = s.state.contact_state[ok]
                cdelta[b, pos[ok]] = s.state.contact_delta[ok]
                cowner[b, pos[ok]] = s.state.contact_owner[ok]
            if m:
                i = ids % t.nx
                j = ids // t.nx
                origin[b] = (i.min(), j.min())
                li, lj = i - i.min(), j - j.min()
                if li.max() >= wx or lj.max() >= wy:
                    raise ValueError("corridor larger than the allocated window")
                slot[b, lj, li] = np.arange(m)
            st = s.state
            bx[b], br[b], bv[b], bw[b] = st.body_x, st.body_quat, st.body_v, st.body_w
            wae[b] = st.wheel_angle_error
            yaw[b] = st.yaw_int
            # The reference continues at the speed the rover already has (no jump).
            # A change of direction (forward to reverse) starts the reference from rest.
            fwd = float(np.dot(st.body_v[0], quat_x_axis(st.body_quat[0])))
            dirn = s.segments[0][3] if s.segments else 1
            vref[b] = (
                0.0 if dirn * fwd < -0.05 else max(min(st.speed_ref, abs(fwd) + 0.1), abs(fwd))
            )
            active[b] = 1
            mode[b] = Mode.from_label(s.mode)
            start[b] = s.settle
            drive[b] = s.drive
            if s.mode == "torque":
                target[b] = s.torque
            for k, (pose, kappa, length, dirn) in enumerate(s.segments):
                seg_start[b, k] = pose
                seg_shape[b, k] = (kappa, length, dirn)
            seg_count[b] = len(s.segments)
            limit[b] = s.settle + s.duration
            tilt[b] = math.radians(s.tilt_limit_deg)
            ccheck[b] = int(s.check_contact)
        self.n = n
        a = lambda arr, val: arr.assign(val)  # noqa: E731
        a(self.particle_gid, gid)
        a(self.particle_neighbor, nbr)
        a(self.particle_rest_length, rlen)
        a(self.particle_count, count)
        a(self.particle_q[0], q)
        a(self.particle_qd[0], qd)
        self.particle_f.zero_()
        a(self.contact_state, cstate)
        a(self.contact_delta, cdelta)
        a(self.contact_owner, cowner)
        a(self.window_origin, origin)
        a(self.window_slot, slot)
        a(self.body_x, bx)
        a(self.body_quat, br)
        a(self.body_v, bv)
        a(self.body_w, bw)
        a(self.wheel_angle_error, wae)
        a(self.rollout_active, active)
        self.rollout_status.zero_()
        a(self.ctrl_mode, mode)
        a(self.program_start, start)
        a(self.drive_cmd, drive)
        a(self.seg_start, seg_start)
        a(self.seg_shape, seg_shape)
        a(self.seg_count, seg_count)
        a(self.time_limit, limit)
        a(self.tilt_limit, tilt)
        a(self.contact_check, ccheck)
        a(self.yaw_int, yaw)
        a(self.v_ref, vref)
        a(self.wheel_target, target)
        for arr in (
            self.sim_time,
            self.sim_step,
            self.track_seg,
            self.dub_s,
            self.low_contact_time,
            self.work,
            self.frame_count,
            self.wheel_load,
            self.wheel_state,
            self.wheel_torque,
            self.dub_radius,
        ):
            arr.zero_()
        self.dub_path.zero_()
        self.dub_origin.zero_()
        self.replan_time.fill_(-1.0)
        for arr in self.metric.values():
            arr.zero_()

    # ------------------------------------------------------------------ stepping
    def run(self, max_steps: int, check_every: int = 50) -> int:
        """Step until every rollout is done or ``max_steps``; returns the steps taken."""
        cmds = self.cmds
        steps = 0
        while steps < max_steps:
            chunk = min(check_every, max_steps - steps)
            for k in range(chunk):
                for c in cmds[(steps + k) & 1]:
                    c.launch()
            steps += chunk
            wp.synchronize_device(self.device)
            if not self.rollout_active.numpy()[: self.n].any():
                break
        self.steps = steps
        return steps

    def results(self) -> list[RolloutResult]:
        n = self.n
        cur = self.steps & 1
        status = self.rollout_status.numpy()[:n]
        tnow = self.sim_time.numpy()[:n]
        start = self.program_start.numpy()[:n]
        m = {k: v.numpy()[:n] for k, v in self.metric.items()}
        work = self.work.numpy()[:n]
        fc = self.frame_count.numpy()[:n]
        ft = self.frame_time.numpy()
        fx = self.frame_body_x.numpy()
        fr = self.frame_body_quat.numpy()
        fv = self.frame_velocity.numpy()
        fs = self.frame_wheel_state.numpy()
        fsl = self.frame_wheel_slip.numpy()
        ftq = self.frame_wheel_torque.numpy()
        fl = self.frame_wheel_load.numpy()
        fseg = self.frame_segment.numpy()
        bx, br = self.body_x.numpy(), self.body_quat.numpy()
        bv, bw = self.body_v.numpy(), self.body_w.numpy()
        wae = self.wheel_angle_error.numpy()
        yaw, vref = self.yaw_int.numpy(), self.v_ref.numpy()
        # Each rollout's particles were last written at the step before it finished:
        # into buffer (finish step) & 1, where sim_step = finish step + 1.
        done_at = np.maximum(self.sim_step.numpy()[:n] - 1, 0)
        pq_buf = [self.particle_q[0].numpy(), self.particle_q[1].numpy()]
        pqd_buf = [self.particle_qd[0].numpy(), self.particle_qd[1].numpy()]
        gid = self.particle_gid.numpy()
        count = self.particle_count.numpy()
        cs = self.contact_state.numpy()
        cd = self.contact_delta.numpy()
        co = self.contact_owner.numpy()
        out = []
        for b in range(n):
            k = int(fc[b])
            traj = Trajectory(
                t=ft[b, :k].astype(np.float64),
                body_pose=np.concatenate([fx[b, :k], fr[b, :k]], axis=-1).astype(np.float64),
                velocity=fv[b, :k].astype(np.float64),
                wheel_contact=fs[b, :k].copy(),
                wheel_slip=fsl[b, :k].astype(np.float64),
                wheel_torque=ftq[b, :k].astype(np.float64),
                wheel_load=fl[b, :k].astype(np.float64),
                segment=fseg[b, :k].copy(),
            )
            # Soil state near the wheels goes with the end state.
            c = int(count[b])
            buf = int(done_at[b]) & 1 if int(status[b]) != 0 else cur
            pq, pqd = pq_buf[buf], pqd_buf[buf]
            wheels = bx[b, 4:, :2].astype(np.float64)
            pxy = pq[b, :c, :2].astype(np.float64)
            near = np.zeros(c, dtype=bool)
            for w in range(6):
                near |= np.sum((pxy - wheels[w]) ** 2, axis=1) < 0.8**2
            moved = near & (
                (np.linalg.norm(pq[b, :c] - self.terrain.rest_q[gid[b, :c]], axis=1) > 1e-6)
                | (cs[b, :c] != 0)
            )
            end = VehicleState(
                body_x=bx[b].astype(np.float64),
                body_quat=br[b].astype(np.float64),
                body_v=bv[b].astype(np.float64),
                body_w=bw[b].astype(np.float64),
                wheel_angle_error=wae[b].astype(np.float64),
                yaw_int=float(yaw[b]),
                speed_ref=float(vref[b]),
                particle_gid=gid[b, :c][moved].astype(np.int64),
                particle_q=pq[b, :c][moved].astype(np.float64),
                particle_qd=pqd[b, :c][moved].astype(np.float64),
                contact_state=cs[b, :c][moved].copy(),
                contact_delta=cd[b, :c][moved].astype(np.float64),
                contact_owner=co[b, :c][moved].copy(),
            )
            out.append(
                RolloutResult(
                    outcome=Outcome(int(status[b])).label,
                    duration=float(tnow[b] - start[b]),
                    max_deviation=float(m["dev"][b]),
                    max_heading_deviation=float(m["hdev"][b]),
                    max_roll=float(m["roll"][b]),
                    max_pitch=float(m["pitch"][b]),
                    mean_slip=float(m["slip"][b] / max(m["slip_n"][b], 1.0)),
                    energy=float(work[b]),
                    end_state=end,
                    trajectory=traj,
                    particle_count=c,
                    steps=self.steps,
                )
            )
        return out


def static_arrays(terrain: TerrainModel, vehicle: VehicleModel, device: str) -> dict:
    """Model arrays shared by every batch of a scene."""
    f32 = np.float32
    return {
        "rest_q": wp.array(terrain.rest_q.astype(f32), dtype=wp.vec3, device=device),
        "mu": wp.array(terrain.mu.astype(f32), dtype=float, device=device),
        "body_mass": wp.array(vehicle.body_mass.astype(f32), dtype=float, device=device),
        "body_inertia": wp.array(vehicle.body_inertia.astype(f32), dtype=wp.vec3, device=device),
        "conn_a": wp.array(vehicle.connector_a, dtype=wp.int32, device=device),
        "conn_b": wp.array(vehicle.connector_b, dtype=wp.int32, device=device),
        "conn_pa": wp.array(vehicle.connector_pa.astype(f32), dtype=wp.vec3, device=device),
        "conn_pb": wp.array(vehicle.connector_pb.astype(f32), dtype=wp.vec3, device=device),
    }


class Simulator:
    """Runs lists of rollouts in batches, split over ``threads`` host threads.

    Batches are cached by shape, so repeated calls with similar sizes reuse their
    allocations and recorded launches.
    """

    def __init__(
        self,
        terrain: TerrainModel,
        vehicle: VehicleModel,
        sim: SimulationParams,
        planner: PlannerParams,
        *,
        device: str = "cpu",
        threads: int | None = None,
        roll_locked: bool = False,
        gains: TrackingGains | None = None,
    ):
        self.gains = gains if gains is not None else TrackingGains()
        self.terrain = terrain
        self.vehicle = vehicle
        self.sim = sim
        self.planner = planner
        self.device = device
        self.threads = max(1, threads if threads is not None else sim.threads)
        if device != "cpu":
            self.threads = 1  # one stream; the GPU parallelises the batch itself
        self.roll_locked = roll_locked
        self.static = static_arrays(terrain, vehicle, device)
        self._cache: dict[int, list[RolloutBatch]] = {}
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._lock = threading.Lock()

    def _shape(self, specs):
        t = self.terrain
        P = max((len(s.corridor) for s in specs), default=1)
        wy = wx = 1
        for s in specs:
            ids = np.asarray(s.corridor)
            if len(ids):
                i, j = ids % t.nx, ids // t.nx
                wx = max(wx, int(i.max() - i.min() + 1))
                wy = max(wy, int(j.max() - j.min() + 1))
        S = max((len(s.segments) for s in specs), default=1)
        dur = max(s.settle + s.duration for s in specs)
        F = int(math.ceil(dur * record_rate_hz(self.sim))) + 4
        return P, (wy, wx), max(S, 1), F

    def _batch(self, slot: int, specs) -> RolloutBatch:
        P, window, S, F = self._shape(specs)
        with self._lock:
            for rb in self._cache.get(slot, []):
                if rb.fits(specs, P, window, S, F):
                    return rb
            rb = RolloutBatch(
                self.terrain,
                self.vehicle,
                self.sim,
                self.planner,
                capacity=_round_up(len(specs), 4),
                particle_capacity=_round_up(P, 256),
                window=(_round_up(window[0], 16), _round_up(window[1], 16)),
                segment_capacity=_round_up(S, 4),
                frame_capacity=_round_up(F, 64),
                device=self.device,
                static=self.static,
                roll_locked=self.roll_locked,
                gains=self.gains,
            )
            self._cache.setdefault(slot, []).append(rb)
            if len(self._cache[slot]) > 4:
                self._cache[slot].pop(0)
            return rb

    def _run_slice(self, slot: int, specs: list[RolloutSpec]) -> list[RolloutResult]:
        rb = self._batch(slot, specs)
        rb.load(specs)
        dur = max(s.settle + s.duration for s in specs)
        rb.run(int(math.ceil(dur / self.sim.dt)) + 10)
        return rb.results()

    def run(
        self, specs: list[RolloutSpec], *, batch_size: int | None = None
    ) -> list[RolloutResult]:
        """Simulate every rollout; results in the order of ``specs``.

        ``batch_size`` caps how many rollouts one thread steps together (default: all of
        its share).
        """
        specs = list(specs)
        if not specs:
            return []
        n_thr = min(self.threads, len(specs))
        # Longest-first assignment: each rollout goes to the thread with the least work
        # so far (work ~ time limit x corridor size), so no thread waits on the other.
        load = [0.0] * n_thr
        parts_idx: list[list[int]] = [[] for _ in range(n_thr)]
        cost = [(s.settle + s.duration) * max(len(s.corridor), 1) for s in specs]
        for i in sorted(range(len(specs)), key=lambda i: -cost[i]):
            k = min(range(n_thr), key=lambda k: load[k])
            parts_idx[k].append(i)
            load[k] += cost[i]
        chunks = []
        for idx in parts_idx:
            idx.sort()
            cap = batch_size or max(len(idx), 1)
            chunks.append([idx[i : i + cap] for i in range(0, len(idx), cap)])

        def work(k):
            res = []
            for c in chunks[k]:
                res.extend(zip(c, self._run_slice(k, [specs[i] for i in c])))
            return res

        if n_thr == 1 or self._pool is None:
            parts = [work(k) for k in range(n_thr)]
        else:
            parts = list(self._pool.map(work, range(n_thr)))
        out: list[RolloutResult | None] = [None] * len(specs)
        for part in parts:
            for i, r in part:
                out[i] = r
        return out
