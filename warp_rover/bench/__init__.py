"""Performance figures of warp_rover, as plain dicts ready for JSON, and ``warp-rover bench``.

``measure_terrain`` times the particle terrain step (``kernels.terrain.terrain_step``) on
batches of corridors: the Warp kernel stepped by one host thread, by two host threads
(each launching on its half of the batch), and the numpy reference of
:mod:`warp_rover.terrain.reference`, all in the same run and on the same corridors;
``check_terrain`` checks that the two agree. The rollout and MuJoCo figures live in
:mod:`warp_rover.bench.rollouts`; ``measure_planner`` plans the bundled scenes with
physics on and off. ``run_bench`` runs all of them in one process and checks the
figures against the project's targets (reported, never enforced); ``format_table``
prints the result.
"""

from __future__ import annotations

import json
import math
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import warp as wp

from ..errors import SceneError
from ..io.atomic import write_json
from ..scene import bundled_scene_names, load_scene, parse_scene
from ..scene.expect import check_expectations
from ..sim.terrain_batch import TerrainBatch
from ..terrain.model import TerrainModel, build_terrain
from ..terrain.reference import TerrainReference, pack_corridors
from .rollouts import bench_worlds, measure_mujoco, measure_rollouts

__all__ = [
    "TARGETS",
    "check_terrain",
    "format_table",
    "machine_info",
    "measure_mujoco",
    "measure_planner",
    "measure_rollouts",
    "measure_terrain",
    "run_bench",
    "targets",
]

# (rollouts, particles per rollout): 1e4, 1e5 and 1e6 particles in all.
_TERRAIN_CASES = ((10, 1000), (25, 4000), (100, 10000))
_TERRAIN_CASES_QUICK = ((4, 500), (10, 1000))


