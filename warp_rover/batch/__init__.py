"""Batch planning: many start/goal queries over one or more scenes, in parallel processes.

``run_batch`` plans every query of a batch and writes each query's outputs (plan.json,
trajectory.usd, plan.png, as ``warp-rover plan`` does) under ``out_dir/<scene>/<query>/``,
then ``summary.csv`` and ``summary.json`` in ``out_dir``.

Input: a folder of scene files (each planned from its own start to its own goal, query
``default``), or one scene (a path or a bundled name) with a query file: a CSV with the
header ``name,start_x,start_y,start_heading_deg,goal_x,goal_y,goal_heading_deg``, or a JSON
list ``[{"name": ..., "start": [x, y, deg], "goal": [x, y, deg]}, ...]``. With a folder
and a query file, every scene gets every query.

Workers: long-lived ``spawn`` processes, each with a pipe of its own. A worker keeps Warp's
loaded kernels and a small cache of :class:`~warp_rover.world.World` objects (keyed by the
scene file's sha256 and path) across queries, and the parent hands a free worker a query
of a scene it has already loaded when there is one. ``concurrent.futures`` is not used on
purpose: a ``ProcessPoolExecutor`` cannot kill the one worker whose query hangs (cancel
only stops queries that have not started), and terminating its processes breaks the
whole pool, losing every query in flight and every warm cache. Here a query past its
timeout, or a worker that dies (a segfault, the OOM killer), costs that query only: the
worker is killed and replaced, the others carry on. An exception inside a worker is sent
back and recorded as ``crashed``; the worker stays up but forgets that scene's World.
With more than one worker each simulator runs on one host thread, so that the processes
do not oversubscribe the cores.

``timeout_s`` bounds a query's planning (``run_plan``, writes included). Loading its
scene's models, which happens only in a worker that has not loaded that scene yet
(process start-up and, with a cold Warp kernel cache, kernel compilation included), has
its own, more generous bound ``load_timeout_s``. So the first query in a fresh worker
gets the same planning time as the others, and a cold compile does not time out.

Resume: a query is skipped when its folder holds a plan.json whose ``scene.sha256`` and
``query`` block (name, start, goal, physics) match; its row is read back from that file.
The ``query`` block is added to plan.json after every output of the query is written, so
it also marks the query as complete: an interrupted query is planned again.
"""

from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import io
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import re
import signal
import sys
import time
import traceback
from collections import OrderedDict
from pathlib import Path
from typing import Any, TextIO

from ..errors import InputError
from ..io.atomic import atomic_path, write_json
from ..kernels.types import Outcome
from ..scene import Scene, load_scene

__all__ = [
    "CSV_COLUMNS",
    "BatchJob",
    "BatchResult",
    "add_arguments",
    "prepare_batch",
    "read_queries",
    "run_batch",
    "run_from_args",
    "run_jobs",
    "write_summary",
]

#: Header of a CSV query file (any column order, no other columns).
CSV_COLUMNS = (
    "name",
    "start_x",
    "start_y",
    "start_heading_deg",
    "goal_x",
    "goal_y",
    "goal_heading_deg",
)
#: Edge outcomes that fail (DESIGN.md, plan.json ``edges``); one summary.csv column each.
FAILURE_REASONS = tuple(
    o.label
    for o in sorted(
        set(Outcome) - {Outcome.RUNNING, Outcome.OK}, key=lambda o: (o != Outcome.GEOMETRY, o)
    )
)
#: Worlds a worker keeps loaded; each holds a whole terrain model, so keep this small.
WORLD_CACHE_SIZE = 2
DEFAULT_QUERY = "default"
# A query's phases in a worker, each with its own time limit.
LOADING, PLANNING = "loading the scene's models", "planning"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


