"""The batched simulator: lists of rollouts run in batches over host threads.

:class:`Simulator` splits a list of rollouts over ``threads`` host threads, longest first,
and runs each thread's share in :class:`~warp_rover.sim.rollout_batch.RolloutBatch`es
cached by shape. A Warp CPU launch runs on one thread and releases the GIL, so each
thread stepping its own slice of the batch uses its own core.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..params import PlannerParams, SimulationParams, TrackingGains
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from .arrays import BatchShape, StaticArrays
from .rollout_batch import RolloutBatch
from .types import RolloutResult, RolloutSpec, record_rate_hz

__all__ = ["Simulator", "StepLoopObserver", "split_longest_first"]

StepLoopObserver = Callable[[RolloutBatch, float], None]
"""Called after each batch's step loop with the batch and the loop's wall time [s]; from
the thread that ran it, so it must be thread-safe."""

_CACHED_SHAPES = 4
"""Batches kept per thread; the oldest is dropped past this."""


def _round_up(n: int, q: int) -> int:
    return max(q, int(math.ceil(n / q)) * q)


def split_longest_first(cost: list[float], parts: int) -> list[list[int]]:
    """Indices of ``cost`` in ``parts`` groups of about equal total: each item, costliest
    first, goes to the group with the least total so far. Each group is sorted."""
    load = [0.0] * parts
    groups: list[list[int]] = [[] for _ in range(parts)]
    for i in sorted(range(len(cost)), key=lambda i: -cost[i]):
        k = min(range(parts), key=lambda k: load[k])
        groups[k].append(i)
        load[k] += cost[i]
    for group in groups:
        group.sort()
    return groups


class Simulator:
    """Runs lists of rollouts in batches, split over ``threads`` host threads.

    Batches are cached by shape, so repeated calls with similar sizes reuse their
    allocations and recorded launches.

    Attributes:
        gains: the TRACK controller's gains.
        threads: host threads (1 on a GPU device).
        static: the scene's static device arrays, shared by every batch.
        on_step_loop: optional :data:`StepLoopObserver` (the rollout benchmark's timer).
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
        self.static = StaticArrays.from_models(terrain, vehicle, device)
        self.on_step_loop: StepLoopObserver | None = None
        self._cache: dict[int, list[RolloutBatch]] = {}
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._lock = threading.Lock()

    def _need(self, specs: list[RolloutSpec]) -> BatchShape:
        """The shape ``specs`` need: rollouts, largest corridor, its grid window, most
        segments and most frames."""
        nx = self.terrain.nx
        particles = max((len(s.corridor) for s in specs), default=1)
        wy = wx = 1
        for s in specs:
            ids = np.asarray(s.corridor)
            if len(ids):
                i, j = ids % nx, ids // nx
                wx = max(wx, int(i.max() - i.min() + 1))
                wy = max(wy, int(j.max() - j.min() + 1))
        segments = max((len(s.segments) for s in specs), default=1)
        duration = max(s.settle + s.duration for s in specs)
        frames = int(math.ceil(duration * record_rate_hz(self.sim))) + 4
        return BatchShape(len(specs), particles, (wy, wx), max(segments, 1), frames)

    def _batch(self, slot: int, specs: list[RolloutSpec]) -> RolloutBatch:
        """A cached batch of thread ``slot`` that fits ``specs``, or a new one, with
        capacities rounded up so that similar lists reuse it."""
        need = self._need(specs)
        with self._lock:
            for rb in self._cache.get(slot, []):
                if rb.fits(need):
                    return rb
            shape = BatchShape(
                capacity=_round_up(need.capacity, 4),
                particle_capacity=_round_up(need.particle_capacity, 256),
                window=(_round_up(need.window[0], 16), _round_up(need.window[1], 16)),
                segment_capacity=_round_up(need.segment_capacity, 4),
                frame_capacity=_round_up(need.frame_capacity, 64),
            )
            rb = RolloutBatch(
                self.terrain,
                self.vehicle,
                self.sim,
                self.planner,
                shape=shape,
                device=self.device,
                static=self.static,
                roll_locked=self.roll_locked,
                gains=self.gains,
            )
            cached = self._cache.setdefault(slot, [])
            cached.append(rb)
            if len(cached) > _CACHED_SHAPES:
                cached.pop(0)
            return rb

    def _run_slice(self, slot: int, specs: list[RolloutSpec]) -> list[RolloutResult]:
        rb = self._batch(slot, specs)
        rb.load(specs)
        duration = max(s.settle + s.duration for s in specs)
        observer = self.on_step_loop
        start = time.perf_counter()
        rb.run(int(math.ceil(duration / self.sim.dt)) + 10)
        if observer is not None:
            observer(rb, time.perf_counter() - start)
        return rb.results()

    def relax(self, specs: list[RolloutSpec], steps: int) -> list[RolloutResult]:
        """Quasi-static relaxation of each spec's state with its program (brakes on, for
        a rest state) for ``steps`` steps, rounded up to even, with kinetic damping after
        every step (``RolloutBatch.relax``). One batch on this thread; results in the
        order of ``specs``, their end states the relaxed states."""
        specs = list(specs)
        if not specs:
            return []
        rb = self._batch(0, specs)
        rb.load(specs)
        rb.relax(steps)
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
        n_threads = min(self.threads, len(specs))
        # Longest first, so no thread waits on the other: work ~ time limit x corridor.
        cost = [(s.settle + s.duration) * max(len(s.corridor), 1) for s in specs]
        chunks = []
        for idx in split_longest_first(cost, n_threads):
            cap = batch_size or max(len(idx), 1)
            chunks.append([idx[i : i + cap] for i in range(0, len(idx), cap)])

        def work(k: int) -> list[tuple[int, RolloutResult]]:
            done = []
            for chunk in chunks[k]:
                done.extend(zip(chunk, self._run_slice(k, [specs[i] for i in chunk])))
            return done

        if n_threads == 1 or self._pool is None:
            parts = [work(k) for k in range(n_threads)]
        else:
            parts = list(self._pool.map(work, range(n_threads)))
        out: list[RolloutResult | None] = [None] * len(specs)
        for part in parts:
            for i, result in part:
                out[i] = result
        return out
