"""``tools/drive_uncertain.py``'s summary of its drives (the results file's ``summary``)."""

import importlib.util
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "tools" / "drive_uncertain.py"
_spec = importlib.util.spec_from_file_location("drive_uncertain", _PATH)
tool = importlib.util.module_from_spec(_spec)
sys.modules["drive_uncertain"] = tool
_spec.loader.exec_module(tool)


def _row(reached, walls):
    return {"reached": reached, "replans": len(walls), "replan_wall_s": walls}


def test_summary_counts_drives_and_pools_the_replans():
    """Reached drives, replans per drive (median, most) and the replans' walls pooled
    over the drives, sorted, with their median."""
    s = tool.summarise([_row(True, [4.0, 1.0]), _row(False, []), _row(True, [10.0])])
    assert (s["drives"], s["reached"]) == (3, 2)
    assert (s["median_replans"], s["max_replans"], s["replans"]) == (1.0, 2, 3)
    assert s["replan_wall_s"] == [1.0, 4.0, 10.0]
    assert s["median_replan_wall_s"] == pytest.approx(4.0)


def test_summary_without_replans_has_no_median_wall():
    s = tool.summarise([_row(True, []), _row(True, [])])
    assert s["replans"] == 0 and s["median_replan_wall_s"] is None
    assert s["median_replans"] == 0.0 and s["max_replans"] == 0
