"""Robust edge evaluation: the map and its hardest corner first, the search's samples
only for undecided edges, in chunks, with the samples each path still lives on carried
from node to node; and a robust plan's honest success estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import plane_scene

from warp_rover.kernels.types import Outcome
from warp_rover.params import PlannerParams, UncertaintyParams
from warp_rover.planning import robust
from warp_rover.planning.cost import Goal
from warp_rover.planning.segments import Edge
from warp_rover.scene.schema import Patch
from warp_rover.sim.types import RolloutResult, Trajectory
from warp_rover.vehicle.state import VehicleState


def _result(outcome, duration=2.0, deviation=0.01):
    state = VehicleState(np.zeros((10, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (10, 1)),
                         np.zeros((10, 3)), np.zeros((10, 3)))  # fmt: skip
    return RolloutResult(outcome, duration, deviation, 0.0, 0.0, 0.0, 0.0, 0.0, state,
                         Trajectory.empty(), 0, 0)  # fmt: skip


class FakeRollouts:
    """Each edge's outcome from its sample, so the test knows exactly what every run
    gives: edge ``e`` fails on the map when ``fails[e]`` holds "map", at the hardest
    corner when it holds "hard", and on a drawn sample whose index it holds; counts the
    runs."""

    def __init__(self, fails, near_limit=()):
        self.fails = fails
        self.near_limit = set(near_limit)
        self.runs = 0

    def __call__(self, rollouts, edges, **kw):
        out = []
        for e in edges:
            key = e.segments[0].name
            if e.sample is None:
                which = "map"
            elif e.sample.index < 0:
                which = "hard"
            else:
                which = e.sample.index
            scale = 1.0 if e.sample is None else e.sample.ground_scale
            ok = which not in self.fails.get(key, ())
            dev = 0.2 if key in self.near_limit else 0.01
            out.append(_result(Outcome.OK if ok else Outcome.SLIP, 2.0 / scale, dev))
        self.runs += len(out)
        return out


def _evaluator(monkeypatch, fake, **params):
    monkeypatch.setattr(robust, "rollout_edges", fake)
    u = UncertaintyParams(mu_scale=(0.6, 1.0), seed=3)
    patch = (Patch("circle", center=(5.0, 5.0), radius=1.0, mu=0.2),)
    p = PlannerParams(**params)
    return robust.RobustEvaluator(
        None, u, patch, 0.8, p, settle_s=0.0, goal=Goal((0.0, 0.0, 0.0), 1.0, 1.0)
    )


class Seg:
    """A stand-in segment: a name the fake rollouts key on, and a path length [m]."""

    def __init__(self, name, length=1.5):
        self.name, self.length = name, length


def _edge(name, memo=None, length=1.5):
    return Edge(None, [Seg(name, length)], memo=memo)


def test_required_successes():
    """An edge must succeed on ceil((1 − risk)·N) samples: 23 of 24 at risk 0.05, all 8
    of 8, and at least one."""
    assert robust.required_successes(24, 0.05) == 23
    assert robust.required_successes(8, 0.05) == 8
    assert robust.required_successes(20, 0.05) == 19
    assert robust.required_successes(3, 0.5) == 2 and robust.required_successes(1, 0.5) == 1


def test_map_failure_and_hardest_success_decide_without_samples(monkeypatch):
    """An edge that holds at the hardest corner (μ × 0.6) is accepted after that one run,
    with the corner's time as its own; one that fails there and on the map is rejected
    with the map's outcome after two; no sample runs, and every sample stays alive."""
    fake = FakeRollouts({"fails": {"map", "hard"}})
    ev = _evaluator(monkeypatch, fake)
    bad, good = ev.evaluate([_edge("fails"), _edge("easy")])
    assert bad.outcome == Outcome.SLIP and good.outcome == Outcome.OK
    assert fake.runs == 3 and len(good.rollouts) == 1 and len(bad.rollouts) == 2
    assert good.memo.alive == ev.everyone and ev.stats.sampled == 0
    assert good.duration == pytest.approx(2.0 / 0.6) and good.extra_cost == 0.0


