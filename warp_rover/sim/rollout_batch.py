"""A batch of up to B rollouts: device arrays, recorded launches, load, run, results.

A step is five launches over the whole batch (``sim.launches``). They are recorded once
(``record_cmd=True``) for each parity of the double-buffered particle state, so the step
loop only replays them (about 6 µs each on the CPU). On a CPU the step loop instead
replays one recorded ``step_loop`` launch per chunk of steps (``kernels.step_loop``: the
five kernels' per-rollout functions, many steps in one launch), which gives the same
results bit for bit without the five launches' fixed cost and GIL time per step.
Finished or failed rollouts are masked inside the kernels; the loop stops as soon as
every rollout is done.

With ``threads`` > 1 every host thread has its own recorded ``step_loop`` launch and
takes groups of rollouts in turn (``sim.threads.run_groups``). With the five launches
every host thread has its own recorded launches over the same arrays, each masked by its
own copy of ``rollout_active`` that holds only the rollouts it owns; ``sim.threads``
steps them in chunks and moves rollouts between threads at every chunk's end, so that no
thread waits for another's longest rollout.

:meth:`RolloutBatch.relax` runs the same steps with ``kinetic_damping`` after each: a
quasi-static relaxation of the loaded states to their static equilibrium.
"""

from __future__ import annotations

import time
from concurrent.futures import Executor
from typing import NamedTuple

import numpy as np
import warp as wp

from ..kernels.bodies import BodyParams
from ..kernels.contact import ContactParams
from ..kernels.control import ControlParams
from ..kernels.terrain import ActiveSetParams, TerrainParams
from ..kernels.types import SLICE_CONTACTS
from ..params import PlannerParams, SimulationParams, TrackingGains
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from .arrays import BatchArrays, BatchShape, StaticArrays, StatusArrays, zeros
from .launches import (
    ACTIVE_MARGIN,
    ACTIVE_PERIOD,
    active_set_params,
    body_params,
    contact_params,
    control_params,
    launch_active_set,
    launch_contact,
    launch_control,
    launch_kinetic_damping,
    launch_step_loop,
    launch_terrain,
    launch_vehicle,
    set_step_loop,
    step_loop_params,
    terrain_params,
)
from .packing import pack_specs, unpack_results, write_batch
from .threads import replay, run_groups, run_threads
from .types import RolloutResult, RolloutSpec
from .types import wake_radius as default_wake_radius
from .windows import CorridorWindows, node_margin

__all__ = ["RolloutBatch", "StepLaunches", "StepParams"]


class StepParams(NamedTuple):
    """The settings structs of the five kernels of a step."""

    control: ControlParams
    active_set: ActiveSetParams
    contact: ContactParams
    terrain: TerrainParams
    vehicle: BodyParams


class StepLaunches(NamedTuple):
    """The five recorded launches of one step, in the order they run."""

    control: wp.Launch
    active_set: wp.Launch
    contact: wp.Launch
    terrain: wp.Launch
    vehicle: wp.Launch


