"""End-to-end outputs: the USD written by ``plan`` against plan.json, the height model
shared by kernels and Python, and the package layout of a built wheel."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from warp_rover.cli import main
from warp_rover.terrain.heightfield import HeightField

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def flat_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    assert main(["plan", "flat", "--out", str(out), "--quiet", "--no-plot"]) == 0
    return out, json.loads((out / "plan.json").read_text())


def test_plan_usd_matches_plan_json(flat_plan):
    """trajectory.usd from ``plan``: metres, Z up, one time sample per trajectory frame on
    integer codes with none duplicated, and the chassis pose at a sampled frame equal to
    plan.json's within 1 mm (and its orientation within 1e-4)."""
    from pxr import Usd, UsdGeom

    out, plan = flat_plan
    stage = Usd.Stage.Open(str(out / "trajectory.usd"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert stage.GetTimeCodesPerSecond() == pytest.approx(plan["trajectory"]["rate_hz"])
    pose = np.array(plan["trajectory"]["pose"])
    chassis = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Rover/chassis"))
    ops = {op.GetOpName(): op for op in chassis.GetOrderedXformOps()}
    translate = ops["xformOp:translate"].GetAttr()
    orient = ops["xformOp:orient"].GetAttr()
    codes = translate.GetTimeSamples()
    assert len(codes) == len(pose)
    assert len(set(codes)) == len(codes)
    assert all(float(c).is_integer() for c in codes)
    for k in (0, len(pose) // 2, len(pose) - 1):
        np.testing.assert_allclose(np.array(translate.Get(k)), pose[k, :3], atol=1e-3)
        q = orient.Get(k)
        quat = np.array([*q.GetImaginary(), q.GetReal()])
        if np.dot(quat, pose[k, 3:]) < 0:
            quat = -quat
        np.testing.assert_allclose(quat, pose[k, 3:], atol=1e-4)


def test_kernel_height_model_matches_python():
    """``kernels.heightfield.height_normal`` evaluates the same surface as
    ``HeightField.height_at``: heights within 1e-5 m and normals within 1e-5 at random
    points of a random grid (float32 kernel against float64 numpy)."""
    from warp_rover.kernels.heightfield import sample_heights

    rng = np.random.default_rng(0)
    z = rng.normal(size=(40, 60)).cumsum(axis=0).cumsum(axis=1) * 0.01
    hf = HeightField(z, 0.1)
    xy = rng.uniform([0.0, 0.0], [5.9, 3.9], size=(500, 2))
    out = wp.empty(500, dtype=wp.vec4, device="cpu")
    wp.launch(
        sample_heights,
        dim=500,
        inputs=[
            wp.array(z.astype(np.float32), dtype=float),
            0.1,
            wp.array(xy.astype(np.float32), dtype=wp.vec2),
        ],
        outputs=[out],
        device="cpu",
    )
    got = out.numpy()
    zp, n = hf.height_at(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(got[:, 3], zp, atol=1e-5)
    np.testing.assert_allclose(got[:, :3], n, atol=1e-5)


def test_wheel_installs_kernels_and_scenes_inside_the_package(tmp_path):
    """A built wheel (what ``pip install .`` installs) holds the Warp kernels as
    ``warp_rover/kernels`` and the bundled scenes as ``warp_rover/scenes`` package data,
    and no bare top-level ``kernels`` module."""
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if res.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {res.stderr.strip().splitlines()[-1:]}")
    wheel = next(tmp_path.glob("warp_rover-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "warp_rover/kernels/contact.py" in names
    assert "warp_rover/kernels/terrain.py" in names
    assert "warp_rover/scenes/slippery-patch.toml" in names
    assert not any(n.startswith("kernels/") for n in names)


@pytest.mark.parametrize(
    "program", ["drive:1,x,2", "drive:1,0", "drive:1,0,-3", "spin", "path:/no/such.json"]
)
def test_simulate_bad_program_exits_2_and_writes_nothing(tmp_path, program):
    """A bad ``--program`` is bad input: exit code 2, nothing written."""
    out = tmp_path / "out"
    assert main(["simulate", "flat", "--program", program, "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_simulate_drive_writes_the_trajectory_schema(tmp_path):
    """``simulate --program drive:V,OMEGA,SECONDS`` writes trajectory.json in DESIGN.md's
    schema (pose, velocity, wheel contact and slip per frame at rate_hz; controls), the
    USD and the plot, and the rover ends up ahead of where it started."""
    out = tmp_path / "sim"
    code = main(["simulate", "flat", "--program", "drive:0.8,0.0,3", "--out", str(out), "--quiet"])
    assert code == 0
    doc = json.loads((out / "trajectory.json").read_text())
    assert {"scene", "program", "trajectory", "controls", "outcome"} <= set(doc)
    tr = doc["trajectory"]
    n = len(tr["t"])
    assert n > 100
    assert np.array(tr["pose"]).shape == (n, 7)
    assert np.array(tr["velocity"]).shape == (n, 3)
    assert np.array(tr["wheel_contact"]).shape == (n, 6)
    assert np.array(tr["wheel_slip"]).shape == (n, 6)
    assert np.array(doc["controls"]["wheel_torque"]).shape == (n, 6)
    np.testing.assert_allclose(np.diff(tr["t"]), 1.0 / tr["rate_hz"], atol=1e-4)
    pose = np.array(tr["pose"])
    assert pose[-1, 0] - pose[0, 0] > 2.0  # 0.8 m/s for 3 s, less the start ramp
    assert (out / "trajectory.usd").is_file() and (out / "simulate.png").is_file()