def machine_info(device: str = "cpu") -> dict:
    """CPU model, core counts, load, library versions and the Warp device."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    try:
        load = [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:  # pragma: no cover - not Linux
        load = None
    return {
        "cpu_model": model,
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "loadavg_1_5_15": load,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "warp": wp.__version__,
        "device": str(wp.get_device(device)),
        "device_name": wp.get_device(device).name,
    }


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
        gid, nbr, rest_length, count, q = pack_corridors(model, corridors)
        ref = TerrainReference(
            model.rest_q, model.nx, model.particle_mass, model.anchor_ke, model.anchor_kd,
            model.neighbor_ke, model.neighbor_kd, 1.0e-3, gid, nbr, rest_length, count,
            np.ones(rollouts, np.int32),
        )  # fmt: skip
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


# ----------------------------------------------------------------------------- cross-check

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
    gid, nbr, rest_length, count, q = pack_corridors(model, corridors)
    live = (np.arange(q.shape[1])[None, :] < count[:, None])[..., None]
    ref = TerrainReference(
        model.rest_q, model.nx, model.particle_mass, model.anchor_ke, model.anchor_kd,
        model.neighbor_ke, model.neighbor_kd, dt, gid, nbr, rest_length, count,
        np.ones(len(corridors), np.int32),
    )  # fmt: skip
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
    moved = float(np.abs(state[0] - model.rest_q[gid])[live[..., 0]].max())
    return {
        "agree": bool(moved > 1.0e-4 and max(diff.values()) <= _TERRAIN_AGREE_M),
        "max_abs_diff_m": diff,
        "tolerance_m": _TERRAIN_AGREE_M,
        "max_displacement_m": moved,
        "particles": int(count.sum()),
        "rollouts": len(corridors),
        "steps": steps,
        "reference": "numpy float64 (terrain_reference.TerrainReference)",
    }


# ----------------------------------------------------------------------------- planner


def _planner_scenes(names, quick: bool) -> list:
    """The scenes to plan, loaded (a bad name fails here, before any long run)."""
    if names is None:
        names = ["flat"] if quick else bundled_scene_names()
    return [load_scene(n) for n in names]


def _plan_once(world, physics: bool) -> dict:
    from ..cli.commands import run_plan

    with tempfile.TemporaryDirectory(prefix="warp-rover-bench-") as tmp:
        t0 = time.perf_counter()
        code = run_plan(world, Path(tmp), physics=physics, usd=False, plot=False, quiet=True)
        call_wall = time.perf_counter() - t0
        plan = json.loads((Path(tmp) / "plan.json").read_text(encoding="utf-8"))
    stats = plan["stats"]
    wall = stats["wall_s"]
    return {
        "physics": "on" if physics else "off",
        "exit_code": int(code),
        "status": plan["status"],
        "validated": bool(plan["validated"]),
        "validation_outcome": plan["validation_outcome"],
        "cost_s": plan["cost"],
        "wall_s": float(wall["total"]),
        "call_wall_s": call_wall,
        "physics_s": float(wall["physics"]),
        "validation_s": float(wall.get("validation", 0.0)),
        "physics_share": float(wall["physics"]) / max(float(wall["total"]), 1e-9),
        "expansions": int(stats["expansions"]),
        "rollouts": int(stats["rollouts"]),
        "batches": int(stats["batches"]),
        "expect_problems": check_expectations(world.scene, plan),
    }


def measure_planner(names=None, quick: bool = False, *, log: Callable | None = None) -> dict:
    """Plan each scene with physics on and off (``warp-rover plan --physics on|off``).

    Args:
        names: scene names or files (default: every bundled scene; ``quick``: ``flat``).
        quick: the CI smoke selection when ``names`` is None.
        log: called with a progress line per plan, or None.

    Returns:
        {"scenes": [...]}: per scene its name, ``world_build_s`` and ``runs`` (physics on,
        off), each with status, validated, cost [s], planner ``wall_s`` (search and
        validation), ``call_wall_s`` (also settling and writing plan.json), physics
        seconds and share, expansions, rollouts, batches and the scene's unmet
        ``[expect]`` entries. A scene that needs the shared DEMs, when they are missing,
        is ``{"name", "skipped": reason}``. A plan that raises is ``{"physics",
        "error"}``, so the other scenes' figures survive it.
    """
    from ..world import World

    out = []
    for scene in _planner_scenes(names, quick):
        t0 = time.perf_counter()
        try:
            world = World(scene)
        except SceneError as e:
            if not scene.expect.get("requires_shared_terrain"):
                raise
            out.append({"name": scene.name, "skipped": f"shared terrain missing: {e}"})
            continue
        entry = {"name": scene.name, "world_build_s": time.perf_counter() - t0, "runs": []}
        for physics in (True, False):
            try:
                run = _plan_once(world, physics)
                line = f"{run['status']}, validated {run['validated']}, {run['wall_s']:.1f} s"
            except Exception as e:  # one broken plan must not lose the other figures
                run = {"physics": "on" if physics else "off", "error": f"{type(e).__name__}: {e}"}
                line = run["error"]
            entry["runs"].append(run)
            if log:
                log(f"  plan {scene.name} physics {run['physics']}: {line}")
        out.append(entry)
    return {"scenes": out}


# ----------------------------------------------------------------------------- report

TARGETS = {
    "terrain_particle_steps_per_s": 20.0e6,
    "terrain_speedup_vs_numpy": 8.0,
    "rollout_vehicle_seconds_per_wall_s": 15.0,
    "rollout_vs_mujoco": 0.45,
    "thread_scaling": 1.8,
    "batch_vs_serial": 8.0,
    "slippery_patch_wall_s": 60.0,
}
"""The project's performance targets: reported as PASS or MISS, never enforced."""


def _target(name, value, threshold, *, at_most=False, where="", unit="") -> dict:
    if value is None:
        status = "n/a"
    else:
        status = "PASS" if (value <= threshold if at_most else value >= threshold) else "MISS"
    return {
        "target": name,
        "value": value,
        "threshold": threshold,
        "comparison": "<=" if at_most else ">=",
        "unit": unit,
        "where": where,
        "status": status,
    }


def _rollout_rate(rollouts: dict, threads: int, batch: int):
    for r in rollouts.get("runs", []):
        if r["threads"] == threads and r["batch"] == batch:
            return r["vehicle_seconds_per_wall_s"]
    return None


