#!/usr/bin/env python3
"""The docs site's generated parts: the scene keys (from ``params.py``'s field metadata
and ``tools/scene_keys.py``), the command line's help (from its parser), the bundled
scenes (from their TOML) and the result tables (from ``docs/results/*.json``).

As the mkdocs hook of ``mkdocs.yml``, it replaces every line ``<!-- generated: NAME -->``
of a page with the Markdown of NAME, and renders README.md as the site's home page. As a
script it prints one part, to read or to paste:

    python tools/docs_tables.py NAME        # NAME: see --list
    python tools/docs_tables.py --list
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scene_keys import SCENE_KEYS, Key  # noqa: E402

__all__ = ["generate", "names", "param_tables", "param_unit", "render_readme"]

MARKER = re.compile(r"^<!-- generated: ([\w:.-]+) -->$", re.M)

#: A scene that the reader accepts with every table at its default: parsing it records
#: which tables the reader fills from a parameter dataclass.
MINIMAL_SCENE = {
    "name": "docs",
    "terrain": {"source": "plane", "size": [10.0, 10.0]},
    "start": {"pose": [2.0, 5.0, 0.0]},
    "goal": {"pose": [8.0, 5.0, 0.0]},
}

#: Units of the parameters whose metadata ``doc`` gives none in brackets ("-": a ratio or
#: a factor). An integer, a switch or a string needs none.
UNITS = {
    "VehicleParams.chassis_size": "m",
    "VehicleParams.chassis_mass": "kg",
    "VehicleParams.chassis_height": "m",
    "VehicleParams.axle_spacing": "m",
    "VehicleParams.axle_mass": "kg",
    "VehicleParams.axle_length": "m",
    "VehicleParams.axle_radius": "m",
    "VehicleParams.wheel_radius": "m",
    "VehicleParams.wheel_width": "m",
    "VehicleParams.wheel_mass": "kg",
    "VehicleParams.track": "m",
    "VehicleParams.motor_torque_limit": "N·m",
    "VehicleParams.brake_torque_limit": "N·m",
    "VehicleParams.roll_limit_deg": "deg",
    "VehicleParams.roll_stiffness": "N·m/rad",
    "VehicleParams.roll_damping": "N·m·s/rad",
    "VehicleParams.roll_limit_stiffness": "N·m/rad",
    "PlannerParams.heuristic_weight": "-",
    "PlannerParams.friction_prior": "-",
    "PlannerParams.w_slip": "s per slip ratio·s",
    "PlannerParams.w_tilt": "s/deg",
    "PlannerParams.w_roughness": "s/m",
    "PlannerParams.heading_dev_max_deg": "deg",
    "PlannerParams.static_tilt_max_deg": "deg",
    "PlannerParams.min_stability_deg": "deg",
    "PlannerParams.min_clearance": "m",
    "PlannerParams.contact_lost_s": "s",
    "PlannerParams.subgoal_heading_deg": "deg",
    "PlannerParams.timeout_factor": "-",
    "PlannerParams.risk": "-",
}
#: What a parameter is, where its metadata has no ``doc``.
DOCS = {
    "VehicleParams.chassis_size": "chassis box: length, width, height",
    "VehicleParams.chassis_mass": "chassis mass",
    "VehicleParams.axle_mass": "mass of each axle",
    "VehicleParams.axle_length": "length of each axle",
    "VehicleParams.wheel_radius": "wheel radius",
    "VehicleParams.wheel_width": "wheel width",
    "VehicleParams.wheel_mass": "mass of each wheel",
    "VehicleParams.motor_torque_limit": "saturation of each wheel motor",
    "VehicleParams.brake_torque_limit": "limit of each wheel's brake",
    "VehicleParams.roll_limit_deg": "roll travel of each axle joint, each way",
    "VehicleParams.roll_damping": "damping of each axle roll joint",
    "PlannerParams.heading_bins": "headings of the lattice",
    "PlannerParams.reverse": "reverse motions on demand",
    "PlannerParams.max_expansions": "expansion budget",
    "PlannerParams.heading_dev_max_deg": "slip failure: heading error from the nominal segment",
    "PlannerParams.contact_lost_s": "contact_lost failure: fewer than 4 wheels for this long",
    "PlannerParams.subgoal_heading_deg": "sub-goal heading tolerance",
}

#: Bounds the reader adds to a parameter's own range.
RANGE_NOTES = {
    "SoilParams.sphere_radius": "at most 10 × `terrain.spacing`; 0: 2.5 × spacing",
}

#: What each result file measures (the benchmarks page's index).
RESULT_TITLES = {
    "bench": "terrain kernel, rollouts, MuJoCo peer, planner, targets",
    "bench_batch": "batch planning throughput: a plan_many loop against Dask workers",
    "check_scenes": "every bundled scene planned and checked against its [expect]",
    "cold_start": "first run with an empty kernel cache against a warm one",
    "fidelity": "physical fidelity protocols against analytic mechanics",
    "fidelity_placed_start": "hold and release protocols from the placed (unrelaxed) start",
    "suite_30_seed0": "30 generated scenes planned three ways",
    "suite_seed1_hard_cases": "seed 1's hard end games: 10-11° tilts with ice, a lunar ridge crop",
    "suite_30_seed0_two_level": "the development seed again (two-level only): the regression test",
    "suite_30_seed11": "fresh seed 11: 30 generated scenes and 6 infeasible ones, defaults",
    "suite_30_seed11_no_funnel": "fresh seed 11 with planner.funnel = false (the A/B)",
    "suite_30_seed12_no_funnel": "fresh seed 12 with planner.funnel = false (the A/B)",
    "suite_30_seed12": "fresh seed 12: 30 generated scenes and 6 infeasible ones, defaults",
    "closed_loop": "drives on truths at 100-55% of the map's friction, open and closed loop",
    "uncertain_suite_seed21": "maps declared wrong: nominal, worst-case, robust plans on truths",
    "uncertain_suite_seed22": "the same on a second fresh seed",
    "bench_samples": "a batch of rollouts each on its own terrain sample against the map's",
    "drive_uncertain_seed21": "robust drives with replanning on the uncertain suite, μ at 55%",
    "drive_uncertain_seed22": "the same drives on the suite's seed 22",
}


# -- scene keys --------------------------------------------------------------------------


def param_tables() -> list[tuple[str, type]]:
    """The scene tables the reader fills from a parameter dataclass, in the reader's
    order: ``[("terrain.soil", SoilParams), ("vehicle", VehicleParams), ...]``, recorded
    while it parses :data:`MINIMAL_SCENE`."""
    from warp_rover.scene import reader

    seen: list[tuple[str, type]] = []
    original = reader._read_params

    def record(r, base):
        seen.append((r.prefix, type(base)))
        return original(r, base)

    reader._read_params = record
    try:
        reader.parse_scene(MINIMAL_SCENE, "<docs>", ROOT)
    finally:
        reader._read_params = original
    return seen


def param_unit(cls: type, f: dataclasses.Field) -> str | None:
    """The unit of a parameter: the first ``[...]`` of its ``doc``, :data:`UNITS`, or ""
    for an integer, a switch or a string; None when a number has none."""
    m = re.search(r"\[([^\]]+)\]", f.metadata.get("doc", ""))
    if m:
        return m.group(1)
    unit = UNITS.get(f"{cls.__name__}.{f.name}")
    if unit is not None:
        return unit
    return "" if f.type in ("int", "bool", "str") else None


def _num(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if x == 2**63 - 1:
        return "2⁶³ − 1"
    if isinstance(x, int):
        return f"{x:,}" if abs(x) >= 10_000 else str(x)
    if isinstance(x, float):
        # 1e7, not 1e+07
        return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{x:g}")
    return str(x)


def _value(v) -> str:
    if v is ...:
        return "required"
    if v is None:
        return "—"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, (tuple, list)):
        return "`[" + ", ".join(_num(x) for x in v) + "]`"
    return f"`{_num(v)}`"


def _bounds(lo, hi, lo_open=False) -> str:
    if lo is None and hi is None:
        return "any finite"
    if hi is None:
        return f"{'>' if lo_open else '≥'} {_num(lo)}"
    if lo is None:
        return f"≤ {_num(hi)}"
    return f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}]"


def _param_rows(prefix: str, cls: type) -> list[list[str]]:
    base = cls()
    rows = []
    for f in dataclasses.fields(cls):
        default = getattr(base, f.name)
        if isinstance(default, bool):
            rng = "true, false"
        elif isinstance(default, str):
            rng = ", ".join(f"`{c}`" for c in f.metadata.get("choices") or ()) or "a string"
        elif isinstance(default, tuple):
            hi = f.metadata.get("range", (None, None))[1]
            rng = f"each in {_bounds(0.0, hi if hi is not None else 100.0, True)}"
        else:
            rng = _bounds(*f.metadata.get("range", (None, None)))
        unit = param_unit(cls, f)
        note = RANGE_NOTES.get(f"{cls.__name__}.{f.name}")
        rng = f"{rng}; {note}" if note else rng
        doc = f.metadata.get("doc") or DOCS.get(f"{cls.__name__}.{f.name}", "")
        rows.append([f"`{f.name}`", unit or "—", _value(default), rng, doc])
    return rows


def _key_rows(keys: list[Key]) -> list[list[str]]:
    rows = []
    for k in keys:
        if k.choices:
            rng = ", ".join(f"`{c}`" for c in k.choices)
        elif k.kind == "bool":
            rng = "true, false"
        elif k.kind in ("string", "path"):
            rng = "a file path" if k.kind == "path" else "a string"
        elif k.lo is None and k.hi is None:
            rng = ""
        else:
            rng = _bounds(k.lo, k.hi, k.lo_open)
            if k.kind == "vector":
                rng = f"each in {rng}" if rng.startswith(("[", "(")) else f"each {rng}"
        rng = "; ".join(x for x in (rng, k.range_note) if x)
        unit = k.unit or "—"
        if k.kind == "vector":
            unit = f"{k.n} × {unit}" if "," not in unit else f"[{unit}]"
        rows.append([f"`{k.key.rsplit('.', 1)[-1]}`", unit, _value(k.default), rng, k.meaning])
    return rows


def _table(rows: list[list[str]], head=("key", "unit", "default", "range", "meaning")) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(out)


def _group(key: str) -> str:
    return key.rsplit(".", 1)[0] if "." in key else ""


def _heading(group: str) -> str:
    if not group:
        return "Top level"
    if group.endswith("[]"):
        return f"`[[{group[:-2]}]]`"
    return f"`[{group}]`"


def scene_keys_markdown() -> str:
    """Every scene key, table by table: the reader's own (:data:`SCENE_KEYS`) and the
    parameter tables' (field metadata)."""
    groups: dict[str, list] = {}
    for k in SCENE_KEYS:
        groups.setdefault(_group(k.key), []).append(("key", k))
    order = list(groups)
    params = {}
    last = len(order) - 1
    for prefix, cls in param_tables():
        params[prefix] = cls
        if prefix not in groups:
            # a sub-table after its parent's keys, a top-level table after the last one
            groups[prefix] = []
            parent = _group(prefix)
            order.insert(order.index(parent) + 1 if parent else last + 1, prefix)
        last = order.index(prefix)
    parts = []
    for g in order:
        rows = _key_rows([k for _, k in groups[g]])
        note = ""
        if g in params:
            cls = params[g]
            rows += _param_rows(g, cls)
            note = f"\n\nFrom `warp_rover.params.{cls.__name__}`: " + " ".join(
                (cls.__doc__ or "").split("\n\n")[0].split()
            )
        slug = re.sub(r"[^a-z0-9]+", "-", g.lower()).strip("-") or "top-level"
        parts.append(f"### {_heading(g)} {{ #keys-{slug} }}{note}\n\n{_table(rows)}")
    return "\n\n".join(parts)


