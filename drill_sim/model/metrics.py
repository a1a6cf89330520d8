"""Stick-slip and drilling-efficiency metrics, over whole records and over a sliding window."""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .stepper import STICK

METRICS_WINDOW = 20.0  # s of simulated time behind the published metrics


def stick_slip_severity(angular_velocity: np.ndarray) -> float:
    """(max - min) / (2 mean) of the bit speed: 0 when steady, 1 or more in full stick-slip."""
    mean = float(np.mean(angular_velocity))
    if mean <= 0.0:
        return 0.0
    return float(np.max(angular_velocity) - np.min(angular_velocity)) / (2.0 * mean)


def peak_to_peak_ratio(angular_velocity: np.ndarray) -> float:
    """(max - min) / mean of the bit speed, the other severity convention in the literature."""
    return 2.0 * stick_slip_severity(angular_velocity)


def stick_fraction(stuck: np.ndarray) -> float:
    """Fraction of samples in which the bit was stuck."""
    return float(np.mean(np.asarray(stuck, dtype=bool))) if len(stuck) else 0.0


def dominant_period(signal: np.ndarray, sample_interval: float) -> float:
    """Period (s) of the strongest spectral line, refined by a parabola through the peak bins."""
    x = np.asarray(signal, dtype=float) - float(np.mean(signal))
    if len(x) < 4 or not np.any(x):
        return math.inf
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    peak = int(np.argmax(spectrum[1:])) + 1
    offset = 0.0
    if 1 <= peak < len(spectrum) - 1:
        a, b, c = np.log(spectrum[peak - 1:peak + 2] + 1e-300)
        denominator = a - 2.0 * b + c
        offset = 0.5 * (a - c) / denominator if denominator != 0 else 0.0
    frequency = (peak + offset) / (len(x) * sample_interval)
    return 1.0 / frequency


def mechanical_specific_energy(weight: np.ndarray, torque: np.ndarray, angular_velocity: np.ndarray,
                               rate_of_penetration: np.ndarray, bit_radius: float) -> float:
    """Energy per volume of rock, Pa: mean power (W V + T Omega) over (pi a^2 mean V); inf if not drilling."""
    mean_rate = float(np.mean(rate_of_penetration))
    if mean_rate <= 0.0:
        return math.inf
    power = np.mean(np.asarray(weight) * rate_of_penetration + np.asarray(torque) * angular_velocity)
    return float(power) / (math.pi * bit_radius ** 2 * mean_rate)


class SlidingMetrics:
    """Severity, stick fraction and MSE over the last ``length`` samples, O(1) amortised per sample.

    The node and ``simulate`` publish these every sample, so a full recomputation
    over 20 s of samples each time would dominate their cost.
    """

    def __init__(self, length: int, bit_radius: float) -> None:
        self.length = length
        self.area = math.pi * bit_radius ** 2
        self.clear()

    def clear(self) -> None:
        self.count = 0
        self._values: deque[tuple[float, bool, float, float]] = deque()
        self._maxima: deque[tuple[int, float]] = deque()
        self._minima: deque[tuple[int, float]] = deque()
        self._speed_sum = self._stuck_sum = self._power_sum = self._rate_sum = 0.0

    def push(self, angular_velocity: float, stuck: bool, power: float, rate_of_penetration: float) -> None:
        index = self.count
        self.count += 1
        self._values.append((angular_velocity, stuck, power, rate_of_penetration))
        self._speed_sum += angular_velocity
        self._stuck_sum += stuck
        self._power_sum += power
        self._rate_sum += rate_of_penetration
        while self._maxima and self._maxima[-1][1] <= angular_velocity:
            self._maxima.pop()
        self._maxima.append((index, angular_velocity))
        while self._minima and self._minima[-1][1] >= angular_velocity:
            self._minima.pop()
        self._minima.append((index, angular_velocity))
        if len(self._values) > self.length:
            old_speed, old_stuck, old_power, old_rate = self._values.popleft()
            self._speed_sum -= old_speed
            self._stuck_sum -= old_stuck
            self._power_sum -= old_power
            self._rate_sum -= old_rate
        first = self.count - len(self._values)
        while self._maxima[0][0] < first:
            self._maxima.popleft()
        while self._minima[0][0] < first:
            self._minima.popleft()

    @property
    def severity(self) -> float:
        mean = self._speed_sum / len(self._values) if self._values else 0.0
        return (self._maxima[0][1] - self._minima[0][1]) / (2.0 * mean) if mean > 0.0 else 0.0

    @property
    def stick_fraction(self) -> float:
        return self._stuck_sum / len(self._values) if self._values else 0.0

    @property
    def mse(self) -> float:
        return self._power_sum / (self.area * self._rate_sum) if self._rate_sum > 0.0 else math.inf


def summarize(samples: np.ndarray, bit_radius: float) -> dict[str, float]:
    """The end-of-run numbers of ``simulate``, over the given SAMPLE_DTYPE rows."""
    omega = samples["angular_velocity"]
    return {
        "mean_bit_rpm": float(np.mean(omega)) * 60.0 / (2.0 * math.pi),
        "severity": stick_slip_severity(omega),
        "stick_fraction": stick_fraction(samples["mode"] == STICK),
        "mean_rop_m_per_h": float(np.mean(samples["rate_of_penetration"])) * 3600.0,
        "mean_wob": float(np.mean(samples["weight"])),
        "mean_torque": float(np.mean(samples["torque"])),
        "mse": mechanical_specific_energy(samples["weight"], samples["torque"], omega,
                                          samples["rate_of_penetration"], bit_radius),
        "surface_mse": mechanical_specific_energy(samples["weight"], samples["surface_torque"],
                                                  samples["surface_speed"], samples["rate_of_penetration"],
                                                  bit_radius),
    }