@dataclasses.dataclass(frozen=True)
class BatchJob:
    """One query of one scene. Poses are (x [m], y [m], heading [deg]).

    Attributes:
        scene: the scene's key: its file's stem, the name of its output folder.
        query: the query's name, the name of its folder under the scene's.
        scene_file: absolute path of the scene file.
        scene_sha256: sha256 of the scene file when the batch was prepared.
        start, goal: the query's poses.
    """

    scene: str
    query: str
    scene_file: str
    scene_sha256: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]

    def out(self, out_dir: Path) -> Path:
        return Path(out_dir) / self.scene / self.query

    def identity(self, physics: bool) -> dict:
        """The ``query`` block of plan.json, compared on resume."""
        return {
            "name": self.query,
            "start": list(self.start),
            "goal": list(self.goal),
            "physics": physics,
        }


@dataclasses.dataclass
class BatchResult:
    """Rows of the summary (see ``summary.json``), in job order, and the batch wall time."""

    rows: list[dict]
    wall_s: float
    summary_csv: Path
    summary_json: Path

    @property
    def exit_code(self) -> int:
        """0 when every query found a plan, else 1."""
        return 0 if all(r["exit_code"] == 0 for r in self.rows) else 1


# --------------------------------------------------------------------------- queries


def _qerr(path, where: str, expected: str, got: Any = ...) -> InputError:
    msg = f"{path}: {where}: expected {expected}"
    return InputError(msg if got is ... else f"{msg}, got {got!r}")


def _check_name(path, where: str, name: Any) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise _qerr(
            path,
            where,
            "a query name of letters, digits, '.', '_' or '-' "
            "(at most 100, not starting with '.', '_' or '-')",
            name,
        )
    return name


def _read_csv(path: Path, text: str) -> list[tuple[str, str, tuple, tuple]]:
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if not header or not any(h.strip() for h in header):
        raise _qerr(path, "row 1", "a header row: " + ",".join(CSV_COLUMNS))
    cols = [h.strip() for h in header]
    for c in cols:
        if c not in CSV_COLUMNS:
            raise _qerr(path, f"row 1, column {c!r}", "only the columns " + ",".join(CSV_COLUMNS))
    for c in CSV_COLUMNS:
        if c not in cols:
            raise _qerr(path, "row 1", f"a column {c!r} (header: {','.join(CSV_COLUMNS)})")
    if len(set(cols)) != len(cols):
        raise _qerr(path, "row 1", "each column once", header)
    out = []
    for row in reader:
        line = reader.line_num
        if not any(v.strip() for v in row):
            continue
        if len(row) != len(cols):
            raise _qerr(path, f"row {line}", f"{len(cols)} fields like the header", len(row))
        rec = dict(zip(cols, (v.strip() for v in row)))
        name = _check_name(path, f"row {line}, column 'name'", rec["name"])
        vals = {}
        for c in CSV_COLUMNS[1:]:
            try:
                v = float(rec[c])
            except ValueError:
                raise _qerr(path, f"row {line}, column {c!r}", "a number", rec[c]) from None
            if not math.isfinite(v):
                raise _qerr(path, f"row {line}, column {c!r}", "a finite number", rec[c])
            vals[c] = v
        start = (vals["start_x"], vals["start_y"], vals["start_heading_deg"])
        goal = (vals["goal_x"], vals["goal_y"], vals["goal_heading_deg"])
        out.append((f"row {line}", name, start, goal))
    return out


def _pose(path, where: str, v: Any) -> tuple[float, float, float]:
    ok = (
        isinstance(v, list)
        and len(v) == 3
        and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
    )
    if not ok:
        raise _qerr(path, where, "[x, y, heading_deg]: a list of 3 finite numbers", v)
    return (float(v[0]), float(v[1]), float(v[2]))