def tracking_gains_markdown() -> str:
    """The TRACK controller's gains (``params.TrackingGains``), which a scene does not set."""
    from warp_rover.params import TrackingGains

    return _table(_param_rows("", TrackingGains))


# -- command line, bundled scenes ---------------------------------------------------------


def cli_markdown() -> str:
    """``warp-rover --help`` and each command's ``--help``, as the parser prints them."""
    import argparse

    os.environ["COLUMNS"] = "92"  # argparse wraps at the terminal's width: a fixed one
    from warp_rover.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parts = [f"```text\n{parser.format_help().rstrip()}\n```"]
    for name, sp in sub.choices.items():
        parts.append(f"### `warp-rover {name}`\n\n```text\n{sp.format_help().rstrip()}\n```")
    return "\n\n".join(parts)


def bundled_scenes_markdown() -> str:
    """The bundled scenes: name, description and what their ``[expect]`` asks."""
    rows = []
    for path in sorted((ROOT / "scenes").glob("*.toml")):
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
        ex = doc.get("expect", {})
        want = [ex["status"]] if "status" in ex else []
        if ex.get("validated"):
            want.append("validated")
        if "avoid_mu_below" in ex:
            want.append(f"never on μ < {_num(ex['avoid_mu_below'])}")
        if ex.get("needs_reverse"):
            want.append("uses reverse")
        needs = "`../shared/terrain`" if ex.get("requires_shared_terrain") else ""
        size = doc.get("terrain", {}).get("size")
        source = doc["terrain"]["source"] + (f", {size[0]:g} × {size[1]:g} m" if size else "")
        rows.append([f"`{path.stem}`", doc.get("description", ""), source, ", ".join(want), needs])
    return _table(rows, ("scene", "what it shows", "terrain", "expected", "needs"))


