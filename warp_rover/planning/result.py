"""Result assembly: the record of each edge tried, and the :class:`PlanResult` of a search
(the path rebuilt from the goal node, validated by one re-simulation from the start, with
its statistics and wall times)."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from ..geometry import Segment, sample_segments
from ..kernels.types import Outcome
from .cost import at_goal, goal_error
from .stall import stall_reason, stall_report
from .types import Candidate, EdgeRecord, Node, PlanResult, SearchStats

if TYPE_CHECKING:
    from ..sim.types import RolloutResult
    from ..vehicle.state import VehicleState
    from .confirm import PlanCheck
    from .evaluator import EdgeEvaluation, EdgeEvaluator
    from .search import Search

__all__ = ["edge_record", "finish", "unreachable"]


def edge_record(
    c: Candidate,
    dst: int | None,
    outcome: Outcome,
    evaluation: EdgeEvaluation | None,
    detail: str = "",
) -> EdgeRecord:
    """The plan.json record of candidate ``c`` tried with ``outcome`` (``evaluation``:
    the physics' verdict, None when it was not simulated)."""
    ev = evaluation
    return EdgeRecord(
        src=c.src.id,
        dst=dst,
        primitive=c.primitive,
        candidate_kind=c.kind,
        outcome=outcome,
        max_deviation_m=float(ev.max_deviation) if ev is not None else 0.0,
        max_tilt_deg=float(math.degrees(max(ev.max_roll, ev.max_pitch))) if ev is not None else 0.0,
        duration_s=float(ev.duration) if ev is not None else 0.0,
        path=sample_segments(c.segments, 0.25)[:, :2],
        detail=detail,
        kinds=tuple(seg.kind for seg in c.segments),
    )


def _path(search: Search, goal_node: Node | None) -> tuple[list[int], list[Segment]]:
    """The node ids from the start to ``goal_node`` and their segments (empty without
    a goal node)."""
    path_nodes: list[int] = []
    segments: list[Segment] = []
    if goal_node is None:
        return path_nodes, segments
    node: Node | None = goal_node
    while node is not None:
        path_nodes.append(node.id)
        node = search.nodes[node.parent] if node.parent is not None else None
    path_nodes.reverse()
    for i in path_nodes[1:]:
        segments.extend(search.nodes[i].segments)
    return path_nodes, segments


def finish(
    search: Search,
    start_state: VehicleState,
    status: str,
    goal_node: Node | None,
    wall: float,
    evaluator: EdgeEvaluator,
    *,
    check: PlanCheck | None = None,
) -> PlanResult:
    """Rebuild the path to ``goal_node``, validate it by one re-simulation from the
    start (``evaluator.validate``), estimate its success on held-out terrain samples
    when the evaluator knows the map's error (``evaluator.estimate``, the validation's
    time includes it), and fill in the wall times (``wall``: the search's [s]). ``check``:
    the continuous run the search already made of the plan to ``goal_node``
    (``confirm.confirm``), used as the validation. Without a plan, say where the search
    stalled (``stall.stall_report``) and why it ended (``stall.stall_reason``)."""
    path_nodes, segments = _path(search, goal_node)
    cost = goal_node.g if goal_node is not None else math.nan
    stats = search.stats
    c2g = search.guide.cost_to_go
    if c2g is not None:
        stats.heuristic["refinements"] = c2g.refinements
        stats.heuristic["refine_s"] = c2g.refine_s
    stats.heuristic["whole_route_tries"] = len(search.approach.whole_tried)
    stats.funnel = search.approach.funnel_summary()
    stall = None
    reason = None
    if goal_node is None:
        stall = stall_report(search)
        reason = stall_reason(status, stall, search)
        stats.reason = reason
    t_val = time.perf_counter()
    validation: RolloutResult | None = None
    validated = False
    goal_err = (math.nan, math.nan)
    goal = search.goal
    if check is not None and goal_node is check.node and check.validation is not None:
        validation = check.validation
        stats.validation_reused = check.reused
    elif len(path_nodes) == 2 and goal_node.result is not None and evaluator.edge_runs_on_map:
        # One edge from the start: its rollout is a continuous run from the start
        # along the whole plan, which is what the validation would re-simulate, bit
        # for bit (tests/test_planner.py); only its time limit was shorter, and it
        # ended inside it.
        validation = goal_node.result
        stats.validation_reused = True
    elif segments:
        validation = evaluator.validate(
            start_state, [search.nodes[i].segments for i in path_nodes[1:]]
        )
    if validation is not None:
        end_pose = validation.end_state.pose
        goal_err = goal_error(end_pose, goal)
        validated = validation.outcome == Outcome.OK and at_goal(end_pose, goal)
    elif goal_node is not None and not segments:
        # The settled start already lies in the goal tolerance: the plan is empty and
        # its continuous run is the settled start itself.
        goal_err = goal_error(start_state.pose, goal)
        validated = at_goal(start_state.pose, goal)
    robustness, sample_runs = None, []
    estimate_s = search.estimate_s
    count = search.params.validation_samples
    if check is not None and goal_node is check.node and check.robustness is not None:
        robustness, sample_runs = check.robustness, check.sample_runs
    elif goal_node is not None and segments and count > 0:
        t_est = time.perf_counter()
        estimated = evaluator.estimate(
            start_state, [search.nodes[i].segments for i in path_nodes[1:]], count=count
        )
        if estimated is not None:  # None: the map taken as exact, nothing was run
            estimate_s += time.perf_counter() - t_est
            robustness, sample_runs = estimated
    t_val = time.perf_counter() - t_val
    w = stats.wall_s
    w.total = wall + t_val
    w.physics = search.physics_s + t_val
    w.search = wall - search.physics_s
    # The continuous runs the search made of the plans it found are validation too.
    w.validation = t_val + search.validation_s
    w.estimate = estimate_s
    return PlanResult(
        status=status,
        nodes=search.nodes,
        path_nodes=path_nodes,
        edges=search.edges,
        stats=stats,
        cost=cost,
        validation=validation,
        validated=validated,
        goal_error=goal_err,
        start_state=start_state,
        segments=segments,
        reason=reason,
        stall=stall,
        robustness=robustness,
        sample_runs=sample_runs,
    )


def unreachable(
    start_state: VehicleState,
    t_start: float,
    *,
    physics: bool,
    evaluation: str,
    reason: str,
    goal_check: dict | None = None,
    heuristic_s: float = 0.0,
    check_s: float = 0.0,
) -> PlanResult:
    """The result for a goal the checks before the search refused (``feasibility``): no
    search at all (``t_start``: when the search began, ``time.perf_counter`` [s];
    ``reason``: why; ``goal_check``: the checks' figures; ``heuristic_s``: the 2-D
    cost-to-go's build time when the refusal needed it [s]; ``check_s``: the checks'
    wall time [s])."""
    stats = SearchStats(physics=physics, reason=reason, goal_check=goal_check)
    stats.evaluation = evaluation
    stats.wall_s.total = time.perf_counter() - t_start
    stats.wall_s.search = time.perf_counter() - t_start
    stats.wall_s.heuristic = heuristic_s
    stats.wall_s.goal_check = check_s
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
        reason=reason,
    )