def targets(report: dict) -> list[dict]:
    """Each of :data:`TARGETS` against the report's figures: PASS, MISS, or n/a when the
    run did not measure it (a ``--quick`` run has no batch 32, a skipped peer no ratio).
    The terrain targets use the largest terrain case."""
    T = TARGETS
    case = report["terrain"]["cases"][-1]
    per = case["particles_per_rollout"]
    at = f"{case['particles']} particles ({case['rollouts']} x {per:.0f})"
    out = [
        _target("terrain step, 2 threads", case["particle_steps_per_s"]["warp_2_thread"],
                T["terrain_particle_steps_per_s"], where=at, unit="particle-steps/s"),
        _target("terrain step, 2 threads vs numpy", case["speedup_vs_numpy"]["warp_2_thread"],
                T["terrain_speedup_vs_numpy"], where=at, unit="x"),
    ]  # fmt: skip

    ro = report["rollouts"]
    size = ro["edges"]["corridor_particles"]["mean"]
    r32 = {t: _rollout_rate(ro, t, 32) for t in (1, 2)}
    out.append(
        _target("rollouts, batch 32, 2 threads", r32[2], T["rollout_vehicle_seconds_per_wall_s"],
                where=f"{size:.0f} particles per rollout", unit="vehicle-s/s")
    )  # fmt: skip
    mj = report["mujoco"]
    for t in (1, 2):
        ratio = mj.get("ratio_warp_rover_to_mujoco", {}).get(str(t))
        name = f"rollouts vs MuJoCo, batch 32, {t} thread{'s' if t > 1 else ''}"
        value = ratio if mj.get("batch") == 32 else None
        out.append(_target(name, value, T["rollout_vs_mujoco"], unit="x"))
    scaling = r32[2] / r32[1] if r32[1] and r32[2] else None
    out.append(
        _target("rollouts, 2 threads vs 1, batch 32", scaling, T["thread_scaling"], unit="x")
    )
    r1 = _rollout_rate(ro, 1, 1)
    serial = r32[1] / r1 if r32[1] and r1 else None
    name = "rollouts, batch 32 vs batch 1 (serial), 1 thread"
    out.append(_target(name, serial, T["batch_vs_serial"], unit="x"))

    value = None
    for scene in report["planner"]["scenes"]:
        if scene["name"] == "slippery-patch" and "runs" in scene:
            run = next(r for r in scene["runs"] if r["physics"] == "on")
            ok = run.get("status") == "found" and run.get("validated")
            value = run["call_wall_s"] if ok else math.inf
    out.append(
        _target("slippery-patch planned and validated", value, T["slippery_patch_wall_s"],
                at_most=True, unit="s", where="physics on: settle, plan, validate")
    )  # fmt: skip
    return out


def _mujoco_ratios(rollouts: dict, mujoco: dict) -> dict:
    """warp_rover vehicle-s/s over MuJoCo's, per thread count, at MuJoCo's batch size."""
    if "runs" not in mujoco:
        return {}
    out = {}
    for run in mujoco["runs"]:
        ours = _rollout_rate(rollouts, run["threads"], mujoco["batch"])
        if ours is not None:
            out[str(run["threads"])] = ours / run["vehicle_seconds_per_wall_s"]
    return out


