"""Warp's kernel cache is reused: a second ``warp-rover plan`` process, and a plan of
another scene, compile nothing new (``tools/cold_start.py`` measures the times)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_second_run_and_another_scene_reuse_every_compiled_module(tmp_path):
    """Cold ``plan flat`` into an empty cache, then ``plan flat`` again and ``plan
    rock-field`` in fresh processes: every run exits 0 and the cache holds
    the same modules after each (a module keyed by scene values would add one)."""
    out = tmp_path / "cold_start.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "cold_start.py"), "--scenes", "flat",
         "rock-field", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(out.read_text())
    runs = report["runs"]
    assert [r["run"] for r in runs] == ["cold", "warm", "warm, other scene"]
    assert runs[0]["modules_in_cache"] > 0
    assert report["cache_reused"] is True, runs
