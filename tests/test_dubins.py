"""Tests of warp_rover.planning.dubins and its Warp twin kernels/dubins.py.

References: OMPL's ``DubinsStateSpace`` (shortest lengths), a numeric root-finding solver
written here (each word), direct integration of the motion ODE (poses), and the numpy
implementation for the Warp functions.
"""

import math

import numpy as np
import pytest
import warp as wp
from hypothesis import given, settings
from hypothesis import strategies as st
from path_checks import check_path_properties, ob, pose_error, random_queries, requires_ompl
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from warp_rover.kernels.dubins import eval_dubins_csc
from warp_rover.planning.dubins import (
    CSC_WORDS,
    DUBINS_WORDS,
    NominalPath,
    PathSegment,
    dubins_all,
    dubins_shortest,
    dubins_word,
)

SIGN = {"L": 1.0, "R": -1.0}


# --- Independent per-word solver: root finding on the endpoint equations -----------------


def arc_end(x, y, th, sign, r, angle):
    """Pose after turning ``angle`` [rad] on a circle: a rotation about its centre."""
    cx, cy = x - sign * r * np.sin(th), y + sign * r * np.cos(th)
    rot = sign * angle
    c, s = np.cos(rot), np.sin(rot)
    return cx + c * (x - cx) - s * (y - cy), cy + s * (x - cx) + c * (y - cy), th + rot


def wrap_2pi(a):
    return np.mod(a, 2 * math.pi)


def roots_on_grid(f, n=4096):
    """All roots of f on [0, 2 pi] found by sign changes on a grid, refined by brentq."""
    t = np.linspace(0.0, 2 * math.pi, n)
    v = f(t)
    roots = []
    for i in np.nonzero(v[:-1] * v[1:] <= 0.0)[0]:
        if v[i] == 0.0:
            roots.append(t[i])
        elif v[i + 1] != 0.0:
            roots.append(brentq(f, t[i], t[i + 1], xtol=1e-14, rtol=1e-14))
    return roots, np.min(np.abs(v))


def numeric_word(q0, q1, r, word):
    """Shortest solution of one Dubins word by root finding, or None.

    The first arc angle t is the unknown. CSC: the line leaving the first arc must be
    tangent to the goal's turning circle with the right orientation (cross product 0,
    forward distance >= 0). CCC: the middle circle after t must touch the goal's circle
    (centres 2r apart). The remaining angles follow, and each solution is verified by
    composing the segments.

    Returns:
        (total length [m], segment lengths [m], smallest |residual| on the grid).
    """
    x0, y0, th0 = q0
    x1, y1, th1 = q1
    s0, s2 = SIGN[word[0]], SIGN[word[2]]
    c1x, c1y = x1 - s2 * r * math.sin(th1), y1 + s2 * r * math.cos(th1)
    solutions = []
    if word[1] == "S":

        def tangency(t):
            ax, ay, psi = arc_end(x0, y0, th0, s0, r, t)
            bx, by = c1x + s2 * r * np.sin(psi), c1y - s2 * r * np.cos(psi)
            return np.cos(psi) * (by - ay) - np.sin(psi) * (bx - ax)

        roots, residual = roots_on_grid(tangency)
        for t in roots:
            ax, ay, psi = arc_end(x0, y0, th0, s0, r, t)
            bx, by = c1x + s2 * r * math.sin(psi), c1y - s2 * r * math.cos(psi)
            straight = math.cos(psi) * (bx - ax) + math.sin(psi) * (by - ay)
            if straight < -1e-9:
                continue  # tangent line runs backwards
            q = wrap_2pi(s2 * (th1 - psi))
            end = arc_end(bx, by, psi, s2, r, q)
            solutions.append((r * t, max(straight, 0.0), r * q, end))
    else:
        s1 = -s0

        def touching(t):
            ax, ay, th = arc_end(x0, y0, th0, s0, r, t)
            cmx, cmy = ax - s1 * r * np.sin(th), ay + s1 * r * np.cos(th)
            return np.hypot(cmx - c1x, cmy - c1y) - 2.0 * r

        roots, residual = roots_on_grid(touching)
        for t in roots:
            ax, ay, tha = arc_end(x0, y0, th0, s0, r, t)
            cmx, cmy = ax - s1 * r * math.sin(tha), ay + s1 * r * math.cos(tha)
            mx, my = 0.5 * (cmx + c1x), 0.5 * (cmy + c1y)
            swept = math.atan2(my - cmy, mx - cmx) - math.atan2(ay - cmy, ax - cmx)
            p = wrap_2pi(s1 * swept)
            bx, by, thb = arc_end(ax, ay, tha, s1, r, p)
            q = wrap_2pi(s0 * (th1 - thb))
            end = arc_end(bx, by, thb, s0, r, q)
            solutions.append((r * t, r * p, r * q, end))
    good = []
    for a, b, c, end in solutions:
        assert pose_error(end, q1) < 1e-7, "numeric solver produced a path missing the goal"
        good.append((a + b + c, (a, b, c)))
    if not good:
        return None, None, residual
    total, lengths = min(good)
    return total, lengths, residual


