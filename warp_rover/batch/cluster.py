"""Batch planning on Dask distributed: :func:`connect` and :func:`run_cluster`.

Where the queries run: an embedded ``LocalCluster`` (``--workers N`` processes, one
thread each, each under a nanny), or an existing cluster started with ``dask scheduler``
and ``dask worker`` (``--scheduler tcp://HOST:8786`` or ``--scheduler-file``). Workers
need warp_rover installed, nothing else: each scene travels as a
:class:`~warp_rover.batch.bundle.SceneBundle` (one task per scene, which the scheduler
can recompute if the worker holding it dies), and each query returns its output files
to the client, which writes them (:mod:`~warp_rover.batch.outputs`).

What the client watches, from the workers' phase events (:data:`~warp_rover.batch.job.TOPIC`):

- **Time limits.** Loading a scene's models has its own limit (``load_timeout_s``:
  process start-up and a cold kernel compile included); planning stops itself at the
  planner's wall budget, and a query still running at twice that budget has its future
  cancelled and its worker restarted by the nanny: recorded ``timeout``.
- **Crashes.** A worker that dies mid-query (a segfault, the OOM killer, SIGKILL) is
  restarted by its nanny and the scheduler runs the query again elsewhere; the client
  counts the starts, and a query whose second run dies too (a third start, or the
  scheduler's ``KilledWorker``) is recorded ``crashed``. The other queries carry on.
- **No worker left.** With no worker connected for :data:`NO_WORKER_S`, the queries left
  are recorded ``crashed``.

The attempts are counted by the client, not by the scheduler's ``allowed-failures``
(which also counts queries that were only queued on the dead worker), so the rule is
the same on any cluster.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import queue
import re
import time
import uuid
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import InputError
from .bundle import SceneBundle, bundle_scene
from .job import TOPIC, JobOptions, plan_query, token
from .outputs import write_error, write_outputs
from .queries import BatchJob
from .summary import INVALID, row

__all__ = [
    "LOADING",
    "MAX_ATTEMPTS",
    "NO_WORKER_S",
    "PLANNING",
    "Connection",
    "connect",
    "run_cluster",
]

# A query's phases in a worker, each with its own time limit; they name the phase in a
# timeout's message.
LOADING, PLANNING = "loading the scene's models", "planning"
#: Runs of a query before a worker death is final: the first and one retry.
MAX_ATTEMPTS = 2
#: Seconds without any worker before the queries left are recorded as crashed.
NO_WORKER_S = 120.0
_POLL_S = 0.2
_RESTART_TIMEOUT_S = 120.0
_ADDRESS = re.compile(r"(tcp|tls|inproc|ucx|ws|wss)://\S+")


@dataclasses.dataclass
class Connection:
    """A Dask client, the LocalCluster it started (None for an existing cluster), and the
    workers it found."""

    client: object
    cluster: object | None
    worker_count: int
    address: str

    def close(self) -> None:
        """Disconnect, and stop the embedded cluster."""
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def _quiet_logs(level=logging.CRITICAL) -> None:
    # Worker restarts and task failures are reported per query in the summary; the
    # scheduler's and nanny's own log lines would only repeat them on stderr.
    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "bokeh"):
        logging.getLogger(name).setLevel(level)


def connect(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_file: str | Path | None = None,
    wait_s: float = 60.0,
) -> Connection:
    """Start an embedded LocalCluster of ``workers`` processes (one thread each), or
    connect to an existing scheduler by address or scheduler file.

    Raises:
        InputError: naming ``--scheduler`` or ``--scheduler-file``: a malformed address,
            a missing file, a scheduler that does not answer, or one without any worker
            within ``wait_s`` [s].
    """
    import dask
    from distributed import Client, LocalCluster

    _quiet_logs()
    if scheduler is not None or scheduler_file is not None:
        if scheduler is not None:
            what, value = "--scheduler", scheduler
            if not _ADDRESS.fullmatch(scheduler):
                raise InputError(
                    f"--scheduler: expected a Dask scheduler address like tcp://HOST:8786, "
                    f"got {scheduler!r}"
                )
            kw = {"address": scheduler}
        else:
            what, value = "--scheduler-file", str(scheduler_file)
            if not Path(scheduler_file).is_file():
                raise InputError(
                    f"--scheduler-file: expected the JSON file written by "
                    f"'dask scheduler --scheduler-file', got {value!r} (no such file)"
                )
            kw = {"scheduler_file": str(scheduler_file)}
        try:
            client = Client(timeout=f"{wait_s}s", **kw)
        except (OSError, TimeoutError, ValueError) as e:
            raise InputError(
                f"{what}: expected a reachable Dask scheduler at {value} ({e})"
            ) from None
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except (TimeoutError, OSError):
            client.close()
            raise InputError(
                f"{what}: expected a scheduler with at least one worker within {wait_s:g} s "
                f"({value})"
            ) from None
        count = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        return Connection(client, None, max(1, count), client.scheduler.address)

    n = workers or os.cpu_count() or 1
    with dask.config.set(
        {
            # Hold queued queries on the scheduler, one per worker thread, so a worker
            # only ever has the query it runs (and a dying one takes no others with it).
            "distributed.scheduler.worker-saturation": 1.0,
            # The client counts a query's runs itself (MAX_ATTEMPTS).
            "distributed.scheduler.allowed-failures": 10,
            # Warp and the simulator need no Dask-managed memory spilling; a big
            # terrain must not pause a worker.
            "distributed.worker.memory.target": False,
            "distributed.worker.memory.spill": False,
            "distributed.worker.memory.pause": False,
        }
    ):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # The scheduler's HTTP routes (health, metrics) would take port 8787, which
            # another cluster's dashboard may hold: any free port will do.
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,
        )
        client = Client(cluster)
    return Connection(client, cluster, n, cluster.scheduler_address)


@dataclasses.dataclass
class _Query:
    index: int
    job: BatchJob
    bundle: object  # the future of the scene's bundle task
    limit_s: float | None  # planning limit: 2 x the planner's wall budget
    future: object = None
    attempts: int = 0
    phase: str | None = None
    t_phase: float = 0.0
    t_first: float | None = None
    worker: str | None = None
    done: bool = False


def _hold(bundle: SceneBundle) -> SceneBundle:
    """A task whose result is the bundle: workers fetch it from each other, and the
    scheduler can recompute it from the graph if the worker holding it dies."""
    return bundle


def _exit_now() -> None:  # pragma: no cover - runs in the worker it kills
    os._exit(1)


def run_cluster(
    todo: Sequence[tuple[int, BatchJob]],
    out_dir: Path,
    options: JobOptions,
    conn: Connection,
    *,
    load_timeout_s: float | None,
    on_row: Callable[[int, dict], None],
    say: Callable[[str], None] = lambda text: None,
) -> None:
    """Plan each ``(index, job)`` of ``todo`` on the cluster of ``conn``.

    Calls ``on_row(index, row)`` in this process as each query ends (after its outputs
    are written under ``out_dir``): its summary row from plan.json, or a ``crashed`` or
    ``timeout`` row. Returns when every query has ended; on an exception (Ctrl-C
    included) cancels the queries left.

    Args:
        load_timeout_s: wall-clock limit [s] on loading a scene's models in a worker;
            None: no limit.
    """
    from distributed import KilledWorker, wait

    client = conn.client
    events: queue.SimpleQueue = queue.SimpleQueue()
    client.subscribe_topic(TOPIC, events.put)
    physics = options.physics
    queries: dict[str, _Query] = {}

    def finish(q: _Query, result: dict) -> None:
        q.done = True
        if q.future is not None:
            # Let the worker drop the result now: a worker that dies while still holding
            # it would otherwise make the scheduler plan the query again.
            q.future.release()
        q.future = None
        result.setdefault("attempts", q.attempts)
        on_row(q.index, result)

    def failed(q: _Query, code: str, message: str) -> None:
        wall = None if q.t_first is None else round(time.monotonic() - q.t_first, 3)
        finish(
            q,
            row(
                q.job,
                physics,
                out_dir,
                status=code,
                exit_code=code,
                wall_s=wall,
                message=message,
                attempts=q.attempts,
            ),
        )

    def submit(q: _Query) -> None:
        q.phase, q.worker = None, None
        q.future = client.submit(
            plan_query,
            q.bundle,
            q.job,
            options,
            key=f"warp-rover-query-{uuid.uuid4().hex}",
            pure=False,
            priority=-q.index,
        )

    def stop(q: _Query) -> None:
        """Cancel ``q`` and restart the worker running it (the nanny starts a new one)."""
        fut, worker = q.future, q.worker
        q.future = None
        if fut is not None:
            fut.cancel()
            fut.release()
        if worker is None:
            return
        status = {}
        with contextlib.suppress(Exception):
            status = client.restart_workers(
                [worker], timeout=_RESTART_TIMEOUT_S, raise_for_error=False
            )
        if status.get(worker) not in ("OK", "removed"):  # no nanny: stop it at least
            with contextlib.suppress(Exception):
                client.run(_exit_now, workers=[worker], wait=False)
            say(f"batch: worker {worker} did not restart ({status.get(worker, 'error')})")

    # One bundle task per scene; a scene that no longer loads fails its queries here.
    bundles: dict[tuple[str, str], tuple[object, SceneBundle] | InputError] = {}
    for _, job in todo:
        key = (job.scene_file, job.scene_sha256)
        if key in bundles:
            continue
        try:
            b = bundle_scene(job)
        except InputError as e:
            bundles[key] = e
            continue
        with warnings.catch_warnings():
            # A large DEM in the graph is intended: it is what makes the task recomputable.
            warnings.simplefilter("ignore", UserWarning)
            fut = client.submit(_hold, b, key=f"warp-rover-scene-{uuid.uuid4().hex}", pure=False)
        bundles[key] = (fut, b)

    for index, job in todo:
        entry = bundles[(job.scene_file, job.scene_sha256)]
        q = _Query(index, job, None, None)
        queries[token(job)] = q
        if isinstance(entry, InputError):  # the scene changed, or a data file went away
            failed(q, INVALID, str(entry))
            continue
        fut, b = entry
        budget = options.wall_budget_s or b.scene.planner.max_wall_s
        q.bundle = fut
        q.limit_s = 2.0 * budget if math.isfinite(budget) else None
        submit(q)

    no_worker_since: float | None = None
    last_check = 0.0
    try:
        while True:
            live = [q for q in queries.values() if not q.done]
            if not live:
                break
            futures = [q.future for q in live if q.future is not None]
            by_key = {q.future.key: q for q in live if q.future is not None}
            done = set()
            if not futures:
                time.sleep(_POLL_S)
            else:
                with contextlib.suppress(TimeoutError):
                    done = wait(futures, timeout=_POLL_S, return_when="FIRST_COMPLETED").done
            now = time.monotonic()

            while not events.empty():
                _, msg = events.get()
                if not isinstance(msg, dict) or msg.get("batch") != options.batch_id:
                    continue
                q = queries.get(msg.get("query"))
                if q is None or q.done or q.future is None:
                    continue
                if msg.get("event") == "start":
                    q.attempts += 1
                    q.phase, q.t_phase, q.worker = LOADING, now, msg.get("worker")
                    if q.t_first is None:
                        q.t_first = now
                    if q.attempts > MAX_ATTEMPTS:
                        # The scheduler started it a third time: stop that run too (a
                        # cancelled task would otherwise run on to its end).
                        stop(q)
                        q.attempts = MAX_ATTEMPTS
                        failed(
                            q,
                            "crashed",
                            f"the worker died while running this query, {MAX_ATTEMPTS} times "
                            "(retried once)",
                        )
                elif msg.get("event") == "planning":
                    q.phase, q.t_phase = PLANNING, now

            for fut in done:
                q = by_key.get(fut.key)
                if q is None or q.done or q.future is not fut:
                    continue
                if fut.status == "finished":
                    result = fut.result()
                    if "invalid" in result:
                        failed(q, INVALID, result["invalid"])
                    elif "files" in result:
                        try:
                            r = write_outputs(
                                q.job, result["files"], out_dir, physics, attempts=q.attempts
                            )
                        except (ValueError, KeyError) as e:
                            failed(q, "crashed", f"no valid plan.json came back ({e})")
                        else:
                            finish(q, r)
                    else:
                        write_error(q.job, out_dir, result.get("traceback", ""))
                        failed(q, "crashed", result.get("error", "unknown error"))
                elif fut.status == "error":
                    exc = fut.exception()
                    if isinstance(exc, KilledWorker) and q.attempts < MAX_ATTEMPTS:
                        fut.release()
                        submit(q)  # the scheduler gave up before our retry: run it again
                    elif isinstance(exc, KilledWorker):
                        failed(
                            q,
                            "crashed",
                            f"the worker died while running this query, {q.attempts} times "
                            "(retried once)",
                        )
                    else:
                        failed(q, "crashed", " ".join(f"{type(exc).__name__}: {exc}".split())[:500])
                else:  # cancelled by someone else (the cluster was shut down)
                    failed(q, "crashed", f"the query's task was {fut.status} by the cluster")

            for q in queries.values():
                if q.done or q.future is None or q.phase is None:
                    continue
                limit = load_timeout_s if q.phase == LOADING else q.limit_s
                if limit is not None and now - q.t_phase > limit:
                    phase = q.phase
                    why = " (twice the planner's wall budget)" if phase == PLANNING else ""
                    stop(q)
                    failed(
                        q,
                        "timeout",
                        f"{phase} took longer than {limit:g} s{why}; the worker was restarted",
                    )

            if now - last_check > 2.0:
                last_check = now
                count = len(client.scheduler_info(n_workers=-1).get("workers", {}))
                if count:
                    no_worker_since = None
                elif no_worker_since is None:
                    no_worker_since = now
                elif now - no_worker_since > NO_WORKER_S:
                    for q in queries.values():
                        if not q.done:
                            if q.future is not None:
                                q.future.cancel()
                            failed(q, "crashed", f"no Dask worker for {NO_WORKER_S:g} s")
    finally:
        for q in queries.values():
            if q.future is not None:
                with contextlib.suppress(Exception):
                    q.future.cancel()
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(TOPIC)
