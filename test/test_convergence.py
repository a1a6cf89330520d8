"""Halving dt changes the statistics of the paper's case C by less than 0.5 % (docs/model.md)."""
from __future__ import annotations

import numpy as np
import pytest
from helpers import last, simulate

from drill_sim.model.metrics import dominant_period, stick_fraction
from drill_sim.model.stepper import STICK


def statistics(*overrides: str) -> tuple[float, dict[str, float]]:
    sim, rows = simulate("paper_fig12_c.yaml", *overrides, duration=300.0)
    tail = last(rows, 200.0)
    return sim.stepper.dt, {
        "period": dominant_period(tail["angular_velocity"], 1.0 / sim.publish_rate),
        "stick_fraction": stick_fraction(tail["mode"] == STICK),
        "mean_torque": float(np.mean(tail["torque"])),
    }


def test_halving_dt_changes_case_c_statistics_by_less_than_half_a_percent():
    dt, coarse = statistics()
    assert dt == pytest.approx(1e-3)  # the automatic step, 1e-3 t*
    half_dt, fine = statistics(f"sim.time_step={dt / 2!r}")
    assert half_dt == pytest.approx(dt / 2)
    assert coarse["stick_fraction"] > 0.1
    for name in coarse:
        assert fine[name] == pytest.approx(coarse[name], rel=5e-3), name
