"""``warp-rover bench --closed-loop N``: closed-loop success against the size of the map's
error.

Scenes (:func:`closed_loop_scene`): N generated 20 × 12 m maps, small enough that a
drive's replans fit a 2-core machine, in the uncertain suite's kinds (``--suite N
--uncertain``, whose 40 m scenes take minutes a plan there): a low-friction disc on the
straight route, a gap between two, a side slope of low ground friction, each on
procedural hills tilted 0–10°; each declares ``mu_scale`` [0.7, 1] and its patch edges
±1 m. Truths: the map's friction (ground and every patch) at
:data:`MISMATCH` = 100, 85, 70 and 55% of the map's, each patch's edge moved by 1 m
outward or inward (a fair coin per patch, seeded by the scene and the level): 100–70%
lie inside the declared error, 55% outside it (the map was over-confident).

Each scene is planned twice from its settled start, nominal (the map as exact) and
robust, and each plan is driven on every truth three ways (:data:`LOOPS`): ``open`` (the
plan alone, what ``warp-rover plan`` gives), ``replan`` (monitor, stop and replan on the
map as given) and ``learn`` (replan on the belief learned from the wheels). A drive
succeeds when the rover ends inside the goal tolerance. The first plan is shared by the
three loops of a planner; a replan has no held-out estimate (``DriveParams``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..scene import parse_scene

__all__ = [
    "KINDS",
    "LOOPS",
    "MISMATCH",
    "PLANNERS",
    "closed_loop_scene",
    "closed_loop_truth",
    "format_closed_loop_table",
    "plot_closed_loop",
    "run_closed_loop",
    "summarise_closed_loop",
]

MISMATCH = (1.0, 0.85, 0.7, 0.55)
"""Truth μ over the map's μ, ground and patches alike [-]."""

PATCH_MOVE_M = 1.0
"""How far each patch's edge lies from where the map has it, outward or inward [m]."""

PLANNERS = ("nominal", "robust")
LOOPS = ("open", "replan", "learn")

# A drive's wall budget in the benchmark [s]: it bounds the run on a busy machine.
_WALL_BUDGET_S = 900.0


def closed_loop_truth(scene, factor: float, key: int):
    """The truth of level ``factor`` for ``scene``: a terrain sample with every μ at
    ``factor`` × the map's and each patch's edge moved by ±``PATCH_MOVE_M``, the signs
    drawn from ``key``."""
    from ..uncertainty import Stream, TerrainSample

    rng = np.random.default_rng([int(key), int(round(factor * 1000)), 24])
    n = len(scene.friction)
    signs = rng.choice([-1.0, 1.0], size=n)
    return TerrainSample(
        stream=int(Stream.BENCH),
        index=-1,
        ground_scale=float(factor),
        patch_scales=(float(factor),) * n,
        patch_offsets=tuple(float(s * PATCH_MOVE_M) for s in signs),
    )


KINDS = ("patch", "gap", "slope")


def closed_loop_scene(seed: int, index: int) -> dict:
    """The scene document of closed-loop scene ``index`` of seed ``seed`` (module
    docstring): kind ``KINDS[index % 3]``."""
    kind = KINDS[index % len(KINDS)]
    rng = np.random.default_rng([seed, index, 24])
    y0 = float(rng.uniform(4.0, 8.0))
    start = [2.0, y0, float(rng.uniform(-15.0, 15.0))]
    goal = [float(rng.uniform(16.0, 18.0)), float(np.clip(y0 + rng.uniform(-2.5, 2.5), 2.5, 9.5)),
            0.0]  # fmt: skip
    slope = float(rng.uniform(8.0, 12.0) if kind == "slope" else rng.uniform(0.0, 10.0))
    mu = float(rng.uniform(0.45, 0.6) if kind == "slope" else rng.uniform(0.6, 0.85))
    doc = {
        "name": f"closed-loop-{seed}-{index:03d}",
        "description": f"generated, {kind}: a map declared wrong ([uncertainty])",
        "terrain": {
            "source": "procedural",
            "size": [20.0, 12.0],
            "seed": int(rng.integers(0, 2**31 - 1)),
            "default_mu": mu,
            "procedural": {
                "hill_amplitude": float(rng.uniform(0.03, 0.12)),
                "hill_wavelength": float(rng.uniform(8.0, 14.0)),
                "octaves": 2,
                "slope_deg": slope,
                "slope_direction_deg": float(rng.uniform(0.0, 360.0)),
            },
        },
        "start": {"pose": start},
        "goal": {"pose": goal, "tolerance": [0.6, 25.0]},
        "uncertainty": {
            "mu_scale": [0.7, 1.0],
            "boundary_m": 1.0,
            "seed": int(rng.integers(0, 2**31 - 1)),
        },
    }
    s, g = np.asarray(start[:2]), np.asarray(goal[:2])
    u = (g - s) / np.linalg.norm(g - s)
    n = np.array([-u[1], u[0]])
    c = s + rng.uniform(0.4, 0.6) * (g - s)
    ice = float(rng.uniform(0.05, 0.15))
    if kind == "patch":
        r = float(rng.uniform(1.2, 2.0))
        doc["friction"] = [_disc(c + rng.uniform(-0.5, 0.5) * n, r, ice)]
    elif kind == "gap":
        r, gap = float(rng.uniform(1.5, 2.5)), float(rng.uniform(2.5, 3.5))
        doc["friction"] = [
            _disc(c + (r + gap / 2) * n, r, ice),
            _disc(c - (r + gap / 2) * n, r, ice),
        ]
    return doc


