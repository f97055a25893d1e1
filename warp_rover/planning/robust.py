"""Robust edge evaluation: each candidate edge simulated on the map and on terrain samples
of its declared error (the scene's ``[uncertainty]``), accepted only when it succeeds on
enough of them, its cost the tail of their costs.

One edge is judged in up to two batches (sequential testing: most edges are decided by
the first):

1. **The hardest corner, then the map.** When the table declares a friction error and no
   height error, every candidate first runs on the hardest corner of it alone (every μ
   at its low end, slippery patches grown, grippy ones shrunk:
   ``uncertainty.hardest_sample``). An edge that succeeds there is taken to succeed on
   every sample (less grip anywhere under its wheels only makes it harder) and is
   accepted after that one run: its successor starts from the corner's end state and
   its cost is the corner's, both the pessimistic case. The others run on the map: an
   edge that fails there is rejected with the map's outcome (the map is the friction's
   best case when ``mu_scale`` ends at 1, and in any case one of the terrains an
   accepted edge must succeed on nearly all of). An edge longer than
   ``SAMPLED_LENGTH_M`` that fails at the corner is rejected there: the search threads
   the risky stretch with shorter edges, whose samples cost little.
2. **The search's samples.** The rest (an edge that needs some of the mapped grip, or
   whose terrain has a height error, which has no worst sign) runs on the
   ``robust_samples`` samples of the search's stream, each from where the path's run on
   that sample ended (else the edge's start state put on that sample:
   ``uncertainty.onto_sample``), in two chunks (sequential
   testing): the first ``SAMPLE_CHUNK``, then the rest only for an edge that is not
   clear yet (it failed within its allowance, or some run came within half a failure
   limit). An edge longer than ``SAMPLED_LENGTH_M`` that fails on one sample is
   rejected there (the long-edge rule of stage 1, for a height error's samples).

The samples are the same for every edge (common random numbers), and each node carries
the samples its path has not failed on and where its runs on them ended
(``EdgeEvaluation.memo``, a :class:`PathSamples`): an edge runs only on those, each from
where the path's run on it stands (a path is driven on a sample as one run, as a
held-out run drives the plan), and is accepted while at least ``ceil((1 − risk) · N)``
of them remain (with the defaults, N = 24 and risk 0.05: 23, one failure along the whole
path). An edge accepted on the samples keeps the map's end state; its cost adds the spread of
the runs it took: ``extra_cost`` is the conditional value at risk of the samples' travel
costs (the mean of the worst ``CVAR_TAIL`` of them) less the map's. The plan's honest
success estimate comes from held-out samples (:meth:`RobustEvaluator.estimate`), never
from these.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..kernels.types import Mode, Outcome
from ..sim.types import RolloutSpec
from ..uncertainty import (
    Stream,
    SuccessEstimate,
    draw_samples,
    hardest_sample,
    onto_sample,
    success_estimate,
)
from .cost import Goal, at_goal
from .evaluator import EdgeEvaluation, NominalEvaluator
from .rollout import PIECE_LENGTH_M, EdgeRollouts, plan_pieces, rollout_chains, rollout_edges
from .segments import Edge

if TYPE_CHECKING:
    from ..geometry import Segment
    from ..params import PlannerParams, UncertaintyParams
    from ..sim.types import RolloutResult
    from ..uncertainty import TerrainSample
    from ..vehicle.state import VehicleState

__all__ = [
    "CVAR_TAIL",
    "SAMPLE_CHUNK",
    "RobustEvaluator",
    "required_successes",
    "run_label",
    "run_on_samples",
    "settle_on",
]

CVAR_TAIL = 0.2
"""The share of an edge's runs whose mean cost is its robust cost (CVaR at 80%)."""

SAMPLED_LENGTH_M = PIECE_LENGTH_M
"""Longest edge [m] run on the search's samples; a longer one that fails at the hardest
corner is rejected (one rollout piece: see ``rollout.PIECE_LENGTH_M``)."""

SAMPLE_CHUNK = 8
"""Samples an undecided edge is first run on; the rest follow only if it is not clear
yet (a failure within the allowance, or a run close to a failure limit)."""

