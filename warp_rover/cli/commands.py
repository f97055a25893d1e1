"""The ``simulate`` and ``plan`` jobs behind the CLI: run, then write every output.

Everything is computed before the first file is written, and each file is written
atomically, so a failed job leaves no half-written output.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..io.atomic import write_json
from ..io.documents import controls_doc, trajectory_doc
from ..kernels.types import Outcome
from ..planning.rollout import edge_spec
from ..planning.segments import Edge, Segment, path_segments, sample_segments, segment_end
from ..sim.types import RolloutSpec, Trajectory, record_rate_hz
from ..vehicle.model import BODY_NAMES
from ..vehicle.quat import roll_pitch

if TYPE_CHECKING:
    from ..world import World

__all__ = ["Program", "parse_program", "run_plan", "run_simulate", "write_visuals"]


@dataclass
class Program:
    kind: str  # "hold" | "drive" | "path"
    text: str
    drive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    waypoints: list | None = None


def parse_program(text: str) -> Program:
    """``hold``, ``drive:V,OMEGA,SECONDS`` or ``path:FILE`` (JSON [[x, y, heading_deg], ...]
    or {"waypoints": [...]})."""
    if text == "hold":
        return Program("hold", text)
    if text.startswith("drive:"):
        parts = text[6:].split(",")
        try:
            v, om, sec = (float(x) for x in parts)
        except ValueError:
            raise InputError(
                f"--program: expected drive:V,OMEGA,SECONDS (three numbers), got {text!r}"
            ) from None
        if (
            not all(math.isfinite(x) for x in (v, om, sec))
            or sec <= 0
            or abs(v) > 10
            or abs(om) > 5
        ):
            raise InputError(
                f"--program: expected |V| <= 10 m/s, |OMEGA| <= 5 rad/s, SECONDS > 0, got {text!r}"
            )
        return Program("drive", text, drive=(v, om, sec))
    if text.startswith("path:"):
        f = Path(text[5:])
        try:
            data = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise InputError(
                f"{f}: expected a readable JSON list of [x, y, heading_deg]: {e}"
            ) from None
        pts = data.get("waypoints") if isinstance(data, dict) else data
        ok = (
            isinstance(pts, list)
            and pts
            and all(
                isinstance(p, list)
                and len(p) == 3
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in p)
                for p in pts
            )
        )
        if not ok:
            raise InputError(f"{f}: waypoints: expected a non-empty list of [x, y, heading_deg]")
        return Program("path", text, waypoints=[(p[0], p[1], math.radians(p[2])) for p in pts])
    raise InputError(f"--program: expected hold, drive:V,OMEGA,SECONDS or path:FILE, got {text!r}")


def _path_segments(world: World, start_pose, waypoints) -> list[Segment]:
    """Shortest CSC Dubins paths through the waypoints, chained from the start pose."""
    from ..planning.dubins import dubins_shortest

    segs: list[Segment] = []
    cur = tuple(start_pose)
    r = world.scene.planner.min_turn_radius
    for waypoint in waypoints:
        segs.extend(path_segments(cur, dubins_shortest(cur, tuple(waypoint), r, csc_only=True)))
        cur = segment_end(segs[-1]) if segs else cur
    return segs


def _check_inside(world, poses, what: str):
    inside = world.terrain.heightfield.contains(poses[:, 0], poses[:, 1], margin=0.5)
    if not np.all(inside):
        raise InputError(f"{world.scene.file}: {what}: expected a motion that stays inside the map")


def run_simulate(
    world,
    program: Program,
    out: Path,
    *,
    duration: float | None,
    usda: bool = False,
    usd: bool = True,
    plot: bool = True,
    quiet=False,
) -> int:
    """Settle the rover at the start pose, run the program, write the outputs."""
    scene = world.scene
    start = world.settled_state(scene.start)
    tip = world.vehicle.static_tip_angle_deg() + 5.0
    segments: list[Segment] = []
    if program.kind == "hold":
        dur = duration if duration is not None else 5.0
        spec = RolloutSpec(
            start, "hold", dur, world.footprint_corridor(scene.start, 1.0), tilt_limit_deg=tip
        )
    elif program.kind == "drive":
        v, om, sec = program.drive
        dur = duration if duration is not None else sec + 2.0
        corr = world.drive_corridor(start.pose, v, om, min(sec, dur))
        spec = RolloutSpec(start, "drive", dur, corr, drive=(v, om, sec), tilt_limit_deg=tip)
        cruise = np.linspace(0, min(sec, dur), 20)
        _check_inside(
            world,
            np.stack(
                [
                    start.pose[0] + v * cruise * np.cos(start.pose[2] + om * cruise),
                    start.pose[1] + v * cruise * np.sin(start.pose[2] + om * cruise),
                ],
                -1,
            ),
            "--program",
        )
    else:
        segments = _path_segments(world, start.pose, program.waypoints)
        if not segments:
            raise InputError("--program: the path has no length")
        _check_inside(world, sample_segments(segments, 0.5), "--program path")
        spec = edge_spec(world, Edge(start, segments), slack_s=2.0)
        spec.tilt_limit_deg = tip
        spec.check_contact = False
        if duration is not None:
            spec.duration = duration
        dur = spec.duration
    if not math.isfinite(dur) or dur <= 0 or dur > 3600:
        raise InputError(f"--duration: expected 0 < S <= 3600, got {dur}")
    res = world.simulator.run([spec])[0]
    rate = record_rate_hz(scene.simulation)
    doc = {
        "scene": scene.name,
        "program": program.text,
        "trajectory": trajectory_doc(res.trajectory, rate),
        "controls": controls_doc(res.trajectory, rate),
        "outcome": res.outcome,
        "duration_s": res.duration,
        "mean_slip": res.mean_slip,
        "max_roll_deg": math.degrees(res.max_roll),
        "max_pitch_deg": math.degrees(res.max_pitch),
    }
    nominal = sample_segments(segments, 0.1) if segments else None
    write_json(out / "trajectory.json", doc)
    write_visuals(world, out, res.trajectory, nominal, usda=usda, usd=usd, plot=False, quiet=quiet)
    if plot:
        _plot_simulation(
            out / "simulate.png",
            res.trajectory,
            f"{scene.name}: {program.text} ({res.outcome})",
            quiet,
        )
    if not quiet:
        p = res.trajectory.body_pose[-1, 0, :3] if len(res.trajectory) else start.body_x[0]
        print(
            f"{scene.name}: {program.text} -> {res.outcome} after {res.duration:.2f} s; "
            f"chassis at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m, "
            f"mean slip {res.mean_slip:.3f} -> {out}",
            file=sys.stderr,
        )
    return 0 if res.outcome == Outcome.OK.label else 1


def _plot_simulation(path, traj: Trajectory, title, quiet):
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


def _lift(world, xy: np.ndarray, dz: float) -> np.ndarray:
    z, _ = world.terrain.heightfield.height_at(xy[:, 0], xy[:, 1])
    return np.column_stack([xy[:, 0], xy[:, 1], z + dz])


def write_visuals(
    world,
    out: Path,
    traj: Trajectory,
    nominal,
    *,
    usda=False,
    usd=True,
    plot=True,
    edges=None,
    title="",
    quiet=False,
):
    """trajectory.usd(a) (always possible: usd-core is a dependency) and plan.png."""
    t = world.terrain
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
            heights=t.heightfield.heights,
            spacing=t.spacing,
            mu=t.mu_grid(),
            rate_hz=record_rate_hz(world.scene.simulation),
            body_names=list(BODY_NAMES),
            body_shapes=world.vehicle.body_shapes(),
            body_pose=traj.body_pose,
            nominal_path=nominal_xyz,
            executed_path=executed,
            explored_edges=explored,
            usda=usda,
        )
    if plot:
        try:
            from ..io.plot import plot_plan

            s = world.scene
            plot_plan(
                out / "plan.png",
                heights=t.heightfield.heights,
                spacing=t.spacing,
                mu=t.mu_grid(),
                keep_out_mask=t.keep_out,
                edges=[(e.path, e.outcome) for e in (edges or [])],
                executed_xy=traj.body_pose[:, 0, :2] if len(traj) else None,
                start=s.start,
                goal=s.goal,
                goal_tolerance_m=s.goal_tolerance[0],
                title=title,
            )
        except ImportError as e:
            print(f"warp-rover: {e}; plan.json and the USD are still written", file=sys.stderr)


def run_plan(
    world, out: Path, *, physics: bool = True, usda=False, usd=True, plot=True, quiet=False
) -> int:
    from ..io.documents import plan_doc
    from ..planning.search import Planner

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