def run_bench(
    quick: bool = False,
    out: str | Path | None = None,
    scenes: list[str] | None = None,
    *,
    device: str = "cpu",
    log: Callable | None = None,
) -> dict:
    """Every benchmark of warp_rover in one process; writes the report to ``out`` (JSON,
    atomically) unless None.

    Sections: ``terrain`` (:func:`measure_terrain`), ``terrain_check``
    (:func:`check_terrain`), ``rollouts`` (:func:`measure_rollouts`), ``mujoco``
    (:func:`measure_mujoco` on the rollouts' terrain, with ``ratio_warp_rover_to_mujoco``
    per thread count), ``planner`` (:func:`measure_planner` of ``scenes``), ``targets``
    (:func:`targets`), ``cross_checks`` (name -> agrees), ``cross_checks_agree`` and
    ``errors`` (plans that raised).
    ``machine`` and ``load`` (``os.getloadavg()`` at the start and the end) say how busy
    the machine was. Scene names are checked before anything runs.
    """
    # Load every module the sections use now: a long run then uses one version of the
    # code even if the files change while it runs.
    from ..cli import commands  # noqa: F401
    from ..planning import search  # noqa: F401

    log = log or (lambda _line: None)
    _planner_scenes(scenes, quick)  # fail on a bad name now, not after the long sections
    wp.init()
    t_all = time.perf_counter()
    report = {
        "benchmark": "warp-rover bench",
        "quick": bool(quick),
        "machine": machine_info(device),
        "load": {"start": list(os.getloadavg())},
    }
    wall = {}

    def section(name, fn):
        log(f"bench: {name} ...")
        t0 = time.perf_counter()
        report[name] = fn()
        wall[name] = time.perf_counter() - t0

    section("terrain", lambda: measure_terrain(quick, device=device))
    section("terrain_check", lambda: check_terrain(quick, device=device))
    t0 = time.perf_counter()
    worlds = bench_worlds(device=device)  # shared by the rollouts and the MuJoCo peer
    wall["rollout_worlds"] = time.perf_counter() - t0
    section("rollouts", lambda: measure_rollouts(quick, worlds=worlds))
    section("mujoco", lambda: measure_mujoco(worlds[1], quick))
    report["mujoco"]["ratio_warp_rover_to_mujoco"] = _mujoco_ratios(
        report["rollouts"], report["mujoco"]
    )
    worlds.clear()  # free the two worlds before the planner builds its own
    section("planner", lambda: measure_planner(scenes, quick, log=log))

    report["targets"] = targets(report)
    checks = {
        "terrain_warp_vs_numpy": report["terrain_check"]["agree"],
        **{f"rollouts_{k}": v["agree"] for k, v in report["rollouts"]["cross_check"].items()},
    }
    report["cross_checks"] = checks
    report["cross_checks_agree"] = all(checks.values())
    report["errors"] = [
        f"plan {scene['name']} physics {run['physics']}: {run['error']}"
        for scene in report["planner"]["scenes"]
        for run in scene.get("runs", [])
        if "error" in run
    ]
    report["load"]["end"] = list(os.getloadavg())
    wall["total"] = time.perf_counter() - t_all
    report["wall_s"] = wall
    if out is not None:
        write_json(out, _json_safe(report))
    return report


