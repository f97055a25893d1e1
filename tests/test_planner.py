"""The two-level planner: optimality on open ground, keep-out zones, unreachable goals,
determinism, batched expansion, and physics in the loop against the geometric ablation."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import plane_scene

from warp_rover.cli import main
from warp_rover.kernels.types import Outcome
from warp_rover.planning.search import Planner
from warp_rover.scene import parse_scene
from warp_rover.scene.shapes import friction_map, keep_out_mask
from warp_rover.world import World


def _plan(world, **kw):
    start = world.settled_state(world.scene.start)
    return Planner(world.search_context(), quiet=True, **kw).run(start)


@pytest.fixture(scope="module")
def flat_world():
    return World(plane_scene(size=(16.0, 10.0), start=(2.0, 5.0, 0.0), goal=(13.0, 5.0, 0.0)))


@pytest.fixture(scope="module")
def flat_plan(flat_world):
    return _plan(flat_world)


def test_open_ground_cost_near_straight_line(flat_world, flat_plan):
    """On flat open ground the plan's cost is within 1.15x the straight-line travel time
    (distance / cruise speed), and the plan is validated by re-simulation."""
    r = flat_plan
    assert r.status == "found" and r.validated
    straight = 11.0 / flat_world.scene.planner.cruise_speed
    assert r.cost <= 1.15 * straight, (r.cost, straight)
    assert r.goal_error[0] <= flat_world.scene.goal_tolerance[0]


def test_one_edge_plan_is_its_own_validation(flat_world, flat_plan):
    """On open ground the plan is one edge from the start (the guided route), so its
    rollout serves as the validation; re-simulating the plan from the start in a run of
    its own gives the same outcome and the same trajectory, bit for bit."""
    r = flat_plan
    assert len(r.path_nodes) == 2 and r.stats.validation_reused
    again = Planner(flat_world.search_context(), quiet=True).validate(r.start_state, r.segments)
    assert again.outcome == r.validation.outcome == Outcome.OK
    assert np.array_equal(again.trajectory.body_pose, r.validation.trajectory.body_pose)
    assert np.array_equal(again.end_state.body_x, r.validation.end_state.body_x)
    # The map is taken as exact: no held-out runs, so no estimate time.
    assert r.robustness is None and r.stats.wall_s.estimate == 0.0


def test_arcs_past_a_half_circle_are_cut_and_tracked(flat_world):
    """An analytic path whose arc turns 198° (5.2 m at r = 1.5 m) is cut into arcs of at
    most 90° (the TRACK controller fails an arc past a half circle at its first step);
    the controller tracks the cut arc to its end ("ok", within the 0.3 m sub-goal
    tolerance of the end pose)."""
    from warp_rover.geometry import segment_end
    from warp_rover.planning.dubins import NominalPath, PathSegment
    from warp_rover.planning.segments import MAX_SEGMENT_TURN, path_segments

    st = flat_world.settled_state((5.0, 5.0, 0.0))
    path = NominalPath(tuple(st.pose), (PathSegment("R", 5.2, -1.0 / 1.5, 1),), "R")
    segs = path_segments(st.pose, path)
    assert len(segs) == 3 and all(abs(s.kappa) * s.length <= MAX_SEGMENT_TURN for s in segs)
    planner = Planner(flat_world.search_context(), quiet=True)
    cut = planner.validate(st, segs)
    end = segment_end(segs[-1])
    x, y = cut.end_state.pose[:2]
    assert cut.outcome == Outcome.OK and math.hypot(x - end[0], y - end[1]) <= 0.3


OBSTACLE = {"shape": "rectangle", "center": [6.5, 4.0], "size": [1.2, 3.0]}


# An uninformed search (straight-line heuristic, primitives only), where batching many
# nodes pays; the defaults reach this goal in a handful of batches whatever K is.
UNINFORMED = {
    "heuristic": "euclidean",
    "guided_length": 0.0,
    "heuristic_weight": 2.0,
    "primitive_length": 2.0,
    "cruise_speed": 1.0,
}


def _obstacle_scene(evaluation: str = "lazy", k: int = 4, **planner):
    return plane_scene(
        size=(13.0, 8.0),
        start=(2.0, 4.0, 0.0),
        goal=(11.5, 4.0, 0.0),
        keep_out=[OBSTACLE],
        planner={"evaluation": evaluation, "batch_nodes": k, **planner},
    )


@pytest.fixture(scope="module")
def obstacle_plans():
    """The same keep-out scene planned with the defaults, lazily and eagerly, and by an
    uninformed eager search with K = 1 and K = 8 nodes per batch, with the physics off
    (the batches are counted the same, without their rollouts)."""
    plans = {
        k: _plan(World(_obstacle_scene("eager", k, **UNINFORMED)), physics=False) for k in (1, 8)
    }
    plans["lazy"] = _plan(World(_obstacle_scene()))
    plans["eager"] = _plan(World(_obstacle_scene("eager")))
    return plans


def test_keep_out_zone_is_avoided(obstacle_plans):
    """A keep-out zone between start and goal is avoided: no sample of the re-simulated
    trajectory, chassis centre or corner wheel, lies inside it."""
    zone = _obstacle_scene().keep_out
    assert len(zone) == 1
    for r in (obstacle_plans["lazy"], obstacle_plans["eager"]):
        assert r.status == "found" and r.validated
        pose = r.validation.trajectory.body_pose
        assert len(pose) > 0
        pts = pose[:, [0, 4, 5, 8, 9], :2].reshape(-1, 2)  # chassis and corner wheels
        assert not keep_out_mask(zone, pts[:, 0], pts[:, 1]).any()


def test_unreachable_goal_gives_no_path_quickly(tmp_path):
    """A goal ringed by keep-out zones gives ``no_path`` and exit code 1, in seconds."""
    ring = [
        {"shape": "rectangle", "center": [12.0, 7.5], "size": [4.0, 0.4]},
        {"shape": "rectangle", "center": [12.0, 2.5], "size": [4.0, 0.4]},
        {"shape": "rectangle", "center": [10.0, 5.0], "size": [0.4, 5.4]},
        {"shape": "rectangle", "center": [14.0, 5.0], "size": [0.4, 5.4]},
    ]
    scene = tmp_path / "ring.toml"
    lines = [
        'name = "ring"',
        "[terrain]",
        'source = "plane"',
        "size = [18.0, 10.0]",
        "[start]",
        "pose = [2.0, 5.0, 0.0]",
        "[goal]",
        "pose = [12.0, 5.0, 0.0]",
    ]
    for z in ring:
        lines += [
            "[[keep_out]]",
            'shape = "rectangle"',
            f"center = {z['center']}",
            f"size = {z['size']}",
        ]
    scene.write_text("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    code = main(
        ["plan", str(scene), "--out", str(tmp_path / "out"), "--quiet", "--no-plot", "--no-usd"]
    )
    assert code == 1
    assert time.perf_counter() - t0 < 30.0
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert doc["status"] == "no_path" and doc["validated"] is False


def test_same_scene_same_plan(tmp_path):
    """The same scene and seed give the same plan.json, timings aside."""
    docs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        assert main(["plan", "flat", "--out", str(out), "--quiet", "--no-plot", "--no-usd"]) == 0
        d = json.loads((out / "plan.json").read_text())
        d["stats"].pop("wall_s")
        docs.append(d)
    assert docs[0] == docs[1]


def test_batched_expansion_k1_and_k8(obstacle_plans):
    """Uninformed eager expansion with K = 1 and K = 8 both find plans around the
    obstacle, and K = 8 needs fewer batches than K = 1."""
    for k in (1, 8):
        assert obstacle_plans[k].status == "found"
        assert obstacle_plans[k].stats.evaluation == "eager"
    b1, b8 = obstacle_plans[1].stats.batches, obstacle_plans[8].stats.batches
    assert b8 < b1, (b1, b8)


def test_lazy_plans_cost_no_more_than_eager(obstacle_plans):
    """With the default heuristic, lazy evaluation (simulate an edge only when it reaches
    the front, the default) loses no plan quality against eager expansion (simulate every
    successor of K = 4 nodes): its plan around the obstacle costs at most 15% more than
    the eager one, and the lazy search simulates fewer edges. (With pivots the lazy
    search finds a cheaper plan than the eager one on this scene, 18.1 s against 21.2 s,
    the eager plan's cost before pivots too.)"""
    lazy, eager = obstacle_plans["lazy"], obstacle_plans["eager"]
    assert lazy.stats.evaluation == "lazy" and lazy.status == "found"
    assert lazy.cost <= 1.15 * eager.cost, (lazy.cost, eager.cost)
    assert lazy.stats.rollouts < eager.stats.rollouts, (lazy.stats.rollouts, eager.stats.rollouts)


def _slippery_scene():
    d = {
        "name": "slippery-small",
        "terrain": {
            "source": "procedural",
            "size": [26.0, 16.0],
            "seed": 3,
            "default_mu": 0.8,
            "procedural": {
                "hill_amplitude": 0.15,
                "hill_wavelength": 14.0,
                "octaves": 2,
                "slope_deg": 6.0,
                "slope_direction_deg": 90.0,
            },
        },
        "friction": [{"shape": "circle", "center": [13.0, 8.0], "radius": 3.0, "mu": 0.05}],
        "start": {"pose": [3.0, 8.0, 0.0]},
        "goal": {"pose": [23.0, 8.0, 0.0], "tolerance": [0.6, 25.0]},
    }
    return parse_scene(d, "<slippery-small>", Path("."))


@pytest.mark.slow
def test_physics_in_the_loop_avoids_slippery_patch():
    """The paper's Figure 8 in small: an ice patch (μ = 0.05) on a 6° side slope lies on
    the direct route. With physics on the plan is found and validated and no trajectory
    sample lies on the ice; with physics off (geometry only) the plan crosses the ice and
    its validation by re-simulation fails."""
    s = _slippery_scene()
    w = World(s)
    on = _plan(w, physics=True)
    assert on.status == "found" and on.validated
    p = on.validation.trajectory.body_pose[:, 0, :2]
    assert len(p) > 0
    assert (friction_map(s.terrain.default_mu, s.friction, p[:, 0], p[:, 1]) > 0.2).all()
    off = _plan(w, physics=False)
    assert off.status == "found"
    assert len(off.segments) > 0
    nominal = np.array([seg.start[:2] for seg in off.segments])
    mu = friction_map(s.terrain.default_mu, s.friction, nominal[:, 0], nominal[:, 1])
    assert (mu < 0.2).any(), "the geometric plan should go straight over the ice"
    assert not off.validated


def test_hill_too_steep_is_skirted():
    """A hill whose flanks exceed the tilt limits is skirted: the re-simulated plan's
    chassis never tilts past the static limit and never climbs near the top."""
    d = {
        "name": "hill",
        "terrain": {
            "source": "plane",
            "size": [24.0, 16.0],
            "features": [{"kind": "bump", "center": [12.0, 8.0], "radius": 4.0, "height": 2.5}],
        },
        "start": {"pose": [2.5, 8.0, 0.0]},
        "goal": {"pose": [21.5, 8.0, 0.0], "tolerance": [0.6, 25.0]},
    }
    w = World(parse_scene(d, "<hill>", Path(".")))
    r = _plan(w)
    assert r.status == "found" and r.validated
    z = r.validation.trajectory.body_pose[:, 0, 2]
    assert z.max() < 1.2, "the rover climbed the hill instead of skirting it"
    assert math.degrees(max(r.validation.max_roll, r.validation.max_pitch)) < 30.0