def test_each_word_matches_numeric_root_finder():
    """Every word's closed-form lengths equal those found by root finding, and each word
    has a solution exactly when the root finder finds one."""
    rng = np.random.default_rng(7)
    # Short queries too: CCC words exist only for turning circles within 4r.
    queries = random_queries(rng, 40) + random_queries(rng, 40, extent=2.0, r_range=(0.5, 2.0))
    found = dict.fromkeys(DUBINS_WORDS, 0)
    for q0, q1, r in queries:
        for word in DUBINS_WORDS:
            path = dubins_word(q0, q1, r, word)
            total, lengths, residual = numeric_word(q0, q1, r, word)
            if total is None:
                # Only a double root (circles exactly tangent) may hide between grid points.
                assert path is None or residual < 1e-3 * r, (q0, q1, r, word)
                continue
            assert path is not None, (q0, q1, r, word)
            found[word] += 1
            assert path.word == word
            got = [seg.length for seg in path.segments]
            assert got == pytest.approx(lengths, abs=1e-7), (q0, q1, r, word)
            assert pose_error(path.end, q1) < 1e-9
    assert all(n > 10 for n in found.values()), found


def test_shortest_is_best_word():
    """dubins_shortest returns the shortest of dubins_all (all six words, or the four CSC
    words with csc_only), and dubins_all holds only words that reach the goal."""
    for q0, q1, r in random_queries(np.random.default_rng(3), 100, extent=3.0):
        paths = dubins_all(q0, q1, r)
        assert set(paths) <= set(DUBINS_WORDS) and {"LSL", "RSR"} <= set(paths)
        assert all(pose_error(p.end, q1) < 1e-9 for p in paths.values())
        best = dubins_shortest(q0, q1, r)
        assert best.length == min(p.length for p in paths.values())
        csc = dubins_shortest(q0, q1, r, csc_only=True)
        assert csc.word in CSC_WORDS
        assert csc.length == min(p.length for w, p in paths.items() if w in CSC_WORDS)


def test_csc_only_is_longer_for_nearby_poses():
    """For poses closer than a few radii the true shortest is often CCC, strictly shorter
    than the best CSC path, e.g. a half-metre sidestep ending heading back (r = 1 m)."""
    q0, q1, r = (0.0, 0.0, 0.0), (0.5, 0.0, math.pi), 1.0
    best = dubins_shortest(q0, q1, r)
    csc = dubins_shortest(q0, q1, r, csc_only=True)
    assert best.word in ("LRL", "RLR")
    assert csc.length > best.length + 0.5
    # Not a corner case: it happens on a sizeable share of random short queries.
    queries = random_queries(np.random.default_rng(11), 200, extent=1.5, r_range=(1.0, 1.0))
    longer = sum(
        dubins_shortest(*q, csc_only=True).length > dubins_shortest(*q).length + 1e-9
        for q in queries
    )
    assert longer > 20