class RolloutBatch:
    """Device arrays and recorded launches for a batch of ``shape``.

    Allocated once per shape and reused for every list of rollouts that fits.

    Args:
        terrain, vehicle, sim, planner: the scene's models and parameters.
        shape: the batch's capacities.
        device: Warp device of every array and launch.
        static: the scene's static arrays, shared between batches (default: built here).
        roll_locked: hold every roll joint at its stop (no articulation).
        wake_radius: sleeping radius of the terrain step [m] (default: ``wake_radius``
            of ``sim.types``).
        active_margin, active_period: the terrain's active set: margin [m] and longest
            time between rebuilds [steps] (``sim.launches``; a margin larger than the
            map puts every corridor block in the set, for the tests).
        gains: the TRACK controller's gains.
        threads: host threads that may step the batch together (:meth:`run` with a
            pool).
        fused: on a CPU, step with the fused ``step_loop`` launch (default); False
            replays the five launches of every step (the GPU path, and the benchmark's
            comparison).

    Attributes:
        arrays: the batch's device arrays (``sim.arrays.BatchArrays``).
        params: the kernels' settings structs (``StepParams``).
        cmds: the step's launches for particle buffer 0 and 1 (``StepLaunches``) of
            host thread 0, which owns every loaded rollout outside a threaded run.
        owners: each host thread's ``rollout_active`` (B,) int32 device arrays: 1 for a
            running rollout it owns; thread 0's is ``arrays.status.rollout_active``.
        thread_cmds: each host thread's pair of ``StepLaunches``.
        fused: whether the step loop runs ``step_loop`` launches (``fused`` and a CPU).
        thread_loops: each host thread's recorded ``step_loop`` launch (empty unless
            ``fused``), which :meth:`run` replays instead of ``thread_cmds``
            (``sim.threads.run_groups``).
        loop_seconds: wall time of the last :meth:`run`'s step loop [s].
        relax_cmd: ``kinetic_damping``, after a step (recorded on first use, like
            ``thread_cmds`` and ``cmds``).
        windows: where the last :meth:`load`'s corridor particles sit in the particle
            windows (``sim.windows.CorridorWindows``).
        rollout_count: rollouts loaded by the last :meth:`load`.
        steps: steps taken by the last :meth:`run`.
    """

    def __init__(
        self,
        terrain: TerrainModel,
        vehicle: VehicleModel,
        sim: SimulationParams,
        planner: PlannerParams,
        *,
        shape: BatchShape,
        device: str = "cpu",
        static: StaticArrays | None = None,
        roll_locked: bool = False,
        wake_radius: float | None = None,
        gains: TrackingGains | None = None,
        active_margin: float = ACTIVE_MARGIN,
        active_period: int = ACTIVE_PERIOD,
        threads: int = 1,
        fused: bool = True,
    ):
        self.terrain = terrain
        self.shape = shape
        self.device = device
        if wake_radius is None:
            wake_radius = default_wake_radius(terrain, vehicle)
        if static is None:
            static = StaticArrays.from_models(terrain, vehicle, device)
        self.wake_radius = wake_radius
        self.static = static
        self.node_margin = node_margin(terrain.spacing)
        self.arrays = BatchArrays.allocate(
            shape,
            device,
            contact_slots=SLICE_CONTACTS * int(sim.contact_slices),
            node_margin=self.node_margin,
        )
        gains = gains if gains is not None else TrackingGains()
        self.params = StepParams(
            control=control_params(
                sim, planner, vehicle, gains, frame_capacity=shape.frame_capacity
            ),
            active_set=active_set_params(
                wake_radius=wake_radius,
                window=shape.window,
                margin=active_margin,
                period=active_period,
            ),
            contact=contact_params(
                terrain, vehicle, sim, window=shape.window, node_margin=self.node_margin
            ),
            terrain=terrain_params(
                terrain, dt=sim.dt, wake_radius=wake_radius, window=shape.window, device=device
            ),
            vehicle=body_params(vehicle, sim, roll_locked=roll_locked),
        )
        a = self.arrays
        rollouts = shape.capacity
        self.owners = [a.status.rollout_active] + [
            zeros(rollouts, wp.int32, device) for _ in range(1, max(1, threads))
        ]
        self.fused = fused and wp.get_device(device).is_cpu
        # One recorded step_loop per host thread (each sets its own range and steps).
        self.thread_loops = [self._record_loop() for _ in self.owners] if self.fused else []
        # The five launches are recorded on first use: a fused batch needs them only for
        # the benchmark's kernel profile, and recording loads their four kernel modules.
        self._thread_cmds: list[tuple[StepLaunches, StepLaunches]] | None = None
        self._relax_cmd: wp.Launch | None = None
        self.loop_seconds = 0.0
        self.windows = CorridorWindows([], terrain.nx, shape.window)
        self.rollout_count = 0
        self.steps = 0

    def _record_step(self, cur: int, owner: wp.array) -> StepLaunches:
        """The step's five launches reading particle buffer ``cur``, recorded, for the
        rollouts set in ``owner`` (a host thread's ``rollout_active``)."""
        a, st, params = self.arrays, self.static, self.params
        status = StatusArrays(rollout_active=owner, rollout_status=a.status.rollout_status)
        return StepLaunches(
            control=launch_control(
                params.control, st.body_mass, a.program, a.bodies, a.wheels, a.controller, status,
                a.metrics, a.frames, record_cmd=True,
            ),
            active_set=launch_active_set(
                params.active_set, a.particles, owner, a.bodies.body_x, cur=cur, record_cmd=True,
            ),
            contact=launch_contact(
                params.contact, st, status, a.bodies, a.particles, a.contacts,
                a.wheels, cur=cur, record_cmd=True,
            ),
            terrain=launch_terrain(
                params.terrain, a.particles, owner, a.bodies.body_x, cur=cur, record_cmd=True,
            ),
            vehicle=launch_vehicle(
                params.vehicle, st, status, a.wheels, a.bodies, a.metrics, record_cmd=True
            ),
        )  # fmt: skip

    @property
    def thread_cmds(self) -> list[tuple[StepLaunches, StepLaunches]]:
        if self._thread_cmds is None:
            self._thread_cmds = [
                (self._record_step(0, owner), self._record_step(1, owner)) for owner in self.owners
            ]
        return self._thread_cmds

    @property
    def cmds(self) -> tuple[StepLaunches, StepLaunches]:
        return self.thread_cmds[0]

    @property
    def relax_cmd(self) -> wp.Launch:
        if self._relax_cmd is None:
            a = self.arrays
            self._relax_cmd = launch_kinetic_damping(
                self.static, a.status, a.particles, a.bodies, a.controller, record_cmd=True
            )
        return self._relax_cmd

    def _record_loop(self) -> wp.Launch:
        """A recorded ``step_loop`` launch over the batch's arrays."""
        a = self.arrays
        return launch_step_loop(
            self.params, step_loop_params(0, 0, 0, 0), self.static, a.program, a.status,
            a.bodies, a.wheels, a.controller,
            a.metrics, a.frames, a.contacts, a.particles, record_cmd=True,
        )  # fmt: skip

    def fits(self, need: BatchShape) -> bool:
        """Whether rollouts that need ``need`` fit this batch."""
        return self.shape.fits(need)

    def load(self, specs: list[RolloutSpec]) -> None:
        """Write the rollouts' initial states, corridors and programs to the device."""
        slots = self.arrays.contacts.contact_state.shape[2]
        packed = pack_specs(specs, self.terrain, self.shape, slots, self.node_margin)
        write_batch(self.arrays, packed)
        self.windows = packed.windows
        self.rollout_count = len(specs)

    def run(
        self,
        max_steps: int,
        check_every: int = 50,
        pool: Executor | None = None,
        threads: int | None = None,
    ) -> int:
        """Step until every rollout is done or ``max_steps``; returns the steps taken.
        With a ``pool`` (of at least ``threads`` workers, default ``len(owners)``) the host
        threads step the batch together (``sim.threads.run_groups``, or ``run_threads``
        with the five launches, which uses every owner)."""
        start = time.perf_counter()
        if self.fused:
            count = min(threads or len(self.owners), len(self.owners)) if pool is not None else 1
            steps = run_groups(self, pool, max_steps, check_every, count)
        elif pool is not None and len(self.owners) > 1:
            steps = run_threads(self, pool, max_steps, check_every)
        else:
            steps = self._run_one(max_steps, check_every)
        self.loop_seconds = time.perf_counter() - start
        self.steps = steps
        return steps

    def _run_one(self, max_steps: int, check_every: int) -> int:
        """The step loop on the calling thread (host thread 0 owns every rollout)."""
        cmds = self.cmds
        active = self.arrays.status.rollout_active
        steps = 0
        while steps < max_steps:
            chunk = min(check_every, max_steps - steps)
            replay(cmds, steps, chunk)
            steps += chunk
            wp.synchronize_device(self.device)
            if not active.numpy()[: self.rollout_count].any():
                break
        return steps

    def relax(self, steps: int) -> int:
        """Step the loaded rollouts ``steps`` times (rounded up to even, so the particle
        state ends in buffer 0) with kinetic damping after every step: a quasi-static
        relaxation to the static equilibrium (``kernels.bodies.kinetic_damping``).
        Returns the steps taken."""
        steps = steps + (steps & 1)
        self.arrays.controller.ke_prev.zero_()
        if self.fused:
            cmd = self.thread_loops[0]
            set_step_loop(cmd, step_loop_params(0, steps, 0, self.shape.capacity, damping=True))
            cmd.launch()
            self.steps = steps
            return steps
        for k in range(steps):
            replay(self.cmds, k, 1)
            self.relax_cmd.launch()
        wp.synchronize_device(self.device)
        self.steps = steps
        return steps

    def corridor_particles(self, b: int, buffer: int = 0):
        """Rollout b's corridor particles in particle buffer ``buffer``, in corridor order:
        (global ids (n,) int64, positions [m] (n, 3), velocities [m/s] (n, 3), float32)."""
        p = self.arrays.particles
        q = self.windows.gather(p.particle_q[buffer].numpy(), b)
        q = (q.astype(np.float64) + self.windows.frame[b]).astype(np.float32)  # onto the map
        qd = self.windows.gather(p.particle_qd[buffer].numpy(), b)
        return self.windows.gid[b], q, qd

    def results(self) -> list[RolloutResult]:
        """Results of the rollouts of the last :meth:`load`, after :meth:`run`."""
        return unpack_results(
            self.arrays, self.windows, self.rollout_count, self.steps, self.terrain.rest_q_at
        )