def test_undecided_edges_are_judged_on_the_samples(monkeypatch):
    """An edge that fails at the hardest corner runs on the samples: it is accepted when
    at most one of the 24 fails (risk 0.05) and rejected otherwise, with the samples'
    failure; the memo drops exactly the samples it failed on, and a path that lost one
    sample cannot lose another."""
    fake = FakeRollouts(
        {"one": {"hard", 3}, "two": {"hard", 3, 17}, "other": {"hard", 9}},
        near_limit={"one", "two", "other"},
    )
    ev = _evaluator(monkeypatch, fake)
    one, two, other = ev.evaluate([_edge("one"), _edge("two"), _edge("other")])
    assert one.outcome == Outcome.OK and other.outcome == Outcome.OK
    assert two.outcome == Outcome.SLIP
    assert one.memo.alive == ev.everyone & ~(1 << 3)
    assert len(one.rollouts) == 2 + 24
    after = ev.evaluate([_edge("other", memo=one.memo)])[0]
    assert after.outcome == Outcome.SLIP  # samples 3 and 9 lost along the path
    again = ev.evaluate([_edge("one", memo=one.memo)])[0]
    assert again.outcome == Outcome.OK and len(again.rollouts) == 2 + 23  # 3 not rerun


def test_long_edges_that_fail_at_the_corner_are_not_sampled(monkeypatch):
    """A 20 m edge (longer than one rollout piece) that fails at the hardest corner is
    rejected there, after that one run; a 1.5 m one that fails there runs on the map and
    the samples."""
    fake = FakeRollouts({"long": {"hard"}, "short": {"hard"}}, near_limit={"long", "short"})
    ev = _evaluator(monkeypatch, fake)
    long_, short = ev.evaluate([_edge("long", length=20.0), _edge("short")])
    assert long_.outcome == Outcome.SLIP and len(long_.rollouts) == 1
    assert short.outcome == Outcome.OK and len(short.rollouts) == 2 + 24


def test_comfortable_edges_stop_after_the_first_chunk(monkeypatch):
    """An undecided edge whose first 8 sample runs all succeed far from every limit is
    accepted without the other 16; one close to a limit runs on all 24."""
    fake = FakeRollouts({}, near_limit={"tight"})
    ev = _evaluator(monkeypatch, fake)
    ev.hardest = None  # undecided without the corner: as with a height error
    ev.height_error = True
    calm, tight = ev.evaluate([_edge("calm"), _edge("tight")])
    assert calm.outcome == tight.outcome == Outcome.OK
    assert len(calm.rollouts) == 1 + robust.SAMPLE_CHUNK
    assert len(tight.rollouts) == 1 + 24


def test_cvar_is_the_mean_of_the_worst_fifth():
    """The tail cost is the mean of the worst ceil(0.2·n) costs."""
    assert robust._cvar([1.0, 2.0, 3.0, 4.0, 10.0]) == 10.0
    assert robust._cvar([float(v) for v in range(1, 11)]) == pytest.approx(9.5)


@pytest.fixture(scope="module")
def robust_plan():
    """A 12 x 8 m plane with an ice disc between start and goal, and a declared error:
    μ 0.7–1.0 and patch edges ±1 m."""
    from warp_rover.planning.search import Planner
    from warp_rover.world import World

    scene = plane_scene(
        size=(12.0, 8.0),
        start=(1.5, 4.0, 0.0),
        goal=(10.5, 4.0, 0.0),
        friction=[{"shape": "circle", "center": [6.0, 4.6], "radius": 1.2, "mu": 0.1}],
        uncertainty={"mu_scale": [0.7, 1.0], "boundary_m": 1.0, "seed": 2},
        planner={"validation_samples": 16},
    )
    world = World(scene)
    start = world.settled_state(scene.start)
    return world, Planner(world.search_context(), quiet=True).run(start)


def test_robust_plan_reports_its_success_on_held_out_samples(robust_plan):
    """With an [uncertainty] table the plan is found, validated on the map, and carries
    a success estimate on 16 held-out samples (the validation stream, not the search's)
    whose interval holds its rate; the search judged edges on samples."""
    world, result = robust_plan
    assert result.status == "found" and result.validated
    est = result.robustness
    assert est is not None and est.samples == 16 and len(result.sample_runs) == 16
    lo, hi = est.ci95
    assert lo <= est.success_rate <= hi
    assert sum(est.outcomes.values()) == 16
    ev = world.search_context().evaluator
    assert isinstance(ev, robust.RobustEvaluator)
    assert math.isfinite(result.cost)
    # The held-out runs' time is a part of the validation's, and of the physics'.
    w = result.stats.wall_s
    assert 0.0 < w.estimate <= w.validation <= w.physics <= w.total