# -- results -----------------------------------------------------------------------------


def _result(stem: str) -> dict:
    return json.loads((RESULTS / f"{stem}.json").read_text(encoding="utf-8"))


def _machine(m) -> str:
    if isinstance(m, dict):
        return f"{m.get('cpu_model')}, {m.get('cpu_usable')} cores, load {m.get('loadavg_1_5_15')}"
    return str(m)


def provenance_line(stem: str) -> str:
    """The line "Command: ..." with the commit, date and machine of a result file."""
    p = _result(stem).get("provenance", {})
    return (
        f"Command: `{p.get('command', '?')}`  \nCommit `{p.get('commit', '?')}`, "
        f"{p.get('date', '?')}, {_machine(p.get('machine', '?'))}. "
        f"Raw: [`docs/results/{stem}.json`](results/{stem}.json)"
    )


def results_index() -> str:
    """Every result file with what it measures, its command, commit and date."""
    rows = []
    for path in sorted(RESULTS.glob("*.json")):
        p = json.loads(path.read_text(encoding="utf-8")).get("provenance", {})
        rows.append([
            f"[`{path.name}`](results/{path.name})",
            RESULT_TITLES.get(path.stem, "—"),
            f"`{p.get('command', '—')}`",
            f"`{p.get('commit', '—')}`",
            str(p.get("date", "—"))[:10],
        ])  # fmt: skip
    return _table(rows, ("file", "what it measures", "command", "commit", "date"))


