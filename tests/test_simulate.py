"""``warp-rover simulate``: bad programs refused, and the trajectory.json schema."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warp_rover.cli import main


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
