"""Arithmetic of the benchmark summaries (no env, no compile)."""

from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.time_to_success import summarize  # noqa: E402


def _row(epoch, success, wall, rate):
    return {
        "epoch": str(epoch),
        "env_steps": str(1000 * epoch),
        "wall_time": str(wall),
        "env_steps_per_s": str(rate),
        "test/is_success": str(success),
    }


def test_time_to_success_picks_the_first_epoch_at_each_level():
    rows = [
        _row(1, 0.1, 50.0, 10.0),
        _row(2, 0.92, 60.0, 100.0),
        _row(3, 0.88, 70.0, 300.0),
        _row(4, 0.97, 80.0, 200.0),
    ]
    s = summarize(rows, [0.5, 0.9, 0.95, 0.99])
    assert s["reached"][0.5] == {"epoch": 2, "env_steps": 2000, "wall_time": 60.0}
    assert s["reached"][0.9]["epoch"] == 2
    assert s["reached"][0.95] == {"epoch": 4, "env_steps": 4000, "wall_time": 80.0}
    assert s["reached"][0.99] is None
    assert s["train_env_steps_per_s"] == 200.0  # median after the compile epoch
    assert s["best_test_success"] == 0.97 and s["final_test_success"] == 0.97


def test_time_to_success_rejects_an_empty_log():
    with pytest.raises(ValueError):
        summarize([], [0.9])