def _bench(rep: dict) -> str:
    from warp_rover.bench.report import format_table

    return f"```text\n{format_table(rep)}\n```"


def _suite(rep: dict) -> str:
    from warp_rover.bench.suite import format_suite_table

    return format_suite_table(rep)


def _fidelity(rep: dict) -> str:
    import importlib.util

    # tools/fidelity.py by its path: mkdocs loads this hook with its own sys.path
    spec = importlib.util.spec_from_file_location("fidelity", ROOT / "tools" / "fidelity.py")
    fidelity = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fidelity)
    return fidelity.table(rep)


def _check_scenes(rep: dict) -> str:
    rows = []
    for name, r in rep["scenes"].items():
        if "skipped" in r:
            rows.append([f"`{name}`", "skipped", "", "", "", "", "", r["skipped"]])
            continue
        rows.append([
            f"`{name}`", r["status"], "yes" if r["validated"] else "no", f"{r['cost_s']:.1f}",
            f"{r['wall_s']:.1f}", str(r["expansions"]), str(r["rollouts"]),
            "; ".join(r["missed"]) or "met",
        ])  # fmt: skip
    head = ("scene", "status", "validated", "cost [s]", "wall [s]", "expansions", "rollouts",
            "[expect]")  # fmt: skip
    return _table(rows, head)


