"""The uncertain planning suite: scenes whose map is declared wrong, planned three ways and
scored on fresh truths.

``generate_uncertain_scene(seed, index)`` makes scene ``index`` of suite ``seed``
(deterministic), one of five kinds in turn:

- ``slippery``: the generated suite's procedural scene (hills on a tilt, low-friction
  patches on or near the route, keep-out walls), its map wrong by μ × [0.7, 1] and patch
  edges ±1 m;
- ``field``: a field of 8–14 small ice discs (r 0.7–1.4 m) across the route on a 6–11°
  tilt, the routes the gaps between them, wrong by μ × [0.7, 1] and edges ±0.5–1 m:
  many independent errors that combine;
- ``near``: one patch whose edge passes 0.3–1.0 m from the straight route, edges ±1 m;
- ``gap``: two patches with a 2.5–4 m gap on the straight route, edges ±0.5–1 m;
- ``dem``: the generated suite's 40 m DEM crop (every fifth scene), with a smooth height
  error of σ 0.1–0.25 m and correlation 4–8 m, μ × [0.75, 1] and edges ±0.5 m (skipped,
  with the reason, without ``../shared/terrain``).

A drawn scene is kept when the generated suite's test finds it solvable in principle on
the map (``suite._accept``); else it is drawn again.

``plan_uncertain_scene`` plans each scene three ways, with the defaults:

- ``nominal``: on the map as if it were exact (``--nominal``);
- ``worst-case``: nominally, on the hardest corner of the error taken as the map (every μ
  at ``mu_scale``'s low end, slippery patches grown and grippy ones shrunk by
  ``boundary_m``: ``uncertainty.hardest_sample``), the conservative planner;
- ``robust``: the planner with its defaults on the scene (``planning.robust``).

Each plan is then run open-loop on ``truths`` fresh truths drawn from the declared error
(stream ``Stream.BENCH``, which neither the search nor the validation draws from), each
from the start settled on it, as a replay runs it; a truth is reached when the run ends
ok inside the goal tolerance. Per method the row gives the plan's status, cost [s] (as
planned), wall [s] (search and validation; robust: with its held-out estimate, whose
own share is ``estimate_s``), rollouts, the success on truths and, for the robust plan,
the predicted success and its interval.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from ..scene import parse_scene
from .suite import _accept, _scenes_dir, generate_scene, is_dem_index

__all__ = [
    "KINDS",
    "METHODS",
    "format_uncertain_table",
    "generate_uncertain_scene",
    "plan_uncertain_scene",
    "run_uncertain_suite",
    "summarise_uncertain",
]

METHODS = ("nominal", "worst-case", "robust")
KINDS = ("slippery", "field", "near", "gap", "dem")
_MAX_DRAWS = 40


def _kind(index: int) -> str:
    return "dem" if is_dem_index(index) else KINDS[index % 4]


def _plane_doc(rng, name: str, slope_range=(0.0, 4.0)) -> dict:
    """A hilly tilted map with a start and goal 26–32 m apart across it, east-going."""
    width, height = 40.0, 24.0
    y0 = float(rng.uniform(8.0, 16.0))
    start = [3.0, y0, float(rng.uniform(-20.0, 20.0))]
    goal = [float(rng.uniform(31.0, 36.0)), float(np.clip(y0 + rng.uniform(-5, 5), 4, 20)), 0.0]
    return {
        "name": name,
        "terrain": {
            "source": "procedural",
            "size": [width, height],
            "seed": int(rng.integers(0, 2**31 - 1)),
            "default_mu": float(rng.uniform(0.6, 0.85)),
            "procedural": {
                "hill_amplitude": float(rng.uniform(0.05, 0.25)),
                "hill_wavelength": float(rng.uniform(10.0, 20.0)),
                "octaves": 2,
                "slope_deg": float(rng.uniform(*slope_range)),
                "slope_direction_deg": float(rng.uniform(0.0, 360.0)),
            },
        },
        "start": {"pose": start},
        "goal": {"pose": goal, "tolerance": [0.6, 25.0]},
    }


def _route(doc):
    s = np.asarray(doc["start"]["pose"][:2], float)
    g = np.asarray(doc["goal"]["pose"][:2], float)
    d = g - s
    return s, g, d / np.linalg.norm(d), np.linalg.norm(d)


def _disc(c, r, mu):
    return {"shape": "circle", "center": [float(c[0]), float(c[1])], "radius": float(r), "mu": mu}


def _field_doc(rng, name):
    doc = _plane_doc(rng, name, (6.0, 11.0))
    s, _, u, length = _route(doc)
    n = np.array([-u[1], u[0]])
    discs = []
    for _ in range(400):
        if len(discs) >= int(rng.integers(8, 15)):
            break
        c = s + rng.uniform(0.25, 0.8) * length * u + rng.uniform(-7.0, 7.0) * n
        r = float(rng.uniform(0.7, 1.4))
        if all(np.hypot(*(c - d[0])) > r + d[1] + 2.2 for d in discs):
            discs.append((c, r))
    doc["friction"] = [_disc(c, r, float(rng.uniform(0.05, 0.15))) for c, r in discs]
    doc["uncertainty"] = {"mu_scale": [0.7, 1.0], "boundary_m": float(rng.uniform(0.5, 1.0))}
    return doc


def _near_doc(rng, name):
    doc = _plane_doc(rng, name, (0.0, 8.0))
    s, _, u, length = _route(doc)
    n = np.array([-u[1], u[0]])
    r = float(rng.uniform(2.0, 4.0))
    side = 1.0 if rng.random() < 0.5 else -1.0
    c = s + rng.uniform(0.35, 0.65) * length * u + side * (r + rng.uniform(0.3, 1.0)) * n
    doc["friction"] = [_disc(c, r, float(rng.uniform(0.05, 0.15)))]
    doc["uncertainty"] = {"mu_scale": [0.7, 1.0], "boundary_m": 1.0}
    return doc


def _gap_doc(rng, name):
    doc = _plane_doc(rng, name, (0.0, 8.0))
    s, _, u, length = _route(doc)
    n = np.array([-u[1], u[0]])
    gap = float(rng.uniform(2.5, 4.0))
    c = s + rng.uniform(0.35, 0.65) * length * u
    r = float(rng.uniform(2.5, 4.0))
    mu = float(rng.uniform(0.05, 0.15))
    doc["friction"] = [_disc(c + (r + gap / 2) * n, r, mu), _disc(c - (r + gap / 2) * n, r, mu)]
    doc["uncertainty"] = {"mu_scale": [0.7, 1.0], "boundary_m": float(rng.uniform(0.5, 1.0))}
    return doc


def generate_uncertain_scene(seed: int, index: int, draw: int = 0) -> dict:
    """The scene document of scene ``index`` of uncertain suite ``seed``, drawn for the
    ``draw``-th time (module docstring), its ``[uncertainty]`` seed its own."""
    kind = _kind(index)
    name = f"uncertain-{seed}-{index:03d}"
    rng = np.random.default_rng([seed, index, draw, 7])
    if kind == "slippery":
        doc = generate_scene(seed + 1_000_003, index, draw)
        doc["uncertainty"] = {"mu_scale": [0.7, 1.0], "boundary_m": 1.0}
    elif kind == "dem":
        doc = generate_scene(seed + 1_000_003, index, draw)
        doc["uncertainty"] = {
            "mu_scale": [0.75, 1.0],
            "boundary_m": 0.5,
            "height_sigma_m": float(rng.uniform(0.1, 0.25)),
            "height_correlation_m": float(rng.uniform(4.0, 8.0)),
        }
    else:
        doc = {"field": _field_doc, "near": _near_doc, "gap": _gap_doc}[kind](rng, name)
    doc["name"] = name
    doc["description"] = f"generated, {kind}: a map declared wrong ([uncertainty])"
    doc["uncertainty"]["seed"] = int(rng.integers(0, 2**31 - 1))
    return doc


def _truth_labels(world, plan, samples, start) -> list[str]:
    """Each truth's label for ``plan`` (a PlanResult) run open-loop from ``start`` (the
    rover settled on the map) on ``world``."""
    from ..planning.robust import run_label, run_on_samples

    edges = [plan.nodes[i].segments for i in plan.path_nodes[1:]]
    if plan.status != "found" or not edges:
        return ["no_plan"] * len(samples)
    goal = world.search_context(nominal=True).goal
    runs = run_on_samples(world.rollouts, start, edges, samples, world.scene.simulation.settle_s)
    return [run_label(r, goal) for r in runs]


def plan_uncertain_scene(
    doc: dict, *, truths: int = 20, methods=METHODS, log: Callable | None = None
) -> dict:
    """Build scene ``doc``, check it, plan it with each of ``methods`` and score each plan
    on ``truths`` fresh truths (module docstring)."""
    from ..planning.search import Planner
    from ..uncertainty import Stream, draw_samples, hardest_sample
    from ..world import World

    scene = parse_scene(doc, f"<{doc['name']}>", _scenes_dir())
    world = World(scene)
    row: dict = {"name": doc["name"], "kind": doc["description"].split(",")[1].split(":")[0]}
    ok, why, facts = _accept(world)
    row.update(facts)
    if not ok:
        row["rejected"] = why
        return row
    u = scene.uncertainty
    samples = draw_samples(u, len(scene.friction), Stream.BENCH, truths)
    map_start = world.settled_state(scene.start)
    row["methods"] = {}
    for method in methods:
        t0 = time.perf_counter()
        if method == "worst-case":
            hard = hardest_sample(u, scene.friction, scene.terrain.default_mu)
            planning_world = World(scene, map_error=hard)
            ctx = planning_world.search_context(nominal=True)
        else:
            planning_world = world
            ctx = world.search_context(nominal=method == "nominal")
        start = planning_world.settled_state(scene.start)
        result = Planner(ctx, quiet=True).run(start)
        wall = time.perf_counter() - t0
        # Scored on the map's world (the truths are drawn around the map, not its
        # corner), from the start settled there.
        labels = _truth_labels(world, result, samples, map_start)
        reached = labels.count("ok")
        entry = {
            "status": result.status,
            "validated": bool(result.validated),
            "cost_s": result.cost if math.isfinite(result.cost) else None,
            "wall_s": wall,
            "estimate_s": result.stats.wall_s.estimate,
            "rollouts": result.stats.rollouts,
            "expansions": result.stats.expansions,
            "truths": truths,
            "reached": reached,
            "success_on_truths": reached / truths if truths else None,
            "truth_outcomes": dict(sorted(Counter(labels).items())),
        }
        if result.robustness is not None:
            entry["predicted"] = result.robustness.success_rate
            entry["predicted_ci95"] = list(result.robustness.ci95)
        row["methods"][method] = entry
    if log:
        parts = ", ".join(
            f"{m} {e['reached']}/{e['truths']} ({e['status']}, {e['wall_s']:.0f} s)"
            for m, e in row["methods"].items()
        )
        log(f"  {doc['name']} [{row['kind']}]: {parts}")
    return row


def summarise_uncertain(rows: list[dict]) -> dict:
    """Per method over the planned scenes: success on truths (all truths pooled), found
    and validated plans, median cost and wall; for robust, the mean |predicted −
    observed| (calibration, points) and how often the observed rate lies in the
    predicted interval; and the scenes where worst case has no validated plan and robust
    has one."""
    planned = [r for r in rows if "methods" in r]
    out: dict = {"scenes": len(planned)}
    for m in METHODS:
        runs = [r["methods"][m] for r in planned if m in r["methods"]]
        if not runs:
            continue
        reached = sum(e["reached"] for e in runs)
        total = sum(e["truths"] for e in runs)
        costs = [e["cost_s"] for e in runs if e["cost_s"] is not None]
        out[m] = {
            "success_on_truths": reached / total if total else None,
            "found_validated": sum(e["status"] == "found" and e["validated"] for e in runs),
            "cost_median_s": float(np.median(costs)) if costs else None,
            "wall_median_s": float(np.median([e["wall_s"] for e in runs])),
            "rollouts_median": float(np.median([e["rollouts"] for e in runs])),
        }
        pred = [
            (e["predicted"], e["success_on_truths"], e["predicted_ci95"])
            for e in runs
            if "predicted" in e
        ]
        if pred:
            out[m]["calibration_mean_abs_points"] = float(
                100.0 * np.mean([abs(p - o) for p, o, _ in pred])
            )
            out[m]["observed_in_interval"] = sum(lo <= o <= hi for _, o, (lo, hi) in pred)
            out[m]["predicted_scenes"] = len(pred)
    both = [r for r in planned if {"worst-case", "robust"} <= set(r["methods"])]
    out["robust_only_validated"] = sum(
        not (
            r["methods"]["worst-case"]["status"] == "found"
            and r["methods"]["worst-case"]["validated"]
        )
        and r["methods"]["robust"]["status"] == "found"
        and r["methods"]["robust"]["validated"]
        for r in both
    )
    # The price of robustness, scene by scene.
    ratios = [
        r["methods"]["robust"]["wall_s"] / max(r["methods"]["nominal"]["wall_s"], 1e-9)
        for r in planned
        if {"robust", "nominal"} <= set(r["methods"])
    ]
    out["robust_wall_over_nominal_median"] = float(np.median(ratios)) if ratios else None
    # Where the price goes: the held-out estimate's share of the robust wall, and the
    # ratio without it (the search and its continuous run alone).
    split = [
        (r["methods"]["robust"], r["methods"]["nominal"]["wall_s"])
        for r in planned
        if {"robust", "nominal"} <= set(r["methods"]) and "estimate_s" in r["methods"]["robust"]
    ]
    if split:
        out["robust_estimate_share_median"] = float(
            np.median([e["estimate_s"] / max(e["wall_s"], 1e-9) for e, _ in split])
        )
        out["robust_wall_without_estimate_over_nominal_median"] = float(
            np.median([(e["wall_s"] - e["estimate_s"]) / max(n, 1e-9) for e, n in split])
        )
    return out


def run_uncertain_suite(
    n: int,
    seed: int,
    *,
    truths: int = 20,
    methods=METHODS,
    indices=None,
    log: Callable | None = None,
    partial: Callable[[dict], None] | None = None,
) -> dict:
    """Plan scenes ``indices`` (default 0 .. n − 1) of uncertain suite ``seed``: each
    drawn until the suite's test accepts it (at most ``_MAX_DRAWS`` times), planned
    three ways and scored on ``truths`` truths. The rows and their summary; ``partial``
    is handed the report so far after every scene (a long run that stops keeps them)."""
    from .suite import DEMS, _scenes_dir

    rows = []
    t_all = time.perf_counter()
    for index in indices if indices is not None else range(n):
        if _kind(index) == "dem":
            missing = [
                f for f, *_ in DEMS if not (_scenes_dir() / "../../shared/terrain" / f).exists()
            ]
            if len(missing) == len(DEMS):
                rows.append(
                    {"name": f"uncertain-{seed}-{index:03d}", "skipped": "no ../shared/terrain"}
                )
                continue
        for draw in range(_MAX_DRAWS):
            doc = generate_uncertain_scene(seed, index, draw)
            try:
                row = plan_uncertain_scene(doc, truths=truths, methods=methods, log=log)
            except Exception as e:  # a DEM the machine lacks: the suite goes on
                from ..errors import InputError

                if not isinstance(e, InputError):
                    raise
                row = {"name": doc["name"], "skipped": str(e)}
            if "rejected" not in row:
                row["draw"] = draw
                break
        rows.append(row)
        if partial is not None:
            partial(_report(n, seed, truths, methods, rows, t_all))
    return _report(n, seed, truths, methods, rows, t_all)


def _report(n, seed, truths, methods, rows, t_all) -> dict:
    return {
        "suite": {"n": n, "seed": seed, "truths": truths, "methods": list(methods)},
        "summary": summarise_uncertain(rows),
        "rows": list(rows),
        "wall_s": time.perf_counter() - t_all,
    }


def _fmt(x, spec=".1f", scale=1.0):
    return "—" if x is None else format(x * scale, spec)


def format_uncertain_table(report: dict) -> str:
    """The suite's summary as a markdown table: per method the success on truths, the
    predicted success (robust), found and validated plans, median cost, wall and
    rollouts; then the calibration and the robust-only scenes."""
    s = report["summary"]
    lines = [
        "| method | success on truths | found+validated | median cost [s] | median wall [s] | "
        "median rollouts |",
        "|---|---|---|---|---|---|",
    ]
    for m in METHODS:
        if m not in s:
            continue
        r = s[m]
        lines.append(
            f"| {m} | {_fmt(r['success_on_truths'], '.1f', 100)}% | "
            f"{r['found_validated']}/{s['scenes']} | {_fmt(r['cost_median_s'])} | "
            f"{_fmt(r['wall_median_s'])} | {_fmt(r['rollouts_median'], '.0f')} |"
        )
    rob = s.get("robust", {})
    if "calibration_mean_abs_points" in rob:
        lines.append("")
        lines.append(
            f"Robust: mean |predicted − observed| {rob['calibration_mean_abs_points']:.1f} points; "
            f"observed inside the predicted 95% interval on {rob['observed_in_interval']} of "
            f"{rob.get('predicted_scenes', s['scenes'])} scenes with a prediction; "
            "worst case without a validated plan where robust has one: "
            f"{s['robust_only_validated']}; robust wall / nominal wall, median "
            f"{_fmt(s['robust_wall_over_nominal_median'], '.2f')}×."
        )
        if "robust_estimate_share_median" in s:
            lines[-1] += (
                " Of the robust wall, the held-out estimate took a median "
                f"{_fmt(s['robust_estimate_share_median'], '.0f', 100)}%; without it, robust "
                f"wall / nominal wall, median "
                f"{_fmt(s['robust_wall_without_estimate_over_nominal_median'], '.2f')}×."
            )
    return "\n".join(lines)
