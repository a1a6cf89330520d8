"""Timed setpoint schedules (docs/tools.md) and the setpoint limits of README.md."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .parameters import Value

RPM, WOB, HOOK_LOAD, TORQUE = "rpm", "wob", "hook_load", "torque"
SETPOINT_KINDS = (RPM, WOB, HOOK_LOAD)  # what scenario files set; a motor torque comes from a controller's topic
# Runtime-changeable rock parameters and the BitRock field each sets: changed while running (a new formation,
# a scenario's step), they are logged and replayed like setpoints.
ROCK_PROPERTIES = {
    "rock.intrinsic_specific_energy": "intrinsic_specific_energy",
    "rock.contact_stress": "contact_stress",
    "rock.friction_coefficient": "friction_coefficient",
}
CONTROLLER_PARAMETER = "top_drive.controller"
STEPPED = (*ROCK_PROPERTIES, CONTROLLER_PARAMETER)  # the runtime parameters a scenario may step


class SetpointError(ValueError):
    """A setpoint that must be rejected: NaN, infinite, negative or over its limit."""


def setpoint_limit(kind: str, params: Mapping[str, Value], submerged_weight: float) -> float:
    """Upper bound of a setpoint: limits.max_rpm, limits.max_hook_load (0 = 2 W_s), and W_s for wob."""
    if kind == RPM:
        return float(params["limits.max_rpm"])
    if kind == HOOK_LOAD:
        return float(params["limits.max_hook_load"]) or 2.0 * submerged_weight
    return submerged_weight


def clip_torque_setpoint(value: float, low: float, high: float) -> tuple[float, bool]:
    """A motor-torque command within the motor limits, and whether it had to be clipped; not finite is refused."""
    if not math.isfinite(value):
        raise SetpointError(f"{TORQUE} setpoint {value!r} is not a finite number")
    clipped = min(high, max(low, value))
    return clipped, clipped != value


def check_setpoint(kind: str, value: float, limit: float) -> float:
    if not math.isfinite(value):
        raise SetpointError(f"{kind} setpoint {value!r} is not a finite number")
    if value < 0.0:
        raise SetpointError(f"{kind} setpoint {value:g} is negative")
    if value > limit:
        raise SetpointError(f"{kind} setpoint {value:g} is over its limit {limit:g}")
    return value


@dataclass(frozen=True)
class ScenarioEntry:
    """From ``time`` on, move the named setpoints to their targets over ``ramp`` seconds; runtime parameters
    (STEPPED: the rock's, the drive's controller as its index in CONTROLLERS) step to theirs at ``time``."""

    time: float
    targets: Mapping[str, float]
    ramp: float = 0.0
    steps: Mapping[str, float] = field(default_factory=dict)


class _Ramp:
    """One setpoint as a piecewise-linear function of time, each entry ramping from where it was."""

    def __init__(self, initial: float) -> None:
        self.times: list[float] = []
        self.segments: list[tuple[float, float, float, float]] = []  # start, end, from, to
        self.initial = initial

    def add(self, time: float, ramp: float, target: float) -> None:
        start_value = self(time)
        self.times.append(time)
        self.segments.append((time, time + ramp, start_value, target))

    def __call__(self, time: float) -> float:
        return float(self.values(np.array([time]))[0])

    def values(self, times: np.ndarray) -> np.ndarray:
        """The setpoint at each of ``times`` (s)."""
        times = np.asarray(times, dtype=float)
        index = np.searchsorted(np.array(self.times), times, side="right") - 1
        out = np.full(len(times), self.initial)
        for number, (start, end, value_from, value_to) in enumerate(self.segments):
            inside = index == number
            if not inside.any():
                continue
            t = times[inside]
            ramped = value_from + (value_to - value_from) * (t - start) / (end - start) if end > start else t * 0.0
            out[inside] = np.where(t >= end, value_to, ramped)
        return out


class Scenario:
    """Setpoints over time; weight targets given as hook load are turned into W_o through W_s."""

    def __init__(self, entries: Sequence[ScenarioEntry], initial_rpm: float, initial_weight: float,
                 submerged_weight: float) -> None:
        self.entries = sorted(entries, key=lambda entry: entry.time)
        self.rpm = _Ramp(initial_rpm)
        self.applied_weight = _Ramp(initial_weight)
        for entry in self.entries:
            if RPM in entry.targets:
                self.rpm.add(entry.time, entry.ramp, entry.targets[RPM])
            if WOB in entry.targets:
                self.applied_weight.add(entry.time, entry.ramp, entry.targets[WOB])
            if HOOK_LOAD in entry.targets:
                self.applied_weight.add(entry.time, entry.ramp, submerged_weight - entry.targets[HOOK_LOAD])

    @property
    def parameter_steps(self) -> list[tuple[float, str, float]]:
        """(time, parameter, value) of the runtime parameters' steps, in time order."""
        return [(entry.time, name, value) for entry in self.entries for name, value in entry.steps.items()]

    @property
    def end_time(self) -> float:
        return max((entry.time + entry.ramp for entry in self.entries), default=0.0)
