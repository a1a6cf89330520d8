"""Metrics on signals whose answers are known by hand, and the sliding window against the batch form."""
from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import last, simulate

from drill_sim.model.metrics import (
    SlidingMetrics,
    dominant_period,
    mechanical_specific_energy,
    peak_to_peak_ratio,
    stick_fraction,
    stick_slip_severity,
    summarize,
)
from drill_sim.model.stepper import STICK


def test_severity_conventions_stick_fraction_and_period_of_known_signals():
    t = np.arange(0, 100, 0.01)
    omega = 6.0 + 3.0 * np.sin(2 * math.pi * t / 2.5)
    assert stick_slip_severity(omega) == pytest.approx(0.5, rel=1e-4)
    assert peak_to_peak_ratio(omega) == pytest.approx(1.0, rel=1e-4)
    assert dominant_period(omega, 0.01) == pytest.approx(2.5, rel=1e-3)
    assert stick_fraction(np.array([True, False, False, True])) == 0.5
    assert stick_slip_severity(np.zeros(10)) == 0.0


def test_mechanical_specific_energy_of_the_steady_state():
    # steady drilling: MSE = (W V + T Omega) / (pi a^2 V), with V = d Omega / (2 pi)
    weight, torque, omega, depth_of_cut, radius = 8e4, 4.5e3, 2 * math.pi, 0.0086, 0.108
    rate = depth_of_cut * omega / (2 * math.pi)
    expected = (weight * rate + torque * omega) / (math.pi * radius ** 2 * rate)
    ones = np.ones(5)
    assert mechanical_specific_energy(weight * ones, torque * ones, omega * ones, rate * ones,
                                      radius) == pytest.approx(expected)
    assert mechanical_specific_energy(ones, ones, ones, 0 * ones, radius) == math.inf


def test_sliding_window_equals_the_batch_metrics_over_the_last_20_s():
    sim, rows = simulate("default.yaml", duration=60.0)
    tail = last(rows, 20.0)
    assert len(tail) == 2000
    assert rows["severity"][-1] == pytest.approx(stick_slip_severity(tail["angular_velocity"]), rel=1e-9)
    assert rows["stick_fraction"][-1] == pytest.approx(stick_fraction(tail["mode"] == STICK), abs=1e-12)
    assert rows["mse"][-1] == pytest.approx(mechanical_specific_energy(
        tail["weight"], tail["torque"], tail["angular_velocity"], tail["rate_of_penetration"], 0.108), rel=1e-9)
    window = SlidingMetrics(3, 0.1)
    for value in (1.0, 5.0, 3.0, 2.0):
        window.push(value, False, 1.0, 1.0)
    assert window.severity == pytest.approx((5.0 - 2.0) / (2 * 10.0 / 3))
    summary = summarize(tail, 0.108)
    assert summary["surface_mse"] == pytest.approx(summary["mse"], rel=0.05)  # little energy stays in the string
