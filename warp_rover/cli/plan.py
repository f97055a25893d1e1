"""``warp-rover plan``: settle the rover at the start pose, plan, write plan.json, the USD
and plan.png.

plan.json is written first and each file atomically, so a failed write leaves the files
written before it whole, and no half-written one.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..io.atomic import write_json
from ..io.documents import plan_doc
from ..planning.search import Planner
from ..planning.segments import sample_segments
from ..sim.types import Trajectory, record_rate_hz
from .visuals import write_visuals

if TYPE_CHECKING:
    from ..world import World

__all__ = ["run_plan"]


def run_plan(
    world: World,
    out: Path,
    *,
    physics: bool = True,
    usda: bool = False,
    usd: bool = True,
    plot: bool = True,
    quiet: bool = False,
) -> int:
    """Plan from the scene's start to its goal and write the outputs in ``out``.

    Args:
        physics: False: the geometric-only ablation (the plan is still validated by
            simulation).
        usda: write text USD (trajectory.usda) instead of trajectory.usd.
        usd, plot: write the USD file and plan.png.
        quiet: no progress or summary line on stderr.

    Returns:
        The exit code: 0 when a plan was found, else 1.
    """
    start = world.settled_state(world.scene.start)
    planner = Planner(world, physics=physics, quiet=quiet)
    result = planner.run(start)
    doc = plan_doc(world.scene, result, record_rate_hz(world.scene.simulation))
    write_json(out / "plan.json", doc)
    traj = result.validation.trajectory if result.validation is not None else None
    nominal = sample_segments(result.segments, 0.1) if result.segments else None
    title = (
        f"{world.scene.name}: {result.status}, "
        f"{'validated' if result.validated else 'not validated'}, "
        f"cost {doc['cost'] if doc['cost'] is not None else float('nan'):.1f} s, "
        f"{result.stats.wall_s.total:.0f} s wall, physics {'on' if physics else 'off'}"
    )
    if traj is None:
        traj = Trajectory.at_rest(start)
    write_visuals(
        world,
        out,
        traj,
        nominal,
        usda=usda,
        usd=usd,
        plot=plot,
        edges=result.edges,
        title=title,
        quiet=quiet,
    )
    if not quiet:
        s = result.stats.as_dict()
        print(
            f"{world.scene.name}: {result.status}, validated {result.validated}, "
            f"cost {doc['cost']}, "
            f"goal error {doc['goal_error']['position_m']} m; {s['expansions']} expansions, "
            f"{s['rollouts']} rollouts in {s['batches']} batches, {s['wall_s']['total']:.1f} s "
            f"({s['wall_s']['physics']:.1f} s physics) -> {out}",
            file=sys.stderr,
        )
    return 0 if result.status == "found" else 1