def test_long_edges_that_fail_on_a_sample_are_rejected_there(monkeypatch):
    """With a height error (no corner), a 20 m edge that fails on one sample of the first
    chunk is rejected after that chunk; a 1.5 m one with the same failure runs on all 24
    and is accepted (one failure is within the allowance)."""
    fake = FakeRollouts({"long": {2}, "short": {2}}, near_limit={"long", "short"})
    ev = _evaluator(monkeypatch, fake)
    ev.hardest = None
    ev.height_error = True
    long_, short = ev.evaluate([_edge("long", length=20.0), _edge("short")])
    assert long_.outcome == Outcome.SLIP and len(long_.rollouts) == 1 + robust.SAMPLE_CHUNK
    assert short.outcome == Outcome.OK and len(short.rollouts) == 1 + 24


def test_the_screen_runs_the_corner_then_the_map_and_never_the_samples(monkeypatch):
    """``screen`` (the goal funnel's verdicts): an edge that holds at the hardest corner
    is accepted on that run, with its time; one that fails there is judged by its run on
    the map, whether that succeeds or fails; no sample runs."""
    fake = FakeRollouts({"fails": {"map", "hard"}, "tight": {"hard", 1, 2}})
    ev = _evaluator(monkeypatch, fake)
    bad, good, tight = ev.screen([_edge("fails"), _edge("easy"), _edge("tight")])
    assert fake.runs == 3 + 2
    assert bad.outcome == Outcome.SLIP and tight.outcome == Outcome.OK
    assert good.outcome == Outcome.OK and good.duration == pytest.approx(2.0 / 0.6)
    assert tight.duration == pytest.approx(2.0)  # the map's run
    assert ev.stats.sampled == 0 and ev.stats.rollouts == 5
    ev.height_error = True  # no corner with a height error: the map alone
    assert [v.outcome for v in ev.screen([_edge("easy"), _edge("fails")])] == [
        Outcome.OK,
        Outcome.SLIP,
    ]
    assert fake.runs == 5 + 2


class TracingRollouts(FakeRollouts):
    """FakeRollouts whose runs end in a state marked with their sample (body 0's x is
    100 + the sample's index; the map's run ends at 0), recording where each run of an
    edge started (``starts[(name, sample index)]``)."""

    def __init__(self, fails, near_limit=()):
        super().__init__(fails, near_limit)
        self.starts = {}

    def __call__(self, rollouts, edges, **kw):
        out = super().__call__(rollouts, edges, **kw)
        for e, r in zip(edges, out):
            index = None if e.sample is None else e.sample.index
            self.starts[(e.segments[0].name, index)] = e.state
            end = r.end_state.copy()
            end.body_x[0, 0] = 0.0 if index is None else 100.0 + index
            r.end_state = end
        return out


def test_a_path_is_driven_on_each_sample_as_one_run(monkeypatch):
    """An edge accepted on the samples hands its successor the state each sample's run
    ended in, and the next edge runs on sample i from there (not from the map's state
    moved onto it); a sample the edge failed on carries nothing, and an edge decided
    without samples hands on no sample states."""
    fake = TracingRollouts({"first": {"hard", 5}, "second": {"hard"}}, near_limit={"first"})
    ev = _evaluator(monkeypatch, fake)
    first = ev.evaluate([_edge("first")])[0]
    assert first.outcome == Outcome.OK
    assert sorted(first.memo.states) == [i for i in range(24) if i != 5]
    assert first.memo.states[7].body_x[0, 0] == 107.0
    second = ev.evaluate([Edge(first.end_state, [Seg("second")], memo=first.memo)])[0]
    assert second.outcome == Outcome.OK
    for i in range(robust.SAMPLE_CHUNK):
        if i == 5:
            assert ("second", 5) not in fake.starts  # failed on the path: not rerun
        else:
            assert fake.starts[("second", i)] is first.memo.states[i]
    assert fake.starts[("second", None)] is first.end_state  # the map's run: the map's state
    easy = ev.evaluate([_edge("easy", memo=first.memo)])[0]
    assert len(easy.rollouts) == 1 and easy.memo.states == {}
    assert easy.memo.alive == first.memo.alive
