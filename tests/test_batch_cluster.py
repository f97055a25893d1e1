"""Batch planning on a real Dask cluster (``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1) whose workers are SIGKILLed mid-query, and resume after a batch
interrupted by Ctrl-C. Both run ``warp-rover batch`` in a process of its own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from warp_rover.batch import CSV_COLUMNS, run_batch
from warp_rover.batch.job import TOPIC

BATCH = [sys.executable, "-c", "import sys; from warp_rover.cli import main; sys.exit(main())"]
DASK = str(Path(sys.executable).with_name("dask"))

# A 12 x 8 m DEM (0.5 m cells, a gentle tilt), so the scene has a data file to ship.
SCENE = """\
name = "cluster-dem"

[terrain]
source = "dem"
spacing = 0.1
  [terrain.dem]
  path = "ground.npy"

[start]
pose = [2.0, 4.0, 0.0]
[goal]
pose = [8.0, 4.0, 0.0]
tolerance = [0.6, 25.0]

[planner]
max_wall_s = 60.0
primitive_length = 2.0

[simulation]
settle_s = 0.2
"""


def write_scene(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    r, c = np.mgrid[0:17, 0:25]
    np.save(folder / "ground.npy", 0.01 * c + 0.005 * r)
    (folder / "ground.json").write_text(json.dumps({"cell_size_m": 0.5}))
    path = folder / "scene.toml"
    path.write_text(SCENE, encoding="utf-8")
    return path


def write_queries(folder: Path, n: int) -> Path:
    lines = [",".join(CSV_COLUMNS)]
    for k in range(n):
        y = 3.0 + 0.4 * k
        lines.append(f"q{k},2.0,{y:.1f},0,8.0,{y:.1f},0")
    path = folder / "queries.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM the process group started with ``proc`` (it is its leader), then SIGKILL."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(15)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(15)


def wait_for(predicate, timeout: float, what: str):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


@pytest.mark.slow
def test_real_cluster_survives_workers_killed_mid_query(tmp_path):
    """A batch of six DEM queries on a scheduler and two workers started by hand: the
    worker planning q1 is SIGKILLed (its nanny restarts it) and q1 is planned again and
    found; the worker planning q3 is killed, then the one planning its retry too, and q3
    is recorded crashed after two runs. The DEM is deleted once planning has begun, so
    the retries load it from what the client shipped. Every query has exactly one
    summary row and one progress line, its folder only its own files (no temporary
    file), and the other queries are found on their first run."""
    from distributed import Client

    scenes = tmp_path / "scenes"
    scene = write_scene(scenes)
    queries = write_queries(scenes, 6)
    sched_file = tmp_path / "scheduler.json"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs: list[subprocess.Popen] = []
    files = []

    def start(name: str, args: list[str]) -> subprocess.Popen:
        log = open(logs / f"{name}.log", "w")
        files.append(log)
        p = subprocess.Popen(
            args, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path, start_new_session=True
        )
        procs.append(p)
        return p

    client = None
    try:
        start(
            "scheduler",
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
        )  # fmt: skip
        wait_for(sched_file.is_file, 60, "the scheduler file")
        for k in range(2):
            start(
                f"worker{k}",
                [DASK, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{k}"],
            )  # fmt: skip
        client = Client(scheduler_file=str(sched_file), timeout="30s")
        client.wait_for_workers(2, timeout=60)

        out = tmp_path / "out"
        batch = subprocess.Popen(
            [*BATCH, "batch", str(scene), "--queries", str(queries), "--out", str(out),
             "--scheduler-file", str(sched_file), "--no-plot"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        )  # fmt: skip
        procs.append(batch)

        def planning(query: str, seen: set[int]):
            """The pid of a worker planning ``query`` that was not killed yet."""
            for _, msg in client.get_events(TOPIC):
                if msg["query"] == f"scene/{query}" and msg["event"] == "planning":
                    if msg["pid"] not in seen:
                        return msg["pid"]
            return None

        killed: set[int] = set()
        for query, times in (("q1", 1), ("q3", 2)):
            for _ in range(times):
                pid = wait_for(lambda q=query: planning(q, killed), 120, f"{query} planning")
                if query == "q1" and not killed:
                    (scenes / "ground.npy").unlink()  # from here on, workers use their copy
                time.sleep(0.3)  # well inside the query (about 2 s of planning)
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)

        _, stderr = batch.communicate(timeout=300)
        assert batch.returncode == 1, stderr  # q3 crashed
        summary = json.loads((out / "summary.json").read_text())
        rows = {r["query"]: r for r in summary["rows"]}
        assert sorted(rows) == [f"q{k}" for k in range(6)] and len(summary["rows"]) == 6
        assert rows["q3"]["exit_code"] == rows["q3"]["status"] == "crashed", rows["q3"]
        assert rows["q3"]["attempts"] == 2 and "2 times (retried once)" in rows["q3"]["message"]
        assert (rows["q1"]["status"], rows["q1"]["attempts"]) == ("found", 2), rows["q1"]
        for k in (0, 2, 4, 5):
            assert (rows[f"q{k}"]["status"], rows[f"q{k}"]["attempts"]) == ("found", 1)
        for k in range(6):
            assert stderr.count(f"scene/q{k}:") == 1, stderr
            folder = out / "scene" / f"q{k}"
            names = sorted(p.name for p in folder.iterdir()) if folder.exists() else []
            if k == 3:
                assert names == []
                continue
            assert names == ["plan.json", "trajectory.usd"], names
            doc = json.loads((folder / "plan.json").read_text())
            assert doc["query"]["name"] == f"q{k}" and doc["status"] == "found"
        assert not [p for p in out.rglob(".*")], list(out.rglob(".*"))
    finally:
        if client is not None:
            client.close()
        for p in reversed(procs):
            stop_group(p)
        for f in files:
            f.close()


def test_resume_after_interrupted_batch(tmp_path):
    """A batch of four physics-on queries on one local worker, interrupted by SIGINT once
    the first query's plan.json is written, exits 130 with the finished queries in
    summary.csv and no temporary file; run again, it resumes those and plans only the
    others, so every query ends found with one row."""
    scenes = tmp_path / "scenes"
    scene = write_scene(scenes)
    queries = write_queries(scenes, 4)
    out = tmp_path / "out"
    batch = subprocess.Popen(
        [*BATCH, "batch", str(scene), "--queries", str(queries), "--out", str(out),
         "--workers", "1", "--no-plot", "--no-usd"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        wait_for(lambda: (out / "scene" / "q0" / "plan.json").is_file(), 180, "q0's plan.json")
        batch.send_signal(signal.SIGINT)
        _, stderr = batch.communicate(timeout=120)
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait(10)
    assert batch.returncode == 130, stderr
    first = json.loads((out / "summary.json").read_text())
    done = {r["query"] for r in first["rows"]}
    assert "q0" in done and len(done) < 4, done
    assert not [p for p in out.rglob(".*")]

    again = run_batch(scene, out, queries=queries, workers=1, usd=False, plot=False, progress=None)
    assert [r["query"] for r in again.rows] == ["q0", "q1", "q2", "q3"]
    assert {r["query"] for r in again.rows if r["resumed"]} == done
    assert all(r["status"] == "found" for r in again.rows), again.rows