def _bench_batch(rep: dict) -> str:
    rows = [["a `plan_many` loop, one process", f"{rep['loop']['queries_per_min']:.1f}",
             str(rep["loop"]["found"])]]  # fmt: skip
    for n in (1, 2):
        b = rep.get(f"batch_{n}_workers")
        if b:
            rows.append([f"`warp-rover batch`, {n} worker{'s' * (n > 1)}",
                         f"{b['queries_per_min']:.1f}", str(b.get("found", ""))])  # fmt: skip
    head = (f"{rep['queries']} queries (physics {'on' if rep['physics'] else 'off'})",
            "queries / min", "found")  # fmt: skip
    return _table(rows, head)


def _closed_loop(rep: dict) -> str:
    from warp_rover.bench.closed_loop import format_closed_loop_table

    return f"```text\n{format_closed_loop_table(rep)}\n```"


def _uncertain(rep: dict) -> str:
    from warp_rover.bench.uncertain import METHODS, format_uncertain_table

    def cell(e):
        tag = "" if e["status"] == "found" and e["validated"] else f" ({e['status']})"
        return f"{e['reached']}/{e['truths']}{tag}, {e['wall_s']:.0f} s"

    rows = []
    for r in rep["rows"]:
        if "methods" not in r:
            rows.append([f"`{r['name']}`", r.get("skipped", r.get("rejected", "—"))] + ["—"] * 4)
            continue
        ms = r["methods"]
        row = [f"`{r['name']}`", r["kind"].strip()]
        row += [cell(ms[m]) if m in ms else "—" for m in METHODS]
        rob = ms.get("robust", {})
        if "predicted" in rob:
            lo, hi = rob["predicted_ci95"]
            row.append(f"{100 * rob['predicted']:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]")
        else:
            row.append("—")
        rows.append(row)
    head = ("scene", "kind", *(f"{m}: truths reached, wall" for m in METHODS),
            "robust: predicted [95%]")  # fmt: skip
    return format_uncertain_table(rep) + "\n\n" + _table(rows, head)


def _drive_uncertain(rep: dict) -> str:
    rows = [
        [f"`{r['scene']}`", r["kind"], "yes" if r["reached"] else "no", r["ended"],
         str(r["replans"]), f"{r['first_plan_wall_s']:.0f}",
         ", ".join(f"{w:.1f}" for w in r["replan_wall_s"]) or "—"]
        for r in rep["rows"]
    ]  # fmt: skip
    s = rep["summary"]
    head = ("scene", "kind", "reached", "ended", "replans", "first plan [s]", "replans [s]")
    second = rep.get("provenance_second_run")
    wall = s["median_replan_wall_s"]
    tail = (
        f"\n\n{s['reached']}/{s['drives']} reached"
        + (f" (Wilson 95% [{s['ci95'][0]:.2f}, {s['ci95'][1]:.2f}])" if "ci95" in s else "")
        + f"; median {s['median_replans']:g} replans "
        f"per drive (at most {s['max_replans']}); "
        + (f"median replan {wall:.1f} s over {s['replans']} replans." if wall is not None
           else "no replan.")
    )  # fmt: skip
    if second:
        load = second["machine"].split("load ")[-1].split(", Python")[0]
        tail += f" Second run: `{second['command']}`, load {load}."
    return _table(rows, head) + tail


