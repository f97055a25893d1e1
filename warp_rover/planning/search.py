"""The two-level planner: A* over (x, y, θ) with batched physical edge rollouts.

Geometric level: the successors of a node (``motions``: arcs and straights, pivots, a
guided successor), started from the rover's *actual* simulated pose at the node, and the
goal approach's shots. Each candidate is sampled and the rover placed on the terrain
along it (``checks.geometric_check``); a candidate that fails fails with outcome
``geometry`` before any physics.

Physical level: the search context's edge evaluator (``evaluator``) simulates the
candidates that pass, a batch at a time; only the edges the simulation could execute
become nodes. A failed edge is dropped with its reason and the search carries on with
the next best candidates (the paper's backtracking). Which candidates a batch holds is
the expansion policy's choice (``expansion``: lazy or eager).

Reverse successors are generated on demand: for a node at least three of whose five
forward motions failed (a manoeuvre is needed), and for a node near the goal that faces
away from the goal's heading (``goal_approach``), as a later open entry with the
reverse penalty. A rollout that fails also raises the priority of nodes near where it
failed (``cost.FailureGrid``), so the search leaves an area the physics keeps rejecting.

Search order and heuristic: weighted A* on h = max(2-D cost-to-go, Dubins or Reeds–Shepp
distance) (``heuristics``; ``heuristic = "euclidean"``: the straight line over the top
speed). As in Hybrid A*, a physically checked shot, or any simulated edge, that reaches
the goal region ends the search (``goal_approach``).

One batch: the policy pops open entries, expands them into candidates (``Search.expand``)
and drops those that fail the geometric check (``Search.filter``); the survivors are
simulated (``Search.simulate``), the executable ones inserted as nodes
(``Search.insert``), the pivots into the goal they make due simulated at once, and
reverse expansions queued. ``result.finish`` rebuilds the path, validates it and fills
in the statistics.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING

from ..geometry import Segment, segment_end
from ..kernels.types import Outcome
from .checks import geometric_check, roughness
from .confirm import confirm, estimate, reject
from .cost import FailureGrid, at_goal, edge_cost, priority
from .expansion import expansion_policy
from .feasibility import check_connected, check_goal, merge_checks
from .goal_approach import GoalApproach
from .guide import Guide
from .lattice import G_EPS, lattice_key
from .motions import successor_families
from .motions.guided import guided_successor
from .open_list import NODE, OpenEntry, OpenList
from .result import edge_record, finish, unreachable
from .segments import Edge
from .types import Candidate, EdgeRecord, Node, PlanResult, SearchStats

if TYPE_CHECKING:
    from collections.abc import Callable

    from ..sim.types import RolloutResult
    from ..vehicle.state import VehicleState
    from .context import SearchContext
    from .evaluator import EdgeEvaluation

__all__ = ["Planner", "Search"]

# A node with this many failed forward successors (of five) gets a reverse expansion.
_REVERSE_AFTER_FAILURES = 3
# Validated plans sent back to the search for being riskier than ``risk`` on held-out
# samples, at most: each is judged on a fresh block of 64 runs of the whole plan.
MAX_RISK_RETRIES = 2
# A way through the funnel that reached the goal ends the search this many batches
# later at the latest (``Search.defer_goal``).
DEFER_BATCHES = 6
# At most one progress line per this many seconds [s].
_PROGRESS_EVERY_S = 1.0


class Planner:
    """Weighted A* with batched physical evaluation in one :class:`SearchContext`.

    Args:
        ctx: what the search is given (``World.search_context``).
        physics: simulate edges (False: the geometric ablation, edges costed by length;
            the plan is still validated by the context's evaluator).
        quiet: no progress lines.
        log: where progress lines go (default: stderr).
        friction_prior: use the friction prior in the 2-D cost-to-go (default: with
            physics only; the geometric ablation knows geometry only, as Hybrid A* does).
        discs: extra blocked regions (M, 3) of (x [m], y [m], radius [m]) for the chassis
            centre (the two-stage baseline's blocks).
    """

    def __init__(
        self,
        ctx: SearchContext,
        *,
        physics: bool = True,
        quiet: bool = False,
        log: Callable[[str], None] | None = None,
        friction_prior: bool | None = None,
        discs=None,
    ):
        self.ctx = ctx
        self.physics = physics
        self.quiet = quiet
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.friction_prior = physics if friction_prior is None else friction_prior
        self.discs = discs
        self.guide: Guide | None = None

    def run(self, start_state: VehicleState) -> PlanResult:
        """Search from ``start_state`` to the context's goal; see the module docstring."""
        ctx = self.ctx
        params = ctx.params
        t_start = time.perf_counter()
        goal_check = check_goal(ctx, start_state.pose, physics=self.physics)
        if not goal_check.feasible:
            return self._refused(start_state, t_start, goal_check)
        self.guide = Guide(
            ctx,
            friction_prior=self.friction_prior,
            discs=self.discs,
            start_xy=start_state.pose[:2],
        )
        if self.guide.cost_to_go is not None:
            connected = check_connected(ctx, self.guide.cost_to_go, start_state.pose)
            goal_check = merge_checks(goal_check, connected)
            if not goal_check.feasible:
                return self._refused(start_state, t_start, goal_check, self.guide.build_s)
        search = Search(ctx, self.guide, start_state, physics=self.physics, discs=self.discs)
        policy = expansion_policy(params.evaluation)
        goal_node = None
        plan_check = None  # the last plan found, with its continuous run
        status = "no_path"
        while search.open:
            if search.stats.expansions >= params.max_expansions:
                status = "budget_exhausted"
                break
            if time.perf_counter() - t_start > params.max_wall_s:
                status = "budget_exhausted"
                break
            survivors, goal_node = policy.next_batch(search)
            if goal_node is None:
                survivors = search.admissible(survivors)
                if not survivors:
                    continue
                goal_node = search.insert(survivors, search.simulate(survivors))
                if goal_node is None:
                    goal_node = search.approach.flush_pivots()
                search.queue_reverse_on_demand()
            if goal_node is None and search.deferred_due():
                goal_node = search.deferred_goal  # the deferred way in is the plan
            if goal_node is not None:
                if not self.physics:
                    status = "found"  # the ablation's plan is validated once, in finish
                    goal_node = search.best_goal(goal_node)
                    break
                goal_node, plan_check = self._confirmed(search, start_state, goal_node, plan_check)
                if goal_node is not None:
                    status = "found"
                    break
            if not self.quiet:
                search.log_progress(t_start, self.log)
        if goal_node is None and search.best_goal(None) is not None:
            # A way through the funnel that reached the goal and was deferred behind
            # cheaper entries still is a plan when the budget or the open list ran out
            # first (confirmed like any other).
            if self.physics:
                goal_node, plan_check = self._confirmed(search, start_state, None, plan_check)
            else:
                goal_node = search.best_goal(None)
            if goal_node is not None:
                status = "found"
        if goal_node is None and plan_check is not None:
            # No acceptable plan within the budget: the last one found, and why.
            goal_node = plan_check.node
            status = "found"
            out_of = "budget" if search.open else "alternatives"
            if plan_check.validated:
                est = plan_check.robustness
                search.stats.reason = (
                    f"riskier than allowed: {est.success}/{est.samples} held-out runs "
                    f"reached the goal (95% interval up to {est.ci95[1]:.2f}, under "
                    f"1 - risk = {1.0 - params.risk:.2f}), and the search ran out of {out_of}"
                )
            else:
                search.stats.reason = (
                    f"not validated: {search.stats.validation_failures} found plans failed "
                    f"their continuous run from the start, and the search ran out of {out_of}"
                )
        wall = time.perf_counter() - t_start
        search.stats.goal_check = goal_check.as_dict()
        search.stats.wall_s.goal_check = goal_check.seconds
        return finish(search, start_state, status, goal_node, wall, ctx.evaluator, check=plan_check)

    def _confirmed(self, search: Search, start_state, goal_node, plan_check):
        """The goal node whose plan passes its continuous run (``Search.confirm``), the
        cheaper first of ``goal_node`` and the deferred way in through the funnel; each
        that fails is rejected (``confirm.reject``: the search goes on without it).
        Returns (that node or None, the last plan check, else ``plan_check``)."""
        deferred = search.best_goal(None)
        order = [n for n in (goal_node, deferred) if n is not None]
        if len(order) == 2 and order[0].id == order[1].id:
            order = order[:1]
        order.sort(key=lambda n: n.g)
        for node in order:
            if search.is_dead(node):
                continue  # below the stretch an earlier plan failed in
            plan_check = search.confirm(start_state, node)
            if plan_check.validated and not self.too_risky(search, start_state, plan_check):
                return node, plan_check
            # A found plan is a validated plan (and, on an uncertain map, one whose
            # held-out runs do not show it riskier than allowed): the failed stretch is a
            # failed edge, and the search goes on.
            search.drop_deferred(node)
            reject(search, plan_check)
        return None, plan_check

    def _refused(self, start_state, t_start: float, check, heuristic_s: float = 0.0):
        """The ``no_path`` result of a goal the checks refused, with their reason."""
        if not self.quiet:
            self.log(f"no path: {check.reason}")
        return unreachable(
            start_state,
            t_start,
            physics=self.physics,
            evaluation=self.ctx.params.evaluation,
            reason=check.reason,
            goal_check=check.as_dict(),
            heuristic_s=heuristic_s,
            check_s=check.seconds,
        )

    def too_risky(self, search: Search, start_state: VehicleState, check) -> bool:
        """Whether the validated plan of ``check`` is clearly riskier than ``risk``
        allows on held-out samples (``confirm.estimate``, a fresh block per plan; its
        time counted as validation). At most ``MAX_RISK_RETRIES`` plans are sent back;
        the next one is kept, with its estimate and the reason."""
        t0 = time.perf_counter()
        risky = estimate(search, start_state, check, block=search.risk_checks)
        search.risk_checks += 1
        dt = time.perf_counter() - t0
        search.physics_s += dt
        search.validation_s += dt
        if check.robustness is not None:  # else the map is taken as exact: nothing ran
            search.estimate_s += dt
        if risky and search.risk_checks > MAX_RISK_RETRIES:
            est = check.robustness
            search.stats.reason = (
                f"riskier than allowed: {est.success}/{est.samples} held-out runs reached "
                f"the goal (95% interval up to {est.ci95[1]:.2f}, under 1 - risk = "
                f"{1.0 - search.params.risk:.2f}) after {search.stats.risk_retries} "
                f"retries; the last plan is kept"
            )
            return False
        if risky:
            search.stats.risk_retries += 1
        return risky

    def validate(
        self,
        start_state: VehicleState,
        segments: list[Segment],
        edges: list[list[Segment]] | None = None,
    ) -> RolloutResult:
        """Re-simulate the whole plan from the start: one run of its ``edges`` (each a
        list of segments; default: ``segments`` as one edge), ``EdgeEvaluator.validate``."""
        return self.ctx.evaluator.validate(start_state, edges if edges is not None else [segments])

    def h(self, pose) -> float:
        """The heuristic [s] at vehicle pose ``pose`` (``Guide.h``), once ``run`` began."""
        return self.guide.h(pose)


class Search:
    """One search: its state, and the steps the expansion policies and the goal approach
    share (pop, expand, check, simulate, insert).

    Args:
        ctx: the search context.
        guide: the heuristic and nominal costs, built for this search.
        start_state: the settled start; its node is open, forwards.
        physics: simulate edges.
        discs: extra blocked regions for the geometric check (``Planner``).

    Attributes:
        nodes: every node, by id; open: the open list.
        best_g: the cheapest cost [s] reached per lattice cell.
        closed: the (node id, direction) entries expanded.
        failures: where failed rollouts ended.
        edges: every edge tried, in order; stats: the counters.
        physics_s: wall time in rollouts [s].
        candidates: lazy: the candidates on the open list (its entries' ``ref``).
        forward_failures: failed forward primitives per node id.
        reverse_queued: node ids with a reverse expansion queued.
        min_h: the smallest h of any node so far [s].
        approach: the goal approach.
        deferred_goal: the cheapest node a way through the funnel brought into the goal
            region (``defer_goal``), or None; deferred_batch: the batch of the first.
    """

    def __init__(
        self,
        ctx: SearchContext,
        guide: Guide,
        start_state: VehicleState,
        *,
        physics: bool,
        discs=None,
    ):
        self.ctx = ctx
        self.params = ctx.params
        self.goal = ctx.goal
        self.guide = guide
        self.physics = physics
        self.discs = discs
        self.families = successor_families(ctx.params)
        start = Node(0, start_state.pose, start_state, 0.0, None)
        self.nodes: list[Node] = [start]
        self.open = OpenList()
        self.best_g: dict[tuple[int, int, int], float] = {lattice_key(start.pose, self.params): 0.0}
        self.closed: set[tuple[int, int]] = set()
        self.failures = FailureGrid()
        self.edges: list[EdgeRecord] = []
        self.stats = SearchStats(physics=physics, evaluation=self.params.evaluation)
        self.physics_s = 0.0
        self.candidates: list[Candidate] = []
        self.forward_failures: dict[int, int] = {}
        self.reverse_queued: set[int] = set()
        self.approach = GoalApproach(self)
        self.deferred_goal: Node | None = None
        self.deferred_batch = 0
        # Found plans whose continuous run failed (``confirm.reject``): the edges banned
        # from their source node, (node id, segments), and the nodes whose subtree is out.
        self.banned: dict[tuple[int, tuple[Segment, ...]], Outcome] = {}
        self.dead: set[int] = set()
        self.validation_s = 0.0
        self.estimate_s = 0.0  # of validation_s: the held-out runs (``Planner.too_risky``)
        self.risk_checks = 0  # held-out blocks used (``Planner.too_risky``)
        self._last_log = 0.0
        self.stats.heuristic = dict(guide.info)
        self.stats.wall_s.heuristic = guide.build_s
        h0 = self.h(start.pose)
        self.stats.heuristic["start_h_s"] = h0
        self.min_h = h0
        self.open.push(self.params.heuristic_weight * h0, NODE, start.id, 1)

    # ------------------------------------------------------------------ costs
    def h(self, pose) -> float:
        """The heuristic [s] at vehicle pose ``pose`` (``Guide.h``)."""
        return self.guide.h(pose)

    def priority(self, node: Node) -> float:
        """The open-list priority f of ``node`` [s] (``cost.priority``)."""
        return priority(node.g, self.h(node.pose), node.pose, self.failures, self.params)

    def h_end(self, cand: Candidate, end) -> float:
        """h at a candidate's nominal end; 0 for a shot (it ends at the goal)."""
        return 0.0 if cand.kind.ends_at_goal else self.h(end)

    def dominated(self, cand: Candidate) -> bool:
        """Duplicate pruning (as in Hybrid A*): the nominal end cell of ``cand`` is already
        reached more cheaply than ``cand`` could reach it (length over the top speed)."""
        lower = cand.src.g + sum(seg.length for seg in cand.segments) / self.ctx.limits.top_speed
        end_key = lattice_key(segment_end(cand.segments[-1]), self.params)
        return self.best_g.get(end_key, math.inf) <= lower

    # ------------------------------------------------------------------ the steps
    def pop_node(self, entry: OpenEntry) -> tuple[Node | None, bool]:
        """Checks of a popped node entry: (node, at_goal) when it is to be expanded (or
        ends the search), (None, False) when it is closed, dominated, or re-queued with
        the failure penalty found since it was pushed."""
        params = self.params
        node_id, direction = entry.ref, entry.direction
        if (node_id, direction) in self.closed:
            return None, False
        node = self.nodes[node_id]
        if self.dead and self.is_dead(node):
            return None, False  # below a stretch that failed a plan's continuous run
        if self.best_g.get(lattice_key(node.pose, params), math.inf) < node.g - G_EPS:
            return None, False  # a cheaper node reached this cell since
        if at_goal(node.pose, self.goal):
            return node, True
        f_now = self.priority(node) + (params.reverse_penalty if direction < 0 else 0.0)
        if f_now > entry.f + G_EPS:
            self.open.repush(entry, f_now)
            return None, False
        self.closed.add((node_id, direction))
        return node, False

    def is_dead(self, node: Node) -> bool:
        """Whether ``node`` or one of its ancestors failed a found plan's continuous run
        (``confirm.reject``)."""
        cur: Node | None = node
        while cur is not None:
            if cur.id in self.dead:
                return True
            cur = self.nodes[cur.parent] if cur.parent is not None else None
        return False

    def admissible(self, cands: list[Candidate]) -> list[Candidate]:
        """The candidates still worth simulating: none from a dead node, and none that
        repeats a banned edge (recorded with the run's outcome, not simulated again)."""
        if not self.dead:
            return cands
        out = []
        for cand in cands:
            if self.is_dead(cand.src):
                continue
            outcome = self.banned.get((cand.src.id, tuple(cand.segments)))
            if outcome is not None:
                why = "banned: it failed a found plan's continuous run"
                self.edges.append(edge_record(cand, None, outcome, None, why))
                continue
            out.append(cand)
        return out

    def confirm(self, start_state: VehicleState, node: Node):
        """The continuous run of the plan to ``node`` (``confirm.confirm``), its time
        counted as physics and as validation."""
        t0 = time.perf_counter()
        check = confirm(self, start_state, node)
        dt = time.perf_counter() - t0
        self.physics_s += dt
        self.validation_s += dt
        return check

    def expand(self, batch: list[tuple[Node, int]]) -> list[Candidate]:
        """The candidates of every popped (node, direction): each successor family's
        (``motions.successor_families``), less the pruned ones, plus an analytic shot of
        the goal approach (``GoalApproach.shot``)."""
        cands: list[Candidate] = []
        for node, direction in batch:
            for family in self.families:
                for cand in family.candidates(node, direction, self):
                    if self.dominated(cand):
                        self.stats.pruned += 1
                        continue
                    cands.append(cand)
        shot = self.approach.shot(batch)
        if shot is not None:
            cands.append(shot)
        return cands

    def guided(self, node: Node, *, max_length: float | None = None) -> Candidate | None:
        """The guided successor of ``node`` over ``max_length`` [m] (default
        ``guided_length``; inf: the whole route to the goal), into the goal at the goal
        approach's radius (``motions.guided.guided_successor``); None without a 2-D
        grid or with ``guided_length`` 0."""
        params = self.params
        cost_to_go = self.guide.cost_to_go
        if cost_to_go is None or params.guided_length <= 0:
            return None
        return guided_successor(
            node,
            cost_to_go,
            self.goal.pose,
            params.guided_length if max_length is None else max_length,
            params.min_turn_radius,
            way_time=self.guide.way_time,
            check=self.check,
            heading_slack=self.approach.heading_slack,
            goal_radius=self.approach.goal_radius(),
            pivot=params.pivot,
        )

    def check(self, segment_lists: list[list[Segment]]) -> list[str]:
        """The geometric check of each candidate path (``checks.geometric_check``, with
        the planner's blocked discs): '' for a pass, else why it fails."""
        return geometric_check(self.ctx.placer, self.params, segment_lists, self.discs)

    def filter(self, cands: list[Candidate]) -> list[Candidate]:
        """The candidates that pass the geometric check; the others are recorded as
        failed edges."""
        if not cands:
            return []
        reasons = self.check([cand.segments for cand in cands])
        geometry = Outcome.GEOMETRY
        survivors = []
        for cand, reason in zip(cands, reasons):
            if reason:
                self.edges.append(edge_record(cand, None, geometry, None, reason))
                self.stats.count_failure(geometry)
                self.count_forward_failure(cand)
            else:
                survivors.append(cand)
        return survivors

    def count_forward_failure(self, cand: Candidate) -> None:
        """Count a failed forward primitive (an arc, a straight or a pivot) of ``cand.src``
        towards reverse on demand."""
        if cand.kind.is_primitive and not cand.reverse:
            self.forward_failures[cand.src.id] = self.forward_failures.get(cand.src.id, 0) + 1

    def simulate(self, survivors: list[Candidate]) -> list[EdgeEvaluation | None]:
        """The evaluator's verdict on every survivor, in one batch; None for each without
        physics."""
        if not survivors:
            return []
        self.stats.batches += 1
        if not self.physics:
            return [None] * len(survivors)
        t0 = time.perf_counter()
        evaluations = self.ctx.evaluator.evaluate(
            [Edge(cand.src.state, cand.segments, memo=cand.src.memo) for cand in survivors]
        )
        self.physics_s += time.perf_counter() - t0
        self.stats.rollouts += sum(len(e.rollouts) for e in evaluations)
        self.stats.shots += sum(cand.kind.ends_at_goal for cand in survivors)
        return evaluations

    def insert(
        self, survivors: list[Candidate], evaluations: list[EdgeEvaluation | None]
    ) -> Node | None:
        """Record every evaluated edge; each executable one whose end cell it reaches more
        cheaply than before becomes a node and an open entry. Returns a new node in the
        goal region (the cheapest, when several arrive in one batch), else None. A way
        through the goal funnel that reaches the goal does not end the search: its node
        goes on the open list at f = g (``defer_goal``), so that the search ends with it
        only when nothing cheaper is left in front of it, or ``DEFER_BATCHES`` batches
        later (the ways through the funnel are tried ahead of the open list, which would
        otherwise decide the plan's cost)."""
        params = self.params
        ok = Outcome.OK
        at_goal_nodes: list[Node] = []
        for cand, evaluation in zip(survivors, evaluations):
            src = cand.src
            if evaluation is not None and not evaluation.ok:
                self.edges.append(edge_record(cand, None, evaluation.outcome, evaluation))
                self.stats.count_failure(evaluation.outcome)
                self.count_forward_failure(cand)
                # Remember where the physics failed, to steer the search away.
                self.failures.add(evaluation.end_state.pose)
                self.approach.failed(cand, evaluation)
                continue
            if evaluation is None:
                end_pose = segment_end(cand.segments[-1])
                state = src.state  # unused without physics until validation
            else:
                state = evaluation.end_state
                end_pose = state.pose
            rough = roughness(self.ctx.terrain.heightfield, cand.segments)
            cost = edge_cost(
                cand.segments, evaluation, params, limits=self.ctx.limits, roughness_m=rough
            )
            g = src.g + cost
            key = lattice_key(end_pose, params)
            if g >= self.best_g.get(key, math.inf) - G_EPS:
                # Executable, but its cell is already reached more cheaply: no node.
                self.edges.append(edge_record(cand, None, ok, evaluation, "dominated"))
                continue
            node_id = len(self.nodes)
            self.edges.append(edge_record(cand, node_id, ok, evaluation))
            self.best_g[key] = g
            result = evaluation.result if evaluation is not None else None
            memo = evaluation.memo if evaluation is not None else None
            node = Node(
                node_id, end_pose, state, g, src.id, cand.segments, result, cand.reverse, memo
            )
            self.nodes.append(node)
            if at_goal(end_pose, self.goal):
                if cand.kind.is_funnel:
                    self.defer_goal(node)
                    continue
                # As in Hybrid A*, a physically checked motion into the goal region ends
                # the search.
                at_goal_nodes.append(node)
                continue
            self.approach.new_node(node)
            h = self.h(node.pose)
            self.min_h = min(self.min_h, h)
            self.open.push(priority(g, h, node.pose, self.failures, params), NODE, node_id, 1)
            self.approach.endgame_reverse(node)
        return min(at_goal_nodes, key=lambda n: n.g) if at_goal_nodes else None

    def defer_goal(self, node: Node) -> None:
        """A node in the goal region reached by a way through the funnel: on the open list
        at f = its g (no heuristic, no failure penalty: it is the goal), and the cheapest
        such node kept (``deferred_goal``) for a search that ends without popping it."""
        self.open.push(node.g, NODE, node.id, 1)
        self.approach.funnel_tried[1] += 1
        if self.deferred_goal is None:
            self.deferred_batch = self.stats.batches
        if self.deferred_goal is None or node.g < self.deferred_goal.g:
            self.deferred_goal = node

    def deferred_due(self) -> bool:
        """Whether the deferred goal node has waited ``DEFER_BATCHES`` batches: it is the
        plan then."""
        return self.deferred_goal is not None and (
            self.stats.batches - self.deferred_batch >= DEFER_BATCHES
        )

    def drop_deferred(self, node: Node) -> None:
        """``node`` failed its continuous run: it is no longer the deferred goal."""
        if self.deferred_goal is node:
            self.deferred_goal = None

    def best_goal(self, goal_node: Node | None) -> Node | None:
        """The cheaper of ``goal_node`` and the deferred goal node (None: neither); a
        deferred node below a failed plan's stretch (``is_dead``) no longer counts."""
        deferred = self.deferred_goal
        if deferred is not None and self.is_dead(deferred):
            self.deferred_goal = deferred = None
        if goal_node is None or (deferred is not None and deferred.g < goal_node.g):
            return deferred
        return goal_node

    def queue_reverse(self, node: Node) -> None:
        """Queue the reverse expansion of ``node``, with the reverse penalty."""
        self.reverse_queued.add(node.id)
        f = self.priority(node) + self.params.reverse_penalty
        self.open.push(f, NODE, node.id, -1)

    def queue_reverse_on_demand(self) -> None:
        """Reverse on demand: a node most of whose forward motions failed is worth a
        manoeuvre; its reverse successors are expanded as a later entry."""
        if not self.params.reverse:
            return
        for node_id, count in self.forward_failures.items():
            if count >= _REVERSE_AFTER_FAILURES and node_id not in self.reverse_queued:
                self.queue_reverse(self.nodes[node_id])

    def log_progress(self, t_start: float, log: Callable[[str], None]) -> None:
        """At most one line a second: elapsed time against the budget, expansions,
        rollouts, open entries, best f, the heuristic's estimate of what is left (the
        smallest h of any node so far), the failures, and what the evaluator adds (a
        robust one: rollouts per edge, the terrain samples they ran on)."""
        now = time.perf_counter()
        if now - self._last_log < _PROGRESS_EVERY_S:
            return
        self._last_log = now
        params = self.params
        failed = self.stats.rollouts_failed
        fails = ", ".join(f"{k} {v}" for k, v in sorted((o.label, n) for o, n in failed.items()))
        fails = fails or "none"
        log(
            f"{now - t_start:6.1f}/{params.max_wall_s:g} s  expansions "
            f"{self.stats.expansions}/{params.max_expansions}  rollouts {self.stats.rollouts}  "
            f"open {len(self.open)}  best f {self.open.best_f():.1f} s  h left {self.min_h:.1f} s  "
            f"failures: {fails}{self.ctx.evaluator.progress()}"
        )
