"""Tests of warp_rover.planning.reeds_shepp.

References: OMPL's ``ReedsSheppStateSpace`` (shortest lengths), the endpoint of every
candidate path, and metric facts (symmetry, Dubins and Euclidean bounds).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from path_checks import check_path_properties, ob, pose_error, random_queries, requires_ompl

from warp_rover.planning.dubins import dubins_shortest
from warp_rover.planning.reeds_shepp import (
    reeds_shepp_candidates,
    reeds_shepp_length,
    reeds_shepp_shortest,
)


@requires_ompl
def test_shortest_length_matches_ompl():
    """The shortest Reeds–Shepp length equals OMPL's ReedsSheppStateSpace distance to 1e-6
    relative on 400 seeded random queries, near (where CCCC, CCSC and CCSCC words win) and
    far."""
    rng = np.random.default_rng(1990)
    queries = random_queries(rng, 200) + random_queries(rng, 200, extent=2.0)
    for q0, q1, r in queries:
        space = ob.ReedsSheppStateSpace(r)
        a, b = space.allocState(), space.allocState()
        a.setXY(q0[0], q0[1])
        a.setYaw(q0[2])
        b.setXY(q1[0], q1[1])
        b.setYaw(q1[2])
        expected = space.distance(a, b)
        assert reeds_shepp_length(q0, q1, r) == pytest.approx(expected, rel=1e-6, abs=1e-12)


def test_every_candidate_reaches_goal():
    """Each path of every base formula and every symmetry (time-flip, reflection,
    backwards) ends at the goal pose; over many queries all 48 words occur, and segment
    directions and lengths agree with the signed word."""
    rng = np.random.default_rng(48)
    words = set()
    for q0, q1, r in random_queries(rng, 150) + random_queries(rng, 350, extent=2.0):
        for path in reeds_shepp_candidates(q0, q1, r):
            assert pose_error(path.end, q1) < 1e-9, (q0, q1, r, path.word)
            assert len(path.word) == 2 * len(path.segments)
            for seg, kind, sign in zip(path.segments, path.word[::2], path.word[1::2]):
                assert seg.kind == kind and seg.length >= 0.0
                assert seg.direction == (1 if sign == "+" else -1)
            words.add(path.word)
    assert len(words) == 48, sorted(words)


def test_metric_facts():
    """Reeds–Shepp length is symmetric (a path driven backwards in time joins the poses the
    other way), never longer than the forward-only Dubins path, and the shortest is the
    minimum over all candidates."""
    for q0, q1, r in random_queries(np.random.default_rng(4), 150, extent=3.0):
        length = reeds_shepp_length(q0, q1, r)
        assert length == pytest.approx(reeds_shepp_length(q1, q0, r), rel=1e-9, abs=1e-12)
        assert length <= dubins_shortest(q0, q1, r).length + 1e-9
        shortest = min(p.length for p in reeds_shepp_candidates(q0, q1, r))
        assert length == pytest.approx(shortest, rel=1e-12)


def test_known_paths():
    """Closed-form cases: a goal straight behind is reached by reversing that distance
    with no arcs, and identical poses give a zero-length path."""
    q0, r = (1.0, 2.0, 0.5), 1.3
    behind = (q0[0] - 3.0 * math.cos(0.5), q0[1] - 3.0 * math.sin(0.5), 0.5)
    path = reeds_shepp_shortest(q0, behind, r)
    assert path.length == pytest.approx(3.0, abs=1e-9)
    assert all(seg.direction == -1 for seg in path.segments if seg.length > 1e-9)
    assert reeds_shepp_length(q0, q0, r) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError):
        reeds_shepp_length(q0, behind, -1.0)


coord = st.floats(-20.0, 20.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, heading)
radius = st.floats(0.1, 5.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(q0=pose, q1=pose, r=radius)
def test_shortest_path_properties(q0, q1, r):
    """Shortest Reeds–Shepp paths end at the goal (1e-6 m, 1e-6 rad mod 2 pi), sample
    continuously in position and heading, never exceed curvature 1/r, and are no shorter
    than the straight-line distance."""
    check_path_properties(reeds_shepp_shortest(q0, q1, r), q0, q1, r)
