"""The two-level planner: A* over (x, y, θ) with batched physical edge rollouts.

Geometric level: successors of a node are circular arcs and straights (curvatures
{-κmax, -κmax/2, 0, κmax/2, κmax} over a length L, forwards and, with a penalty, in
reverse), started from the rover's *actual* simulated pose at the node. Each candidate is
sampled and the rover placed on the terrain along it; a candidate that leaves the map,
touches a keep-out zone, tilts past the static limit, loses its stability margin or its
ground clearance, or lifts a wheel, fails with outcome ``geometry`` before any physics.

Physical level: the K best open nodes are popped together, all their surviving
successors are rolled out in one batch (``rollout_edges``), and only the edges the
simulation could execute become nodes; a failed edge is dropped with its reason and the
search carries on with the next best candidates (the paper's backtracking).

Reverse successors are generated on demand: for a node at least three of whose five
forward motions failed (a manoeuvre is needed), as a later open entry with the reverse
penalty. A rollout that fails also raises the priority of nodes near where it failed
(``failure_penalty``), so the search leaves an area the physics keeps rejecting.

Search order: f = g + w·h with w = ``heuristic_weight`` (1.5 by default: weighted A*,
whose plan costs at most w times the optimum; w = 1 is plain A*). A successful analytic
shot ends the search, as in Hybrid A*.

Heuristic: straight-line distance to the goal, less the goal's position tolerance,
divided by the rover's top speed. Every edge costs at least its simulated travel time,
and travel time is at least distance over top speed, so it never overestimates
(admissible), even though the simulated poses drift off the lattice. A Dubins or
Reeds–Shepp length would be tighter, but it is not a lower bound once the goal is a
tolerance region and the simulated rover may slide sideways.
"""

from __future__ import annotations

import heapq
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..kernels.types import Outcome
from ..params import cruise_speed
from ..sim.types import RolloutResult
from ..vehicle.state import VehicleState
from .dubins import dubins_shortest
from .rollout import edge_spec, rollout_edges
from .segments import Edge, Segment, path_segments, sample_segments, segment_end

__all__ = ["EdgeRecord", "Node", "PlanResult", "Planner", "plan"]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Node:
    id: int
    pose: tuple[float, float, float]
    state: VehicleState
    g: float
    parent: int | None
    segments: list[Segment] = field(default_factory=list)  # edge from the parent
    result: RolloutResult | None = None
    reverse: bool = False


@dataclass
class EdgeRecord:
    """One edge tried, for plan.json and the plots."""

    src: int
    dst: int | None
    primitive: str
    outcome: str
    max_deviation_m: float
    max_tilt_deg: float
    duration_s: float
    path: np.ndarray  # sampled nominal (x, y), (n, 2)
    detail: str = ""


@dataclass
class PlanResult:
    status: str
    nodes: list[Node]
    path_nodes: list[int]
    edges: list[EdgeRecord]
    stats: dict
    cost: float
    validation: RolloutResult | None
    validated: bool
    goal_error: tuple[float, float]
    start_state: VehicleState
    segments: list[Segment]


