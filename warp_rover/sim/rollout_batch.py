"""A batch of up to B rollouts: device arrays, recorded launches, load, run, results.

A step is four launches over the whole batch (``sim.launches``). They are recorded once
(``record_cmd=True``) for each parity of the double-buffered particle state, so the step
loop only replays them (about 6 µs each on the CPU). Finished or failed rollouts are
masked inside the kernels; the loop stops as soon as every rollout is done.

:meth:`RolloutBatch.relax` runs the same steps with ``kinetic_damping`` after each: a
quasi-static relaxation of the loaded states to their static equilibrium.
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from ..kernels.bodies import BodyParams
from ..kernels.contact import ContactParams
from ..kernels.control import ControlParams
from ..kernels.terrain import TerrainParams
from ..kernels.types import SLICE_CONTACTS
from ..params import PlannerParams, SimulationParams, TrackingGains
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from .arrays import BatchArrays, BatchShape, StaticArrays
from .launches import (
    body_params,
    contact_params,
    control_params,
    launch_contact,
    launch_control,
    launch_kinetic_damping,
    launch_terrain,
    launch_vehicle,
    terrain_params,
)
from .packing import pack_specs, unpack_results, write_batch
from .types import RolloutResult, RolloutSpec
from .types import wake_radius as default_wake_radius

__all__ = ["RolloutBatch", "StepLaunches", "StepParams"]


class StepParams(NamedTuple):
    """The settings structs of the four kernels of a step."""

    control: ControlParams
    contact: ContactParams
    terrain: TerrainParams
    vehicle: BodyParams


class StepLaunches(NamedTuple):
    """The four recorded launches of one step, in the order they run."""

    control: wp.Launch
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
        gains: the TRACK controller's gains.

    Attributes:
        arrays: the batch's device arrays (``sim.arrays.BatchArrays``).
        params: the kernels' settings structs (``StepParams``).
        cmds: the step's launches for particle buffer 0 and 1 (``StepLaunches``).
        relax_cmds: ``kinetic_damping`` after a step from buffer 0 and from buffer 1.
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
        self.arrays = BatchArrays.allocate(
            shape, device, contact_slots=SLICE_CONTACTS * int(sim.contact_slices)
        )
        gains = gains if gains is not None else TrackingGains()
        self.params = StepParams(
            control=control_params(
                sim, planner, vehicle, gains, frame_capacity=shape.frame_capacity
            ),
            contact=contact_params(terrain, vehicle, sim),
            terrain=terrain_params(terrain, dt=sim.dt, wake_radius=wake_radius),
            vehicle=body_params(vehicle, sim, roll_locked=roll_locked),
        )
        self.cmds = (self._record_step(0), self._record_step(1))
        # Kinetic damping on the particle buffer each step wrote (1 - the one it read).
        a = self.arrays
        self.relax_cmds = tuple(
            launch_kinetic_damping(
                self.static,
                a.status,
                a.particles,
                a.bodies,
                a.controller,
                cur=1 - cur,
                record_cmd=True,
            )
            for cur in (0, 1)
        )
        self.rollout_count = 0
        self.steps = 0

    def _record_step(self, cur: int) -> StepLaunches:
        """The step's four launches reading particle buffer ``cur``, recorded."""
        a, st, params = self.arrays, self.static, self.params
        return StepLaunches(
            control=launch_control(
                params.control, st.body_mass, a.program, a.bodies, a.wheels, a.controller, a.status,
                a.metrics, a.frames, record_cmd=True,
            ),
            contact=launch_contact(
                params.contact, st, a.status, a.bodies, a.particles, a.contacts,
                a.wheels, cur=cur, record_cmd=True,
            ),
            terrain=launch_terrain(
                params.terrain, st.rest_q, a.particles, a.status.rollout_active,
                a.bodies.body_x, cur=cur, record_cmd=True,
            ),
            vehicle=launch_vehicle(
                params.vehicle, st, a.status, a.wheels, a.bodies, a.metrics, record_cmd=True
            ),
        )  # fmt: skip

    def fits(self, need: BatchShape) -> bool:
        """Whether rollouts that need ``need`` fit this batch."""
        return self.shape.fits(need)

    def load(self, specs: list[RolloutSpec]) -> None:
        """Write the rollouts' initial states, corridors and programs to the device."""
        slots = self.arrays.contacts.contact_state.shape[2]
        write_batch(self.arrays, pack_specs(specs, self.terrain, self.shape, slots))
        self.rollout_count = len(specs)

    def run(self, max_steps: int, check_every: int = 50) -> int:
        """Step until every rollout is done or ``max_steps``; returns the steps taken."""
        cmds = self.cmds
        active = self.arrays.status.rollout_active
        steps = 0
        while steps < max_steps:
            chunk = min(check_every, max_steps - steps)
            for k in range(chunk):
                for cmd in cmds[(steps + k) & 1]:
                    cmd.launch()
            steps += chunk
            wp.synchronize_device(self.device)
            if not active.numpy()[: self.rollout_count].any():
                break
        self.steps = steps
        return steps

    def relax(self, steps: int) -> int:
        """Step the loaded rollouts ``steps`` times (rounded up to even, so the particle
        state ends in buffer 0) with kinetic damping after every step: a quasi-static
        relaxation to the static equilibrium (``kernels.bodies.kinetic_damping``).
        Returns the steps taken."""
        steps = steps + (steps & 1)
        self.arrays.controller.ke_prev.zero_()
        for k in range(steps):
            for cmd in self.cmds[k & 1]:
                cmd.launch()
            self.relax_cmds[k & 1].launch()
        wp.synchronize_device(self.device)
        self.steps = steps
        return steps

    def results(self) -> list[RolloutResult]:
        """Results of the rollouts of the last :meth:`load`, after :meth:`run`."""
        return unpack_results(self.arrays, self.rollout_count, self.steps, self.terrain.rest_q)
