"""Quiet on a CPU machine: no CUDA-driver warning from Warp's start-up unless a CUDA
device was asked for, while anything else Warp prints at start-up still shows."""

from __future__ import annotations

import subprocess
import sys

import pytest

from warp_rover.device import CUDA_DRIVER_NOTE

SCENE = """\
name = "quiet"
[terrain]
source = "plane"
size = [6.0, 4.0]
[start]
pose = [1.5, 2.0, 0.0]
[goal]
pose = [4.5, 2.0, 0.0]
tolerance = [0.6, 25.0]
[simulation]
settle_s = 0.1
"""

# Stands in for Warp's native start-up: it prints the CUDA-driver note and a real error
# to file descriptor 2, as the C library does.
FAKE_INIT = f"""
import os, sys, warp
from warp._src import context
def fake_init():
    os.write(2, b"{CUDA_DRIVER_NOTE}. GPU execution will not be available.\\n")
    os.write(2, b"Warp error: something real\\n")
    context.runtime = object()
warp.init = fake_init
from warp_rover.device import init_warp
init_warp(sys.argv[1])
init_warp(sys.argv[1])  # a second call does nothing
print("after", file=sys.stderr)
"""


def test_cpu_plan_prints_no_cuda_warning(tmp_path):
    """``warp-rover plan`` on the CPU (physics off, nothing drawn) writes nothing about
    CUDA to stderr, and stderr is empty with --quiet."""
    scene = tmp_path / "quiet.toml"
    scene.write_text(SCENE, encoding="utf-8")
    cmd = [sys.executable, "-c", "import sys; from warp_rover.cli import main; sys.exit(main())"]
    proc = subprocess.run(
        [*cmd, "plan", str(scene), "--physics", "off", "--no-usd", "--no-plot", "--quiet",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""


@pytest.mark.parametrize("device, note_shown", [("cpu", False), ("cuda:0", True)])
def test_init_warp_hides_only_the_driver_note(device, note_shown):
    """For "cpu" the driver note is dropped and every other start-up line is replayed
    on stderr, in order; for a CUDA device nothing is hidden; Warp starts once."""
    proc = subprocess.run(
        [sys.executable, "-c", FAKE_INIT, device], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert (CUDA_DRIVER_NOTE in proc.stderr) is note_shown
    assert proc.stderr.count("Warp error: something real") == 1
    assert proc.stderr.index("something real") < proc.stderr.index("after")
