"""The MuJoCo peer drives the same rover as warp_rover, on a rigid heightfield."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys

import numpy as np
import pytest

from warp_rover.bench import mujoco_peer
from warp_rover.params import VehicleParams

needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None, reason="mujoco is not installed"
)

SPACING = 0.1
G = 9.81


def flat_grid() -> np.ndarray:
    """8 m x 8 m of flat ground at 0.1 m spacing."""
    return np.zeros((81, 81))


def bumpy_grid() -> np.ndarray:
    """8 m x 6 m (x by y) of gentle bumps, asymmetric so that a flipped grid would show."""
    ny, nx = 61, 81
    x = np.arange(nx) * SPACING
    y = np.arange(ny) * SPACING
    return 0.2 * np.sin(x[None, :] / 1.3) * np.cos(y[:, None] / 2.1) + 0.01 * y[:, None]


@pytest.fixture(scope="module")
def flat_model():
    return mujoco_peer.build_model(flat_grid(), SPACING)


def test_missing_mujoco_names_the_extra(monkeypatch):
    """Without MuJoCo, a call fails with an ImportError that says what to install."""
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install 'warp_rover\[bench\]'"):
        mujoco_peer.build_model(flat_grid(), SPACING)


@needs_mujoco
def test_mjcf_compiles(flat_model):
    """The MJCF compiles: one free joint, three roll hinges, six wheel hinges, six motors."""
    assert flat_model.nq == 7 + 3 + 6
    assert flat_model.nv == 6 + 3 + 6
    assert flat_model.nu == 6
    assert np.allclose(flat_model.actuator_forcerange, [[-150.0, 150.0]] * 6)
    assert flat_model.opt.timestep == pytest.approx(1e-3)


@needs_mujoco
def test_hfield_matches_grid_coordinates():
    """A vertical ray at grid node (i, j) hits the hfield at heights[j, i], with the
    heights set after compilation or embedded in the MJCF alike."""
    import mujoco

    heights = bumpy_grid()
    built = mujoco_peer.build_model(heights, SPACING)
    embedded = mujoco.MjModel.from_xml_string(
        mujoco_peer.build_mjcf(heights, SPACING, embed_heights=True)
    )
    assert np.allclose(built.hfield_data, embedded.hfield_data, atol=1e-6)
    data = mujoco.MjData(built)
    mujoco.mj_forward(built, data)
    geom = np.zeros(1, dtype=np.int32)
    for j, i in [(3, 5), (3, 70), (55, 5), (55, 70), (45, 12)]:  # off the rover
        top = np.array([i * SPACING, j * SPACING, 5.0])
        distance = mujoco.mj_ray(built, data, top, np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
        assert 5.0 - distance == pytest.approx(heights[j, i], abs=1e-5)


@needs_mujoco
def test_total_mass(flat_model):
    """The rover weighs 180 + 3·15 + 6·8 = 273 kg, within 0.1%."""
    assert flat_model.body_mass.sum() == pytest.approx(273.0, rel=1e-3)


@needs_mujoco
def test_vehicle_overrides_reach_the_model():
    """The MJCF follows the vehicle parameters: a 200 kg chassis makes 293 kg in all, and
    a 1.4 m track puts the wheels at y = ±0.7 m from the chassis."""
    import mujoco

    vehicle = dataclasses.replace(VehicleParams(), chassis_mass=200.0, track=1.4)
    model = mujoco_peer.build_model(flat_grid(), SPACING, vehicle=vehicle)
    assert model.body_mass.sum() == pytest.approx(293.0, rel=1e-9)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fl = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "wheel_fl")
    fr = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "wheel_fr")
    assert data.xpos[fl, 1] - data.xpos[fr, 1] == pytest.approx(1.4, abs=1e-9)


@needs_mujoco
def test_rest_loads_add_up_to_weight():
    """At rest on flat ground the wheels' normal contact forces add up to m·g within 2%,
    and the middle axle carries the most (MuJoCo reference: 420 / 499 / 420 N)."""
    loads = mujoco_peer.settle_loads(flat_grid(), SPACING)
    weight = 273.0 * G
    assert loads["weight_n"] == pytest.approx(weight, rel=1e-6)
    assert loads["total_normal_force_n"] == pytest.approx(weight, rel=0.02)
    assert loads["relative_error"] < 0.02
    wheel = np.array(loads["wheel_normal_force_n"])
    assert np.all(wheel > 0.0)
    assert wheel[2] > wheel[0] and wheel[3] > wheel[5]


@needs_mujoco
def test_straight_drive_reaches_command(flat_model):
    """Driven straight at 1 m/s (wheels at 4 rad/s) on flat ground, the rover reaches
    1 m/s within 5% after 2 s."""
    data = mujoco_peer.settle(flat_model, seconds=0.5)
    speed = mujoco_peer.drive_straight(flat_model, data, speed=1.0, seconds=2.0)
    assert speed == pytest.approx(1.0, rel=0.05)


@needs_mujoco
def test_measure_quick_reports_positive_figures():
    """A short batched measurement on bumps reports positive throughput on 1 and 2 threads."""
    figures = mujoco_peer.measure(
        bumpy_grid(), SPACING, threads=(1, 2), batch=4, seconds=0.2, settle_seconds=0.3
    )
    assert figures["dt_s"] == pytest.approx(1e-3)
    assert figures["nstep"] == 200
    assert [run["threads"] for run in figures["runs"]] == [1, 2]
    for run in figures["runs"]:
        assert run["wall_s"] > 0.0
        assert run["steps_per_s"] > 0.0
        assert run["vehicle_seconds_per_wall_s"] > 0.0
        assert np.isfinite(run["final_forward_speed_mps"]["mean"])
