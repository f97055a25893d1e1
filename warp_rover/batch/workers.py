"""The pool of worker processes that plans a batch: :func:`run_pool`.

Workers are long-lived ``spawn`` processes, each with a pipe of its own. A worker keeps
Warp's loaded kernels and its World cache (:mod:`warp_rover.batch.job`) across queries,
and a free worker is handed a query of a scene it has already loaded when there is one.
``concurrent.futures`` is not used on purpose: a ``ProcessPoolExecutor`` cannot kill the
one worker whose query hangs (cancel only stops queries that have not started), and
terminating its processes breaks the whole pool, losing every query in flight and every
warm cache. Here a query past its timeout, or a worker that dies (a segfault, the OOM
killer), costs that query only: the worker is killed and replaced, the others carry on.
An exception inside a worker is sent back and recorded as ``crashed``; the worker stays
up but forgets that scene's World.

A query has two phases, each with its own limit: loading its scene's models, which
happens only in a worker that has not loaded that scene yet (process start-up and, with a
cold Warp kernel cache, kernel compilation included), and planning (``run_plan``, writes
included). So the first query in a fresh worker gets the same planning time as the
others, and a cold compile does not time out.

Protocol, parent to worker: ``(index, job)``, or None to exit. Worker to parent:
``("planning", index)`` once the job's World is ready, then ``("done", index, row)`` or
``("crashed", index, message)``.

:func:`run_pool` is the whole interface: the rest of :mod:`warp_rover.batch` neither
knows about processes nor pipes, so another scheduler can replace this module.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import signal
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path

from .job import (
    WORLD_CACHE_SIZE,
    JobOptions,
    forget_world,
    load_world,
    plan_job,
    record_crash,
    scene_key,
)
from .queries import BatchJob
from .summary import row

__all__ = ["LOADING", "PLANNING", "run_pool"]

# A query's phases in a worker, each with its own time limit; they name the phase in a
# timeout's message.
LOADING, PLANNING = "loading the scene's models", "planning"


def run_pool(
    todo: Sequence[tuple[int, BatchJob]],
    out_dir: Path,
    options: JobOptions,
    *,
    workers: int,
    timeout_s: float | None,
    load_timeout_s: float | None,
    on_row: Callable[[int, dict], None],
) -> None:
    """Plan each ``(index, job)`` of ``todo`` in ``workers`` processes.

    Calls ``on_row(index, row)`` in this process as each query ends: its summary row
    from plan.json, or a ``crashed`` or ``timeout`` row. Returns when every query has
    ended; stops every worker on return and on an exception (Ctrl-C included).

    Args:
        timeout_s: wall-clock limit [s] on planning one query; None: no limit.
        load_timeout_s: wall-clock limit [s] on loading a scene's models in a worker;
            None: no limit.
    """
    limits = {LOADING: load_timeout_s, PLANNING: timeout_s}
    ctx = multiprocessing.get_context("spawn")
    slots = [_Slot(ctx, out_dir, options) for _ in range(workers)]
    pending = list(todo)

    def finish(slot: _Slot, result: dict) -> None:
        index = slot.job[0]
        slot.job, slot.deadline = None, None
        on_row(index, result)

    def failed(slot: _Slot, code: str, message: str) -> None:
        _, job = slot.job
        finish(
            slot,
            row(
                job,
                options.physics,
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
                    key = scene_key(s.job[1])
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


# --------------------------------------------------------------------------- worker


def _worker_main(conn, out_dir: str, options: JobOptions) -> None:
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
        try:
            world = load_world(job, options)
            conn.send(("planning", index))
            result = plan_job(world, job, out_path, options)
            conn.send(("done", index, result))
        except Exception as e:
            forget_world(job)
            # One line for the summary; error.txt keeps the whole traceback.
            conn.send(("crashed", index, record_crash(job, out_path, e)))


# --------------------------------------------------------------------------- parent side


class _Slot:
    """One worker process, its pipe, and the job it runs."""

    def __init__(self, ctx, out_dir: Path, options: JobOptions):
        self.ctx, self.out_dir, self.options = ctx, out_dir, options
        self.proc = None
        self.conn = None
        self.job: tuple[int, BatchJob] | None = None
        self.phase = ""
        self.deadline: float | None = None
        self.t_start = 0.0
        # The scenes the worker has loaded, as far as the parent knows (mirrors its cache).
        self.loaded: OrderedDict[tuple[str, str], None] = OrderedDict()

    def start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(
            target=_worker_main,
            args=(child, str(self.out_dir), self.options),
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
        self.phase = PLANNING if scene_key(job) in self.loaded else LOADING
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
        if scene_key(job) in loaded:
            return i
    return 0
