"""The visual outputs of ``plan`` and ``simulate``: trajectory.usd(a), plan.png and
simulate.png.

USD is always possible (usd-core is a dependency); the PNGs need matplotlib, an extra,
and are skipped with a note on stderr when it is missing.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..sim.types import Trajectory, record_rate_hz
from ..vehicle.model import BODY_NAMES
from ..vehicle.quat import roll_pitch

if TYPE_CHECKING:
    from ..planning import EdgeRecord
    from ..world import World

__all__ = ["stage_layer_data", "write_simulation_plot", "write_visuals"]


def stage_layer_data(world: World) -> dict:
    """The USD stages' ``customLayerData``: the scene's name and the terrain's datum keys
    (``height_datum_m``, and ``source_origin_m`` / ``source_crs`` when known)."""
    return {"scene": world.scene.name, **world.terrain.heightfield.datum.as_dict()}


def write_simulation_plot(path: Path, traj: Trajectory, title: str) -> None:
    """simulate.png: speed [m/s], wheel slip, roll and pitch over time [s] of ``traj``."""
    try:
        from ..io.plot import plot_simulation
    except ImportError as e:  # pragma: no cover - matplotlib is an extra
        print(f"warp-rover: {e}; skipping {path.name}", file=sys.stderr)
        return
    try:
        roll, pitch = roll_pitch(traj.body_pose[:, 0, 3:])
        plot_simulation(
            path,
            t=traj.t,
            speed=np.linalg.norm(traj.velocity, axis=1),
            wheel_slip=traj.wheel_slip,
            roll=roll,
            pitch=pitch,
            title=title,
        )
    except ImportError as e:
        print(f"warp-rover: {e}; skipping {path.name}", file=sys.stderr)


def _lift(world: World, xy: np.ndarray, dz: float) -> np.ndarray:
    """Points (n, 2) [m] on the terrain surface, raised by ``dz`` [m]: shape (n, 3)."""
    z, _ = world.terrain.heightfield.height_at(xy[:, 0], xy[:, 1])
    return np.column_stack([xy[:, 0], xy[:, 1], z + dz])


def write_visuals(
    world: World,
    out: Path,
    traj: Trajectory,
    nominal: np.ndarray | None,
    *,
    usda: bool = False,
    usd: bool = True,
    plot: bool = True,
    edges: list[EdgeRecord] | None = None,
    title: str = "",
    quiet: bool = False,
) -> None:
    """trajectory.usd(a) and plan.png in ``out``.

    Args:
        traj: the executed trajectory (the chassis is drawn from it).
        nominal: the nominal path's samples (n, >= 2) [m], x and y first, or None.
        edges: the explored edges, each with ``path`` (n, 2) [m] and ``outcome``.
    """
    t = world.terrain
    grid = t.display_grid() if (usd and len(traj) >= 1) or plot else None
    if usd and len(traj) >= 1:
        from ..io.usd import write_usd

        nominal_xyz = (
            _lift(world, nominal[:, :2], 0.05) if nominal is not None and len(nominal) > 1 else None
        )
        executed = traj.body_pose[:, 0, :3] if len(traj) > 1 else None
        explored = None
        if edges:
            explored = [(_lift(world, e.path, 0.08), e.outcome) for e in edges if len(e.path) > 1]
        write_usd(
            out / ("trajectory.usda" if usda else "trajectory.usd"),
            heights=grid.heights,
            spacing=grid.spacing,
            mu=grid.mu,
            rate_hz=record_rate_hz(world.scene.simulation),
            body_names=list(BODY_NAMES),
            body_shapes=world.vehicle.body_shapes(),
            body_pose=traj.body_pose,
            nominal_path=nominal_xyz,
            executed_path=executed,
            explored_edges=explored,
            usda=usda,
            layer_data=stage_layer_data(world),
        )
    if plot:
        try:
            from ..io.plot import plot_plan

            s = world.scene
            plot_plan(
                out / "plan.png",
                heights=grid.heights,
                spacing=grid.spacing,
                mu=grid.mu,
                keep_out_mask=grid.keep_out,
                edges=[(e.path, e.outcome) for e in (edges or [])],
                executed_xy=traj.body_pose[:, 0, :2] if len(traj) else None,
                start=s.start,
                goal=s.goal,
                goal_tolerance_m=s.goal_tolerance[0],
                title=title,
            )
        except ImportError as e:
            print(f"warp-rover: {e}; plan.json and the USD are still written", file=sys.stderr)
