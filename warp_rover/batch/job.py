"""One batch query, planned inside a worker process: the scene's models, kept warm across
queries, then ``run_plan`` and the completion mark.

This is what a worker does, whoever schedules it (:mod:`warp_rover.batch.workers`
today). A worker keeps a small cache of :class:`~warp_rover.world.World` objects, keyed
by the scene file's sha256 and path, so a query of a scene it has loaded before skips
building the models. An exception leaves that scene's World out of the cache: its state
may be half-updated.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import traceback
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..io.atomic import atomic_path, write_json
from ..scene import load_scene
from .queries import BatchJob
from .summary import row_from_plan

if TYPE_CHECKING:
    from ..world import World

__all__ = [
    "WORLD_CACHE_SIZE",
    "JobOptions",
    "forget_world",
    "load_world",
    "plan_job",
    "record_crash",
    "scene_key",
]

#: Worlds a worker keeps loaded; each holds a whole terrain model, so keep this small.
WORLD_CACHE_SIZE = 2


@dataclasses.dataclass(frozen=True)
class JobOptions:
    """How every query of a batch is planned (picklable: sent to each worker).

    Attributes:
        physics: plan with physics rollouts (False: the geometric-only ablation).
        usd, plot: also write trajectory.usd and plan.png.
        device: Warp device.
        threads: host threads of each simulator (None: the scene's setting).
    """

    physics: bool = True
    usd: bool = True
    plot: bool = True
    device: str = "cpu"
    threads: int | None = None


# Worker-process state: the scenes' models, kept warm across queries (least recently
# used last out). Only ever touched inside a worker process.
_WORLDS: OrderedDict[tuple[str, str], World] = OrderedDict()


def scene_key(job: BatchJob) -> tuple[str, str]:
    """The key of a job's scene in a worker's World cache: (sha256, file)."""
    return (job.scene_sha256, job.scene_file)


def load_world(job: BatchJob, options: JobOptions) -> World:
    """The World of ``job``'s scene: from the cache, or built (and cached).

    Raises:
        InputError: the scene file changed since the batch was prepared.
        SceneError: the scene file no longer loads.
    """
    from ..world import World

    key = scene_key(job)
    if key in _WORLDS:
        _WORLDS.move_to_end(key)
        return _WORLDS[key]
    scene = load_scene(job.scene_file)
    if scene.sha256 != job.scene_sha256:
        raise InputError(
            f"{job.scene_file}: expected the scene file as it was when the batch "
            "was prepared (it has changed since)"
        )
    world = World(scene, device=options.device, threads=options.threads)
    _WORLDS[key] = world
    while len(_WORLDS) > WORLD_CACHE_SIZE:
        _WORLDS.popitem(last=False)
    return world


def forget_world(job: BatchJob) -> None:
    """Drop ``job``'s scene from the cache (after an exception: rebuild it next time)."""
    _WORLDS.pop(scene_key(job), None)


def plan_job(world: World, job: BatchJob, out_dir: Path, options: JobOptions) -> dict:
    """Plan ``job`` on ``world`` with the job's start and goal; write its outputs under
    ``job.out(out_dir)``, then the ``query`` block of plan.json; return its summary row.

    Raises:
        InputError: the start lies outside the map.
    """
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
        query_world,
        out,
        physics=options.physics,
        usd=options.usd,
        plot=options.plot,
        quiet=True,
    )
    plan_path = out / "plan.json"
    doc = json.loads(plan_path.read_text(encoding="utf-8"))
    doc["query"] = job.identity(options.physics)  # last write: marks the query complete
    write_json(plan_path, doc)
    (out / "error.txt").unlink(missing_ok=True)
    return row_from_plan(job, doc, options.physics, out_dir)


def record_crash(job: BatchJob, out_dir: Path, exc: BaseException) -> str:
    """Write the traceback of ``exc`` (the exception being handled) to the query's
    error.txt, best effort, and return the one-line message for its summary row."""
    message = " ".join(f"{type(exc).__name__}: {exc}".split())[:500]
    try:
        with atomic_path(job.out(out_dir) / "error.txt") as tmp:
            tmp.write_text(traceback.format_exc(), encoding="utf-8")
    except OSError:
        pass
    return message
