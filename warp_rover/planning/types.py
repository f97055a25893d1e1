"""The planner's data: search nodes, candidate edges, the edges tried, the statistics and
the result of a search."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..geometry import Segment, SegmentKind
from ..kernels.types import Outcome
from ..sim.types import RolloutResult
from ..uncertainty import SuccessEstimate
from ..vehicle.state import VehicleState
from .kinds import CandidateKind

if TYPE_CHECKING:
    from .funnel import Approach

__all__ = ["Candidate", "EdgeRecord", "Node", "PlanResult", "SearchStats", "WallTimes"]


@dataclass
class Node:
    """A search node: a state the rover reached in simulation.

    Attributes:
        id: index in the planner's node list; the start is 0.
        pose: vehicle pose (x [m], y [m], θ [rad]) of ``state``; without physics, the
            nominal end pose of the edge from the parent.
        state: the full simulated state (bodies, controllers, soil near the wheels) the
            node's successors start from; without physics, the parent's state.
        g: cost from the start [s]: the sum of the edge costs (``cost.edge_cost``).
        parent: id of the node this one was reached from; None for the start.
        segments: the nominal segments of the edge from the parent; empty for the start.
        result: the rollout of that edge that the node keeps (the evaluation's
            ``result``); None for the start and without physics.
        reverse: whether that edge is driven in reverse.
        memo: what the edge evaluator attached to the edge (``EdgeEvaluation.memo``),
            handed back with every edge from this node; None for the start.
    """

    id: int
    pose: tuple[float, float, float]
    state: VehicleState
    g: float
    parent: int | None
    segments: list[Segment] = field(default_factory=list)
    result: RolloutResult | None = None
    reverse: bool = False
    memo: object = None


@dataclass
class Candidate:
    """A successor edge to check: from node ``src`` along ``segments``.

    Attributes:
        src: the node the edge starts from.
        segments: the nominal segments, chained from ``src.pose``.
        kind: the successor family and variant that made it (:class:`CandidateKind`).
        primitive: its name in plan.json, starting with ``kind.label``:
            "fwd k=+0.333 L=1.5", "rev …", "pivot +45", "guided L=12.0", "shot:dubins".
        g_est: lazy evaluation: the estimated cost at its end before it is simulated,
            ``src.g`` plus the nominal edge cost [s]; NaN until estimated.
        way: a way through the goal funnel: the funnel approach it ends with (or, a
            ``FUNNEL`` way, arrives at); None otherwise.
    """

    src: Node
    segments: list[Segment]
    kind: CandidateKind
    primitive: str
    g_est: float = float("nan")
    way: Approach | None = None

    @property
    def reverse(self) -> bool:
        """Whether it is a reverse primitive (a failed one does not count towards
        reverse on demand, and its node is reached in reverse)."""
        return self.kind == CandidateKind.REVERSE


@dataclass
class EdgeRecord:
    """One edge tried, for plan.json and the plots.

    Attributes:
        src: id of the node it starts from.
        dst: id of the node it created; None when it failed or was dominated.
        primitive: the candidate's name (``Candidate.primitive``).
        candidate_kind: the candidate's :class:`CandidateKind`.
        outcome: ``Outcome.OK``, ``GEOMETRY`` or a rollout failure.
        max_deviation_m: largest distance from the nominal segments [m] (0 untried).
        max_tilt_deg: largest roll or pitch of the chassis [deg] (0 untried).
        duration_s: simulated duration [s] (0 untried).
        path: the sampled nominal (x, y) [m], (n, 2).
        detail: why a geometric check failed, "dominated", or "".
        kinds: the ``SegmentKind`` of each of its segments.
    """

    src: int
    dst: int | None
    primitive: str
    candidate_kind: CandidateKind
    outcome: Outcome
    max_deviation_m: float
    max_tilt_deg: float
    duration_s: float
    path: np.ndarray
    detail: str = ""
    kinds: tuple[SegmentKind, ...] = ()


@dataclass
class WallTimes:
    """Wall-clock time of one search [s]: ``total`` = ``search`` + ``physics``, where
    ``physics`` includes the final ``validation`` and the ``funnel``'s build (when this
    search built it) and ``search`` the ``heuristic``'s build and the ``goal_check``.
    ``validation`` includes ``estimate``: the held-out runs of the success estimate (on
    an uncertain map; 0 otherwise)."""

    total: float = 0.0
    physics: float = 0.0
    search: float = 0.0
    validation: float = 0.0
    heuristic: float = 0.0
    goal_check: float = 0.0
    funnel: float = 0.0
    estimate: float = 0.0

    def as_dict(self) -> dict[str, float]:
        """The plan.json ``stats.wall_s`` object."""
        return {
            "total": self.total,
            "physics": self.physics,
            "search": self.search,
            "validation": self.validation,
            "heuristic": self.heuristic,
            "goal_check": self.goal_check,
            "funnel": self.funnel,
            "estimate": self.estimate,
        }


@dataclass
class SearchStats:
    """Counters of one search.

    Attributes:
        expansions: (node, direction) entries expanded [-].
        rollouts: edges simulated [-].
        shots: analytic shots simulated [-].
        batches: expansion batches with at least one candidate past the geometric check:
            rollout batches, or with physics off the batches that would have been [-].
        pruned: successors skipped before any check, their end cell already reached more
            cheaply (duplicate pruning) [-].
        rollouts_failed: failed edges per ``Outcome``, in the order first seen.
        reason: why the search ended early (an unreachable goal); None otherwise.
        goal_check: the checks before the search (``feasibility.GoalCheck.as_dict``);
            None when none ran.
        funnel: the goal funnel's figures (``funnel.GoalFunnel.summary``): built or
            reused, its approaches, the rollouts it ran; None when the search needed
            none.
        wall_s: the wall-clock times.
        physics: whether edges were simulated (False: the geometric ablation).
        evaluation: "lazy" or "eager" (``PlannerParams.evaluation``).
        validation_reused: the plan is one edge from the start, whose rollout served as
            the validation (the same continuous run from the start, bit for bit).
        validation_failures: found plans whose continuous run from the start failed, each
            sent back to the search (``confirm``) [-].
        risk_retries: validated plans sent back to the search because their held-out
            runs showed them riskier than ``risk`` allows [-].
        heuristic: the heuristic's figures: kind, cell [m], cells, configurations
            placed, whether the friction prior is on, and the start's h [s] (its build
            time is ``wall_s.heuristic``).
    """

    expansions: int = 0
    rollouts: int = 0
    shots: int = 0
    batches: int = 0
    pruned: int = 0
    rollouts_failed: dict[Outcome, int] = field(default_factory=dict)
    reason: str | None = None
    goal_check: dict | None = None
    funnel: dict | None = None
    wall_s: WallTimes = field(default_factory=WallTimes)
    physics: bool = True
    evaluation: str = "lazy"
    validation_reused: bool = False
    validation_failures: int = 0
    risk_retries: int = 0
    heuristic: dict = field(default_factory=dict)

    def count_failure(self, outcome: Outcome) -> None:
        """Count one failed edge that ended with ``outcome``."""
        self.rollouts_failed[outcome] = self.rollouts_failed.get(outcome, 0) + 1

    def as_dict(self) -> dict:
        """The plan.json ``stats`` object (keys in the order plan.json has always had)."""
        out: dict = {
            "expansions": self.expansions,
            "rollouts": self.rollouts,
            "shots": self.shots,
            "batches": self.batches,
            "pruned": self.pruned,
            "rollouts_failed": {o.label: n for o, n in self.rollouts_failed.items()},
        }
        if self.reason is not None:
            out["reason"] = self.reason
        if self.goal_check is not None:
            out["goal_check"] = dict(self.goal_check)
        if self.funnel is not None:
            out["funnel"] = dict(self.funnel)
        out["wall_s"] = self.wall_s.as_dict()
        out["physics"] = self.physics
        out["evaluation"] = self.evaluation
        out["validation_reused"] = self.validation_reused
        if self.validation_failures:
            out["validation_failures"] = self.validation_failures
        if self.risk_retries:
            out["risk_retries"] = self.risk_retries
        out["heuristic"] = dict(self.heuristic)
        return out


@dataclass
class PlanResult:
    """The result of one search.

    Attributes:
        status: "found", "no_path" (the open list ran empty, or the goal is not
            connected to the start) or "budget_exhausted" (``max_expansions`` or
            ``max_wall_s`` reached).
        nodes: every node created, indexed by ``Node.id``.
        path_nodes: ids of the nodes from the start to the goal; empty unless found.
        edges: every edge tried, in the order tried.
        stats: the counters and wall times.
        cost: the goal node's cost g [s]; NaN unless found.
        validation: the whole plan re-simulated from the start in one run; None unless
            found.
        validated: the validation ended "ok" inside the goal tolerance.
        goal_error: the validation's end pose against the goal: distance [m] and
            absolute heading error [rad]; NaN without a validation.
        start_state: the settled state the search started from.
        segments: the nominal segments of the plan, start to goal; empty unless found.
        reason: why no plan was found, one line: the goal check that refused the goal
            (``no_path`` before any search), the open list running empty, or the budget
            and where the search stalled; None when found.
        stall: where a search that ran out of budget stalled (``stall.stall_report``);
            None otherwise.
        robustness: the plan's success estimate on held-out terrain samples of the
            scene's ``[uncertainty]``; None when the map is taken as exact.
        sample_runs: those held-out runs (the fan of the plots).
    """

    status: str
    nodes: list[Node]
    path_nodes: list[int]
    edges: list[EdgeRecord]
    stats: SearchStats
    cost: float
    validation: RolloutResult | None
    validated: bool
    goal_error: tuple[float, float]
    start_state: VehicleState
    segments: list[Segment]
    reason: str | None = None
    stall: dict | None = None
    robustness: SuccessEstimate | None = None
    sample_runs: list[RolloutResult] = field(default_factory=list)
