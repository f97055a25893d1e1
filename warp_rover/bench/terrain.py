"""Terrain step figures: the particle step (``kernels.terrain.terrain_step``) timed, and
checked against its numpy twin.

``measure_terrain`` times it on batches of corridors: the Warp kernel stepped by one host
thread, by two host threads (each launching on its half of the batch), and the numpy
reference of :mod:`warp_rover.terrain.reference`, all in the same run and on the same
corridors; ``check_terrain`` checks that the kernel and the reference agree.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import warp as wp

from ..scene import parse_scene
from ..sim.terrain_batch import TerrainBatch
from ..terrain.model import TerrainModel, build_terrain
from ..terrain.reference import TerrainReference
from .machine import machine_info

__all__ = ["check_terrain", "measure_terrain"]

# (rollouts, particles per rollout): 1e4, 1e5 and 1e6 particles in all.
_TERRAIN_CASES = ((10, 1000), (25, 4000), (100, 10000))
_TERRAIN_CASES_QUICK = ((4, 500), (10, 1000))


def _bench_terrain_model() -> TerrainModel:
    """A 40 m x 40 m procedural map at the default 0.1 m spacing (160,801 particles)."""
    data = {
        "name": "bench-terrain",
        "terrain": {
            "source": "procedural",
            "size": [40.0, 40.0],
            "spacing": 0.1,
            "seed": 7,
            "procedural": {"hill_amplitude": 1.0, "rocks": 20},
        },
        "start": {"pose": [2.0, 2.0, 0.0]},
        "goal": {"pose": [38.0, 38.0, 0.0]},
    }
    return build_terrain(parse_scene(data, "<bench>", Path(".")))


def _disc_corridors(model: TerrainModel, rollouts: int, per_rollout: int, seed: int):
    """``rollouts`` disc corridors of about ``per_rollout`` particles, at random centres
    kept clear of the map edge (rollouts overlap, as a planner's batch does)."""
    rng = np.random.default_rng(seed)
    s = model.spacing
    radius = s * math.sqrt(per_rollout / math.pi)
    w, h = model.heightfield.size
    centres = rng.uniform([radius + s, radius + s], [w - radius - s, h - radius - s], (rollouts, 2))
    return [model.corridor(c[None, :], radius) for c in centres]


def _rate(run, particles: int, target_s: float, repeats: int = 3) -> tuple[float, float]:
    """Particle-steps per second of ``run(steps)``: the best of ``repeats`` timed runs,
    each about ``target_s`` long, after one warm-up step. Also returns the process's CPU
    seconds per wall second in that run: about the thread count when no other process
    competed for the cores."""
    run(1)
    t0 = time.perf_counter()
    run(1)
    one = max(time.perf_counter() - t0, 1e-6)
    steps = max(1, int(target_s / one))
    best, cpu = math.inf, 0.0
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        run(steps)
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, (time.process_time() - c0) / wall
    return particles * steps / best, cpu


def measure_terrain(quick: bool = False, *, device: str = "cpu", seed: int = 0) -> dict:
    """Particle-steps per second of the terrain step, Warp (1 and 2 threads) and numpy.

    Corridors are discs of the procedural 40 m x 40 m map, B rollouts x n particles:
    10 x 1000, 25 x 4000 and 100 x 10000 (1e4, 1e5 and 1e6 particles in all); ``quick``
    runs 4 x 500 and 10 x 1000 only, with shorter timings. Compile time is excluded (the
    module is loaded and one step taken before timing). dt = 1 ms.

    Returns:
        {"machine", "layout", "cases": [...], "bytes_per_particle": {...}}; each case's
        ``particle_steps_per_s`` has keys ``warp_1_thread``, ``warp_2_thread``,
        ``numpy_float64`` (every particle integrated: no sleeping) and
        ``warp_1_thread_all_asleep`` (sleeping on, every wheel far away);
        ``speedup_vs_numpy`` is relative to the numpy reference; ``cpu_s_per_wall_s``
        near 1 and 2 for the Warp runs means no other process took the cores.
    """
    wp.init()
    machine = machine_info(device)  # load average before the run
    model = _bench_terrain_model()
    cases = _TERRAIN_CASES_QUICK if quick else _TERRAIN_CASES
    target = 0.1 if quick else 0.6
    out_cases = []
    bytes_pp = None
    for k, (rollouts, per) in enumerate(cases):
        corridors = _disc_corridors(model, rollouts, per, seed + k)
        n = int(sum(len(c) for c in corridors))
        rate, load = {}, {}
        for threads in (1, 2):
            with TerrainBatch(model, corridors, threads=threads, device=device) as tb:
                rate[f"warp_{threads}_thread"], load[f"warp_{threads}_thread"] = _rate(
                    tb.step, n, target
                )
                if bytes_pp is None:
                    cap = tb.slot_count
                    bytes_pp = {
                        "state": tb.state_bytes() / cap,
                        "batch_tables": tb.static_bytes() / cap,
                        "map_rest_q_per_map_particle": tb.rest_q.capacity / model.particle_count,
                        "note": "state: q, qd (double-buffered) and f, float32 vec3; batch "
                        "tables: gid, 8 neighbour ids (int32) and 8 rest lengths (float32) "
                        "per padded corridor slot; rest_q is shared by every rollout",
                    }
        # Sleeping on, every wheel far away: the cost of a corridor with nothing to do.
        with TerrainBatch(model, corridors, wake_radius=0.6, device=device) as tb:
            tb.set_wheels(np.full((rollouts, 6, 3), -100.0))
            rate["warp_1_thread_all_asleep"], _ = _rate(tb.step, n, target)
        ref, q = TerrainReference.for_corridors(model, corridors, 1.0e-3)
        state = [q, np.zeros_like(q), np.zeros_like(q)]

        def ref_run(steps, ref=ref, state=state):
            for _ in range(steps):
                state[0], state[1] = ref.step(state[0], state[1], state[2])

        rate["numpy_float64"], _ = _rate(ref_run, n, target, repeats=2)
        out_cases.append(
            {
                "particles": n,
                "rollouts": rollouts,
                "particles_per_rollout": n / rollouts,
                "particle_steps_per_s": rate,
                "speedup_vs_numpy": {
                    "warp_1_thread": rate["warp_1_thread"] / rate["numpy_float64"],
                    "warp_2_thread": rate["warp_2_thread"] / rate["numpy_float64"],
                },
                "scaling_2_vs_1_thread": rate["warp_2_thread"] / rate["warp_1_thread"],
                "cpu_s_per_wall_s": load,
            }
        )
    return {
        "benchmark": "terrain_step",
        "quick": bool(quick),
        "machine": machine,
        "layout": (
            "B rollouts x n particles, disc corridors at random centres on a 40 m x 40 m "
            f"procedural map ({model.particle_count} particles, spacing 0.1 m), dt 1 ms; "
            "Warp float32 on 1 and 2 host threads (each with its own arrays for its half "
            "of the batch), numpy float64 reference on 1 thread"
        ),
        "cases": out_cases,
        "bytes_per_particle": bytes_pp,
    }


_TERRAIN_AGREE_M = 1.0e-5
"""Largest position difference [m] between the float32 kernel and the float64 reference
after the check's steps (the tolerance of tests/test_terrain.py)."""


def check_terrain(quick: bool = False, *, device: str = "cpu", seed: int = 0) -> dict:
    """The Warp terrain step on 1 and 2 threads against the float64 numpy reference.

    Four disc corridors of the benchmark map (1000 particles each; ``quick``: 500) are
    stepped 300 times (``quick``: 100) at dt = 1 ms under the same seeded random external
    forces (σ = 150 N) by the kernel and by :class:`TerrainReference`. The corridors lie
    near the map's origin: float32 coordinates resolve 5e-7 m at 6 m but 4e-6 m at 32 m,
    and the check is of the step, not of the float format.

    Returns:
        JSON-able dict: ``agree`` (every particle within ``tolerance_m`` on both thread
        counts, and the forces moved the terrain by more than 1e-4 m), ``max_abs_diff_m``
        per thread count, ``max_displacement_m`` and the sizes.
    """
    wp.init()
    dt = 1.0e-3
    model = _bench_terrain_model()
    radius = model.spacing * math.sqrt((500 if quick else 1000) / math.pi)
    corridors = [
        model.corridor(np.array([[x, y]]), radius)
        for x in (radius + 0.5, 3.0 * radius + 1.0)
        for y in (radius + 0.5, 3.0 * radius + 1.0)
    ]
    steps = 100 if quick else 300
    ref, q = TerrainReference.for_corridors(model, corridors, dt)
    count = np.array([len(c) for c in corridors])
    live = (np.arange(q.shape[1])[None, :] < count[:, None])[..., None]
    state = (q.copy(), np.zeros_like(q))
    rng = np.random.default_rng(seed)
    batches = {t: TerrainBatch(model, corridors, dt=dt, threads=t, device=device) for t in (1, 2)}
    try:
        for _ in range(steps):
            f = rng.normal(0.0, 150.0, q.shape) * live
            for tb in batches.values():
                tb.set_forces(f)
                tb.step(1)
            state = ref.step(state[0], state[1], f.copy())
        diff = {
            f"warp_{t}_thread": float(np.abs(tb.positions() - state[0])[live[..., 0]].max())
            for t, tb in batches.items()
        }
    finally:
        for tb in batches.values():
            tb.close()
    moved = float(np.abs(state[0] - q)[live[..., 0]].max())
    return {
        "agree": bool(moved > 1.0e-4 and max(diff.values()) <= _TERRAIN_AGREE_M),
        "max_abs_diff_m": diff,
        "tolerance_m": _TERRAIN_AGREE_M,
        "max_displacement_m": moved,
        "particles": int(count.sum()),
        "rollouts": len(corridors),
        "steps": steps,
        "reference": "numpy float64 (terrain.reference.TerrainReference)",
    }
