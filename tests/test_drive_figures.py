"""The figures of a set of drives (``bench.closed_loop.drive_figures``): the closed-loop
benchmark's summary per configuration and the uncertain-suite drives' summary."""

import pytest

from warp_rover.bench.closed_loop import drive_figures, summarise_closed_loop


def _row(reached, walls, **keys):
    return {"reached": reached, "replans": len(walls), "replan_wall_s": walls, **keys}


def test_figures_count_drives_and_pool_the_replans():
    """Reached drives with their Wilson interval, replans per drive (median, most) and
    the replans' walls pooled over the drives, sorted, with their median."""
    s = drive_figures([_row(True, [4.0, 1.0]), _row(False, []), _row(True, [10.0])])
    assert (s["drives"], s["reached"]) == (3, 2)
    assert s["success_rate"] == pytest.approx(0.6667)
    lo, hi = s["ci95"]
    assert lo < 2 / 3 < hi
    assert (s["median_replans"], s["max_replans"], s["replans"]) == (1.0, 2, 3)
    assert s["replan_wall_s"] == [1.0, 4.0, 10.0]
    assert s["median_replan_wall_s"] == pytest.approx(4.0)


def test_figures_without_replans_have_no_median_wall():
    s = drive_figures([_row(True, []), _row(True, [])])
    assert s["replans"] == 0 and s["median_replan_wall_s"] is None
    assert s["median_replans"] == 0.0 and s["max_replans"] == 0
    # 2 of 2: Wilson's interval still leaves room below 1.
    assert s["ci95"][1] == 1.0 and s["ci95"][0] < 0.5


def test_the_closed_loop_summary_is_the_figures_of_each_configuration():
    rows = [
        _row(True, [2.0], planner="robust", loop="learn", mismatch=0.55),
        _row(False, [], planner="robust", loop="learn", mismatch=0.55),
        _row(True, [], planner="robust", loop="open", mismatch=0.55),
    ]
    out = summarise_closed_loop(rows)
    assert [(s["loop"], s["drives"], s["reached"]) for s in out] == [
        ("open", 1, 1),
        ("learn", 2, 1),
    ]
    learn = drive_figures(rows[:2])
    for key in ("success_rate", "ci95", "median_replans", "median_replan_wall_s"):
        assert out[1][key] == learn[key]
    assert "replan_wall_s" not in out[1]  # the benchmark's summary keeps its keys