# Margin [m] of the footprint corridor a start is settled on (as World.relax).
_SETTLE_MARGIN = 0.3


def required_successes(samples: int, risk: float) -> int:
    """How many of ``samples`` runs an edge must succeed on: ceil((1 − risk)·N), at least 1."""
    return max(1, math.ceil((1.0 - risk) * samples - 1e-9))


def _travel_cost(run: RolloutResult, params: PlannerParams) -> float:
    """The part of ``cost.edge_cost`` a run decides: time, slip and tilt [s]."""
    tilt = math.degrees(max(run.max_roll, run.max_pitch))
    return run.duration * (1.0 + params.w_slip * run.mean_slip) + params.w_tilt * tilt


def _length(edge: Edge) -> float:
    """Path length [m] of an edge's segments (a pivot has none)."""
    return float(sum(s.length for s in edge.segments))


def _cvar(costs: list[float]) -> float:
    """Mean of the worst ``CVAR_TAIL`` of ``costs`` (at least one)."""
    worst = sorted(costs, reverse=True)
    k = max(1, math.ceil(CVAR_TAIL * len(worst) - 1e-9))
    return sum(worst[:k]) / k


@dataclass(frozen=True)
class PathSamples:
    """What a node carries for the robust evaluator (``EdgeEvaluation.memo``).

    Attributes:
        alive: the search's samples its path has not failed on (bit i: sample i).
        states: for the samples its last edge ran on and succeeded, the state that run
            ended in (sample index → VehicleState): the next edge runs on sample i from
            there, so that a path is driven on each sample as one run, as the held-out
            runs drive the plan. A sample its last edge did not run on (an edge decided
            without samples, or accepted after the first chunk) starts the next edge
            from the map's state moved onto it (``uncertainty.onto_sample``).
    """

    alive: int
    states: dict = field(default_factory=dict)


@dataclass
class RobustStats:
    """What robust evaluation ran: edges judged, and rollouts per stage [-]."""

    edges: int = 0
    screened: int = 0  # decided by the map and the hardest corner alone
    sampled: int = 0  # that needed the search's samples
    rollouts: int = 0

    @property
    def per_edge(self) -> float:
        """Rollouts per judged edge [-]."""
        return self.rollouts / self.edges if self.edges else 0.0