def _read_json(path: Path, text: str) -> list[tuple[str, str, tuple, tuple]]:
    try:
        data = json.loads(text, parse_constant=lambda c: math.nan)
    except json.JSONDecodeError as e:
        raise _qerr(path, f"line {e.lineno}, column {e.colno}", f"valid JSON ({e.msg})") from None
    if not isinstance(data, list):
        raise _qerr(
            path, "<root>", 'a list of {"name", "start", "goal"} objects', type(data).__name__
        )
    out = []
    for i, item in enumerate(data):
        if not isinstance(item, dict):
            raise _qerr(path, f"[{i}]", 'an object {"name", "start", "goal"}', item)
        for k in item:
            if k not in ("name", "start", "goal"):
                raise _qerr(path, f"[{i}].{k}", "only the keys name, start, goal (unknown key)")
        for k in ("name", "start", "goal"):
            if k not in item:
                raise _qerr(path, f"[{i}].{k}", "this required key")
        name = _check_name(path, f"[{i}].name", item["name"])
        out.append(
            (
                f"[{i}]",
                name,
                _pose(path, f"[{i}].start", item["start"]),
                _pose(path, f"[{i}].goal", item["goal"]),
            )
        )
    return out


def read_queries(path: str | Path) -> list[tuple[str, tuple, tuple]]:
    """Read a CSV or JSON query file: ``[(name, start, goal), ...]``, poses in (m, m, deg).

    Raises:
        InputError: naming the file, the row or key, and what was expected.
    """
    path = Path(path)
    if path.suffix.lower() not in (".csv", ".json"):
        raise _qerr(path, "<file>", "a query file ending in .csv or .json")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise _qerr(path, "<file>", "a readable UTF-8 query file", str(e)) from None
    rows = _read_csv(path, text) if path.suffix.lower() == ".csv" else _read_json(path, text)
    if not rows:
        raise _qerr(path, "<file>", "at least one query")
    seen: dict[str, str] = {}
    for where, name, _, _ in rows:
        if name in seen:
            raise _qerr(path, where, f"a unique name ({name!r} is also at {seen[name]})")
        seen[name] = where
    return [(name, start, goal) for _, name, start, goal in rows]


# --------------------------------------------------------------------------- jobs


