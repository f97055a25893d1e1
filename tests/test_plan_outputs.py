"""End-to-end outputs of ``warp-rover plan``: the USD it writes against its plan.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warp_rover.cli import main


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