class RobustEvaluator:
    # Its edges' runs are not all on the map: a one-edge plan is validated by a run of
    # its own, never by its edge's rollout.
    edge_runs_on_map = False

    """Edges judged on the map and on terrain samples of ``uncertainty`` (module
    docstring); the plan validated on the map, and estimated on held-out samples.

    Args:
        rollouts: the scene's edge rollouts.
        uncertainty: the scene's ``[uncertainty]`` table.
        patches: the scene's friction patches (each sample scales and moves them).
        ground_mu: the ground's μ the patches are judged against (``default_mu``).
        params: the planner parameters (``risk``, ``robust_samples``, the cost weights).
        settle_s: the time a held-out run's start is settled on its sample [s].
        goal: the goal region (what a held-out run must end in).
    """

    def __init__(
        self,
        rollouts: EdgeRollouts,
        uncertainty: UncertaintyParams,
        patches,
        ground_mu: float,
        params: PlannerParams,
        *,
        settle_s: float,
        goal: Goal,
    ):
        self.rollouts = rollouts
        self.uncertainty = uncertainty
        self.patches = tuple(patches)
        self.params = params
        self.settle_s = settle_s
        self.goal = goal
        self.nominal = NominalEvaluator(rollouts)
        self.samples = draw_samples(
            uncertainty, len(self.patches), Stream.SEARCH, params.robust_samples
        )
        friction_error = uncertainty.mu_scale[0] < 1.0 or uncertainty.boundary_m > 0.0
        self.hardest = (
            hardest_sample(uncertainty, self.patches, ground_mu) if friction_error else None
        )
        self.height_error = uncertainty.height_sigma_m > 0.0
        self.need = required_successes(len(self.samples), params.risk)
        self.everyone = (1 << len(self.samples)) - 1
        # Sequential testing: the first SAMPLE_CHUNK samples, then the rest.
        m = len(self.samples)
        self.chunks = [(0, min(SAMPLE_CHUNK, m))] + (
            [(SAMPLE_CHUNK, m)] if m > SAMPLE_CHUNK else []
        )
        self.stats = RobustStats()

    # -- the search's edges -----------------------------------------------------------

    def evaluate(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """One verdict per edge (module docstring), the edges of a stage in one batch."""
        if not edges:
            return []
        n = len(edges)
        self.stats.edges += n
        alive = [self.everyone if e.memo is None else e.memo.alive for e in edges]
        verdicts: list[EdgeEvaluation | None] = [None] * n
        hard = self._on_corner(edges)
        for k, run in enumerate(hard):
            if run is not None and run.outcome == Outcome.OK:
                verdicts[k] = _with_runs(EdgeEvaluation.of(run), [run], alive[k])
        # A long edge (a whole-route shot, a guided run) that fails at the corner is
        # rejected as the corner's failure: sampling it would cost robust_samples times
        # its whole length, and the search reaches the same place by shorter edges,
        # whose samples are cheap, threading the risky stretch only where it must.
        for k in range(n):
            if verdicts[k] is None and hard[k] is not None and _length(edges[k]) > SAMPLED_LENGTH_M:
                verdicts[k] = _with_runs(EdgeEvaluation.of(hard[k]), [hard[k]], alive[k])
        rest = [k for k in range(n) if verdicts[k] is None]
        self.stats.screened += n - len(rest)
        if not rest:
            return verdicts
        nominal = dict(zip(rest, self._on_map([edges[k] for k in rest])))
        pending = []
        for k in rest:
            ran = [nominal[k]] + ([hard[k]] if hard[k] is not None else [])
            if nominal[k].outcome != Outcome.OK:
                verdicts[k] = _with_runs(EdgeEvaluation.of(nominal[k]), ran, alive[k])
                self.stats.screened += 1
            else:
                pending.append(k)
        if pending:
            self.stats.sampled += len(pending)
            self._sample(edges, pending, nominal, hard, alive, verdicts)
        return verdicts

    def screen(self, edges: list[Edge]) -> list[EdgeEvaluation]:
        """Stage 1 alone, for a screen of many short manoeuvres (the goal funnel, whose
        ways in are judged in full by :meth:`evaluate` when the search takes them): each
        edge on the hardest corner when the table declares a friction error and no
        height error, else (and where the corner failed) on the map; its verdict is that
        run's. One batch per stage, at most two rollouts per edge."""
        if not edges:
            return []
        n = len(edges)
        self.stats.edges += n
        self.stats.screened += n
        hard = self._on_corner(edges)
        rest = [k for k in range(n) if hard[k] is None or hard[k].outcome != Outcome.OK]
        on_map = dict(zip(rest, self._on_map([edges[k] for k in rest])))
        return [EdgeEvaluation.of(on_map.get(k, hard[k])) for k in range(n)]

    def _on_corner(self, edges: list[Edge]) -> list[RolloutResult | None]:
        """Each edge run on the hardest corner, one batch, when the table declares a
        friction error and no height error (else no runs: None each)."""
        if self.hardest is None or self.height_error:
            return [None] * len(edges)
        self.stats.rollouts += len(edges)
        return rollout_edges(
            self.rollouts, [Edge(e.state, e.segments, self.hardest) for e in edges]
        )

    def _on_map(self, edges: list[Edge]) -> list[RolloutResult]:
        """Each edge run on the map, one batch."""
        if not edges:
            return []
        self.stats.rollouts += len(edges)
        return rollout_edges(self.rollouts, edges)

    def _sample(self, edges, pending, nominal, hard, alive, verdicts) -> None:
        """Stage 2 for the ``pending`` edges: the search's samples in chunks (sequential
        testing), each chunk of every pending edge in one batch; ``verdicts`` filled in."""
        runs: dict[int, list[RolloutResult]] = {k: [] for k in pending}
        given_up: set[int] = set()
        ended: dict[int, dict[int, VehicleState]] = {k: {} for k in pending}
        # The samples each edge still lives on, and those it has failed on.
        mask = {k: alive[k] for k in pending}
        open_ = list(pending)
        for lo, hi in self.chunks:
            jobs = [(k, i) for k in open_ for i in range(lo, hi) if mask[k] >> i & 1]
            if not jobs:
                break
            batch = [
                Edge(self._start_on(edges[k], i), edges[k].segments, self.samples[i])
                for k, i in jobs
            ]
            results = rollout_edges(self.rollouts, batch)
            self.stats.rollouts += len(results)
            for (k, i), r in zip(jobs, results):
                runs[k].append(r)
                if r.outcome != Outcome.OK:
                    mask[k] &= ~(1 << i)
                else:
                    ended[k][i] = r.end_state
            still = []
            for k in open_:
                if bin(mask[k]).count("1") < self.need:
                    continue  # clearly failed: decided
                if mask[k] != alive[k] and _length(edges[k]) > SAMPLED_LENGTH_M:
                    # A long edge that failed on a sample is rejected there, as one that
                    # fails at the hardest corner: its other samples would cost their
                    # number times its whole length, and shorter edges thread the place.
                    given_up.add(k)
                    continue
                if hi < len(self.samples) and not self._comfortable(runs[k]):
                    still.append(k)  # not clear yet: the next chunk
            open_ = still
        for k in pending:
            verdicts[k] = self._judge(
                nominal[k], hard[k], runs[k], PathSamples(mask[k], ended[k]), k in given_up
            )

    def _start_on(self, edge: Edge, i: int) -> VehicleState:
        """Where edge ``edge`` starts on sample ``i``: the state the path's run on that
        sample ended in, when its last edge ran there (the path driven on the sample as
        one run); else the edge's start on the map, moved onto the sample."""
        carried = edge.memo.states.get(i) if edge.memo is not None else None
        return carried if carried is not None else onto_sample(edge.state, self.samples[i])

    def _comfortable(self, runs: list[RolloutResult]) -> bool:
        """Whether every run of an edge so far succeeded with room to spare (a deviation,
        heading error and tilt at most half their failure limits): then its remaining
        samples are not run (sequential testing's early acceptance)."""
        p = self.params
        for r in runs:
            if r.outcome != Outcome.OK or r.max_deviation > 0.5 * p.d_max:
                return False
            if math.degrees(r.max_heading_deviation) > 0.5 * p.heading_dev_max_deg:
                return False
            if math.degrees(max(r.max_roll, r.max_pitch)) > 0.5 * p.max_tilt_deg:
                return False
        return bool(runs)

    def _judge(
        self,
        nominal: RolloutResult,
        hard: RolloutResult | None,
        runs: list[RolloutResult],
        path: PathSamples,
        given_up: bool = False,
    ) -> EdgeEvaluation:
        """The verdict on an edge from its runs on the search's samples: accepted while
        at least ``need`` samples are alive on its path (``path``: their bits and the
        states its runs ended in), unless it was ``given_up`` (a long edge that failed on
        a sample: rejected)."""
        everything = [nominal, *([hard] if hard is not None else []), *runs]
        if given_up or bin(path.alive).count("1") < self.need:
            failed = [r for r in runs if r.outcome != Outcome.OK]
            worst = Counter(r.outcome for r in failed).most_common(1)[0][0]
            first = next(r for r in failed if r.outcome == worst)
            return _with_runs(EdgeEvaluation.of(first), everything, path.alive)
        ok = [r for r in runs if r.outcome == Outcome.OK]
        tail = _cvar([_travel_cost(r, self.params) for r in ok]) if ok else 0.0
        extra = max(0.0, tail - _travel_cost(nominal, self.params))
        return _accepted(nominal, everything, extra, path)

    def progress(self) -> str:
        """The progress line's note: rollouts per judged edge, and the share of edges
        the first stage decided."""
        st = self.stats
        share = st.screened / st.edges if st.edges else 0.0
        return f"  samples/edge {st.per_edge:.1f} ({share:.0%} decided without samples)"

    # -- the plan ---------------------------------------------------------------------

    def validate(self, start_state: VehicleState, edges: list[list[Segment]]) -> RolloutResult:
        """The plan re-simulated on the map (``validated`` keeps its meaning)."""
        return self.nominal.validate(start_state, edges)

    def estimate(
        self, start_state: VehicleState, edges: list[list[Segment]], *, count: int, first: int = 0
    ) -> tuple[SuccessEstimate, list[RolloutResult]]:
        """The plan run on ``count`` held-out samples (the validation stream from sample
        ``first``: samples the search never saw), each from the start settled on its
        sample, in pieces as the validation runs it; the success estimate and the runs."""
        samples = draw_samples(self.uncertainty, len(self.patches), Stream.VALIDATION, count, first)
        runs = run_on_samples(self.rollouts, start_state, edges, samples, self.settle_s)
        labels = [run_label(r, self.goal) for r in runs]
        return success_estimate(labels, self.uncertainty.seed), runs


def run_label(run: RolloutResult, goal: Goal) -> str:
    """ "ok" for a run that ended ok inside the goal tolerance, else what happened
    (its outcome's label, or "off_goal")."""
    if run.outcome != Outcome.OK:
        return run.outcome.label
    return "ok" if at_goal(run.end_state.pose, goal) else "off_goal"


def run_on_samples(
    rollouts: EdgeRollouts,
    start_state: VehicleState,
    edges: list[list[Segment]],
    samples: list[TerrainSample],
    settle_s: float,
) -> list[RolloutResult]:
    """A plan (its ``edges``) run from ``start_state`` on each terrain sample, in one
    batch: the start settled on the sample (``settle_on``), then the plan in pieces as
    the validation runs it (``rollout.plan_pieces``)."""
    starts = settle_on(rollouts, start_state, samples, settle_s)
    pieces = plan_pieces(edges)
    return rollout_chains(rollouts, [(s, pieces) for s in starts], slack_s=2.0, samples=samples)


def settle_on(
    rollouts: EdgeRollouts, state: VehicleState, samples: list[TerrainSample], settle_s: float
) -> list[VehicleState]:
    """``state`` (at rest on the map) put on each sample and relaxed there with the
    brakes on for ``settle_s`` [s], as one batch (``World.relax`` on a sample); a sample
    with neither friction nor height error keeps ``state`` itself."""
    moved = [onto_sample(state, s) for s in samples]
    if settle_s <= 0.0 or all(s.is_nominal for s in samples):
        return moved
    sim = rollouts.simulator
    specs = [
        RolloutSpec(
            state=st,
            mode=Mode.HOLD,
            duration=settle_s + 0.01,
            corridor=rollouts.corridor(st.pose, _SETTLE_MARGIN),
            sample=s,
        )
        for st, s in zip(moved, samples)
    ]
    steps = int(round(settle_s / sim.sim.dt))
    out = []
    for res in sim.relax(specs, steps):
        end = res.end_state
        # At rest by construction: the last kinetic-energy peak has been taken out.
        end.body_v[:] = 0.0
        end.body_w[:] = 0.0
        end.particle_qd[:] = 0.0
        out.append(end)
    return out


def _accepted(
    nominal: RolloutResult, runs: list[RolloutResult], extra_cost: float, path: PathSamples
) -> EdgeEvaluation:
    """An accepted edge: the map's run for its successor, with the spread's cost."""
    base = EdgeEvaluation.of(nominal)
    return EdgeEvaluation(
        outcome=base.outcome,
        end_state=base.end_state,
        duration=base.duration,
        mean_slip=base.mean_slip,
        max_roll=base.max_roll,
        max_pitch=base.max_pitch,
        max_deviation=base.max_deviation,
        extra_cost=float(extra_cost),
        result=nominal,
        rollouts=tuple(runs),
        memo=path,
    )


def _with_runs(evaluation: EdgeEvaluation, runs: list[RolloutResult], alive: int) -> EdgeEvaluation:
    """``evaluation`` counting every run the edge took, with the ``alive`` samples and no
    sample states: an edge decided without samples (a successor restarts each sample
    from its state moved onto it), or a rejected one (no successor)."""
    memo = PathSamples(alive, {})
    return EdgeEvaluation(**{**evaluation.__dict__, "rollouts": tuple(runs), "memo": memo})
