"""Warp functions for shortest arc-straight-arc (CSC) Dubins paths, one per thread.

Encoding of a path, as returned by ``dubins_csc`` and read by ``dubins_pose``: a
``wp.vec4`` ``(word, first_arc, straight, last_arc)``, where ``word`` is the word index as a
float (0 LSL, 1 RSR, 2 LSR, 3 RSL, the order of ``warp_rover.planning.dubins.CSC_WORDS``) and the
other three are segment lengths [m]. The path's start pose and turning radius are not
stored: the caller passes them again, as it already holds them.

Plain float32 scalar math with no shared state, so the functions run the same on CPU and
CUDA. It mirrors ``warp_rover.planning.dubins.dubins_shortest(..., csc_only=True)``, which the tests
check this against.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

__all__ = ["dubins_csc", "dubins_pose", "eval_dubins_csc"]

TWO_PI = wp.constant(6.283185307179586)
# float32 rounding can turn a zero arc into a hair below a full turn, which would add a
# spurious 2*pi*r loop; an arc this close to 2*pi [rad] is taken as zero (shifts the end by
# at most this times r, below float32 position noise of a few-metre path).
FULL_TURN_SNAP = wp.constant(1.0e-5)


@wp.func
def _turn_angle(a: float):
    """Turning angle wrapped to [0, 2 pi) [rad], rounded zeros snapped to 0."""
    t = a - TWO_PI * wp.floor(a / TWO_PI)
    if t >= TWO_PI - FULL_TURN_SNAP:
        t = 0.0
    return t


@wp.func
def _csc_lengths(
    x0: float,
    y0: float,
    th0: float,
    x1: float,
    y1: float,
    th1: float,
    r: float,
    s0: float,
    s1: float,
):
    """Lengths [m] (first arc, straight, last arc) of the CSC path with turn signs s0, s1.

    A sign is +1 for L, -1 for R. Returns a negative straight length when the word has no
    solution (inner tangent between circles closer than 2r).
    """
    # Turning circle centres, to the left (sign +1) or right (-1) of each pose.
    c0x = x0 - s0 * r * wp.sin(th0)
    c0y = y0 + s0 * r * wp.cos(th0)
    c1x = x1 - s1 * r * wp.sin(th1)
    c1y = y1 + s1 * r * wp.cos(th1)
    vx = c1x - c0x
    vy = c1y - c0y
    dist2 = vx * vx + vy * vy
    # In the tangent line's frame the end circle sits (s1 - s0) r to the left of the start
    # circle: 0 for outer tangents, -+2r for inner ones.
    offset = (s1 - s0) * r
    straight2 = dist2 - offset * offset
    result = wp.vec3(0.0, -1.0, 0.0)
    if straight2 >= 0.0:
        straight = wp.sqrt(straight2)
        tangent_heading = th0  # coincident circles: this tangent adds no loop
        if dist2 > 0.0:
            tangent_heading = wp.atan2(vy, vx) - wp.atan2(offset, straight)
        t = _turn_angle(s0 * (tangent_heading - th0))
        q = _turn_angle(s1 * (th1 - tangent_heading))
        result = wp.vec3(r * t, straight, r * q)
    return result


@wp.func
def _word_signs(word: int):
    """Turn signs (first arc, last arc) of CSC word index 0 LSL, 1 RSR, 2 LSR, 3 RSL."""
    s0 = 1.0
    s1 = 1.0
    if word == 1 or word == 3:
        s0 = -1.0
    if word == 1 or word == 2:
        s1 = -1.0
    return wp.vec2(s0, s1)


@wp.func
def dubins_csc(x0: float, y0: float, th0: float, x1: float, y1: float, th1: float, r: float):
    """Shortest CSC Dubins path from pose (x0, y0, th0) to (x1, y1, th1).

    Args:
        x0, y0, th0: start position [m] and heading [rad].
        x1, y1, th1: goal position [m] and heading [rad].
        r: minimum turning radius [m], > 0.

    Returns:
        ``wp.vec4(word, first_arc, straight, last_arc)``: word index as a float (0 LSL,
        1 RSR, 2 LSR, 3 RSL) and segment lengths [m]. Ties go to the lower index.
    """
    best = wp.vec4(0.0, 0.0, 0.0, 0.0)
    best_length = 1.0e30
    for word in range(4):
        signs = _word_signs(word)
        seg = _csc_lengths(x0, y0, th0, x1, y1, th1, r, signs[0], signs[1])
        length = seg[0] + seg[1] + seg[2]
        if seg[1] >= 0.0 and length < best_length:
            best_length = length
            best = wp.vec4(float(word), seg[0], seg[1], seg[2])
    return best


@wp.func
def _advance(x: float, y: float, heading: float, curvature: float, travel: float):
    """Pose (x [m], y [m], heading [rad]) after ``travel`` [m] at constant ``curvature``.

    Chord form: the chord of an arc turning by a is travel * sinc(a / 2) long and points
    along the mean heading, so straights need no special case and short arcs don't cancel.
    """
    half_turn = 0.5 * curvature * travel
    sinc = 1.0 - half_turn * half_turn / 6.0  # series: sin(h)/h loses digits near 0
    if wp.abs(half_turn) > 1.0e-3:
        sinc = wp.sin(half_turn) / half_turn
    chord = travel * sinc
    mid = heading + half_turn
    return wp.vec3(x + chord * wp.cos(mid), y + chord * wp.sin(mid), heading + 2.0 * half_turn)


@wp.func
def dubins_pose(x0: float, y0: float, th0: float, path: wp.vec4, r: float, s: float):
    """Pose and curvature at arc length ``s`` along a path from ``dubins_csc``.

    Args:
        x0, y0, th0: start pose of the path, position [m] and heading [rad].
        path: ``wp.vec4(word, first_arc, straight, last_arc)`` as from ``dubins_csc``.
        r: the turning radius [m] the path was made with.
        s: arc length [m]; clamped to [0, path length].

    Returns:
        ``wp.vec4(x [m], y [m], heading [rad], curvature [1/m])``. The heading is unwrapped
        (``th0`` plus the turning so far). On a segment boundary the curvature is that of
        the segment starting there.
    """
    signs = _word_signs(int(path[0] + 0.5))
    first = path[1]
    straight = path[2]
    last = path[3]
    s_c = wp.clamp(s, 0.0, first + straight + last)
    k0 = signs[0] / r
    k1 = signs[1] / r
    pose = wp.vec3(x0, y0, th0)
    curvature = k0
    if s_c < first:
        pose = _advance(x0, y0, th0, k0, s_c)
    else:
        pose = _advance(x0, y0, th0, k0, first)
        if s_c < first + straight:
            pose = _advance(pose[0], pose[1], pose[2], 0.0, s_c - first)
            curvature = 0.0
        else:
            pose = _advance(pose[0], pose[1], pose[2], 0.0, straight)
            pose = _advance(pose[0], pose[1], pose[2], k1, s_c - first - straight)
            curvature = k1
    return wp.vec4(pose[0], pose[1], pose[2], curvature)


@wp.kernel
def eval_dubins_csc(
    # In:
    query: wp.array2d[float],
    sample_s: wp.array2d[float],
    # Out:
    path_out: wp.array[wp.vec4],
    pose_out: wp.array2d[wp.vec4],
):
    """Shortest CSC path per query and poses along it; one thread per query.

    Args:
        query: rows ``(x0 [m], y0 [m], th0 [rad], x1 [m], y1 [m], th1 [rad], r [m])``,
            shape (query_count, 7).
        sample_s: arc lengths [m] to evaluate, shape (query_count, sample_count).
        path_out: encoded path (see module docstring), shape (query_count,).
        pose_out: ``(x, y, heading, curvature)`` at each sample, shape
            (query_count, sample_count).
    """
    i = wp.tid()
    x0 = query[i, 0]
    y0 = query[i, 1]
    th0 = query[i, 2]
    r = query[i, 6]
    path = dubins_csc(x0, y0, th0, query[i, 3], query[i, 4], query[i, 5], r)
    path_out[i] = path
    for j in range(sample_s.shape[1]):
        pose_out[i, j] = dubins_pose(x0, y0, th0, path, r, sample_s[i, j])
