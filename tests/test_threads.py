"""Two host threads stepping one batch (``sim.threads``): the same results as one thread,
bit for bit, whichever thread steps which rollout when."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import plane_world

from warp_rover.planning.rollout import edge_spec
from warp_rover.planning.segments import Edge, Segment
from warp_rover.sim import threads as sim_threads


@pytest.fixture(scope="module")
def worlds():
    kw = {"size": (20.0, 12.0), "start": (4.0, 6.0, 0.0)}
    worlds = {t: plane_world(threads=t, **kw) for t in (1, 2)}
    worlds[2].simulator.min_rollouts_per_thread = 1  # seven rollouts: split them anyway
    return worlds


def _specs(world):
    """Seven edges from the settled start: straights and arcs, forward and reverse, with
    time limits from 0.4 s to 4.6 s so that they end at different steps (some time out)."""
    start = world.settled_state(world.scene.start)
    km = 1.0 / world.scene.planner.min_turn_radius
    specs = []
    for k, (f, d) in enumerate(((0, 1), (1, 1), (-1, 1), (0.5, 1), (0, -1), (-0.5, -1), (1, 1))):
        spec = edge_spec(world, Edge(start, [Segment(tuple(start.pose), f * km, 1.5, d)]))
        spec.duration = 0.4 + 0.7 * k
        specs.append(spec)
    return specs


def test_two_threads_equal_one_bit_for_bit_while_rollouts_move(worlds, monkeypatch):
    """Seven rollouts ending at different times, on one thread and on two: outcomes,
    durations, trajectories, end poses and soil are bit-identical. On two threads the
    rollouts still running are split again at every chunk of 50 steps (each owned by
    exactly one thread), the split changes as rollouts finish, and the finished ones are
    owned by none."""
    splits = []
    assign = sim_threads._assign

    def recording(rb, running, cost):
        assign(rb, running, cost)
        masks = np.stack([o.numpy() for o in rb.owners])
        splits.append((running.copy(), masks))

    monkeypatch.setattr(sim_threads, "_assign", recording)
    one = worlds[1].simulator.run(_specs(worlds[1]))
    two = worlds[2].simulator.run(_specs(worlds[2]))
    assert len({r.outcome for r in one}) > 1  # some succeed, some time out
    for a, b in zip(one, two):
        assert a.outcome == b.outcome and a.duration == b.duration and a.steps == b.steps
        assert np.array_equal(a.trajectory.body_pose, b.trajectory.body_pose)
        assert np.array_equal(a.end_state.body_x, b.end_state.body_x)
        assert np.array_equal(a.end_state.particle_gid, b.end_state.particle_gid)
        assert np.array_equal(a.end_state.particle_q, b.end_state.particle_q)
    assert len(splits) > 10
    for running, masks in splits:
        assert np.array_equal(masks.sum(axis=0), running)
    assert len({m.tobytes() for _, m in splits}) > 2


@pytest.mark.parametrize(
    "cost, parts",
    [([1.0] * 4, 2), ([5.0, 1, 1, 1, 1, 1], 2), ([1.0, 2, 3], 3), ([3.0], 2), ([], 2),
     (list(np.random.default_rng(0).uniform(60, 200, 31)), 2)],
)  # fmt: skip
def test_contiguous_split_is_the_best_one_of_consecutive_runs(cost, parts):
    """Every index lands in exactly one run, the runs are consecutive and in order, and
    their largest total is the least of every split into ``parts`` consecutive runs
    (found by brute force for two parts; for three, of the item ranges), to 1e-9."""
    groups = sim_threads.split_contiguous(cost, parts)
    assert len(groups) == parts
    assert [i for g in groups for i in g] == list(range(len(cost)))
    worst = max((sum(cost[i] for i in g) for g in groups), default=0.0)
    if parts == 2:
        best = min((max(sum(cost[:k]), sum(cost[k:])) for k in range(len(cost) + 1)), default=0)
    else:
        n = len(cost)
        best = min(
            max(sum(cost[:a]), sum(cost[a:b]), sum(cost[b:]))
            for a in range(n + 1)
            for b in range(a, n + 1)
        )
    assert worst <= best + 1e-9
