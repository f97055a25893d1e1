"""The two-level planner: A* over (x, y, θ) with batched physical edge rollouts.

Geometric level: successors of a node are circular arcs and straights (``successors``),
started from the rover's *actual* simulated pose at the node. Each candidate is sampled
and the rover placed on the terrain along it (``checks.geometric_check``); a candidate
that fails fails with outcome ``geometry`` before any physics.

Physical level: the K best open nodes are popped together, all their surviving
successors are rolled out in one batch (``rollout_edges``), and only the edges the
simulation could execute become nodes; a failed edge is dropped with its reason and the
search carries on with the next best candidates (the paper's backtracking).

Reverse successors are generated on demand: for a node at least three of whose five
forward motions failed (a manoeuvre is needed), as a later open entry with the reverse
penalty. A rollout that fails also raises the priority of nodes near where it failed
(``cost.FailureGrid``), so the search leaves an area the physics keeps rejecting.

Search order and heuristic: weighted A* with an admissible heuristic (``cost``). A
successful analytic shot ends the search, as in Hybrid A*.

One batch of the search: pop up to K open entries (``_pop_batch``), expand them into
candidates (``_expand``), drop those that fail the geometric check (``_filter``),
simulate the survivors (``_simulate``), insert the executable ones as nodes
(``_insert``), and queue reverse expansions (``_queue_reverse``). ``_finish`` rebuilds
the path, validates it and fills in the statistics.
"""

from __future__ import annotations

import heapq
import math
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

from ..kernels.types import Outcome
from ..params import cruise_speed
from ..sim.types import RolloutResult
from ..vehicle.state import VehicleState
from .checks import geometric_check, goal_connected, roughness
from .cost import FailureGrid, Goal, at_goal, edge_cost, goal_error, heuristic, priority
from .rollout import edge_spec, rollout_edges
from .segments import Edge, Segment, sample_segments, segment_end
from .successors import analytic_shot, lattice_key, primitives
from .types import Candidate, EdgeRecord, Node, PlanResult, SearchStats

if TYPE_CHECKING:
    from collections.abc import Callable

    from ..world import World

__all__ = ["Planner", "plan"]

# Costs within this of each other are equal: float rounding must not reopen a cell.
_G_EPS = 1e-9
# A node with this many failed forward successors (of five) gets a reverse expansion.
_REVERSE_AFTER_FAILURES = 3


class _Entry(NamedTuple):
    """An open entry; the heap orders by (f, tie), and tie is unique."""

    f: float
    tie: int
    node_id: int
    direction: int  # successors to expand: 1 forward, -1 reverse


class _OpenList:
    """A binary heap of open entries. Each new entry takes the next tie number, so equal
    priorities pop in the order pushed; a re-prioritised entry keeps its number."""

    def __init__(self) -> None:
        self._heap: list[_Entry] = []
        self._tie = 0

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, f: float, node_id: int, direction: int) -> None:
        heapq.heappush(self._heap, _Entry(f, self._tie, node_id, direction))
        self._tie += 1

    def repush(self, entry: _Entry, f: float) -> None:
        heapq.heappush(self._heap, entry._replace(f=f))

    def pop(self) -> _Entry:
        return heapq.heappop(self._heap)

    def best_f(self) -> float:
        return min((e.f for e in self._heap), default=float("nan"))


@dataclass
class _Search:
    """The state of one search."""

    nodes: list[Node]
    open: _OpenList
    best_g: dict[tuple[int, int, int], float]
    closed: set[tuple[int, int]] = field(default_factory=set)  # (node id, direction)
    failures: FailureGrid = field(default_factory=FailureGrid)
    edges: list[EdgeRecord] = field(default_factory=list)
    stats: SearchStats = field(default_factory=SearchStats)
    physics_s: float = 0.0  # wall time in rollouts [s]