def _disc(c, r, mu):
    return {"shape": "circle", "center": [float(c[0]), float(c[1])], "radius": float(r), "mu": mu}


def _scene_docs(n: int, seed: int) -> list[dict]:
    return [closed_loop_scene(seed, index) for index in range(n)]


def _drive_row(world, truth_world, plan, planner: str, loop: str) -> dict:
    from ..driving import DriveParams, drive

    params = DriveParams(wall_budget_s=_WALL_BUDGET_S, replan=loop != "open", learn=loop == "learn")
    result = drive(
        world,
        truth_world,
        params=params,
        nominal=planner == "nominal",
        first_plan=plan,
        quiet=True,
    )
    return {
        "planner": planner,
        "loop": loop,
        "reached": bool(result.reached),
        "ended": result.ended,
        "replans": int(result.replans),
        "replan_wall_s": [round(leg.plan_wall_s, 3) for leg in result.legs[1:]],
        "distance_m": round(result.distance_m, 3),
        "time_s": round(result.time_s, 3),
        "wall_s": round(result.wall_s, 3),
    }


def run_closed_loop(
    n: int,
    seed: int = 0,
    *,
    mismatch=MISMATCH,
    planners=PLANNERS,
    loops=LOOPS,
    log: Callable[[str], None] | None = None,
    on_scene: Callable[[dict], None] | None = None,
) -> dict:
    """Drive the first ``n`` scenes (module docstring) on every truth of ``mismatch``,
    planned each of ``planners`` ways, each of ``loops``; the rows and their summary.
    ``on_scene`` is handed the report so far after each scene (``scenes_done`` of ``n``):
    a long run keeps what it measured."""
    from ..driving import plan_leg
    from ..world import World
    from .suite import _scenes_dir

    say = log or (lambda m: None)
    rows = []
    t_all = time.perf_counter()

    def report(done: int) -> dict:
        return {
            "closed_loop": {
                "n": n,
                "seed": seed,
                "scenes_done": done,
                "mismatch": list(mismatch),
                "patch_move_m": PATCH_MOVE_M,
                "planners": list(planners),
                "loops": list(loops),
            },
            "summary": summarise_closed_loop(rows),
            "rows": rows,
            "wall_s": round(time.perf_counter() - t_all, 3),
        }

    for k, doc in enumerate(_scene_docs(n, seed)):
        scene = parse_scene(doc, f"<{doc['name']}>", _scenes_dir())
        world = World(scene)
        start = world.settled_state(scene.start)
        plans = {}
        for planner in planners:
            t0 = time.perf_counter()
            plans[planner] = plan_leg(world, start, nominal=planner == "nominal")
            say(f"closed-loop: {doc['name']}: {planner} plan {plans[planner].status} "
                f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip
        for factor in mismatch:
            truth = World(scene, map_error=closed_loop_truth(scene, factor, seed * 1000 + k))
            for planner in planners:
                for loop in loops:
                    row = _drive_row(world, truth, plans[planner], planner, loop)
                    row.update(scene=doc["name"], mismatch=factor)
                    row["plan_status"] = plans[planner].status
                    rows.append(row)
                    say(f"closed-loop: {doc['name']} mu x{factor:.2f} {planner}/{loop}: "
                        f"{'reached' if row['reached'] else row['ended']}, "
                        f"{row['replans']} replans, {row['wall_s']:.1f} s")  # fmt: skip
        if on_scene is not None:
            on_scene(report(k + 1))
    return report(n)


def drive_figures(rows: list[dict]) -> dict:
    """The figures of a set of drives (rows with ``reached``, ``replans`` and
    ``replan_wall_s``): drives, reached, the success rate and its Wilson 95% interval,
    the replans per drive (median, most), the replans' wall times [s] pooled (sorted)
    and their median; None where there is nothing to take a median of."""
    from ..uncertainty.stats import wilson_interval

    k = sum(bool(r["reached"]) for r in rows)
    walls = sorted(w for r in rows for w in r["replan_wall_s"])
    counts = [r["replans"] for r in rows]
    lo, hi = wilson_interval(k, len(rows))
    return {
        "drives": len(rows),
        "reached": k,
        "success_rate": round(k / len(rows), 4) if rows else None,
        "ci95": [round(lo, 4), round(hi, 4)],
        "median_replans": float(np.median(counts)) if counts else None,
        "max_replans": max(counts, default=0),
        "replans": len(walls),
        "median_replan_wall_s": round(float(np.median(walls)), 3) if walls else None,
        "replan_wall_s": walls,
    }


def summarise_closed_loop(rows: list[dict]) -> list[dict]:
    """Per (planner, loop, mismatch): drives, reached, the success rate and its Wilson
    95% interval, the median replans and the median replan wall time [s]
    (``drive_figures``)."""
    keep = ("drives", "reached", "success_rate", "ci95", "median_replans",
            "median_replan_wall_s")  # fmt: skip
    out = []

    def order(t):
        return (t[0], LOOPS.index(t[1]) if t[1] in LOOPS else 9, -t[2])

    keys = sorted({(r["planner"], r["loop"], r["mismatch"]) for r in rows}, key=order)
    for planner, loop, factor in keys:
        sel = [
            r for r in rows if (r["planner"], r["loop"], r["mismatch"]) == (planner, loop, factor)
        ]
        figures = drive_figures(sel)
        out.append({"planner": planner, "loop": loop, "mismatch": factor,
                    **{key: figures[key] for key in keep}})  # fmt: skip
    return out


def format_closed_loop_table(report: dict) -> str:
    """The summary as a text table: success (reached/drives) per configuration and level,
    then the median replans and replan wall time of each configuration."""
    levels = report["closed_loop"]["mismatch"]
    head = "planner  loop    " + "".join(f"  mu x{f:<5.2f}" for f in levels) + "  replans  replan s"
    lines = [head, "-" * len(head)]
    summary = report["summary"]
    configs = []
    for s in summary:
        if (s["planner"], s["loop"]) not in configs:
            configs.append((s["planner"], s["loop"]))
    for planner, loop in configs:
        cells, reps, walls = [], [], []
        for f in levels:
            s = next((s for s in summary if (s["planner"], s["loop"], s["mismatch"]) ==
                      (planner, loop, f)), None)  # fmt: skip
            cells.append(f"{s['reached']:>4d}/{s['drives']:<5d}" if s else f"{'-':>10s}")
        sel = [r for r in report["rows"] if (r["planner"], r["loop"]) == (planner, loop)]
        reps = [r["replans"] for r in sel]
        walls = [w for r in sel for w in r["replan_wall_s"]]
        med_w = f"{np.median(walls):8.1f}" if walls else f"{'-':>8s}"
        lines.append(f"{planner:8s} {loop:7s}" + "".join(f"  {c}" for c in cells)
                     + f"  {np.median(reps) if reps else 0:7.1f}  {med_w}")  # fmt: skip
    return "\n".join(lines)


def plot_closed_loop(report: dict, path) -> object:
    """Success rate against the truth's μ over the map's, one line per configuration
    (each nudged by a hair so that equal lines stay visible; the Wilson intervals are in
    the JSON); saved at ``path`` (PNG). Raises ImportError without matplotlib."""
    from pathlib import Path

    from ..io.plot import _matplotlib, _save_atomic

    _, Figure, Canvas = _matplotlib()
    fig = Figure(figsize=(6.4, 4.2), dpi=110, layout="constrained")
    ax = fig.subplots()
    styles = {"open": ":", "replan": "--", "learn": "-"}
    colors = {"nominal": "tab:red", "robust": "tab:blue"}
    summary = report["summary"]
    k = 0
    for planner in report["closed_loop"]["planners"]:
        for loop in report["closed_loop"]["loops"]:
            sel = [s for s in summary if (s["planner"], s["loop"]) == (planner, loop)]
            if not sel:
                continue
            sel.sort(key=lambda s: -s["mismatch"])
            x = [100 * s["mismatch"] for s in sel]
            y = [s["success_rate"] - 0.006 * k for s in sel]
            k += 1
            ax.plot(x, y, styles.get(loop, "-"), marker="o", ms=4, color=colors.get(planner),
                    label=f"{planner}, {loop}")  # fmt: skip
    ax.axvspan(70, 100, color="0.9", zorder=0, label="inside the declared error")
    ax.invert_xaxis()
    ax.set_xlabel("truth μ, % of the map's (patch edges moved ±1 m)")
    ax.set_ylabel("drives that reached the goal")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7, loc="lower left")
    n = report["closed_loop"]["n"]
    ax.set_title(f"closed loop on {n} scenes", fontsize=10)
    return _save_atomic(fig, Canvas, Path(path))
