"""The generated planning suite: scenes nobody tuned for, planned three ways.

``generate_scene(seed, index)`` makes scene ``index`` of suite ``seed`` (deterministic):

- procedural hills of random amplitude (0.1–0.5 m) and wavelength (10–20 m) on a tilt of
  random size (0–12°) and direction, on a map of 36–44 m × 28–40 m (the hills alone
  have median slopes of 2–8° and 90th percentiles of 4–14°, the range of the bundled
  and real-terrain scenes; the tilt adds to them);
- one or two low-friction patches (μ 0.03–0.15, circles or rectangles) on or near the
  straight route;
- zero to two keep-out walls (3–8 m × 0.5 m) near the route;
- start and goal at least 25 m apart, with random headings;
- every fifth scene from the third (index % 5 == 2) also one or two patches of soft soil
  (dry-sand or lete-sand, circles or rectangles of the friction patches' sizes) on or
  near the straight route, drawn from their own random stream (the rest of the scene is
  the one it would be without them);
- every fifth scene instead a 40 m × 40 m crop of one of the three real DEMs of
  ``../shared/terrain`` (read through the bundled scenes' relative path, as the bundled
  DEM scenes do), with a random start/goal pair and up to one low-friction patch;
  skipped, with the reason, when the DEMs are absent.

A drawn scene is kept only when it is solvable in principle (``_accept``): the start and
goal poses pass the placement filter and stand on ground that holds the rover with a
margin (slope demand at most _END_HOLD of the friction, so that it can turn there), and
the 2-D grid connects them with every cell where the friction cannot hold the rover
treated as blocked (so a way around every patch exists); otherwise it is drawn again
from the next sub-seed.

A suite also holds ``infeasible`` scenes whose goal cannot be reached by construction
(:mod:`~warp_rover.bench.infeasible`: on ice on a tilt, walled in, halfway up a steep
ramp, on top of a mesa), named ``suite-<seed>-x<k>``. Every scene is labelled by the
planner's own goal checks (``planning.feasibility.goal_verdict``, on the settled start):
feasible, or infeasible with the test that refused it and its reason. The summaries
count the scenes labelled feasible (``summary``: success, found *and* validated) and,
apart, those labelled infeasible (``summary_infeasible``: how many the planner answered
``no_path`` with a reason, and how fast); a constructed scene the checks label feasible,
or a generated one they label infeasible, is listed (``label_mismatch``), and a
``no_path`` on a scene labelled feasible is a false ``no_path`` (``false_no_path``).

``run_suite`` plans each scene three ways and reports per method: success (found *and*
validated), wall time (settle, search with the heuristic's build, and validation),
expansions, rollouts and cost; medians and p90s over the suite and over its slippery
subset (scenes whose straight route crosses ground where the friction cannot hold the
rover). Methods:

- ``two-level``: the planner with its defaults (physics in the loop);
- ``physics-off``: the geometric ablation, validated by the same re-simulation (it is
  the two-stage baseline's first round, so it is planned once);
- ``two-stage``: :func:`warp_rover.planning.baseline.plan_two_stage`.

The infeasible scenes are planned by ``two-level`` only (the ablation and the baseline
never simulate, so they cannot see a goal the rover cannot hold at).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np

from ..device import init_warp
from ..errors import SceneError
from ..io.atomic import json_safe, write_json
from ..scene import parse_scene
from .infeasible import EXPECTED_TEST, infeasible_scene

__all__ = [
    "DEMS",
    "METHODS",
    "format_suite_table",
    "generate_scene",
    "is_soil_index",
    "label_scene",
    "run_suite",
    "summarise",
    "summarise_infeasible",
]

METHODS = ("two-level", "physics-off", "two-stage")
"""The planning methods of the suite, in report order."""

DEMS = (
    ("earth_bc_als_dtm_1m.npy", 1.0, (800.0, 450.0), 0.75),
    ("mars_jezero_hirise_3p7m.npy", 3.69, (3778.6, 3778.6), 0.7),
    ("moon_lola_site01_ridge_10m_crop512.npy", 10.0, (5120.0, 5120.0), 0.65),
)
"""The real DEMs: file in ../shared/terrain, cell [m], extent (x, y) [m], default μ."""

# The bundled DEM scenes' relative path to the shared terrain, from the scenes folder.
_SHARED_TERRAIN = "../../shared/terrain"
# Every this-many-th scene (index % _DEM_EVERY == _DEM_EVERY - 1) is a DEM scene.
_DEM_EVERY = 5
# Every this-many-th scene from the _SOIL_AT-th (a procedural one) gains soft-soil patches.
_SOIL_EVERY = 5
_SOIL_AT = 2
# The soft soils the suite draws.
_SOILS = ("dry-sand", "lete-sand")
# The fewest metres between start and goal.
_MIN_SEPARATION = 25.0
# Drawing attempts per scene before it is reported as not generated.
_MAX_DRAWS = 40
# Ground where tan(slope) / μ reaches this cannot hold the rover (the slippery subset).
_HOLD_LIMIT = 1.0
# The start and goal need a margin: tan(slope) / μ at most this there.
_END_HOLD = 0.6


def _scenes_dir() -> Path:
    return Path(str(resources.files("warp_rover.scenes")))


def _route_point(rng, start, goal, lo, hi, lateral):
    """A point on the straight route at a random fraction in [lo, hi], moved sideways by
    a normal draw of std ``lateral`` [m]."""
    s, g = np.asarray(start[:2]), np.asarray(goal[:2])
    d = g - s
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-9)
    return s + rng.uniform(lo, hi) * d + rng.normal(0.0, lateral) * n


def _start_goal(rng, width, height, margin=3.0):
    """Start and goal poses (x, y, heading [deg]) at least _MIN_SEPARATION apart."""
    for _ in range(1000):
        a = rng.uniform([margin, margin], [width - margin, height - margin])
        b = rng.uniform([margin, margin], [width - margin, height - margin])
        if np.linalg.norm(a - b) >= _MIN_SEPARATION:
            break
    h = rng.uniform(0.0, 360.0, 2)
    return [float(a[0]), float(a[1]), float(h[0])], [float(b[0]), float(b[1]), float(h[1])]


def _clear_of(points, centre, reach) -> bool:
    """Whether every point (x, y) lies farther than ``reach`` [m] from ``centre``."""
    return all(math.hypot(p[0] - centre[0], p[1] - centre[1]) > reach for p in points)


def _patch(rng, start, goal, mu_range=(0.03, 0.15)):
    """A low-friction patch on or near the straight route, and its reach [m]."""
    c = _route_point(rng, start, goal, 0.3, 0.7, 1.5)
    mu = float(rng.uniform(*mu_range))
    if rng.random() < 0.5:
        r = float(rng.uniform(2.5, 5.0))
        return {"shape": "circle", "center": [float(c[0]), float(c[1])], "radius": r, "mu": mu}, r
    size = rng.uniform(3.0, 8.0, 2)
    return {
        "shape": "rectangle",
        "center": [float(c[0]), float(c[1])],
        "size": [float(size[0]), float(size[1])],
        "angle_deg": float(rng.uniform(0.0, 180.0)),
        "mu": mu,
    }, 0.5 * float(np.hypot(*size))


def _wall(rng, start, goal):
    """A keep-out wall near the route, and its reach [m]."""
    c = _route_point(rng, start, goal, 0.2, 0.8, 4.0)
    length = float(rng.uniform(3.0, 8.0))
    return {
        "shape": "rectangle",
        "center": [float(c[0]), float(c[1])],
        "size": [length, 0.5],
        "angle_deg": float(rng.uniform(0.0, 180.0)),
    }, 0.5 * length


def _obstacles(rng, start, goal, n_patches, n_walls, mu_range=(0.03, 0.15)):
    """Patches and walls that keep 2.5 m clear of the start and goal."""
    ends = [start, goal]
    friction, keep_out = [], []
    while len(friction) < n_patches:
        p, reach = _patch(rng, start, goal, mu_range)
        if _clear_of(ends, p["center"], reach + 2.5):
            friction.append(p)
    tries = 0
    while len(keep_out) < n_walls and tries < 50:
        tries += 1
        w, reach = _wall(rng, start, goal)
        if _clear_of(ends, w["center"], reach + 2.5):
            keep_out.append(w)
    return friction, keep_out


def _procedural_doc(rng, name: str) -> dict:
    width, height = float(rng.uniform(36.0, 44.0)), float(rng.uniform(28.0, 40.0))
    start, goal = _start_goal(rng, width, height)
    friction, keep_out = _obstacles(
        rng, start, goal, int(rng.integers(1, 3)), int(rng.integers(0, 3))
    )
    return {
        "name": name,
        "description": "generated: hills on a tilt, low-friction patches, keep-out walls",
        "terrain": {
            "source": "procedural",
            "size": [width, height],
            "seed": int(rng.integers(0, 2**31 - 1)),
            "default_mu": float(rng.uniform(0.6, 0.9)),
            "procedural": {
                "hill_amplitude": float(rng.uniform(0.1, 0.5)),
                "hill_wavelength": float(rng.uniform(10.0, 20.0)),
                "octaves": int(rng.integers(2, 4)),
                "slope_deg": float(rng.uniform(0.0, 12.0)),
                "slope_direction_deg": float(rng.uniform(0.0, 360.0)),
            },
        },
        "friction": friction,
        "keep_out": keep_out,
        "start": {"pose": start},
        "goal": {"pose": goal, "tolerance": [0.6, 25.0]},
    }


def _dem_doc(rng, name: str, which: int) -> dict:
    file, cell, extent, mu = DEMS[which % len(DEMS)]
    size = 40.0
    # Keep two DEM cells clear of the DEM's border, where the interpolant has no support.
    x0 = float(rng.uniform(2 * cell, extent[0] - size - 2 * cell))
    y0 = float(rng.uniform(2 * cell, extent[1] - size - 2 * cell))
    start, goal = _start_goal(rng, size, size)
    friction, _ = _obstacles(rng, start, goal, int(rng.integers(0, 2)), 0, (0.05, 0.15))
    return {
        "name": name,
        "description": f"generated: a random start/goal pair on {file}",
        "terrain": {
            "source": "dem",
            "spacing": 0.1,
            "default_mu": mu,
            "dem": {"path": f"{_SHARED_TERRAIN}/{file}", "crop": [x0, y0, size, size]},
        },
        "friction": friction,
        "start": {"pose": start},
        "goal": {"pose": goal, "tolerance": [0.7, 30.0]},
    }


def _soil_patches(rng, start, goal) -> list[dict]:
    """One or two soft-soil patches on or near the straight route, each kept 2.5 m clear
    of the start and goal (the friction patches' shapes and sizes)."""
    patches = []
    n = int(rng.integers(1, 3))
    tries = 0
    while len(patches) < n and tries < 50:
        tries += 1
        p, reach = _patch(rng, start, goal)
        if _clear_of([start, goal], p["center"], reach + 2.5):
            del p["mu"]
            p["preset"] = _SOILS[int(rng.integers(0, len(_SOILS)))]
            patches.append(p)
    return patches


def is_soil_index(index: int) -> bool:
    """Whether scene ``index`` of a suite has soft-soil patches."""
    return index % _SOIL_EVERY == _SOIL_AT and not is_dem_index(index)


def is_dem_index(index: int) -> bool:
    """Whether scene ``index`` of a suite is a DEM scene."""
    return index % _DEM_EVERY == _DEM_EVERY - 1


def generate_scene(seed: int, index: int, draw: int = 0, *, soil: bool = False) -> dict:
    """The scene document of scene ``index`` of suite ``seed``, drawn for the ``draw``-th
    time (a rejected draw is replaced by the next). ``soil``: the soft-soil suite, whose
    scenes ``is_soil_index`` also carry soft-soil patches (off, the suite's scenes are
    the ones its published figures were measured on)."""
    rng = np.random.default_rng([seed, index, draw])
    name = f"suite-{seed}-{index:03d}"
    if is_dem_index(index):
        return _dem_doc(rng, name, index // _DEM_EVERY)
    doc = _procedural_doc(rng, name)
    if soil and is_soil_index(index):
        soil_rng = np.random.default_rng([seed, index, draw, 1])
        start, goal = doc["start"]["pose"], doc["goal"]["pose"]
        doc["soil"] = _soil_patches(soil_rng, start, goal)
        doc["description"] += ", soft-soil patches"
    return doc


def _accept(world) -> tuple[bool, str, dict]:
    """Whether a drawn scene is solvable in principle (module docstring), why not, and
    its facts: whether its straight route crosses ground that cannot hold the rover
    (``slippery``) and the grid's straight-line hold ratio."""
    from scipy.ndimage import label

    from ..params import cruise_speed
    from ..planning.checks import placement_failures
    from ..planning.heuristics import build_cost_to_go

    sc = world.scene
    p = sc.planner
    ends = np.array([sc.start, sc.goal], dtype=np.float64)
    codes = placement_failures(world.placer.place(ends), p)
    if codes.any():
        return False, "start or goal pose fails the placement filter", {}
    c2g = build_cost_to_go(
        world.terrain,
        world.vehicle,
        world.placer,
        p,
        sc.goal[:2],
        sc.goal_tolerance[0],
        cruise_speed(p, world.vehicle.params),
        friction_prior=True,
        start_xy=tuple(sc.start[:2]),
    )

    def cell(xy):
        i, j, _ = c2g.index(xy[0], xy[1])
        return int(j), int(i)

    a, b = cell(sc.start), cell(sc.goal)
    if max(c2g.hold_ratio[a], c2g.hold_ratio[b]) > _END_HOLD:
        return False, "start or goal on ground too steep for its friction to turn on", {}
    # Only the cost-to-go's region is known (all of a suite scene's small map).
    holdable = ~c2g.blocked & (c2g.hold_ratio < _HOLD_LIMIT) & c2g.inside_mask()
    # The start and goal cells stand for their poses, which passed the filter above.
    for k in (a, b):
        holdable[k] = True
    lab, _ = label(holdable, structure=np.ones((3, 3)))
    if lab[a] == 0 or lab[a] != lab[b]:
        return False, "no way from start to goal on ground that holds the rover", {}
    t = np.linspace(0.0, 1.0, 200)
    line = ends[0, :2] + t[:, None] * (ends[1, :2] - ends[0, :2])
    ratio = max(float(c2g.hold_ratio[cell(q)]) for q in line)
    return True, "", route_facts(ratio)


def route_facts(ratio: float) -> dict:
    """A scene's facts from the largest hold ratio along its straight route: whether it
    crosses ground that cannot hold the rover (``slippery``), and the ratio, null where
    no friction holds it at all (an infinite ratio: JSON has no infinity)."""
    finite = math.isfinite(ratio)
    return {"slippery": bool(ratio >= _HOLD_LIMIT), "route_hold_ratio": ratio if finite else None}


def _median(v):
    return float(np.median(v)) if len(v) else None


def _p90(v):
    return float(np.percentile(v, 90)) if len(v) else None


def summarise(rows: list[dict], method: str) -> dict:
    """Success rate and the medians and p90s of one method over ``rows`` (planned scenes).
    Wall time and counts are over every scene; cost over the successful ones."""
    runs = [r["methods"][method] for r in rows if method in r.get("methods", {})]
    ok = [r for r in runs if r.get("success")]
    wall = [r["wall_s"] for r in runs if "wall_s" in r]
    out = {
        "scenes": len(runs),
        "success": len(ok),
        "success_rate": len(ok) / len(runs) if runs else None,
    }
    for key in ("wall_s", "cpu_s", "expansions", "rollouts"):
        vals = [r[key] for r in runs if key in r]
        out[f"{key}_median"] = _median(vals)
        out[f"{key}_p90"] = _p90(vals)
    for key in ("cost_s", "executed_s"):
        vals = [r[key] for r in ok if r.get(key) is not None]
        out[f"{key}_median"] = _median(vals)
        out[f"{key}_p90"] = _p90(vals)
    out["wall_s_max"] = max(wall) if wall else None
    return out


def _run_entry(result, wall_s, expansions, rollouts) -> dict:
    """The report entry of one plan."""
    found = result.status == "found"
    return {
        "status": result.status,
        "validated": bool(result.validated),
        "success": bool(found and result.validated),
        "validation_outcome": result.validation.outcome.label if result.validation else None,
        "cost_s": float(result.cost) if math.isfinite(result.cost) else None,
        # The validated run's duration: comparable across methods, unlike the cost (a
        # geometric plan is costed by length over speed).
        "executed_s": float(result.validation.duration) if result.validated else None,
        "wall_s": float(wall_s),
        "expansions": int(expansions),
        "rollouts": int(rollouts),
    }


def label_scene(world, start_pose) -> dict:
    """The label of a scene by the planner's own goal checks from the settled start pose
    ``start_pose`` (``planning.feasibility.goal_verdict``): feasible, or the test that
    refused it and why, with the checks' wall time [s]."""
    from ..planning.feasibility import goal_verdict

    v = goal_verdict(world.search_context(), start_pose)
    return {
        "feasible": v.feasible,
        "test": v.test or None,
        "reason": v.reason or None,
        "seconds": round(v.seconds, 3),
    }


def plan_scene(
    doc: dict, methods=METHODS, *, log: Callable | None = None, constructed: str | None = None
) -> dict:
    """Build scene ``doc``, check it (``_accept``, unless it is ``constructed``
    infeasible: its kind), label it (:func:`label_scene`) and plan it with each of
    ``methods`` (``two-level`` only for a constructed one)."""
    from ..planning.baseline import plan_two_stage
    from ..planning.search import Planner
    from ..world import World

    scene = parse_scene(doc, f"<{doc['name']}>", _scenes_dir())
    t0 = time.perf_counter()
    world = World(scene)
    row: dict = {"name": doc["name"], "world_build_s": time.perf_counter() - t0}
    if constructed is None:
        ok, why, facts = _accept(world)
        row.update(facts)
        if not ok:
            row["rejected"] = why
            return row
    else:
        row["constructed"] = constructed
        row["expected_test"] = EXPECTED_TEST[constructed]
        methods = [m for m in methods if m == "two-level"]
    t0, c0 = time.perf_counter(), time.process_time()
    start = world.settled_state(scene.start)
    settle = time.perf_counter() - t0
    settle_cpu = time.process_time() - c0
    row["settle_s"] = settle
    row["label"] = label_scene(world, start.pose)
    row["methods"] = {}
    if "two-level" in methods:
        c0 = time.process_time()
        r = Planner(world.search_context(), quiet=True).run(start)
        s = r.stats
        entry = _run_entry(r, settle + s.wall_s.total, s.expansions, s.rollouts)
        entry["cpu_s"] = settle_cpu + time.process_time() - c0
        entry["heuristic_build_s"] = s.wall_s.heuristic
        entry["validation_s"] = s.wall_s.validation
        entry["shots"] = s.shots
        entry["rollouts_failed"] = {o.label: n for o, n in s.rollouts_failed.items()}
        entry["reason"] = r.reason
        if s.goal_check is not None:
            entry["goal_check_test"] = s.goal_check.get("test")
        if s.funnel is not None:
            keys = ("reused", "ways", "rollouts", "tried", "reached")
            entry["funnel"] = {k: s.funnel[k] for k in keys}
            entry["funnel"]["build_s"] = s.wall_s.funnel
        row["methods"]["two-level"] = entry
    if "physics-off" in methods or "two-stage" in methods:
        c0 = time.process_time()
        ts = plan_two_stage(world.search_context(), start, start_pose=scene.start)
        cpu = settle_cpu + time.process_time() - c0
        f = ts.first
        # The re-simulation is the geometric plan's only rollout.
        rollouts = int(f.validation is not None)
        off = _run_entry(f, settle + ts.first_wall_s, f.stats.expansions, rollouts)
        if "physics-off" in methods:
            row["methods"]["physics-off"] = off
        if "two-stage" in methods:
            entry = _run_entry(ts.result, settle + ts.wall_s, ts.expansions, ts.rollouts)
            entry["rounds"] = ts.rounds
            entry["cpu_s"] = cpu
            entry["blocked_discs"] = len(ts.discs)
            row["methods"]["two-stage"] = entry
    if log:
        parts = ", ".join(
            f"{m} {'ok' if e['success'] else e['status']} {e['wall_s']:.1f} s"
            for m, e in row["methods"].items()
        )
        label = "" if row["label"]["feasible"] else f" [infeasible: {row['label']['test']}]"
        log(f"  {doc['name']}{' (slippery)' if row.get('slippery') else ''}{label}: {parts}")
    return row


def run_suite(
    n: int,
    seed: int,
    *,
    methods=METHODS,
    planner: dict | None = None,
    indices=None,
    infeasible: int | None = None,
    infeasible_indices=None,
    out: str | Path | None = None,
    log: Callable | None = None,
    soil: bool = False,
) -> dict:
    """Generate ``n`` scenes of suite ``seed`` and ``infeasible`` scenes infeasible by
    construction (default ``n // 5``), plan each with ``methods`` and summarise; writes
    the report to ``out`` (JSON, atomically) unless None. ``planner``: a ``[planner]``
    table given to every scene (default: none, the defaults); ``indices``: plan only
    these scenes of the ``n`` (and then only the infeasible ones of
    ``infeasible_indices``); ``infeasible_indices``: plan only these of the infeasible
    ones; ``soil``: the soft-soil suite (``generate_scene``). A DEM scene whose terrain is
    missing is ``{"name", "skipped"}``; a scene rejected ``_MAX_DRAWS`` times is
    ``{"name", "rejected"}``."""
    from .machine import machine_info

    t_all = time.perf_counter()
    init_warp("cpu")  # quiet on a CPU machine, before machine_info asks Warp
    machine = machine_info()
    if infeasible is None:
        infeasible = n // 5
    regular = list(range(n)) if indices is None else list(indices)
    if infeasible_indices is None:
        infeasible_indices = list(range(infeasible)) if indices is None else []
    todo = [(False, i) for i in regular] + [(True, k) for k in infeasible_indices]
    settings = {
        "n": n,
        "seed": seed,
        "methods": list(methods),
        "planner": dict(planner or {}),
        "indices": None if indices is None else list(indices),
        "infeasible": infeasible,
        "infeasible_indices": list(infeasible_indices),
    }
    rows = []
    for is_constructed, index in todo:
        row = None
        for draw in range(_MAX_DRAWS):
            if is_constructed:
                doc, kind = infeasible_scene(seed, index, draw)
            else:
                doc, kind = generate_scene(seed, index, draw, soil=soil), None
            if planner:
                doc["planner"] = dict(planner)
            try:
                row = plan_scene(doc, methods, log=log, constructed=kind)
            except SceneError as e:
                if doc["terrain"]["source"] != "dem":
                    raise
                row = {"name": doc["name"], "skipped": f"shared terrain missing: {e}"}
                break
            row["draw"] = draw
            if "rejected" not in row:
                row["scene"] = doc
                break
            if log:
                log(f"  {doc['name']} draw {draw} rejected: {row['rejected']}")
        rows.append(row)
        if out is not None and len(rows) < len(todo):
            # The report so far, marked partial: a long suite stopped early keeps it.
            write_json(out, json_safe(_report(rows, settings, machine, t_all, partial=True)))
    report = _report(rows, settings, machine, t_all)
    if out is not None:
        write_json(out, json_safe(report))
    return report


def summarise_infeasible(rows: list[dict], method: str = "two-level") -> dict:
    """Over ``rows`` (scenes labelled infeasible): how many the method answered
    ``no_path`` with a reason, how many by the test the construction expects, and the
    median, p90 and largest wall time of those answers [s]."""
    runs = [(r, r["methods"][method]) for r in rows if method in r.get("methods", {})]
    answered = [e for _, e in runs if e["status"] == "no_path" and e.get("reason")]
    expected = [
        e
        for r, e in runs
        if r.get("expected_test") and e.get("goal_check_test") == r["expected_test"]
    ]
    wall = [e["wall_s"] for e in answered]
    return {
        "scenes": len(runs),
        "no_path_with_reason": len(answered),
        "by_expected_test": len(expected),
        "constructed": sum(1 for r, _ in runs if r.get("constructed")),
        "wall_s_median": _median(wall),
        "wall_s_p90": _p90(wall),
        "wall_s_max": max(wall) if wall else None,
    }


def _is_feasible(row: dict) -> bool:
    return bool(row.get("label", {}).get("feasible", True))


def _report(rows, settings, machine, t_all, *, partial=False):
    """The suite report of the scenes planned so far (``rows``)."""
    planned = [r for r in rows if "methods" in r]
    feasible = [r for r in planned if _is_feasible(r)]
    infeasible = [r for r in planned if not _is_feasible(r)]
    slippery = [r for r in feasible if r.get("slippery")]
    methods = settings["methods"]
    mismatch = [
        r["name"]
        for r in planned
        if (r.get("constructed") and r["label"].get("test") != r.get("expected_test"))
        or (not r.get("constructed") and not _is_feasible(r))
    ]
    false_no_path = [
        r["name"]
        for r in feasible
        if any(e.get("status") == "no_path" for e in r["methods"].values())
    ]
    report = {
        "benchmark": "warp-rover planning suite",
        "suite": dict(settings),
        "machine": machine,
        "scenes": rows,
        "summary": {m: summarise(feasible, m) for m in methods},
        "summary_slippery": {m: summarise(slippery, m) for m in methods},
        "summary_infeasible": {"two-level": summarise_infeasible(infeasible)},
        "label_mismatch": mismatch,
        "false_no_path": false_no_path,
        "skipped": [r["name"] for r in rows if "skipped" in r],
        "wall_s": time.perf_counter() - t_all,
    }
    if partial:
        report["partial"] = f"{len(rows)} of the scenes planned so far"
    report["load_end"] = list(os.getloadavg())
    return report


def _fmt(x, spec=".1f"):
    return "-" if x is None else format(x, spec)


def format_suite_table(report: dict) -> str:
    """The suite's summary as markdown: one row per method, for all scenes and for the
    slippery subset."""
    su = report["suite"]
    m = report["machine"]
    load = m.get("loadavg_1_5_15") or []
    lines = [
        f"Planning suite: {su['n']} scenes and {su.get('infeasible', 0)} infeasible by "
        f"construction, seed {su['seed']}"
        + (f", [planner] {su['planner']}" if su.get("planner") else "")
        + (f"; skipped: {', '.join(report['skipped'])}" if report["skipped"] else "")
        + f"; {m.get('cpu_model', '?')}, {m.get('cpu_usable', '?')} cores usable, load "
        + " ".join(f"{x:.2f}" for x in load)
        + " at start, "
        + " ".join(f"{x:.2f}" for x in report.get("load_end", []))
        + f" at end; {report['wall_s'] / 60:.0f} min",
        "",
        "| subset | method | success | wall median [s] | wall p90 [s] | CPU median [s] "
        "| expansions median | expansions p90 | rollouts median | rollouts p90 "
        "| executed median [s] | cost median [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for subset, key in (("feasible", "summary"), ("slippery", "summary_slippery")):
        for m, s in report[key].items():
            rate = "-" if s["success_rate"] is None else f"{100 * s['success_rate']:.0f}%"
            lines.append(
                f"| {subset} | {m} | {s['success']}/{s['scenes']} ({rate}) "
                f"| {_fmt(s['wall_s_median'])} | {_fmt(s['wall_s_p90'])} "
                f"| {_fmt(s['cpu_s_median'])} "
                f"| {_fmt(s['expansions_median'], '.0f')} | {_fmt(s['expansions_p90'], '.0f')} "
                f"| {_fmt(s['rollouts_median'], '.0f')} | {_fmt(s['rollouts_p90'], '.0f')} "
                f"| {_fmt(s['executed_s_median'])} | {_fmt(s['cost_s_median'])} |"
            )
    inf = report.get("summary_infeasible", {}).get("two-level")
    if inf is not None:
        lines += [
            "",
            f"Infeasible scenes (labelled by the goal checks): {inf['scenes']} "
            f"({inf['constructed']} by construction); two-level answered no_path with a "
            f"reason on {inf['no_path_with_reason']}, by the expected test on "
            f"{inf['by_expected_test']}; wall median {_fmt(inf['wall_s_median'])} s, "
            f"p90 {_fmt(inf['wall_s_p90'])} s, max {_fmt(inf['wall_s_max'])} s. "
            f"False no_path: {len(report.get('false_no_path', []))}"
            + (f" ({', '.join(report['false_no_path'])})" if report.get("false_no_path") else "")
            + f"; label mismatches: {len(report.get('label_mismatch', []))}"
            + (f" ({', '.join(report['label_mismatch'])})" if report.get("label_mismatch") else "")
            + ".",
        ]
    return "\n".join(lines)
