"""Checks shared by the Dubins and Reeds–Shepp tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

try:
    from ompl import base as ob
except ImportError:  # the cross-check is optional; everything else runs without OMPL
    ob = None

requires_ompl = pytest.mark.skipif(
    ob is None, reason="ompl is not importable (pip install ompl); OMPL cross-check skipped"
)


def random_queries(rng, count, extent=10.0, r_range=(0.3, 3.0)):
    """Random (q0, q1, r): positions in a square of half-width ``extent`` [m]."""
    out = []
    for _ in range(count):
        q0 = (*rng.uniform(-extent, extent, 2), rng.uniform(-math.pi, math.pi))
        q1 = (*rng.uniform(-extent, extent, 2), rng.uniform(-math.pi, math.pi))
        out.append((tuple(map(float, q0)), tuple(map(float, q1)), float(rng.uniform(*r_range))))
    return out


def pose_error(a, b):
    """Largest of position error [m] and heading error [rad] modulo 2 pi."""
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(math.remainder(a[2] - b[2], 2 * math.pi)))


def check_path_properties(path, q0, q1, r):
    """Endpoints, continuity, curvature bound and length bound of a sampled path."""
    assert pose_error(path.start, q0) == 0.0
    assert pose_error(path.end, q1) < 1e-6
    ds = r / 8.0
    smp = path.sample(ds)
    assert smp["s"][0] == 0.0 and smp["s"][-1] == pytest.approx(path.length, abs=1e-12)
    step = np.diff(smp["s"])
    assert np.all(step <= ds * (1 + 1e-9))
    # A chord is never longer than its arc, and heading turns at most |curvature| per metre.
    jump = np.hypot(np.diff(smp["x"]), np.diff(smp["y"]))
    assert np.all(jump <= step + 1e-9)
    assert np.all(np.abs(np.diff(smp["heading"])) <= step / r + 1e-9)
    assert np.all(np.abs(smp["curvature"]) <= 1.0 / r + 1e-9)
    assert pose_error((smp["x"][-1], smp["y"][-1], smp["heading"][-1]), q1) < 1e-6
    assert path.length >= math.hypot(q1[0] - q0[0], q1[1] - q0[1]) - 1e-9