@requires_ompl
def test_shortest_length_matches_ompl():
    """The shortest Dubins length equals OMPL's DubinsStateSpace distance to 1e-6
    relative on 300 seeded random queries, near and far."""
    rng = np.random.default_rng(2024)
    queries = random_queries(rng, 150) + random_queries(rng, 150, extent=2.0)
    for q0, q1, r in queries:
        space = ob.DubinsStateSpace(r)
        a, b = space.allocState(), space.allocState()
        a.setXY(q0[0], q0[1])
        a.setYaw(q0[2])
        b.setXY(q1[0], q1[1])
        b.setYaw(q1[2])
        expected = space.distance(a, b)
        assert dubins_shortest(q0, q1, r).length == pytest.approx(expected, rel=1e-6, abs=1e-12)


def test_pose_at_matches_integrated_motion():
    """pose_at's closed form equals integrating dx/ds = cos(h), dy/ds = sin(h),
    dh/ds = curvature along every segment, including a reversed one."""
    r = 1.5
    segments = (
        PathSegment("L", 2.0, 1 / r, 1),
        PathSegment("S", 1.0, 0.0, -1),
        PathSegment("R", 3.0, -1 / r, -1),
        PathSegment("R", 0.7, -1 / r, 1),
    )
    path = NominalPath(start=(0.3, -0.2, 0.4), segments=segments, word="LSRR")
    cum = np.cumsum([0.0] + [seg.length for seg in segments])

    def rhs(s, q):
        i = min(np.searchsorted(cum, s, side="right") - 1, len(segments) - 1)
        seg = segments[i]
        return [
            seg.direction * math.cos(q[2]),
            seg.direction * math.sin(q[2]),
            seg.direction * seg.curvature,
        ]

    s_eval = np.linspace(0.0, path.length, 40)
    sol = solve_ivp(
        rhs, (0.0, path.length), path.start, t_eval=s_eval, rtol=1e-11, atol=1e-12, max_step=0.01
    )
    for k, s in enumerate(s_eval):
        assert pose_error(path.pose_at(s), sol.y[:, k]) < 1e-7
    smp = path.sample(0.1)
    assert smp["curvature"][0] == 1 / r and smp["direction"][-1] == 1


def test_sample_endpoints_and_spacing():
    """sample(ds) starts at s = 0, ends at s = length, and its spacing never exceeds ds;
    an exact multiple of ds gives length/ds + 1 samples."""
    path = dubins_shortest((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), 1.0)
    smp = path.sample(0.5)
    assert len(smp["s"]) == 9
    assert smp["x"] == pytest.approx(np.linspace(0.0, 4.0, 9), abs=1e-12)
    assert set(smp) == {"s", "x", "y", "heading", "curvature", "direction"}
    assert all(v.shape == (9,) for v in smp.values())
    with pytest.raises(ValueError):
        path.sample(0.0)


def test_degenerate_queries():
    """Identical poses give a zero-length path, and a goal reached by a straight then one
    arc gives LSL with a zero first arc, not a spurious full turn from float rounding."""
    q = (1.2, -3.4, 0.7)
    assert dubins_shortest(q, q, 2.0).length == pytest.approx(0.0, abs=1e-9)
    for th in np.linspace(-math.pi, math.pi, 61):
        for turn in np.linspace(0.1, 3.0, 11):
            for r in (0.7, 1.0, 2.3):
                # 2 m straight along th from the origin, then a left arc turning by `turn`.
                x, y = 2.0 * math.cos(th), 2.0 * math.sin(th)
                goal = (
                    x + r * (math.sin(th + turn) - math.sin(th)),
                    y - r * (math.cos(th + turn) - math.cos(th)),
                    th + turn,
                )
                path = dubins_word((0.0, 0.0, th), goal, r, "LSL")
                assert path.length == pytest.approx(2.0 + r * turn, abs=1e-9)


