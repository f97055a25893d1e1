"""The uncertain suite's scenes and its summary: every kind parses with its declared error
and is the same twice; the summary pools truths, measures calibration only where a
prediction exists and counts the scenes only robust planning validated."""

from __future__ import annotations

import copy

import pytest

from warp_rover.bench.suite import _scenes_dir
from warp_rover.bench.uncertain import (
    format_uncertain_table,
    generate_uncertain_scene,
    summarise_uncertain,
)
from warp_rover.scene import parse_scene


@pytest.mark.parametrize("index", [0, 1, 2, 3])
def test_each_kind_declares_its_error_and_is_deterministic(index):
    doc = generate_uncertain_scene(21, index)
    assert doc == generate_uncertain_scene(21, index)
    assert doc != generate_uncertain_scene(22, index)
    scene = parse_scene(copy.deepcopy(doc), f"<{doc['name']}>", _scenes_dir())
    u = scene.uncertainty
    assert u is not None
    lo, hi = u.mu_scale
    assert 0.0 < lo < hi <= 1.0
    assert u.boundary_m > 0.0


def _entry(reached, truths=20, *, status="found", validated=True, wall=1.0, pred=None):
    e = {
        "status": status,
        "validated": validated,
        "cost_s": 30.0 if status == "found" else None,
        "wall_s": wall,
        "rollouts": 4,
        "truths": truths,
        "reached": reached,
        "success_on_truths": reached / truths,
    }
    if pred is not None:
        e["predicted"], e["predicted_ci95"] = pred
    return e


def _row(nominal, worst, robust):
    return {"name": "s", "kind": "field", "methods": {
        "nominal": nominal, "worst-case": worst, "robust": robust}}  # fmt: skip


def test_summary_pools_truths_and_scores_calibration_where_predicted():
    rows = [
        _row(_entry(10), _entry(20, wall=2.0), _entry(18, wall=10.0, pred=(0.95, (0.85, 0.98)))),
        _row(
            _entry(20),
            _entry(0, status="budget_exhausted", validated=False, wall=3.0),
            _entry(20, wall=40.0, pred=(1.0, (0.94, 1.0))),
        ),
        _row(_entry(5), _entry(5), _entry(0, status="budget_exhausted", validated=False)),
        {"name": "skipped", "skipped": "no ../shared/terrain"},
    ]
    s = summarise_uncertain(rows)
    assert s["scenes"] == 3
    assert s["nominal"]["success_on_truths"] == pytest.approx(35 / 60)
    assert s["robust"]["success_on_truths"] == pytest.approx(38 / 60)
    assert s["robust"]["found_validated"] == 2
    # |0.95 - 0.90| and |1.0 - 1.0|: 2.5 points over the two predicted scenes.
    assert s["robust"]["calibration_mean_abs_points"] == pytest.approx(2.5)
    assert s["robust"]["predicted_scenes"] == 2
    assert s["robust"]["observed_in_interval"] == 2
    assert s["robust_only_validated"] == 1
    assert s["robust_wall_over_nominal_median"] == pytest.approx(10.0)
    assert "robust_estimate_share_median" not in s  # rows from before the split
    table = format_uncertain_table({"summary": s})
    assert "| robust | 63.3% | 2/3 |" in table
    assert "2 of 2 scenes with a prediction" in table


def test_an_infinite_hold_ratio_is_written_null():
    """A route no friction holds (hold ratio inf) is a fact JSON can hold: null, with
    ``slippery`` saying why; finite facts pass unchanged and the row is strict JSON (the
    facts of the plain suite's scenes and of the uncertain suite's alike)."""
    import json

    from warp_rover.bench.suite import route_facts

    facts = route_facts(float("inf"))
    assert facts == {"slippery": True, "route_hold_ratio": None}
    assert route_facts(0.4)["route_hold_ratio"] == 0.4
    json.dumps(facts, allow_nan=False)


def test_summary_splits_the_robust_wall_at_its_held_out_estimate():
    """The price of robustness, where it goes: the median share of the robust wall that
    the held-out estimate took, and the median robust-over-nominal wall without it."""
    rows = []
    for nominal_wall, robust_wall, estimate in (
        (1.0, 10.0, 8.0),
        (2.0, 30.0, 20.0),
        (1.0, 5.0, 1.0),
    ):
        robust = _entry(20, wall=robust_wall, pred=(1.0, (0.94, 1.0)))
        robust["estimate_s"] = estimate
        rows.append(_row(_entry(20, wall=nominal_wall), _entry(20), robust))
    s = summarise_uncertain(rows)
    # Shares 0.8, 0.667, 0.2; ratios without the estimate 2, 5, 4.
    assert s["robust_estimate_share_median"] == pytest.approx(2.0 / 3.0)
    assert s["robust_wall_without_estimate_over_nominal_median"] == pytest.approx(4.0)
    assert s["robust_wall_over_nominal_median"] == pytest.approx(10.0)
    assert "held-out estimate took a median 67%; without it" in format_uncertain_table(
        {"summary": s}
    )
