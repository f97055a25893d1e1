"""The rover on inclined planes: braked hold and sliding, the hold/slide boundary near
tan α = μ, climbing, and tipping over on a side slope.

Planes rise toward +x (heading 0 faces uphill) or, for side slopes, toward +y (heading
0 runs along the contour, left wheels uphill). Analytic figures from
shared/reference/rover-mechanics.md: with locked wheels friction holds up to α = atan μ
and a sliding rover accelerates at g(sin α − μ cos α). The 400 N·m brake limit gives
1600 N per wheel, far above the friction these tests ask for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from warp_rover.sim.types import RolloutSpec
from warp_rover.vehicle.quat import roll_pitch

G = 9.81
HOLD_TOLERANCE = 0.02  # [m]: moving less than this in the hold time counts as holding


def slope_world(make_world, slope_deg, mu, *, x0=6.0):
    """A plane of ``slope_deg`` rising toward +x, the rover at (x0, 2) facing uphill."""
    return make_world(size=(8.0, 4.0), mu=mu, slope_deg=slope_deg, start=(x0, 2.0, 0.0))


def downhill_corridor(world, pose, metres, direction=(-1.0, 0.0), margin=0.3):
    """Particles under the wheels from ``pose`` to ``metres`` along ``direction``."""
    d = np.arange(0.0, metres + 0.25, 0.25)
    path = np.stack(
        [pose[0] + d * direction[0], pose[1] + d * direction[1], np.full_like(d, pose[2])], -1
    )
    return world.footprint_corridor(path, margin)


def hold(world, seconds, *, settled=True, slide_room=4.5):
    """Brakes on from the settled (or placed) state; (initial state, result)."""
    pose = world.scene.start
    state = world.settled_state(pose) if settled else world.rest_state(pose)
    spec = RolloutSpec(
        state=state,
        mode="hold",
        duration=seconds,
        corridor=downhill_corridor(world, pose, slide_room),
    )
    return state, world.simulator.run([spec])[0]


def displacement(state, res) -> np.ndarray:
    """Chassis distance [m] from its initial position, per recorded frame."""
    return np.linalg.norm(res.trajectory.body_pose[:, 0, :3] - state.body_x[0], axis=1)


def test_braked_hold_on_15deg_mu06(make_world):
    """α = 15°, μ = 0.6 (tan α = 0.45 μ), brakes on, from the settled state: the chassis
    moves less than 2 cm in 3 s. Measured: 4.8 mm at most, 2.8 mm at the end."""
    state, res = hold(slope_world(make_world, 15.0, 0.6), 3.0)
    assert res.outcome == "ok"
    assert displacement(state, res).max() < HOLD_TOLERANCE


def test_braked_slide_on_25deg_mu02(make_world):
    """α = 25°, μ = 0.2 (tan α = 2.3 μ), brakes on, from the settled state: the rover
    slides, and its mean acceleration down the slope, fitted as s = a·t²/2 + v0·t + s0
    over 0.3 to 1.8 s (after the start transient), is within 15% of
    g(sin α − μ cos α) = 2.368 m/s². Measured: 2.069 m/s² (−12.6%)."""
    alpha, mu = math.radians(25.0), 0.2
    state, res = hold(slope_world(make_world, 25.0, mu), 2.0)
    traj = res.trajectory
    assert res.outcome == "ok"
    downhill = np.array([-math.cos(alpha), 0.0, -math.sin(alpha)])
    s = (traj.body_pose[:, 0, :3] - state.body_x[0]) @ downhill
    m = (traj.t >= 0.3) & (traj.t <= 1.8)
    a = 2.0 * np.polyfit(traj.t[m], s[m], 2)[0]
    expected = G * (math.sin(alpha) - mu * math.cos(alpha))
    assert a == pytest.approx(expected, rel=0.15)


SWEEP = [(0.3, a) for a in (12.0, 14.0, 15.5, 18.0, 20.0)] + [
    (0.5, a) for a in (22.0, 25.0, 28.0, 30.0)
]


def test_hold_slide_boundary_is_at_tan_alpha_equal_mu(make_world):
    """Brakes on, from the settled state, 2 s, over μ = 0.3 with α = 12°, 14°, 15.5°, 18°,
    20° and μ = 0.5 with α = 22°, 25°, 28°, 30°: "holds" means the chassis moved less
    than 2 cm. Every pair with tan α < 0.9 μ holds, every pair with tan α > 1.1 μ slides,
    and for each μ the holding angles all lie below the sliding ones (one boundary)."""
    moved = {}
    for mu, alpha in SWEEP:
        state, res = hold(slope_world(make_world, alpha, mu), 2.0)
        moved[(mu, alpha)] = float(displacement(state, res)[-1])
    table = {k: round(v, 4) for k, v in moved.items()}
    for (mu, alpha), dist in moved.items():
        ratio = math.tan(math.radians(alpha)) / mu
        if ratio < 0.9:
            assert dist < HOLD_TOLERANCE, ("should hold", mu, alpha, table)
        if ratio > 1.1:
            assert dist >= HOLD_TOLERANCE, ("should slide", mu, alpha, table)
    for mu in (0.3, 0.5):
        held = [a for m, a in SWEEP if m == mu and moved[(m, a)] < HOLD_TOLERANCE]
        slid = [a for m, a in SWEEP if m == mu and moved[(m, a)] >= HOLD_TOLERANCE]
        assert not held or not slid or max(held) < min(slid), (mu, table)


@pytest.mark.parametrize(("mu", "seconds"), [(0.8, 4.0), (0.1, 2.0)])
def test_climbing_15deg_slope(make_world, mu, seconds):
    """Driving up a 15° slope at v = 0.5 m/s: with μ = 0.8 the rover climbs, its progress
    up the slope in 4 s at least 80% of v·t = 2 m; with μ = 0.1 (tan 15° = 2.7 μ) it
    cannot: over 0.5 to 2 s the mean |slip ratio| of the touching wheels is above 0.5
    and its progress is below 20% of v·t (it slides back down; 2 s keeps it on the map).
    Measured: μ = 0.8: 0.81·v·t, climbing at 0.40 m/s with mean |slip| 0.19; μ = 0.1:
    mean |slip| 1.32, progress −2.9 m."""
    v = 0.5
    world = make_world(size=(9.0, 4.0), mu=mu, slope_deg=15.0, start=(5.0, 2.0, 0.0))
    pose = world.scene.start
    state = world.settled_state(pose) if mu > 0.3 else world.rest_state(pose)
    corridor = np.union1d(
        world.drive_corridor(pose, v, 0.0, seconds, margin=0.3),
        downhill_corridor(world, pose, 3.5),
    )
    spec = RolloutSpec(
        state=state, mode="drive", duration=seconds, corridor=corridor, drive=(v, 0.0, seconds)
    )
    res = world.simulator.run([spec])[0]
    traj = res.trajectory
    assert res.outcome == "ok"
    alpha = math.radians(15.0)
    uphill = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
    progress = (traj.body_pose[-1, 0, :3] - state.body_x[0]) @ uphill
    m = traj.t >= 0.5
    touching = traj.wheel_contact[m] > 0
    mean_slip = np.abs(traj.wheel_slip[m])[touching].mean()
    if mu > 0.3:
        assert progress >= 0.8 * v * seconds, (progress, mean_slip)
    else:
        assert mean_slip > 0.5, mean_slip
        assert progress < 0.2 * v * seconds, progress


def side_slope_world(make_world, slope_deg, mu):
    """A plane rising toward +y; the rover at (2.5, 6) heading +x, along the contour."""
    return make_world(
        size=(5.0, 8.0), mu=mu, slope_deg=slope_deg, slope_direction_deg=90.0, start=(2.5, 6.0, 0.0)
    )


def side_hold(world, seconds, tilt_limits):
    """Brakes on from the placed state, one rollout per tilt limit [deg]."""
    pose = world.scene.start
    state = world.rest_state(pose)
    corridor = downhill_corridor(world, pose, 3.0, direction=(0.0, -1.0))
    specs = [
        RolloutSpec(
            state=state, mode="hold", duration=seconds, corridor=corridor, tilt_limit_deg=limit
        )
        for limit in tilt_limits
    ]
    return state, world.simulator.run(specs)


def chassis_roll_deg(res) -> np.ndarray:
    return np.degrees(roll_pitch(res.trajectory.body_pose[:, 0, 3:])[0])


def test_side_slope_below_the_tip_angle_stays_upright(make_world):
    """On a 45° side slope (below the static tip angle, about 53°) with μ = 1.6, heading
    along the contour, the braked rover stays upright for 3 s: no tip-over at a tilt
    limit of static angle + 5°, and the chassis roll stays below the static angle.
    Measured: roll 45° → 46.7° (soil and roll-joint compliance), at most 47.1°."""
    world = side_slope_world(make_world, 45.0, 1.6)
    static = world.vehicle.static_tip_angle_deg()
    assert 52.0 < static < 60.0
    _, (res,) = side_hold(world, 3.0, [static + 5.0])
    assert res.outcome == "ok"
    assert chassis_roll_deg(res).max() < static


def test_tipover_on_a_side_slope_is_detected(make_world):
    """On a 60° side slope with μ = 2.5 (> tan 60° = 1.73, so friction holds), heading
    along the contour, the rover rolls over about its downhill wheels and it is detected:
    outcome "tipover" at a tilt limit of the slope + 5°, and with an 85° limit the roll
    really grows to 85° within 3 s. The slope is past the static tip angle with the
    pivot at the downhill wheels' outer rims, atan(0.65 / 0.415) = 57.4°. Measured: roll
    60° -> 81° in 0.5 s, 87° at most; the chassis moves 0.9 m down the slope as it rolls."""
    slope = 60.0
    world = side_slope_world(make_world, slope, 2.5)
    assert slope > world.vehicle.static_tip_angle_deg()
    _, (res, full) = side_hold(world, 3.0, [slope + 5.0, 85.0])
    assert res.outcome == "tipover"
    assert np.degrees(res.max_roll) > slope + 4.0  # tracked every step, not per frame
    assert full.outcome == "tipover", np.degrees(full.max_roll)