def test_bad_arguments_raise():
    """A non-positive radius or an unknown word is rejected with ValueError."""
    with pytest.raises(ValueError):
        dubins_shortest((0, 0, 0), (1, 1, 0), 0.0)
    with pytest.raises(ValueError):
        dubins_word((0, 0, 0), (1, 1, 0), 1.0, "LLL")


# --- Property tests -----------------------------------------------------------------------

coord = st.floats(-20.0, 20.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, heading)
radius = st.floats(0.1, 5.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(q0=pose, q1=pose, r=radius, csc_only=st.booleans())
def test_shortest_path_properties(q0, q1, r, csc_only):
    """Shortest and CSC-only paths end at the goal (1e-6 m, 1e-6 rad mod 2 pi), sample
    continuously in position and heading, never exceed curvature 1/r, are no shorter than
    the straight-line distance, and CSC-only is never shorter than the true shortest."""
    path = dubins_shortest(q0, q1, r, csc_only=csc_only)
    check_path_properties(path, q0, q1, r)
    if csc_only:
        assert path.length >= dubins_shortest(q0, q1, r).length - 1e-9


# --- Warp functions -----------------------------------------------------------------------

wp.config.quiet = True
WARP_DEVICES = ["cpu"] + (["cuda"] if wp.is_cuda_available() else [])


@pytest.mark.parametrize("device", WARP_DEVICES)
def test_warp_csc_matches_numpy(device):
    """Warp dubins_csc / dubins_pose (float32; on cpu, and cuda when present) reproduce
    dubins_shortest(csc_only=True): lengths to 1e-4 m, and word, poses and curvature at
    16 arc lengths per path, on 200 seeded random queries."""
    rng = np.random.default_rng(5)
    queries = random_queries(rng, 200, r_range=(0.5, 3.0))
    refs = [dubins_shortest(q0, q1, r, csc_only=True) for q0, q1, r in queries]
    query = np.array([[*q0, *q1, r] for q0, q1, r in queries])
    sample_count = 16
    s = np.sort(rng.uniform(0.0, 1.0, (len(refs), sample_count)), axis=1)
    s[:, 0], s[:, -1] = 0.0, 1.0
    s *= np.array([p.length for p in refs])[:, None]

    query_wp = wp.array(query.astype(np.float32), dtype=float, device=device)
    s_wp = wp.array(s.astype(np.float32), dtype=float, device=device)
    path_wp = wp.zeros(len(refs), dtype=wp.vec4, device=device)
    pose_wp = wp.zeros((len(refs), sample_count), dtype=wp.vec4, device=device)
    wp.launch(
        eval_dubins_csc,
        dim=len(refs),
        inputs=[query_wp, s_wp],
        outputs=[path_wp, pose_wp],
        device=device,
    )
    path_np, pose_np = path_wp.numpy(), pose_wp.numpy()

    compared = 0
    for i, (ref, (q0, q1, r)) in enumerate(zip(refs, queries)):
        assert path_np[i, 1:].sum() == pytest.approx(ref.length, abs=1e-4)
        # Where two words are within float32 noise of a tie, either is a right answer.
        others = [
            p.length for w, p in dubins_all(q0, q1, r).items() if w in CSC_WORDS and w != ref.word
        ]
        if min(others) - ref.length < 1e-3:
            continue
        compared += 1
        assert CSC_WORDS[int(path_np[i, 0])] == ref.word
        assert path_np[i, 1:] == pytest.approx([seg.length for seg in ref.segments], abs=1e-4)
        exp = ref.evaluate(s[i])
        assert pose_np[i, :, 0] == pytest.approx(exp["x"], abs=1e-4)
        assert pose_np[i, :, 1] == pytest.approx(exp["y"], abs=1e-4)
        assert pose_np[i, :, 2] == pytest.approx(exp["heading"], abs=1e-4)
        assert pose_np[i, :, 3] == pytest.approx(exp["curvature"], abs=1e-6)
    assert compared > 190