def _json_safe(o):
    """``o`` with non-finite floats as None (JSON has no NaN or infinity)."""
    if isinstance(o, dict):
        return {k: _json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_safe(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


# ----------------------------------------------------------------------------- table


def _num(x, fmt=".2f", none="-"):
    return none if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _terrain_lines(report) -> list[str]:
    t, chk = report["terrain"], report["terrain_check"]
    lines = [
        "Terrain step [M particle-steps/s]  (dt 1 ms, float32 Warp vs float64 numpy)",
        f"  {'particles':>9}  {'B x n':>11}  {'Warp 1 thr':>10}  {'Warp 2 thr':>10}"
        f"  {'numpy':>7}  {'1 thr/np':>8}  {'2 thr/np':>8}  {'2 thr/1':>7}  {'cpu/wall':>8}"
        f"  {'asleep':>7}",
    ]
    for c in t["cases"]:
        r, s = c["particle_steps_per_s"], c["speedup_vs_numpy"]
        lines.append(
            f"  {c['particles']:>9}  {c['rollouts']:>4} x {c['particles_per_rollout']:<5.0f}"
            f"  {r['warp_1_thread'] / 1e6:>10.1f}  {r['warp_2_thread'] / 1e6:>10.1f}"
            f"  {r['numpy_float64'] / 1e6:>7.2f}  {s['warp_1_thread']:>7.1f}x"
            f"  {s['warp_2_thread']:>7.1f}x  {c['scaling_2_vs_1_thread']:>6.2f}x"
            f"  {c['cpu_s_per_wall_s']['warp_2_thread']:>8.2f}"
            f"  {r['warp_1_thread_all_asleep'] / 1e6:>7.0f}"
        )
    lines.append(
        "  cpu/wall: CPU seconds per wall second of the 2-thread run (near 2: both cores ran); "
        "asleep: 1 thread, every particle asleep"
    )
    diff = ", ".join(f"{k} {v:.1e} m" for k, v in chk["max_abs_diff_m"].items())
    lines.append(
        f"  cross-check vs numpy, {chk['rollouts']} x {chk['particles'] // chk['rollouts']}"
        f" particles, {chk['steps']} steps: max |dq| {diff} (tol {chk['tolerance_m']:.0e})"
        f" -> {'AGREE' if chk['agree'] else 'DISAGREE'}"
    )
    return lines


def _rollout_lines(report) -> list[str]:
    ro = report["rollouts"]
    sc, ed = ro["scene"], ro["edges"]
    cp = ed["corridor_particles"]
    lines = [
        f"Rollouts  ({sc['size_m'][0]:.0f} x {sc['size_m'][1]:.0f} m procedural, hills "
        f"{sc['hill_amplitude_m']} m, dt {sc['dt_s'] * 1e3:g} ms; {ed['length_m']} m edges at "
        f"{ed['cruise_speed_mps']} m/s; corridor {cp['mean']:.0f} particles mean "
        f"({cp['min']}-{cp['max']}))",
        f"  {'threads':>7}  {'batch':>5}  {'edges':>5}  {'wall s':>7}  {'veh-s/s':>8}"
        f"  {'rollouts/s':>10}  {'step loop':>9}  {'occupancy':>9}  {'cpu/wall':>8}  outcomes",
    ]
    for r in ro["runs"]:
        oc = " ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        lines.append(
            f"  {r['threads']:>7}  {r['batch']:>5}  {r['edges']:>5}  {r['wall_s']:>7.2f}"
            f"  {r['vehicle_seconds_per_wall_s']:>8.2f}  {r['rollouts_per_s']:>10.2f}"
            f"  {100 * r['step_loop_share']:>8.1f}%  {100 * r['batch_occupancy']:>8.1f}%"
            f"  {r['cpu_s_per_wall_s']:>8.2f}  {oc}"
        )
    b = ro["ratio_batch"]
    bvs = ", ".join(f"{t} thr {v:.2f}x" for t, v in ro["batch_vs_serial"].items())
    ts = ro["thread_scaling"]
    lines.append(f"  batch {b} vs batch 1 (the same {b} edges one at a time): {bvs}")
    lo, hi = ts["threads"]
    lines.append(f"  {hi} threads vs {lo} at batch {b}: {ts['ratio']:.2f}x")
    kp = ro["kernel_profile"]
    parts = ", ".join(
        f"{k} {100 * kp['kernel_share'][k]:.0f}% ({kp['us_per_step'][k]:.0f} us/step, idle "
        f"{kp['idle_us_per_step'][k]:.0f})"
        for k in kp["kernel_share"]
    )
    lines.append(f"  kernels (1 thread, batch {kp['rollouts']}, {kp['steps']} steps): {parts}")
    lines.append(
        "  step loop: share of the wall in the recorded launches, the rest is Python "
        "(corridors, load, results); occupancy: vehicle-s over the slot-s stepped (a batch "
        "runs until its last rollout ends)"
    )
    cc = ro["cross_check"]
    lines.append(
        "  cross-check: batched = serial "
        f"{'AGREE' if cc['batched_vs_serial']['agree'] else 'DISAGREE'} "
        f"(max {cc['batched_vs_serial']['max_body_position_diff_m']:.1e} m), 2 threads = 1 "
        f"{'AGREE' if cc['threads']['agree'] else 'DISAGREE'} "
        f"(max {cc['threads']['max_body_position_diff_m']:.1e} m)"
    )
    return lines


def _mujoco_lines(report) -> list[str]:
    mj = report["mujoco"]
    if "skipped" in mj:
        return [f"MuJoCo peer: skipped ({mj['skipped']})"]
    lines = [
        f"MuJoCo peer  (mujoco {mj['mujoco_version']}, rigid {mj['ground']}, batch {mj['batch']}"
        f", {mj['seconds']:.1f} s straight at {mj['speed_command_mps']:g} m/s, dt "
        f"{mj['dt_s'] * 1e3:g} ms, same height grid)",
        f"  {'threads':>7}  {'veh-s/s':>8}  {'warp_rover veh-s/s':>18}  {'warp_rover/MuJoCo':>17}",
    ]
    ratios = mj.get("ratio_warp_rover_to_mujoco", {})
    for r in mj["runs"]:
        t = r["threads"]
        ours = _rollout_rate(report["rollouts"], t, mj["batch"])
        lines.append(
            f"  {t:>7}  {r['vehicle_seconds_per_wall_s']:>8.2f}  {_num(ours):>18}"
            f"  {_num(ratios.get(str(t)), '.3f'):>16}x"
        )
    return lines


def _planner_lines(report) -> list[str]:
    lines = [
        "Planner  (wall: search + validation; physics share of that wall)",
        f"  {'scene':<20}  {'physics':>7}  {'status':>8}  {'valid':>5}  {'cost s':>7}"
        f"  {'wall s':>7}  {'phys %':>6}  {'expans':>6}  {'rollouts':>8}  {'batches':>7}  expect",
    ]
    for s in report["planner"]["scenes"]:
        if "skipped" in s:
            lines.append(f"  {s['name']:<20}  skipped: {s['skipped']}")
            continue
        for r in s["runs"]:
            if "error" in r:
                lines.append(f"  {s['name']:<20}  {r['physics']:>7}  ERROR {r['error']}")
                continue
            expect = "ok" if not r["expect_problems"] else "; ".join(r["expect_problems"])
            lines.append(
                f"  {s['name']:<20}  {r['physics']:>7}  {r['status']:>8}"
                f"  {'yes' if r['validated'] else 'no':>5}  {_num(r['cost_s'], '.1f'):>7}"
                f"  {r['wall_s']:>7.1f}  {100 * r['physics_share']:>5.0f}%"
                f"  {r['expansions']:>6}  {r['rollouts']:>8}  {r['batches']:>7}  {expect}"
            )
    return lines


def _target_lines(report) -> list[str]:
    lines = ["Targets  (reported, never enforced)"]
    for t in report["targets"]:
        v = t["value"]
        if v is None or not math.isfinite(v):
            value = "-" if v is None else "not validated"
        elif t["unit"] == "particle-steps/s":
            value = f"{v / 1e6:.1f} M"
        else:
            value = f"{v:.2f}"
        if t["unit"] == "particle-steps/s":
            want = f"{t['comparison']} {t['threshold'] / 1e6:g} M particle-steps/s"
        else:
            want = f"{t['comparison']} {t['threshold']:g} {t['unit']}".rstrip()
        where = f"  [{t['where']}]" if t["where"] else ""
        lines.append(f"  {t['status']:<4}  {t['target']:<50} {value:>13}  {want}{where}")
    return lines


def format_table(report: dict) -> str:
    """The report of :func:`run_bench` as a plain-text table."""
    m, load = report["machine"], report["load"]
    head = (
        f"warp-rover bench{' --quick' if report['quick'] else ''}: {m['cpu_model']}, "
        f"{m['cpu_usable']} of {m['cpu_count']} cores usable, Warp {m['warp']} on "
        f"{m['device']}, Python {m['python']}; load average "
        f"{' '.join(f'{x:.2f}' for x in load['start'])} at start, "
        f"{' '.join(f'{x:.2f}' for x in load.get('end', []))} at end"
    )
    checks = report.get("cross_checks", {})
    bad = [k for k, ok in checks.items() if not ok]
    blocks = [
        [head],
        _terrain_lines(report),
        _rollout_lines(report),
        _mujoco_lines(report),
        _planner_lines(report),
        _target_lines(report),
        [
            f"Cross-checks: {'all agree' if not bad else 'FAILED: ' + ', '.join(bad)} "
            f"({', '.join(checks)}); total {report['wall_s']['total']:.0f} s wall"
        ],
    ]
    if report.get("errors"):
        blocks.append(["Errors:", *(f"  {e}" for e in report["errors"])])
    return "\n\n".join("\n".join(b) for b in blocks)
