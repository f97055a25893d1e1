"""The physical level as the search sees it: an edge evaluator turns candidate edges into
verdicts, one :class:`EdgeEvaluation` per edge, however many rollouts each took.

The search reads only the aggregate: whether the edge is executable (``outcome``), the
state its successor node starts from (``end_state``), the cost inputs (``duration``,
``mean_slip``, ``max_roll``, ``max_pitch``, ``extra_cost``), what plan.json records
(``max_deviation``) and the rollouts it ran (counted in the statistics). So an
evaluator that runs several rollouts per edge plugs in without a change to the search:
for instance one edge on K terrain samples, accepted when enough of them succeed, its
duration their mean and ``extra_cost`` a multiple of their spread, ``result`` (and
``end_state``) the rollout on the nominal terrain.

:class:`NominalEvaluator` is the one-rollout evaluator: each edge is simulated once, on
the scene's terrain, and its evaluation is that rollout's figures unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from ..kernels.types import Outcome
from .rollout import EdgeRollouts, plan_pieces, rollout_chains, rollout_edges

if TYPE_CHECKING:
    from ..geometry import Segment
    from ..sim.types import RolloutResult
    from ..uncertainty import SuccessEstimate
    from ..vehicle.state import VehicleState
    from .segments import Edge

__all__ = ["EdgeEvaluation", "EdgeEvaluator", "NominalEvaluator"]


@dataclass(frozen=True)
class EdgeEvaluation:
    """The physics' verdict on one candidate edge, over every rollout it ran.

    Attributes:
        outcome: ``Outcome.OK`` when the edge is executable, else the failure it is
            recorded with.
        end_state: the state a successor node starts from (or, failed, where the
            failure penalty and the goal approach place the failure: its pose).
        duration: the edge's travel time t for the cost [s].
        mean_slip: its mean slip ratio [-].
        max_roll, max_pitch: its largest roll and pitch of the chassis [rad].
        max_deviation: its largest distance from the nominal segments [m].
        extra_cost: a cost [s] the evaluator adds to the edge cost (a spread over
            samples); 0 for one nominal rollout.
        result: the rollout the successor node keeps: its trajectory is the plan's
            validation when the plan is this one edge from the start.
        rollouts: every rollout run for the edge (``result`` among them).
        memo: what the evaluator carries along the path: the successor node keeps it
            and hands it back with the edges from that node (``Edge.memo``); None for
            one nominal rollout.
    """

    outcome: Outcome
    end_state: VehicleState
    duration: float
    mean_slip: float
    max_roll: float
    max_pitch: float
    max_deviation: float
    extra_cost: float
    result: RolloutResult
    rollouts: tuple[RolloutResult, ...]
    memo: object = None

    @classmethod
    def of(cls, result: RolloutResult) -> EdgeEvaluation:
        """The evaluation of an edge simulated once: that rollout's figures."""
        return cls(
            outcome=result.outcome,
            end_state=result.end_state,
            duration=result.duration,
            mean_slip=result.mean_slip,
            max_roll=result.max_roll,
            max_pitch=result.max_pitch,
            max_deviation=result.max_deviation,
            extra_cost=0.0,
            result=result,
            rollouts=(result,),
        )

    @property
    def ok(self) -> bool:
        """Whether the edge is executable."""
        return self.outcome == Outcome.OK


class EdgeEvaluator(Protocol):
    """Simulates candidate edges for the search and re-simulates its plan.

    ``edge_runs_on_map``: whether an accepted edge's ``result`` ran on the map itself
    (then a one-edge plan's validation is that rollout)."""

    edge_runs_on_map: bool

    def evaluate(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """One evaluation per edge, in order; the edges of one call are one batch."""
        ...

    def validate(self, start_state: VehicleState, edges: list[list[Segment]]) -> RolloutResult:
        """The whole plan, its ``edges`` (each a list of segments), re-simulated from
        ``start_state`` in one continuous run."""
        ...

    def estimate(
        self, start_state: VehicleState, edges: list[list[Segment]], *, count: int, first: int = 0
    ) -> tuple[SuccessEstimate, list[RolloutResult]] | None:
        """The plan's success estimate on ``count`` held-out terrain samples and their
        runs; None when the map is taken as exact."""
        ...

    def progress(self) -> str:
        """What the progress line adds ("" for one rollout per edge)."""
        ...

    def screen(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """A cheaper verdict per edge for a screen of many short manoeuvres (the goal
        funnel) whose survivors are judged again by :meth:`evaluate` when the search
        takes them. Optional: an evaluator without it is asked to ``evaluate``."""
        ...


class NominalEvaluator:
    """One rollout per edge on the scene's terrain (:mod:`~warp_rover.planning.rollout`).

    Args:
        rollouts: the scene's edge rollouts.
    """

    # Every edge's rollout runs on the map: a one-edge plan's rollout is its validation.
    edge_runs_on_map = True

    def __init__(self, rollouts: EdgeRollouts):
        self.rollouts = rollouts

    def evaluate(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """Each edge simulated once, all in one batch (``rollout.rollout_edges``)."""
        return [EdgeEvaluation.of(r) for r in rollout_edges(self.rollouts, edges)]

    def validate(self, start_state: VehicleState, edges: list[list[Segment]]) -> RolloutResult:
        """One run of the plan in pieces of up to ``rollout.PIECE_LENGTH_M`` that end
        only where an edge ended (``rollout.plan_pieces``), each from the previous
        piece's end state, with 2 s of slack per piece."""
        pieces = plan_pieces(edges)
        return rollout_chains(self.rollouts, [(start_state, pieces)], slack_s=2.0)[0]

    def estimate(self, start_state, edges, *, count: int, first: int = 0) -> None:
        """None: the map is taken as exact, there is nothing to estimate."""
        return None

    def screen(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """The same as :meth:`evaluate`: one rollout per edge is already the cheapest."""
        return self.evaluate(edges)

    def progress(self) -> str:
        """Nothing: one rollout per edge."""
        return ""
