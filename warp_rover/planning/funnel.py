"""The goal funnel: the ways into the goal from its neighbourhood, found by simulation
before the search looks for them blindly, and reused by every later search to the goal.

**Approaches** (:func:`approach_candidates`): short manoeuvres that end in the goal
region, each from an approach pose on a ring round the goal (built backwards from the
goal pose, so that the nominal manoeuvre ends on it):

- ``straight``: on the goal heading, ``_STRAIGHT_M`` before the goal (forwards in) or past
  it (reverse in);
- ``arc``: a quarter circle of radius r_min or 2 r_min, or an eighth of one of 2 r_min,
  turning into the goal heading, left or right, forwards or in reverse;
- ``two-point``: a quarter circle of 2 r_min one way then a quarter circle in the other
  direction of travel into the goal (forwards then reverse, or reverse then forwards),
  either hand: the rover arrives facing away from the goal heading and backs round;
- ``pivot``: arriving at the goal position headed k·45° off the goal heading (k = ±1,
  ±2, ±3, 4) and turning on the spot in steps of at most 45°, each from where the last
  one ended, as the search's pivot nodes do. On a slope the rover slides downhill while
  its wheels skid round; a pivot that ends outside the goal region is tried again from
  an arrival point moved against that drift (the slope's drift).

**Build** (:func:`build_funnel`): an approach is simulated only when its approach pose
and its path pass the geometric check, cross no blocked cell and no ground where the
friction cannot hold the rover (the 2-D cost-to-go's hold ratio at least
``_HOLD_LIMIT``), and the 2-D cost-to-go connects its approach pose to the goal. The
rover is settled at rest at every approach pose in one batch (``SearchContext.rest``)
and the manoeuvres are simulated by the context's edge evaluator's screen in one batch
(``EdgeEvaluator.screen``; the pivots one batch per step): the funnel is a screen of
which manoeuvres are worth trying, and each way through it is judged in full (on an
uncertain map, on the terrain samples) when the search takes it. An approach succeeds
when each of its rollouts is executable and the last ends inside the goal region.

**Use** (``goal_approach``): the approach poses that succeeded are the search's
intermediate goals: the shots aim at them (then run their manoeuvre), the guided
successor's route may end on one, and a node near the goal pivots into it when the
drift the funnel measured for its heading brings it inside the region.

**Reuse**: a funnel is keyed on the goal region, the settings it was built with and the
evaluator (:func:`funnel_key`) and kept in ``SearchContext.funnels`` (a world's), so a
later query to the same goal on the same world reuses it at no cost.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..geometry import Segment, advance_pose, sample_segments, wrap_angle
from ..kernels.types import Outcome
from .checks import FAILURE_REASONS, geometric_check, placement_failures
from .cost import at_goal
from .segments import Edge

if TYPE_CHECKING:
    from ..vehicle.state import VehicleState
    from .context import SearchContext
    from .cost import Goal
    from .heuristics import CostToGo

__all__ = [
    "APPROACH_KINDS",
    "Approach",
    "GoalFunnel",
    "approach_candidates",
    "build_funnel",
    "funnel_key",
    "get_funnel",
]

APPROACH_KINDS = ("straight", "arc", "two-point", "pivot")
"""The manoeuvre families of the funnel, in the order they are listed."""

# The straight approach's length [m].
_STRAIGHT_M = 2.0
# Pivot arrivals: k·45° off the goal heading.
_PIVOT_ARRIVALS = (1, -1, 2, -2, 3, -3, 4)
_PIVOT_STEP = math.radians(45.0)
# An approach crossing ground whose slope demand over friction reaches this is not
# simulated (it would slide), as the shots' filter.
_HOLD_LIMIT = 1.0
# Slack [s] of each approach rollout's time limit, as a search edge's.
_SLACK_S = 1.0


@dataclass(frozen=True)
class Approach:
    """One way into the goal and how its simulation went.

    Attributes:
        kind: its family, one of :data:`APPROACH_KINDS`.
        name: its family and variant ("arc r=3.0 90 left fwd").
        pose: the approach pose (x [m], y [m], θ [rad]) its manoeuvre starts from (a
            pivot's: its arrival point, moved against the drift when that was needed).
        segments: the nominal manoeuvre from ``pose`` (a pivot's steps as first tried,
            all at ``pose``; each step was simulated from where the last one ended).
        direction: +1 driven into the goal forwards, -1 in reverse, 0 a pivot.
        simulated: whether it was simulated (else ``detail`` says why not).
        ok: it was simulated and ended inside the goal region.
        outcome: the (last) rollout's outcome; ``GEOMETRY`` when the geometric check
            refused it.
        end_pose: where the simulated rover ended (x, y, θ), or None.
        duration: its simulated time [s] (0 unsimulated).
        steps: a pivot's simulated pose before each step and at its end (x, y, θ);
            empty for the others.
        detail: why it was not simulated, or why a simulated one failed.
    """

    kind: str
    name: str
    pose: tuple[float, float, float]
    segments: tuple[Segment, ...]
    direction: int
    simulated: bool = False
    ok: bool = False
    outcome: Outcome = Outcome.RUNNING
    end_pose: tuple[float, float, float] | None = None
    duration: float = 0.0
    steps: tuple[tuple[float, float, float], ...] = ()
    detail: str = ""

    @property
    def drift(self) -> tuple[float, float] | None:
        """A simulated pivot's drift (end less arrival, x and y [m]); None otherwise."""
        if self.kind != "pivot" or len(self.steps) < 2:
            return None
        return (self.steps[-1][0] - self.steps[0][0], self.steps[-1][1] - self.steps[0][1])


@dataclass
class GoalFunnel:
    """The ways into one goal region, and what building them cost.

    Attributes:
        goal: the goal region.
        approaches: every approach considered, in :data:`APPROACH_KINDS` order.
        rollouts: rollouts the build ran (the edge evaluator's) [-].
        settled: approach poses settled at rest [-].
        build_s: wall time of the build [s].
        uses: searches that used it (1 for the one that built it).
    """

    goal: Goal
    approaches: list[Approach]
    rollouts: int = 0
    settled: int = 0
    build_s: float = 0.0
    uses: int = 0
    pivot_records: list[tuple[float, float, float, float, float]] = field(default_factory=list)

    @property
    def ways(self) -> list[Approach]:
        """The approaches that succeeded."""
        return [a for a in self.approaches if a.ok]

    def pivot_drift(self, heading: float, tol: float = math.radians(25.0)):
        """The drift (x, y) [m] a stepwise pivot into the goal heading from ``heading``
        [rad] had in the funnel's simulations: of the recorded pivot steps (every
        simulated pivot, from each of its steps on to its end) the one that started
        nearest ``heading``, within ``tol`` [rad]; None when none did."""
        best, out = tol, None
        for th, dx, dy, *_ in self.pivot_records:
            err = abs(wrap_angle(th - heading))
            if err <= best:
                best, out = err, (dx, dy)
        return out

    def summary(self, *, reused: bool) -> dict:
        """plan.json's ``stats.funnel``: whether it was reused, its size, the ways by
        family, the rollouts its build took (its wall time is ``stats.wall_s.funnel``)."""
        by_kind: dict[str, list[int]] = {k: [0, 0, 0] for k in APPROACH_KINDS}
        for a in self.approaches:
            row = by_kind[a.kind]
            row[0] += 1
            row[1] += a.simulated
            row[2] += a.ok
        return {
            "reused": reused,
            "approaches": len(self.approaches),
            "simulated": sum(a.simulated for a in self.approaches),
            "ways": len(self.ways),
            "by_kind": {
                k: {"approaches": v[0], "simulated": v[1], "ways": v[2]} for k, v in by_kind.items()
            },
            "rollouts": self.rollouts,
            "settled": self.settled,
            "ways_list": [
                {"name": a.name, "pose": [round(float(v), 4) for v in a.pose]} for a in self.ways
            ],
        }


def _back(end, kappa: float, length: float, direction: int) -> Segment:
    """The segment of curvature ``kappa`` [1/m], ``length`` [m] and ``direction`` that ends
    at vehicle pose ``end``: its start is ``end`` moved back along the same circle."""
    x, y, th = advance_pose(end[0], end[1], end[2], kappa, -length * direction)
    return Segment((float(x), float(y), float(th)), kappa, length, direction)


def pivot_steps(pose, goal_heading: float, heading_slack: float) -> list[float]:
    """The turns [rad] of a stepwise pivot from ``pose`` to within ``heading_slack`` [rad]
    of ``goal_heading``: equal steps of at most 45°; empty when already within it."""
    err = wrap_angle(goal_heading - pose[2])
    if abs(err) <= heading_slack + 1e-9:
        return []
    turn = err - math.copysign(heading_slack, err)
    n = max(1, int(math.ceil(abs(turn) / _PIVOT_STEP - 1e-9)))
    return [turn / n] * n


def approach_candidates(goal, min_turn_radius: float, *, reverse: bool, pivot: bool,
                        heading_slack: float) -> list[Approach]:  # fmt: skip
    """The funnel's approaches to the ``goal`` pose (module docstring), unsimulated."""
    g = tuple(float(v) for v in goal[:3])
    r = min_turn_radius
    dirs = (1, -1) if reverse else (1,)
    word = {1: "fwd", -1: "rev"}
    out: list[Approach] = []
    for d in dirs:
        seg = _back(g, 0.0, _STRAIGHT_M, d)
        name = f"straight {_STRAIGHT_M:g} {word[d]}"
        out.append(Approach("straight", name, seg.start, (seg,), d))
    for radius, turn in ((r, 90.0), (2.0 * r, 90.0), (2.0 * r, 45.0)):
        for side, hand in ((1, "left"), (-1, "right")):
            for d in dirs:
                seg = _back(g, side / radius, radius * math.radians(turn), d)
                name = f"arc r={radius:g} {turn:g} {hand} {word[d]}"
                out.append(Approach("arc", name, seg.start, (seg,), d))
    if reverse:
        radius = 2.0 * r
        quarter = 0.5 * math.pi * radius
        for last in (-1, 1):
            for side, hand in ((1, "left"), (-1, "right")):
                into = _back(g, side / radius, quarter, last)
                first = _back(into.start, -side / radius, quarter, -last)
                name = f"two-point r={radius:g} {hand} {word[-last]}-{word[last]}"
                out.append(Approach("two-point", name, first.start, (first, into), last))
    if pivot:
        for k in _PIVOT_ARRIVALS:
            arrival = (g[0], g[1], g[2] + k * _PIVOT_STEP)
            turns = pivot_steps(arrival, g[2], heading_slack)
            if not turns:
                continue
            segs = tuple(Segment.pivot(arrival, t) for t in turns)
            out.append(Approach("pivot", f"pivot {45 * k:+d}", arrival, segs, 0))
    return out


def funnel_key(ctx: SearchContext, heading_slack: float) -> tuple:
    """What a funnel depends on: the goal region, the manoeuvres' settings, the geometric
    check's limits and the evaluator (its ``funnel_key`` attribute, else its class)."""
    p = ctx.params
    ev = ctx.evaluator
    return (
        tuple(round(float(v), 6) for v in ctx.goal.pose),
        round(ctx.goal.position_tol, 6),
        round(ctx.goal.heading_tol, 6),
        round(heading_slack, 6),
        p.min_turn_radius,
        p.reverse,
        p.pivot,
        p.static_tilt_max_deg,
        p.min_stability_deg,
        p.min_clearance,
        getattr(ev, "funnel_key", type(ev).__qualname__),
    )


def get_funnel(ctx: SearchContext, cost_to_go: CostToGo | None, heading_slack: float):
    """The context's funnel for its goal: the one its ``funnels`` cache holds (reused:
    True), else one built now (:func:`build_funnel`) and cached. Returns (funnel,
    reused); (None, False) without ``ctx.rest``."""
    if ctx.rest is None:
        return None, False
    key = funnel_key(ctx, heading_slack)
    cache = ctx.funnels
    if cache is not None and key in cache:
        funnel = cache[key]
        funnel.uses += 1
        return funnel, True
    funnel = build_funnel(ctx, cost_to_go, heading_slack)
    funnel.uses = 1
    if cache is not None:
        cache[key] = funnel
    return funnel, False


def _filter(ctx: SearchContext, cost_to_go: CostToGo | None, cands: list[Approach]):
    """Split the candidates into those worth simulating and those refused, with why."""
    if not cands:
        return [], []
    reasons = geometric_check(ctx.placer, ctx.params, [list(a.segments) for a in cands])
    # The geometric check skips each path's first sample: the approach pose itself too.
    codes = placement_failures(ctx.placer.place(np.array([a.pose for a in cands])), ctx.params)
    keep, refused = [], []
    for a, why, code in zip(cands, reasons, codes):
        why = FAILURE_REASONS[int(code)] or why
        if not why and cost_to_go is not None:
            xy = sample_segments(list(a.segments), 0.25)
            if not math.isfinite(cost_to_go.at(a.pose[0], a.pose[1])):
                why = "the 2-D cost-to-go does not connect its pose to the goal"
            elif not math.isfinite(cost_to_go.along(xy)):
                why = "crosses a blocked cell"
            elif cost_to_go.worst_hold(xy) >= _HOLD_LIMIT:
                why = "crosses ground whose friction cannot hold the rover"
        if why:
            refused.append(_replace(a, outcome=Outcome.GEOMETRY, detail=why))
        else:
            keep.append(a)
    return keep, refused


def _replace(a: Approach, **kw) -> Approach:
    from dataclasses import replace

    return replace(a, **kw)


def build_funnel(ctx: SearchContext, cost_to_go: CostToGo | None, heading_slack: float):
    """Build the funnel of the context's goal (module docstring): candidates, filter, one
    settle batch, one rollout batch for the drives and the first pivot steps, one per
    further step, and a second round for pivots that drifted out of the goal region."""
    t0 = time.perf_counter()
    p, goal = ctx.params, ctx.goal
    cands = approach_candidates(
        goal.pose, p.min_turn_radius, reverse=p.reverse, pivot=p.pivot, heading_slack=heading_slack
    )
    keep, refused = _filter(ctx, cost_to_go, cands)
    funnel = GoalFunnel(goal, [])
    done = _simulate(ctx, keep, funnel)
    # Second round: the pivots that completed but drifted out of the region, from an
    # arrival point moved back by their drift.
    again = []
    for a in done:
        if a.kind == "pivot" and not a.ok and a.outcome == Outcome.OK and a.drift is not None:
            dx, dy = a.drift
            arrival = (goal.pose[0] - dx, goal.pose[1] - dy, a.pose[2])
            segs = tuple(Segment.pivot(arrival, s.turn) for s in a.segments)
            again.append(_replace(a, pose=arrival, segments=segs, simulated=False,
                                  name=f"{a.name} against the drift"))  # fmt: skip
    keep2, refused2 = _filter(ctx, cost_to_go, again)
    done2 = _simulate(ctx, keep2, funnel)
    order = {a.name: k for k, a in enumerate(cands)}
    funnel.approaches = sorted(
        done + refused + done2 + refused2,
        key=lambda a: (order.get(a.name.replace(" against the drift", ""), 0), a.name),
    )
    funnel.build_s = time.perf_counter() - t0
    return funnel


def _simulate(ctx: SearchContext, approaches: list[Approach], funnel: GoalFunnel):
    """Settle the rover at every approach pose (one batch) and simulate the approaches
    through the edge evaluator: the drives in one batch with every pivot's first step,
    then one batch per further step."""
    if not approaches:
        return []
    goal = ctx.goal
    # The evaluator's screen where it has one: the ways through the funnel are judged
    # in full when the search takes them, so the funnel only needs to know which
    # manoeuvres are worth it (on an uncertain map, the hardest corner or the map).
    judge = getattr(ctx.evaluator, "screen", None) or ctx.evaluator.evaluate
    states = ctx.rest.settle(np.array([a.pose for a in approaches]))
    funnel.settled += len(approaches)
    # Each approach's pending rollouts: drives run whole, pivots a step at a time.
    cur: list[VehicleState] = list(states)
    steps: list[list[tuple[float, float, float]]] = [[tuple(st.pose)] for st in states]
    left = [list(a.segments) if a.kind == "pivot" else None for a in approaches]
    result: list[Approach | None] = [None] * len(approaches)
    duration = [0.0] * len(approaches)
    running = list(range(len(approaches)))
    while running:
        edges = []
        for k in running:
            a = approaches[k]
            if a.kind == "pivot":
                seg = left[k].pop(0)
                edges.append(Edge(cur[k], [Segment.pivot(cur[k].pose, seg.turn)]))
            else:
                edges.append(Edge(cur[k], list(a.segments)))
        evaluations = judge(edges)
        funnel.rollouts += sum(len(e.rollouts) for e in evaluations)
        still = []
        for k, ev in zip(running, evaluations):
            a = approaches[k]
            cur[k] = ev.end_state
            duration[k] += float(ev.duration)
            end = tuple(float(v) for v in ev.end_state.pose)
            if a.kind == "pivot":
                steps[k].append(end)
            if ev.ok and a.kind == "pivot" and left[k]:
                still.append(k)
                continue
            inside = ev.ok and at_goal(end, goal)
            detail = ""
            if not inside:
                detail = ev.outcome.label if not ev.ok else "ends outside the goal region"
            result[k] = _replace(
                a,
                simulated=True,
                ok=inside,
                outcome=ev.outcome,
                end_pose=end,
                duration=duration[k],
                steps=tuple(steps[k]) if a.kind == "pivot" else (),
                detail=detail,
            )
            if a.kind == "pivot" and ev.ok:
                # Every step on to the end is a record of the drift from its heading.
                for s in steps[k][:-1]:
                    funnel.pivot_records.append((s[2], end[0] - s[0], end[1] - s[1], s[0], s[1]))
        running = still
    return [r for r in result if r is not None]