class Planner:
    """A* with batched expansion over one :class:`~warp_rover.world.World`."""

    def __init__(self, world, *, physics: bool = True, quiet: bool = False, log=None):
        self.world = world
        self.scene = world.scene
        self.p = world.scene.planner
        self.physics = physics
        self.quiet = quiet
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        v = world.vehicle.params
        self.top_speed = v.max_speed
        self.cruise = cruise_speed(self.p, v)
        self.kmax = 1.0 / self.p.min_turn_radius
        self.heading_bin = 2 * math.pi / self.p.heading_bins

    # ------------------------------------------------------------------ lattice
    def key(self, pose) -> tuple[int, int, int]:
        cs = self.p.cell_size
        return (
            int(math.floor(pose[0] / cs)),
            int(math.floor(pose[1] / cs)),
            int(round(pose[2] / self.heading_bin)) % self.p.heading_bins,
        )

    def heuristic(self, pose) -> float:
        gx, gy, _ = self.scene.goal
        d = math.hypot(gx - pose[0], gy - pose[1]) - self.scene.goal_tolerance[0]
        return max(d, 0.0) / self.top_speed

    def priority(self, node: Node, fail_grid: dict) -> float:
        """f = g + w·h + the failure penalty: ``failure_penalty`` seconds for each failed
        rollout that ended within one metre-cell of the node. The penalty makes the
        search leave an area where the physics keeps failing (an ice patch, a slope it
        cannot climb) instead of trying every heading in it; 0 turns it off."""
        f = node.g + self.p.heuristic_weight * self.heuristic(node.pose)
        if self.p.failure_penalty > 0 and fail_grid:
            cx, cy = int(math.floor(node.pose[0])), int(math.floor(node.pose[1]))
            count = 0
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    count += fail_grid.get((cx + dx, cy + dy), 0)
            f += self.p.failure_penalty * count
        return f

    def at_goal(self, pose) -> bool:
        gx, gy, gth = self.scene.goal
        tol_p, tol_h = self.scene.goal_tolerance
        return (
            math.hypot(gx - pose[0], gy - pose[1]) <= tol_p and abs(_wrap(pose[2] - gth)) <= tol_h
        )

    def goal_error(self, pose) -> tuple[float, float]:
        gx, gy, gth = self.scene.goal
        return (math.hypot(gx - pose[0], gy - pose[1]), abs(_wrap(pose[2] - gth)))

    def primitives(self, pose, dirs=(1,)) -> list[tuple[list[Segment], str, bool]]:
        L = self.p.primitive_length
        out = []
        for d in dirs:
            for f in (-1.0, -0.5, 0.0, 0.5, 1.0):
                k = f * self.kmax
                name = f"{'fwd' if d > 0 else 'rev'} k={k:+.3f} L={L:g}"
                out.append(([Segment(tuple(pose), k, L, d)], name, d < 0))
        return out

    def analytic_shot(self, pose) -> list[Segment] | None:
        path = dubins_shortest(tuple(pose), tuple(self.scene.goal), self.p.min_turn_radius)
        return path_segments(pose, path) or None

    # ------------------------------------------------------------------ geometry
    def geometric_check(self, candidates: list[list[Segment]]) -> list[str]:
        """'' for a candidate that passes, else the reason it fails."""
        p = self.p
        samples = [sample_segments(c, 0.25)[1:] for c in candidates]
        counts = [len(s) for s in samples]
        pl = self.world.placer.place(np.concatenate(samples))
        out = []
        k = 0
        tilt_max = math.radians(p.static_tilt_max_deg)
        for n in counts:
            sl = slice(k, k + n)
            k += n
            reason = ""
            if not pl.inside[sl].all():
                reason = "outside the map"
            elif pl.keep_out[sl].any():
                reason = "keep-out zone"
            elif (np.abs(pl.roll[sl]) > tilt_max).any() or (np.abs(pl.pitch[sl]) > tilt_max).any():
                reason = "static tilt"
            elif (pl.stability_deg[sl] < p.min_stability_deg).any():
                reason = "tip-over margin"
            elif (pl.clearance[sl] < p.min_clearance).any():
                reason = "ground clearance"
            elif (pl.wheels_on[sl] < 4).any():
                reason = "fewer than four wheels on the ground"
            out.append(reason)
        return out

    def roughness(self, segments) -> float:
        """Std of the terrain height's deviation from a straight chord along the edge [m]."""
        xy = sample_segments(segments, 0.2)[:, :2]
        z, _ = self.world.terrain.heightfield.height_at(xy[:, 0], xy[:, 1])
        s = np.linspace(0.0, 1.0, len(z))
        return float(np.std(z - (z[0] + (z[-1] - z[0]) * s)))

    # ------------------------------------------------------------------ physics
    def simulate(self, edges: list[Edge]) -> list[RolloutResult]:
        return rollout_edges(self.world, edges)

    def edge_cost(self, segments, res: RolloutResult | None, reverse: bool) -> float:
        p = self.p
        if res is None:  # physics off: length over cruise speed
            t = sum(s.length for s in segments) / self.cruise
            tilt = 0.0
            slip = 0.0
        else:
            t = res.duration
            tilt = math.degrees(max(res.max_roll, res.max_pitch))
            slip = res.mean_slip
        cost = t + p.w_slip * slip * t + p.w_tilt * tilt + p.w_roughness * self.roughness(segments)
        if reverse:
            cost += p.reverse_penalty * t
        return cost

    def goal_connected(self, start_pose) -> bool:
        """Necessary condition for a path: the start and goal cells are connected in the
        free space (keep-out zones and the map border grown by half the rover's width,
        which its footprint always covers). Lets an unreachable goal fail at once."""
        t = self.world.terrain
        s = t.spacing
        step = max(1, int(round(0.2 / s)))
        blocked = t.keep_out[::step, ::step].copy()
        blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
        cell = s * step
        grow = 0.5 * (self.world.vehicle.params.track + self.world.vehicle.params.wheel_width)
        r = int((grow - 1e-6) // cell)
        if r > 0:
            by, bx = np.nonzero(blocked)
            grown = blocked.copy()
            for dy in range(-r, r + 1):
                for dx in range(-r, r + 1):
                    if dx * dx + dy * dy <= r * r:
                        yy = np.clip(by + dy, 0, blocked.shape[0] - 1)
                        xx = np.clip(bx + dx, 0, blocked.shape[1] - 1)
                        grown[yy, xx] = True
            blocked = grown
        ny, nx = blocked.shape

        def idx(pose):
            return (
                min(max(int(round(pose[1] / cell)), 0), ny - 1),
                min(max(int(round(pose[0] / cell)), 0), nx - 1),
            )

        a, g = idx(start_pose), idx(self.scene.goal)
        if blocked[g]:
            return False
        seen = np.zeros_like(blocked)
        seen[a] = True
        frontier = seen.copy()
        free = ~blocked
        while frontier.any():
            nxt = np.zeros_like(frontier)
            nxt[1:, :] |= frontier[:-1, :]
            nxt[:-1, :] |= frontier[1:, :]
            nxt[:, 1:] |= frontier[:, :-1]
            nxt[:, :-1] |= frontier[:, 1:]
            frontier = nxt & free & ~seen
            seen |= frontier
            if seen[g]:
                return True
        return bool(seen[g])

    # ------------------------------------------------------------------ search
    def run(self, start_state: VehicleState) -> PlanResult:
        p = self.p
        t_start = time.perf_counter()
        if not self.goal_connected(start_state.pose):
            if not self.quiet:
                self.log("the goal is not connected to the start in the free space: no path")
            return PlanResult(
                status="no_path",
                nodes=[Node(0, start_state.pose, start_state, 0.0, None)],
                path_nodes=[],
                edges=[],
                stats={
                    "expansions": 0,
                    "rollouts": 0,
                    "batches": 0,
                    "pruned": 0,
                    "rollouts_failed": {},
                    "reason": "goal not connected to the start",
                    "wall_s": {
                        "total": time.perf_counter() - t_start,
                        "physics": 0.0,
                        "search": time.perf_counter() - t_start,
                        "validation": 0.0,
                    },
                },
                cost=math.nan,
                validation=None,
                validated=False,
                goal_error=(math.nan, math.nan),
                start_state=start_state,
                segments=[],
            )
        t_physics = 0.0
        nodes: list[Node] = [Node(0, start_state.pose, start_state, 0.0, None)]
        best_g = {self.key(nodes[0].pose): 0.0}
        # Open entries: (f, tie, node id, directions to expand: 1 forward, -1 reverse).
        open_heap = [(self.heuristic(nodes[0].pose), 0, 0, 1)]
        closed: set[tuple[int, int]] = set()
        fail_grid: dict[tuple[int, int], int] = {}
        edges: list[EdgeRecord] = []
        failed: dict[str, int] = {}
        stats = {"expansions": 0, "rollouts": 0, "batches": 0, "pruned": 0}
        goal_node = None
        shot_goal = None
        status = "no_path"
        tie = 1
        while open_heap:
            if stats["expansions"] >= p.max_expansions:
                status = "budget_exhausted"
                break
            if time.perf_counter() - t_start > p.max_wall_s:
                status = "budget_exhausted"
                break
            batch: list[tuple[Node, int]] = []
            while open_heap and len(batch) < p.batch_nodes:
                f, t_, nid, dirn = heapq.heappop(open_heap)
                if (nid, dirn) in closed:
                    continue
                n = nodes[nid]
                if best_g.get(self.key(n.pose), math.inf) < n.g - 1e-9:
                    continue  # a cheaper node reached this cell since
                if self.at_goal(n.pose):
                    goal_node = n
                    break
                # Lazy re-evaluation: failures found since the push may raise f.
                f_now = self.priority(n, fail_grid) + (p.reverse_penalty if dirn < 0 else 0.0)
                if f_now > f + 1e-9:
                    heapq.heappush(open_heap, (f_now, t_, nid, dirn))
                    continue
                closed.add((nid, dirn))
                batch.append((n, dirn))
            if goal_node is not None:
                status = "found"
                break
            if not batch:
                continue
            stats["expansions"] += len(batch)
            # Candidates: primitives of every popped node, plus an analytic shot.
            cands: list[tuple[Node, list[Segment], str, bool]] = []
            for n, dirn in batch:
                for segs, name, rev in self.primitives(n.pose, (dirn,)):
                    # Duplicate pruning (as in Hybrid A*): skip a successor whose nominal
                    # end cell is already reached more cheaply than it could be reached.
                    lower = n.g + sum(s.length for s in segs) / self.top_speed
                    if best_g.get(self.key(segment_end(segs[-1])), math.inf) <= lower:
                        stats["pruned"] = stats.get("pruned", 0) + 1
                        continue
                    cands.append((n, segs, name, rev))
            if p.analytic_shot_every and stats["batches"] % p.analytic_shot_every == 0:
                n = min((b for b, _ in batch), key=lambda b: self.heuristic(b.pose))
                if (
                    math.hypot(self.scene.goal[0] - n.pose[0], self.scene.goal[1] - n.pose[1])
                    <= p.analytic_shot_range
                ):
                    shot = self.analytic_shot(n.pose)
                    if shot:
                        cands.append((n, shot, "shot:dubins", False))
            reasons = self.geometric_check([c[1] for c in cands]) if cands else []
            survivors = []
            forward_failures: dict[int, int] = {}
            for c, reason in zip(cands, reasons):
                if reason:
                    geometry = Outcome.GEOMETRY.label
                    edges.append(self._record(c, None, geometry, None, reason))
                    failed[geometry] = failed.get(geometry, 0) + 1
                    if not c[3]:
                        forward_failures[c[0].id] = forward_failures.get(c[0].id, 0) + 1
                else:
                    survivors.append(c)
            if not survivors:
                results = []
            elif self.physics:
                t0 = time.perf_counter()
                results = self.simulate([Edge(c[0].state, c[1]) for c in survivors])
                t_physics += time.perf_counter() - t0
                stats["rollouts"] += len(results)
                stats["batches"] += 1
            else:
                results = [None] * len(survivors)
                stats["batches"] += 1
            for c, res in zip(survivors, results):
                src, segs, name, rev = c
                if res is not None and res.outcome != "ok":
                    edges.append(self._record(c, None, res.outcome, res))
                    failed[res.outcome] = failed.get(res.outcome, 0) + 1
                    if not rev:
                        forward_failures[src.id] = forward_failures.get(src.id, 0) + 1
                    # Remember where the physics failed, to steer the search away.
                    fx, fy, _ = res.end_state.pose
                    cell = (int(math.floor(fx)), int(math.floor(fy)))
                    fail_grid[cell] = fail_grid.get(cell, 0) + 1
                    continue
                if res is None:
                    end_pose = segment_end(segs[-1])
                    state = src.state  # unused without physics until validation
                else:
                    state = res.end_state
                    end_pose = state.pose
                g = src.g + self.edge_cost(segs, res, rev)
                k = self.key(end_pose)
                if g >= best_g.get(k, math.inf) - 1e-9:
                    # Executable, but its cell is already reached more cheaply: no node.
                    edges.append(self._record(c, None, "ok", res, "dominated"))
                    continue
                nid = len(nodes)
                edges.append(self._record(c, nid, "ok", res))
                best_g[k] = g
                nodes.append(Node(nid, end_pose, state, g, src.id, segs, res, rev))
                heapq.heappush(open_heap, (self.priority(nodes[nid], fail_grid), tie, nid, 1))
                tie += 1
                if name.startswith("shot") and self.at_goal(end_pose):
                    # As in Hybrid A*, a physically checked analytic shot ends the search.
                    shot_goal = nodes[nid]
            # Reverse on demand: a node most of whose forward motions failed is worth a
            # manoeuvre; its reverse successors are expanded as a later entry.
            if p.reverse:
                for n, dirn in batch:
                    if dirn > 0 and forward_failures.get(n.id, 0) >= 3:
                        f_rev = self.priority(n, fail_grid) + p.reverse_penalty
                        heapq.heappush(open_heap, (f_rev, tie, n.id, -1))
                        tie += 1
            if shot_goal is not None:
                goal_node = shot_goal
                status = "found"
                break
            if not self.quiet:
                best = min((e[0] for e in open_heap), default=float("nan"))
                fails = ", ".join(f"{k} {v}" for k, v in sorted(failed.items())) or "none"
                self.log(
                    f"expansions {stats['expansions']:4d}  open {len(open_heap):5d}  "
                    f"best f {best:7.2f}  rollouts {stats['rollouts']:5d}  failures: {fails}"
                )
        wall = time.perf_counter() - t_start
        stats["rollouts_failed"] = failed
        path_nodes: list[int] = []
        segments: list[Segment] = []
        cost = math.nan
        if goal_node is not None:
            n = goal_node
            while n is not None:
                path_nodes.append(n.id)
                n = nodes[n.parent] if n.parent is not None else None
            path_nodes.reverse()
            for i in path_nodes[1:]:
                segments.extend(nodes[i].segments)
            cost = goal_node.g
        t_val = time.perf_counter()
        validation = None
        validated = False
        goal_err = (math.nan, math.nan)
        if segments:
            validation = self.validate(start_state, segments)
            goal_err = self.goal_error(validation.end_state.pose)
            validated = validation.outcome == "ok" and self.at_goal(validation.end_state.pose)
        t_val = time.perf_counter() - t_val
        stats["wall_s"] = {
            "total": wall + t_val,
            "physics": t_physics + t_val,
            "search": wall - t_physics,
            "validation": t_val,
        }
        return PlanResult(
            status=status,
            nodes=nodes,
            path_nodes=path_nodes,
            edges=edges,
            stats=stats,
            cost=cost,
            validation=validation,
            validated=validated,
            goal_error=goal_err,
            start_state=start_state,
            segments=segments,
        )

    def validate(self, start_state: VehicleState, segments: list[Segment]) -> RolloutResult:
        """Re-simulate the whole plan from the start in one continuous run."""
        spec = edge_spec(self.world, Edge(start_state, segments), slack_s=2.0)
        return self.world.simulator.run([spec])[0]

    def _record(self, cand, dst, outcome, res, detail=""):
        src, segs, name, _ = cand
        xy = sample_segments(segs, 0.25)[:, :2]
        return EdgeRecord(
            src=src.id,
            dst=dst,
            primitive=name,
            outcome=outcome,
            max_deviation_m=float(res.max_deviation) if res is not None else 0.0,
            max_tilt_deg=float(math.degrees(max(res.max_roll, res.max_pitch)))
            if res is not None
            else 0.0,
            duration_s=float(res.duration) if res is not None else 0.0,
            path=xy,
            detail=detail,
        )


def plan(world, *, physics: bool = True, quiet: bool = False) -> PlanResult:
    """Plan from the scene's start to its goal (the start state is settled first)."""
    start = world.settled_state(world.scene.start)
    return Planner(world, physics=physics, quiet=quiet).run(start)