def _bench_samples(rep: dict) -> str:
    rows = [
        [name, ", ".join(f"{v:.1f}" for v in r["plain_vehicle_s_per_wall_s"]),
         ", ".join(f"{v:.1f}" for v in r["mixed_vehicle_s_per_wall_s"]),
         f"{r['ratio_of_medians']:.3f}"]
        for name, r in rep["rows"].items()
    ]  # fmt: skip
    head = ("host threads", "on the map [veh-s/s]", "each on its sample [veh-s/s]",
            "mixed / plain (medians)")  # fmt: skip
    return _table(rows, head)


def _cold_start(rep: dict) -> str:
    rows = [
        [f"`{r['scene']}`", r["run"], f"{r['wall_s']:.1f}", str(r["modules_compiled"])]
        for r in rep["runs"]
    ]
    tail = f"\n\nCold over warm: {rep['cold_over_warm']:.2f}×"
    if rep.get("jit_over_warm") is not None:
        tail += f"; compiled at run time over warm: {rep['jit_over_warm']:.2f}×"
    return _table(rows, ("scene", "run", "wall [s]", "modules compiled")) + tail


RENDERERS = {
    "bench": _bench,
    "bench_batch": _bench_batch,
    "bench_samples": _bench_samples,
    "check_scenes": _check_scenes,
    "closed_loop": _closed_loop,
    "cold_start": _cold_start,
    "drive_uncertain_seed21": _drive_uncertain,
    "drive_uncertain_seed22": _drive_uncertain,
    "uncertain_suite_seed21": _uncertain,
    "uncertain_suite_seed22": _uncertain,
    "fidelity": _fidelity,
    "fidelity_placed_start": _fidelity,
    "suite_30_seed0": _suite,
    "suite_30_seed0_two_level": _suite,
    "suite_seed1_hard_cases": _suite,
    "suite_30_seed11": _suite,
    "suite_30_seed11_no_funnel": _suite,
    "suite_30_seed12": _suite,
    "suite_30_seed12_no_funnel": _suite,
}


def result_markdown(stem: str) -> str:
    """One result file's table, under the command that made it."""
    rep = _result(stem)
    render = RENDERERS.get(stem)
    body = render(rep) if render else "(no table for this file: see the raw JSON)"
    return f"{provenance_line(stem)}\n\n{body}"


# -- the hook ----------------------------------------------------------------------------


def names() -> list[str]:
    """Every name a ``<!-- generated: NAME -->`` marker may use."""
    fixed = ["scene-keys", "tracking-gains", "cli", "bundled-scenes", "results"]
    return fixed + [f"results:{p.stem}" for p in sorted(RESULTS.glob("*.json"))]


def generate(name: str) -> str:
    """The Markdown of one generated part (see :func:`names`)."""
    fixed = {
        "scene-keys": scene_keys_markdown,
        "tracking-gains": tracking_gains_markdown,
        "cli": cli_markdown,
        "bundled-scenes": bundled_scenes_markdown,
        "results": results_index,
    }
    if name in fixed:
        return fixed[name]()
    if name.startswith("results:") and (RESULTS / f"{name[8:]}.json").is_file():
        return result_markdown(name[8:])
    raise KeyError(f"no generated part {name!r} (known: {', '.join(names())})")


def render_readme(text: str) -> str:
    """README.md as the site's home page: its links into ``docs/`` made relative to it."""
    return re.sub(r"(\]\(|src=\")docs/", r"\1", text)


def on_files(files, config):
    """mkdocs hook: README.md becomes the site's ``index.md``."""
    from mkdocs.structure.files import File

    text = render_readme((ROOT / "README.md").read_text(encoding="utf-8"))
    files.append(File.generated(config, "index.md", content=text))
    return files


def on_page_markdown(markdown, page, config, files):
    """mkdocs hook: every ``<!-- generated: NAME -->`` line becomes NAME's Markdown."""
    return MARKER.sub(lambda m: generate(m.group(1)), markdown)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    if argv[0] == "--list":
        print("\n".join(names()))
        return 0
    try:
        print(generate(argv[0]))
    except KeyError as e:
        print(f"docs_tables: {e.args[0]}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