class Planner:
    """A* with batched expansion over one :class:`~warp_rover.world.World`."""

    def __init__(
        self,
        world: World,
        *,
        physics: bool = True,
        quiet: bool = False,
        log: Callable[[str], None] | None = None,
    ):
        self.world = world
        self.scene = world.scene
        self.p = world.scene.planner
        self.physics = physics
        self.quiet = quiet
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        v = world.vehicle.params
        self.top_speed = v.max_speed
        self.cruise = cruise_speed(self.p, v)
        self.goal = Goal(world.scene.goal, *world.scene.goal_tolerance)

    def run(self, start_state: VehicleState) -> PlanResult:
        """Search from ``start_state`` to the scene's goal; see the module docstring."""
        p = self.p
        t_start = time.perf_counter()
        if not self._goal_connected(start_state.pose):
            if not self.quiet:
                self.log("the goal is not connected to the start in the free space: no path")
            return self._unreachable(start_state, t_start)
        s = self._start(start_state)
        goal_node = None
        status = "no_path"
        while s.open:
            if s.stats.expansions >= p.max_expansions:
                status = "budget_exhausted"
                break
            if time.perf_counter() - t_start > p.max_wall_s:
                status = "budget_exhausted"
                break
            batch, goal_node = self._pop_batch(s)
            if goal_node is not None:
                status = "found"
                break
            if not batch:
                continue
            s.stats.expansions += len(batch)
            forward_failures: dict[int, int] = {}
            survivors = self._filter(s, self._expand(s, batch), forward_failures)
            results = self._simulate(s, survivors)
            shot_goal = self._insert(s, survivors, results, forward_failures)
            self._queue_reverse(s, batch, forward_failures)
            if shot_goal is not None:
                goal_node = shot_goal
                status = "found"
                break
            if not self.quiet:
                self._log_progress(s)
        return self._finish(s, start_state, status, goal_node, time.perf_counter() - t_start)

    def simulate(self, edges: list[Edge]) -> list[RolloutResult]:
        """Roll out a batch of edges (the physical level)."""
        return rollout_edges(self.world, edges)

    def validate(self, start_state: VehicleState, segments: list[Segment]) -> RolloutResult:
        """Re-simulate the whole plan from the start in one continuous run."""
        spec = edge_spec(self.world, Edge(start_state, segments), slack_s=2.0)
        return self.world.simulator.run([spec])[0]

    # ------------------------------------------------------------------ the steps
    def _start(self, start_state: VehicleState) -> _Search:
        """A search with the start node open, forwards."""
        start = Node(0, start_state.pose, start_state, 0.0, None)
        s = _Search(
            nodes=[start],
            open=_OpenList(),
            best_g={lattice_key(start.pose, self.p): 0.0},
            stats=SearchStats(physics=self.physics),
        )
        s.open.push(heuristic(start.pose, self.goal, self.top_speed), start.id, 1)
        return s

    def _pop_batch(self, s: _Search) -> tuple[list[tuple[Node, int]], Node | None]:
        """Up to ``batch_nodes`` (node, direction) entries to expand, closed as they are
        popped; or, first, a node at the goal."""
        p = self.p
        batch: list[tuple[Node, int]] = []
        while s.open and len(batch) < p.batch_nodes:
            entry = s.open.pop()
            nid, dirn = entry.node_id, entry.direction
            if (nid, dirn) in s.closed:
                continue
            n = s.nodes[nid]
            if s.best_g.get(lattice_key(n.pose, p), math.inf) < n.g - _G_EPS:
                continue  # a cheaper node reached this cell since
            if at_goal(n.pose, self.goal):
                return batch, n
            # Lazy re-evaluation: failures found since the push may raise f.
            f_now = self._priority(n, s.failures) + (p.reverse_penalty if dirn < 0 else 0.0)
            if f_now > entry.f + _G_EPS:
                s.open.repush(entry, f_now)
                continue
            s.closed.add((nid, dirn))
            batch.append((n, dirn))
        return batch, None

    def _expand(self, s: _Search, batch: list[tuple[Node, int]]) -> list[Candidate]:
        """The primitives of every popped node, less the pruned ones, plus an analytic shot
        from the node nearest the goal every ``analytic_shot_every`` batches."""
        p = self.p
        cands: list[Candidate] = []
        for n, dirn in batch:
            for c in primitives(n, dirn, p):
                # Duplicate pruning (as in Hybrid A*): skip a successor whose nominal
                # end cell is already reached more cheaply than it could be reached.
                lower = n.g + sum(seg.length for seg in c.segments) / self.top_speed
                end_key = lattice_key(segment_end(c.segments[-1]), p)
                if s.best_g.get(end_key, math.inf) <= lower:
                    s.stats.pruned += 1
                    continue
                cands.append(c)
        if p.analytic_shot_every and s.stats.batches % p.analytic_shot_every == 0:
            n = min(
                (b for b, _ in batch), key=lambda b: heuristic(b.pose, self.goal, self.top_speed)
            )
            gx, gy, _ = self.goal.pose
            if math.hypot(gx - n.pose[0], gy - n.pose[1]) <= p.analytic_shot_range:
                shot = analytic_shot(n, self.goal.pose, p.min_turn_radius)
                if shot is not None:
                    cands.append(shot)
        return cands

    def _filter(
        self, s: _Search, cands: list[Candidate], forward_failures: dict[int, int]
    ) -> list[Candidate]:
        """The candidates that pass the geometric check; the others are recorded as
        failed edges."""
        if not cands:
            return []
        reasons = geometric_check(self.world.placer, self.p, [c.segments for c in cands])
        geometry = Outcome.GEOMETRY.label
        survivors = []
        for c, reason in zip(cands, reasons):
            if reason:
                s.edges.append(_record(c, None, geometry, None, reason))
                s.stats.count_failure(geometry)
                if not c.reverse:
                    forward_failures[c.src.id] = forward_failures.get(c.src.id, 0) + 1
            else:
                survivors.append(c)
        return survivors

    def _simulate(self, s: _Search, survivors: list[Candidate]) -> list[RolloutResult | None]:
        """One rollout per survivor, in one batch; None for each without physics."""
        if not survivors:
            return []
        s.stats.batches += 1
        if not self.physics:
            return [None] * len(survivors)
        t0 = time.perf_counter()
        results = self.simulate([Edge(c.src.state, c.segments) for c in survivors])
        s.physics_s += time.perf_counter() - t0
        s.stats.rollouts += len(results)
        return results

    def _insert(
        self,
        s: _Search,
        survivors: list[Candidate],
        results: list[RolloutResult | None],
        forward_failures: dict[int, int],
    ) -> Node | None:
        """Record every rollout; each executable edge whose end cell it reaches more
        cheaply than before becomes a node and an open entry. Returns the node of an
        analytic shot that reached the goal, else None."""
        ok = Outcome.OK.label
        shot_goal = None
        for c, res in zip(survivors, results):
            src = c.src
            if res is not None and res.outcome != ok:
                s.edges.append(_record(c, None, res.outcome, res))
                s.stats.count_failure(res.outcome)
                if not c.reverse:
                    forward_failures[src.id] = forward_failures.get(src.id, 0) + 1
                # Remember where the physics failed, to steer the search away.
                s.failures.add(res.end_state.pose)
                continue
            if res is None:
                end_pose = segment_end(c.segments[-1])
                state = src.state  # unused without physics until validation
            else:
                state = res.end_state
                end_pose = state.pose
            rough = roughness(self.world.terrain.heightfield, c.segments)
            g = src.g + edge_cost(
                c.segments, res, c.reverse, self.p, cruise=self.cruise, roughness_m=rough
            )
            k = lattice_key(end_pose, self.p)
            if g >= s.best_g.get(k, math.inf) - _G_EPS:
                # Executable, but its cell is already reached more cheaply: no node.
                s.edges.append(_record(c, None, ok, res, "dominated"))
                continue
            nid = len(s.nodes)
            s.edges.append(_record(c, nid, ok, res))
            s.best_g[k] = g
            node = Node(nid, end_pose, state, g, src.id, c.segments, res, c.reverse)
            s.nodes.append(node)
            s.open.push(self._priority(node, s.failures), nid, 1)
            if c.is_shot and at_goal(end_pose, self.goal):
                # As in Hybrid A*, a physically checked analytic shot ends the search.
                shot_goal = node
        return shot_goal

    def _queue_reverse(
        self, s: _Search, batch: list[tuple[Node, int]], forward_failures: dict[int, int]
    ) -> None:
        """Reverse on demand: a node most of whose forward motions failed is worth a
        manoeuvre; its reverse successors are expanded as a later entry."""
        if not self.p.reverse:
            return
        for n, dirn in batch:
            if dirn > 0 and forward_failures.get(n.id, 0) >= _REVERSE_AFTER_FAILURES:
                s.open.push(self._priority(n, s.failures) + self.p.reverse_penalty, n.id, -1)

    def _finish(
        self,
        s: _Search,
        start_state: VehicleState,
        status: str,
        goal_node: Node | None,
        wall: float,
    ) -> PlanResult:
        """Rebuild the path to ``goal_node``, validate it by one re-simulation from the
        start, and fill in the wall times (``wall``: the search's [s])."""
        path_nodes: list[int] = []
        segments: list[Segment] = []
        cost = math.nan
        if goal_node is not None:
            n = goal_node
            while n is not None:
                path_nodes.append(n.id)
                n = s.nodes[n.parent] if n.parent is not None else None
            path_nodes.reverse()
            for i in path_nodes[1:]:
                segments.extend(s.nodes[i].segments)
            cost = goal_node.g
        t_val = time.perf_counter()
        validation = None
        validated = False
        goal_err = (math.nan, math.nan)
        if segments:
            validation = self.validate(start_state, segments)
            end_pose = validation.end_state.pose
            goal_err = goal_error(end_pose, self.goal)
            validated = validation.outcome == Outcome.OK.label and at_goal(end_pose, self.goal)
        t_val = time.perf_counter() - t_val
        w = s.stats.wall_s
        w.total = wall + t_val
        w.physics = s.physics_s + t_val
        w.search = wall - s.physics_s
        w.validation = t_val
        return PlanResult(
            status=status,
            nodes=s.nodes,
            path_nodes=path_nodes,
            edges=s.edges,
            stats=s.stats,
            cost=cost,
            validation=validation,
            validated=validated,
            goal_error=goal_err,
            start_state=start_state,
            segments=segments,
        )

    # ------------------------------------------------------------------ helpers
    def _priority(self, node: Node, failures: FailureGrid) -> float:
        """The open-list priority f of ``node`` [s] (``cost.priority``)."""
        return priority(node, failures, self.goal, self.p, self.top_speed)

    def _goal_connected(self, start_pose) -> bool:
        """``checks.goal_connected`` with the rover's half width (track plus a wheel)."""
        v = self.world.vehicle.params
        return goal_connected(
            self.world.terrain,
            start_pose,
            self.goal.pose,
            half_width=0.5 * (v.track + v.wheel_width),
        )

    def _unreachable(self, start_state: VehicleState, t_start: float) -> PlanResult:
        """The result for a goal not connected to the start: no search at all."""
        stats = SearchStats(physics=self.physics, reason="goal not connected to the start")
        stats.wall_s.total = time.perf_counter() - t_start
        stats.wall_s.search = time.perf_counter() - t_start
        return PlanResult(
            status="no_path",
            nodes=[Node(0, start_state.pose, start_state, 0.0, None)],
            path_nodes=[],
            edges=[],
            stats=stats,
            cost=math.nan,
            validation=None,
            validated=False,
            goal_error=(math.nan, math.nan),
            start_state=start_state,
            segments=[],
        )

    def _log_progress(self, s: _Search) -> None:
        """One line per batch: expansions, open entries, best f, rollouts, failures."""
        failed = s.stats.rollouts_failed
        fails = ", ".join(f"{k} {v}" for k, v in sorted(failed.items())) or "none"
        self.log(
            f"expansions {s.stats.expansions:4d}  open {len(s.open):5d}  "
            f"best f {s.open.best_f():7.2f}  rollouts {s.stats.rollouts:5d}  failures: {fails}"
        )


def _record(
    c: Candidate, dst: int | None, outcome: str, res: RolloutResult | None, detail: str = ""
) -> EdgeRecord:
    """The plan.json record of candidate ``c`` tried with ``outcome``."""
    return EdgeRecord(
        src=c.src.id,
        dst=dst,
        primitive=c.primitive,
        outcome=outcome,
        max_deviation_m=float(res.max_deviation) if res is not None else 0.0,
        max_tilt_deg=float(math.degrees(max(res.max_roll, res.max_pitch)))
        if res is not None
        else 0.0,
        duration_s=float(res.duration) if res is not None else 0.0,
        path=sample_segments(c.segments, 0.25)[:, :2],
        detail=detail,
    )


def plan(world: World, *, physics: bool = True, quiet: bool = False) -> PlanResult:
    """Plan from the scene's start to its goal (the start state is settled first)."""
    start = world.settled_state(world.scene.start)
    return Planner(world, physics=physics, quiet=quiet).run(start)