def _scenes(inputs) -> list[Scene]:
    items = [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    if not items:
        raise InputError("INPUT: expected a scene folder, a scene file or a bundled scene name")
    scenes = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            files = sorted(p.glob("*.toml"))
            if not files:
                raise InputError(f"{p}: expected a folder holding scene .toml files")
            scenes.extend(load_scene(f) for f in files)
        else:
            scenes.append(load_scene(item))
    return scenes


def _map_size(scene: Scene) -> tuple[float, float] | None:
    """The map's extent [m] when the scene file says it (no DEM or mesh to read)."""
    t = scene.terrain
    if t.source in ("plane", "procedural"):
        return t.size
    if t.source == "dem" and t.dem is not None and t.dem.crop is not None:
        return (t.dem.crop[2], t.dem.crop[3])
    return None


def _deg(pose) -> tuple[float, float, float]:
    return (pose[0], pose[1], math.degrees(pose[2]))


def prepare_batch(inputs, *, queries: str | Path | None = None) -> list[BatchJob]:
    """Validate the scenes and the query file and list the jobs, scene by scene.

    Nothing is written. A start outside a map whose size the scene file gives is bad
    input; a goal outside the map is a query without a plan.

    Raises:
        InputError: bad scene, bad query file, or two scenes with the same file stem.
    """
    scenes = _scenes(inputs)
    qs = read_queries(queries) if queries is not None else None
    jobs = []
    keys: dict[str, str] = {}
    for scene in scenes:
        key = Path(scene.file).stem
        if key in keys:
            raise InputError(
                f"{scene.file}: expected scene files with distinct names "
                f"(the output folder {key!r} is also that of {keys[key]})"
            )
        keys[key] = scene.file
        file = str(Path(scene.file).resolve())
        if qs is None:
            jobs.append(
                BatchJob(
                    key, DEFAULT_QUERY, file, scene.sha256, _deg(scene.start), _deg(scene.goal)
                )
            )
            continue
        size = _map_size(scene)
        for name, start, goal in qs:
            if size is not None and not (0 <= start[0] <= size[0] and 0 <= start[1] <= size[1]):
                raise _qerr(
                    queries,
                    f"query {name!r}, start",
                    f"a start inside the map of {scene.file} "
                    f"(0 <= x <= {size[0]:g}, 0 <= y <= {size[1]:g})",
                    list(start[:2]),
                )
            jobs.append(BatchJob(key, name, file, scene.sha256, start, goal))
    return jobs


# --------------------------------------------------------------------------- rows


def _row(job: BatchJob, physics: bool, out_dir: Path, **kw) -> dict:
    row = {
        "scene": job.scene,
        "query": job.query,
        "status": None,
        "validated": None,
        "cost": None,
        "exit_code": None,
        "wall_s": None,
        "expansions": None,
        "rollouts": None,
        "batches": None,
        "rollouts_failed": {},
        "resumed": False,
        "message": "",
        "start": list(job.start),
        "goal": list(job.goal),
        "physics": physics,
        "scene_sha256": job.scene_sha256,
        "out": str(job.out(out_dir)),
    }
    row.update(kw)
    return row


def _row_from_plan(job: BatchJob, doc: dict, physics: bool, out_dir: Path, **kw) -> dict:
    stats = doc.get("stats", {})
    status = doc.get("status")
    return _row(
        job,
        physics,
        out_dir,
        status=status,
        validated=doc.get("validated"),
        cost=doc.get("cost"),
        exit_code=0 if status == "found" else 1,
        wall_s=stats.get("wall_s", {}).get("total"),
        expansions=stats.get("expansions"),
        rollouts=stats.get("rollouts"),
        batches=stats.get("batches"),
        rollouts_failed=dict(stats.get("rollouts_failed", {})),
        message=str(stats.get("reason", "")),
        **kw,
    )


def _resumed_row(job: BatchJob, physics: bool, out_dir: Path) -> dict | None:
    try:
        doc = json.loads((job.out(out_dir) / "plan.json").read_text(encoding="utf-8"))
        q = doc["query"]
        same = (
            doc["scene"]["sha256"] == job.scene_sha256
            and q["name"] == job.query
            and q["physics"] == physics
            and all(
                math.isclose(a, b, rel_tol=0, abs_tol=1e-9)
                for a, b in zip([*q["start"], *q["goal"]], [*job.start, *job.goal])
            )
            and len(q["start"]) == len(q["goal"]) == 3
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return _row_from_plan(job, doc, physics, out_dir, resumed=True) if same else None


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def write_summary(rows: list[dict], out_dir: Path, wall_s: float) -> tuple[Path, Path]:
    """summary.json (the rows as they are) and summary.csv (one column per failure
    reason, poses split into columns), both written atomically."""
    out_dir = Path(out_dir)
    counts = {
        "queries": len(rows),
        "found": sum(r["exit_code"] == 0 for r in rows),
        "not_found": sum(r["exit_code"] == 1 for r in rows),
        "crashed": sum(r["exit_code"] == "crashed" for r in rows),
        "timeout": sum(r["exit_code"] == "timeout" for r in rows),
        "resumed": sum(bool(r["resumed"]) for r in rows),
    }
    json_path = write_json(
        out_dir / "summary.json", {**counts, "wall_s": round(wall_s, 3), "rows": rows}
    )
    extra = sorted({k for r in rows for k in r["rollouts_failed"]} - set(FAILURE_REASONS))
    reasons = [*FAILURE_REASONS, *extra]
    head = [
        "scene",
        "query",
        "status",
        "validated",
        "cost",
        "exit_code",
        "wall_s",
        "expansions",
        "rollouts",
        "batches",
        *(f"failed_{k}" for k in reasons),
        "resumed",
        "message",
        *CSV_COLUMNS[1:],
        "physics",
        "scene_sha256",
        "out",
    ]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in rows:
        flat = {k: v for k, v in r.items() if k not in ("rollouts_failed", "start", "goal")}
        flat.update({f"failed_{k}": r["rollouts_failed"].get(k, 0) for k in reasons})
        flat.update(zip(CSV_COLUMNS[1:], [*r["start"], *r["goal"]]))
        w.writerow([_csv_value(flat[k]) for k in head])
    csv_path = out_dir / "summary.csv"
    with atomic_path(csv_path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
    return csv_path, json_path


# --------------------------------------------------------------------------- worker

# Worker-process state: the scenes' models, kept warm across queries (least recently
# used last out). Only ever touched inside a worker process.
_WORLDS: OrderedDict[tuple[str, str], Any] = OrderedDict()


def _worker_world(job: BatchJob, device: str, threads: int | None):
    from ..world import World

    key = (job.scene_sha256, job.scene_file)
    if key in _WORLDS:
        _WORLDS.move_to_end(key)
        return _WORLDS[key]
    scene = load_scene(job.scene_file)
    if scene.sha256 != job.scene_sha256:
        raise InputError(
            f"{job.scene_file}: expected the scene file as it was when the batch "
            "was prepared (it has changed since)"
        )
    world = World(scene, device=device, threads=threads)
    _WORLDS[key] = world
    while len(_WORLDS) > WORLD_CACHE_SIZE:
        _WORLDS.popitem(last=False)
    return world


def _worker_plan(world, job: BatchJob, out_dir: Path, opts: dict) -> dict:
    from ..cli.plan import run_plan

    def rad(p):
        return (p[0], p[1], math.radians(p[2]))

    x, y = job.start[:2]
    if not world.terrain.heightfield.contains(x, y):
        w, h = world.terrain.heightfield.size
        raise InputError(
            f"{job.scene_file}: query {job.query!r}: start: expected a pose "
            f"inside the map (0 <= x <= {w:g}, 0 <= y <= {h:g}), got [{x}, {y}]"
        )
    # The models do not depend on the start and goal: share them, swap the scene.
    query_world = copy.copy(world)
    query_world.scene = dataclasses.replace(world.scene, start=rad(job.start), goal=rad(job.goal))
    out = job.out(out_dir)
    run_plan(
        query_world, out, physics=opts["physics"], usd=opts["usd"], plot=opts["plot"], quiet=True
    )
    plan_path = out / "plan.json"
    doc = json.loads(plan_path.read_text(encoding="utf-8"))
    doc["query"] = job.identity(opts["physics"])  # last write: marks the query complete
    write_json(plan_path, doc)
    (out / "error.txt").unlink(missing_ok=True)
    return _row_from_plan(job, doc, opts["physics"], out_dir)


def _worker_main(conn, out_dir: str, opts: dict) -> None:
    """A worker's loop: receive a job, answer ("planning", i) once its World is ready,
    then ("done", i, row) or ("crashed", i, message); exit on None or a closed pipe."""
    # Ctrl-C goes to the whole process group; the parent decides how to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    out_path = Path(out_dir)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        index, job = msg
        key = (job.scene_sha256, job.scene_file)
        try:
            world = _worker_world(job, opts["device"], opts["threads"])
            conn.send(("planning", index))
            row = _worker_plan(world, job, out_path, opts)
            conn.send(("done", index, row))
        except Exception as e:
            _WORLDS.pop(key, None)  # its state may be half-updated; rebuild it next time
            # One line for the summary; error.txt keeps the whole traceback.
            message = " ".join(f"{type(e).__name__}: {e}".split())[:500]
            try:
                with atomic_path(job.out(out_path) / "error.txt") as tmp:
                    tmp.write_text(traceback.format_exc(), encoding="utf-8")
            except OSError:
                pass
            conn.send(("crashed", index, message))


# --------------------------------------------------------------------------- scheduler


class _Slot:
    """One worker process, its pipe, and the job it runs."""

    def __init__(self, ctx, out_dir: Path, opts: dict):
        self.ctx, self.out_dir, self.opts = ctx, out_dir, opts
        self.proc = None
        self.conn = None
        self.job: tuple[int, BatchJob] | None = None
        self.phase = ""
        self.deadline: float | None = None
        self.t_start = 0.0
        self.loaded: OrderedDict[tuple[str, str], None] = OrderedDict()

    def start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(
            target=_worker_main,
            args=(child, str(self.out_dir), self.opts),
            daemon=True,
            name="warp-rover-batch-worker",
        )
        self.proc.start()
        child.close()
        self.conn = parent
        self.loaded.clear()

    def send(self, index: int, job: BatchJob, limits: dict[str, float | None]) -> None:
        if self.proc is None or not self.proc.is_alive():
            self.start()
        try:
            self.conn.send((index, job))
        except OSError:  # the idle worker died since the check: start a fresh one
            self.kill()
            self.start()
            self.conn.send((index, job))
        self.job = (index, job)
        self.t_start = time.monotonic()
        key = (job.scene_sha256, job.scene_file)
        self.phase = PLANNING if key in self.loaded else LOADING
        self.set_deadline(limits)

    def set_deadline(self, limits: dict[str, float | None]) -> None:
        limit = limits[self.phase]
        self.deadline = None if limit is None else self.t_start + limit

    def kill(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.join(10)
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None
        self.loaded.clear()

    def close(self) -> None:
        if self.proc is not None and self.proc.is_alive() and self.job is None:
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.proc.join(5)
        if self.proc is not None and self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None


def _pick(pending: list[tuple[int, BatchJob]], loaded) -> int:
    """Index in ``pending`` of the first job whose scene this worker has loaded, else 0."""
    for i, (_, job) in enumerate(pending):
        if (job.scene_sha256, job.scene_file) in loaded:
            return i
    return 0


def _fmt_s(s: float) -> str:
    s = round(s)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class _Progress:
    def __init__(self, stream: TextIO | None, total: int, to_run: int, resumed: int):
        self.stream, self.total, self.to_run = stream, total, to_run
        self.done = resumed
        self.new = 0
        self.failed = 0
        self.t0 = time.monotonic()

    def say(self, text: str) -> None:
        if self.stream is not None:
            print(text, file=self.stream, flush=True)

    def record(self, row: dict) -> None:
        self.done += 1
        self.new += 1
        self.failed += row["exit_code"] != 0
        if self.stream is None:
            return
        left = self.to_run - self.new
        eta = (time.monotonic() - self.t0) / self.new * left
        what = row["status"] if row["exit_code"] not in ("crashed", "timeout") else row["exit_code"]
        wall = f", {row['wall_s']:.1f} s" if row["wall_s"] is not None else ""
        self.say(
            f"batch: {self.done}/{self.total} done, {self.failed} failed | "
            f"{row['scene']}/{row['query']}: {what}{wall} | ETA {_fmt_s(eta)}"
        )


def _dispatch(todo, rows, out_dir, opts, workers, limits, progress, on_row):
    ctx = multiprocessing.get_context("spawn")
    slots = [_Slot(ctx, out_dir, opts) for _ in range(workers)]
    pending = list(todo)

    def finish(slot: _Slot, row: dict) -> None:
        rows[slot.job[0]] = row
        slot.job, slot.deadline = None, None
        progress.record(row)
        on_row()

    def failed(slot: _Slot, code: str, message: str) -> None:
        _, job = slot.job
        finish(
            slot,
            _row(
                job,
                opts["physics"],
                out_dir,
                status=code,
                exit_code=code,
                wall_s=round(time.monotonic() - slot.t_start, 3),
                message=message,
            ),
        )

    try:
        while pending or any(s.job for s in slots):
            for s in slots:
                if s.job is None and pending:
                    index, job = pending.pop(_pick(pending, s.loaded))
                    s.send(index, job, limits)
            busy = [s for s in slots if s.job is not None]
            deadlines = [s.deadline for s in busy if s.deadline is not None]
            wait = max(0.0, min(deadlines) - time.monotonic()) if deadlines else None
            multiprocessing.connection.wait(
                [s.conn for s in busy] + [s.proc.sentinel for s in busy], wait
            )
            for s in busy:
                while s.job is not None and s.conn.poll():
                    try:
                        msg = s.conn.recv()
                    except (EOFError, OSError):
                        s.proc.join(5)
                        break
                    key = (s.job[1].scene_sha256, s.job[1].scene_file)
                    if msg[0] == "planning":
                        s.loaded[key] = None
                        s.loaded.move_to_end(key)
                        while len(s.loaded) > WORLD_CACHE_SIZE:
                            s.loaded.popitem(last=False)
                        s.phase, s.t_start = PLANNING, time.monotonic()
                        s.set_deadline(limits)
                    elif msg[0] == "done":
                        finish(s, msg[2])
                    else:
                        s.loaded.pop(key, None)
                        failed(s, "crashed", msg[2])
                if s.job is None:
                    continue
                if not s.proc.is_alive():
                    code = s.proc.exitcode
                    s.kill()
                    failed(s, "crashed", f"worker process died (exit code {code}) while {s.phase}")
                elif s.deadline is not None and time.monotonic() > s.deadline:
                    phase = s.phase
                    s.kill()
                    failed(
                        s,
                        "timeout",
                        f"{phase} took longer than {limits[phase]:g} s; "
                        "the worker was killed and replaced",
                    )
    finally:
        for s in slots:
            s.close()


def _validate_options(workers, timeout_s, load_timeout_s=None, label=lambda k: k) -> None:
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InputError(f"{label('workers')}: expected an integer >= 1, got {workers!r}")
    if timeout_s is not None and not (
        isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0
    ):
        raise InputError(f"{label('timeout')}: expected a number of seconds > 0, got {timeout_s!r}")
    if load_timeout_s is not None and not (
        isinstance(load_timeout_s, (int, float))
        and math.isfinite(load_timeout_s)
        and load_timeout_s > 0
    ):
        raise InputError(
            f"{label('load_timeout')}: expected a number of seconds > 0, got {load_timeout_s!r}"
        )


def run_jobs(
    jobs: list[BatchJob],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    timeout_s: float | None = None,
    load_timeout_s: float | None = 600.0,
    physics: bool = True,
    resume: bool = True,
    usd: bool = True,
    plot: bool = True,
    device: str = "cpu",
    progress: TextIO | str | None = "stderr",
) -> BatchResult:
    """Plan prepared jobs (see :func:`prepare_batch`) and write the summary.

    Args:
        workers: worker processes (default ``os.cpu_count()``, never more than the jobs
            to run). With more than one, each worker's simulator runs on 1 thread.
        timeout_s: wall-clock limit [s] on planning one query; None: no limit.
        load_timeout_s: wall-clock limit [s] on loading a scene's models in a worker
            (process start-up and kernel compilation included); None: no limit.
        resume: skip the queries whose plan.json is complete and matches.
        progress: a text stream for progress lines, "stderr" (the default), or None.
    """
    _validate_options(workers, timeout_s, load_timeout_s)
    stream = sys.stderr if progress == "stderr" else progress
    out_dir = Path(out_dir)
    t0 = time.monotonic()
    rows: list[dict | None] = [None] * len(jobs)
    todo = []
    for i, job in enumerate(jobs):
        row = _resumed_row(job, physics, out_dir) if resume else None
        if row is None:
            todo.append((i, job))
        else:
            rows[i] = row
    n = min(workers or os.cpu_count() or 1, len(todo))
    prog = _Progress(stream, len(jobs), len(todo), len(jobs) - len(todo))
    scene_count = len({j.scene for j in jobs})
    prog.say(
        f"batch: {len(jobs)} queries over {scene_count} scene(s), "
        f"{len(jobs) - len(todo)} resumed, {len(todo)} to plan on {n} worker(s) "
        f"-> {out_dir}"
    )
    opts = {
        "physics": physics,
        "usd": usd,
        "plot": plot,
        "device": device,
        "threads": 1 if n > 1 else None,
    }
    last_write = [0.0]

    def on_row():  # keep a partial summary on disk, at most every 2 s
        if time.monotonic() - last_write[0] > 2.0:
            write_summary([r for r in rows if r is not None], out_dir, time.monotonic() - t0)
            last_write[0] = time.monotonic()

    out_dir.mkdir(parents=True, exist_ok=True)
    if todo:
        try:
            limits = {LOADING: load_timeout_s, PLANNING: timeout_s}
            _dispatch(todo, rows, out_dir, opts, n, limits, prog, on_row)
        except BaseException:  # Ctrl-C: keep the summary of the queries that finished
            write_summary([r for r in rows if r is not None], out_dir, time.monotonic() - t0)
            raise
    done = [r for r in rows if r is not None]
    wall = time.monotonic() - t0
    csv_path, json_path = write_summary(done, out_dir, wall)
    bad = sum(r["exit_code"] != 0 for r in done)
    prog.say(
        f"batch: {len(done) - bad}/{len(done)} found a plan, {bad} did not "
        f"({wall:.1f} s) -> {csv_path}"
    )
    return BatchResult(done, wall, csv_path, json_path)


def run_batch(
    inputs,
    out_dir: str | Path,
    *,
    queries: str | Path | None = None,
    workers: int | None = None,
    timeout_s: float | None = None,
    load_timeout_s: float | None = 600.0,
    physics: bool = True,
    resume: bool = True,
    usd: bool = True,
    plot: bool = True,
    device: str = "cpu",
    progress: TextIO | str | None = "stderr",
) -> BatchResult:
    """Plan a batch: ``prepare_batch(inputs, queries=queries)``, then :func:`run_jobs`.

    Bad input raises :class:`~warp_rover.errors.InputError` before anything is written.
    """
    _validate_options(workers, timeout_s, load_timeout_s)
    jobs = prepare_batch(inputs, queries=queries)
    return run_jobs(
        jobs,
        out_dir,
        workers=workers,
        timeout_s=timeout_s,
        load_timeout_s=load_timeout_s,
        physics=physics,
        resume=resume,
        usd=usd,
        plot=plot,
        device=device,
        progress=progress,
    )


# --------------------------------------------------------------------------- command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``warp-rover batch`` and ``tools/batch_plan.py``."""
    p.add_argument("input", help="a folder of scene files, or one scene file or bundled name")
    p.add_argument(
        "--queries",
        default=None,
        help="CSV or JSON file of start/goal queries (poses x, y, heading_deg)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the CPU count)"
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="seconds to plan one query (default: no limit)",
    )
    p.add_argument(
        "--load-timeout",
        type=float,
        default=600.0,
        help="seconds for a worker to load a scene's models, kernel compilation included "
        "(default: 600)",
    )
    p.add_argument(
        "--physics",
        choices=("on", "off"),
        default="on",
        help="off: geometric-only ablation (still validated by simulation)",
    )
    p.add_argument("--device", default="cpu", help="Warp device: cpu or cuda")
    p.add_argument("--no-resume", action="store_true", help="plan every query again")
    p.add_argument("--no-usd", action="store_true", help="do not write the USD files")
    p.add_argument("--no-plot", action="store_true", help="do not draw the PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run_from_args(args: argparse.Namespace) -> int:
    """Run a batch from parsed :func:`add_arguments` options: exit code 0 when every query
    found a plan, 1 otherwise; bad input raises InputError."""
    _validate_options(
        args.workers, args.timeout, args.load_timeout, label=lambda k: "--" + k.replace("_", "-")
    )
    if args.device != "cpu":
        import warp as wp

        if not wp.is_cuda_available():
            raise InputError(
                f"--device: expected cpu here, no CUDA device is available ({args.device!r})"
            )
    try:
        result = run_batch(
            args.input,
            Path(args.out),
            queries=args.queries,
            workers=args.workers,
            timeout_s=args.timeout,
            load_timeout_s=args.load_timeout,
            physics=args.physics == "on",
            resume=not args.no_resume,
            usd=not args.no_usd,
            plot=not args.no_plot,
            device=args.device,
            progress=None if args.quiet else "stderr",
        )
    except KeyboardInterrupt:
        print(
            f"batch: interrupted; the finished queries are in {args.out}/summary.csv",
            file=sys.stderr,
        )
        return 130
    return result.exit_code
