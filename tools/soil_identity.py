"""Firm soil against a baseline checkout: the bundled plans, the fidelity report and the
batch-32 throughput, compared and written as one result file.

Inputs are what the baseline and this checkout wrote: two folders of plan.json files (one
sub-folder per bundled scene, as ``plans_snapshot.sh`` writes them), two fidelity JSON
reports (``tools/fidelity.py --json``), and ``tools/bench32.py`` outputs named
``A1.json``, ``B1.json``, ... (A the baseline, B this checkout on firm soil, C this
checkout with ``--soil dry-sand``; the digit the round, run interleaved A B C A B C).

Plans: per scene, whether the path, the waypoints, the trajectory's poses and the explored
edges (ends, outcome) are identical, and the cost's change [%] (``stats.wall_s`` and
``stats.heuristic.refine_s`` are timings). Fidelity: every value that differs, apart from
the ``seconds`` timings. Throughput: vehicle-s per wall-s per row and run, and the ratios
of the means (B/A, C/B).

Usage: ``python tools/soil_identity.py --plans BASE NEW --fidelity BASE NEW --bench DIR
[--note TEXT] [--json docs/results/soil-firm-identity.json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from warp_rover.bench.machine import provenance
from warp_rover.io.atomic import write_json


def _plan_row(a: dict, b: dict) -> dict:
    pa, pb = np.asarray(a["trajectory"]["pose"]), np.asarray(b["trajectory"]["pose"])
    wa, wb = np.asarray(a["waypoints"]), np.asarray(b["waypoints"])
    ends = [[(e["from"], e["to"], e["outcome"]) for e in d["edges"]] for d in (a, b)]
    return {
        "status": [a["status"], b["status"]],
        "validated": [a["validated"], b["validated"]],
        "path_identical": a["path_nodes"] == b["path_nodes"],
        "waypoints_identical": wa.shape == wb.shape and bool((wa == wb).all()),
        "poses_identical": pa.shape == pb.shape and bool((pa == pb).all()),
        "edges_identical": ends[0] == ends[1],
        "expansions": [a["stats"]["expansions"], b["stats"]["expansions"]],
        "rollouts": [a["stats"]["rollouts"], b["stats"]["rollouts"]],
        "cost_s": [a["cost"], b["cost"]],
        "cost_change_pct": None
        if a["cost"] is None or b["cost"] is None
        else round(100.0 * (b["cost"] - a["cost"]) / a["cost"], 4),
    }


def compare_plans(base: Path, new: Path) -> dict:
    """{scene: row} for every scene ``new`` planned (a scene new to it: its status)."""
    out = {}
    for d in sorted(p for p in new.iterdir() if (p / "plan.json").exists()):
        b = json.loads((d / "plan.json").read_text())
        old = base / d.name / "plan.json"
        if not old.exists():
            out[d.name] = {"new_scene": True, "status": b["status"], "validated": b["validated"],
                           "cost_s": b["cost"]}  # fmt: skip
            continue
        out[d.name] = _plan_row(json.loads(old.read_text()), b)
    return out


def _diff(x, y, path: str, out: list) -> None:
    if isinstance(x, dict) and isinstance(y, dict):
        for k in sorted(set(x) | set(y)):
            if k not in x or k not in y:
                out.append({"key": f"{path}.{k}", "only_in": "new" if k in y else "base"})
            else:
                _diff(x[k], y[k], f"{path}.{k}", out)
    elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
        for i, (u, v) in enumerate(zip(x, y)):
            _diff(u, v, f"{path}[{i}]", out)
    elif x != y:
        row = {"key": path, "base": x, "new": y}
        if isinstance(x, float) and isinstance(y, float) and x != 0.0:
            row["rel"] = abs(y - x) / abs(x)
        out.append(row)


def compare_fidelity(base: Path, new: Path) -> dict:
    """The values that differ (the ``seconds`` timings and the provenance aside)."""
    a, b = (json.loads(p.read_text()) for p in (base, new))
    for d in (a, b):
        d.pop("provenance", None)
        d.pop("seconds", None)
    out: list = []
    _diff(a, b, "", out)
    rel = [r["rel"] for r in out if "rel" in r]
    return {"differing": out, "count": len(out), "largest_rel": max(rel) if rel else 0.0}


def compare_bench(folder: Path) -> dict:
    """Each run's vehicle-s per wall-s and per CPU-s (of the process: on a shared machine
    the wall time waits for a core, the CPU time much less) by row and its outcomes, and
    the ratios of the means per CPU-s and per wall-s (this / base on firm soil, dry-sand
    / firm on this checkout)."""
    runs: dict = {}
    for p in sorted(folder.glob("[ABC][0-9].json")):
        rows = json.loads(p.read_text())
        runs[p.stem] = {
            k: {
                "vehicle_s_per_wall_s": v["vehicle_s_per_wall_s"],
                "vehicle_s_per_cpu_s": round(v["vehicle_s_per_wall_s"] / v["cpu_s_per_wall_s"], 2),
                "outcomes": v["outcomes"],
            }
            for k, v in rows.items()
        }
    out: dict = {"runs": runs, "ratios": {}}
    keys = sorted({k for r in runs.values() for k in r})
    for k in keys:
        for what in ("vehicle_s_per_cpu_s", "vehicle_s_per_wall_s"):
            mean = {}
            for v in "ABC":
                vals = [r[k][what] for n, r in runs.items() if n[0] == v and k in r]
                if vals:
                    mean[v] = float(np.mean(vals))
            if "A" in mean and "B" in mean:
                out["ratios"][f"{k}, {what}: firm, this / base"] = round(mean["B"] / mean["A"], 3)
            if "B" in mean and "C" in mean:
                out["ratios"][f"{k}, {what}: dry-sand / firm"] = round(mean["C"] / mean["B"], 3)
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", nargs=2, type=Path, metavar=("BASE", "NEW"), required=True)
    ap.add_argument("--fidelity", nargs=2, type=Path, metavar=("BASE", "NEW"), required=True)
    ap.add_argument("--bench", type=Path, required=True, help="folder of A1.json, B1.json, ...")
    ap.add_argument("--note", default="", help="what the baseline is, the machine's load")
    ap.add_argument("--json", type=Path, help="write the comparison here")
    a = ap.parse_args(argv)
    rep = {
        "provenance": provenance(" ".join(["python tools/soil_identity.py", *argv])),
        "note": a.note,
        "plans": compare_plans(*a.plans),
        "fidelity": compare_fidelity(*a.fidelity),
        "bench32": compare_bench(a.bench),
    }
    print(json.dumps(rep, indent=1))
    if a.json:
        write_json(a.json, rep)  # atomically: a stopped run leaves no half-written file
    return 0


if __name__ == "__main__":
    sys.exit(main())
