"""A run of the model as the tools see it: output samples, metrics and applied setpoints.

The node, ``simulate`` and ``resimulate`` all drive this class, so the three
produce the same numbers for the same parameters and setpoint log.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .lumped import RPM_TO_RAD_S
from .metrics import METRICS_WINDOW, SlidingMetrics
from .parameters import Value
from .scenario import HOOK_LOAD, RPM, WOB, Scenario
from .stepper import STICK, Stepper

SAMPLE_DTYPE = np.dtype([
    ("time", "f8"), ("torque", "f8"), ("weight", "f8"), ("angular_velocity", "f8"), ("depth_of_cut", "f8"),
    ("rate_of_penetration", "f8"), ("depth", "f8"), ("surface_torque", "f8"), ("surface_speed", "f8"),
    ("hook_load", "f8"), ("mode", "i1"), ("severity", "f8"), ("stick_fraction", "f8"), ("mse", "f8"),
    ("motor_torque", "f8"),
])


# Runtime-changeable rock parameters and the BitRock field each sets: changed while running,
# they are logged and replayed like setpoints.
ROCK_PROPERTIES = {
    "rock.intrinsic_specific_energy": "intrinsic_specific_energy",
    "rock.contact_stress": "contact_stress",
    "rock.friction_coefficient": "friction_coefficient",
}


@dataclass(frozen=True)
class AppliedSetpoint:
    """A setpoint (or rock parameter) as it took effect: from step ``step`` (time ``time``) on."""

    step: int
    time: float
    kind: str
    value: float


class Simulation:
    """The stepper plus the sliding metrics and a log of every setpoint applied."""

    def __init__(self, params: Mapping[str, Value], rigid_torsion: bool = False) -> None:
        self.stepper = Stepper(params, rigid_torsion=rigid_torsion)
        self.publish_rate = float(params["sim.publish_rate"])
        self.metrics = SlidingMetrics(max(1, round(METRICS_WINDOW * self.publish_rate)), self.stepper.bit.bit_radius)
        self.applied: list[AppliedSetpoint] = []
        self.samples_done = 0

    @property
    def time(self) -> float:
        return self.stepper.time

    def apply(self, kind: str, value: float) -> None:
        """Apply a checked setpoint (rpm, wob, hook_load) or rock parameter from the next step on, and log it."""
        stepper = self.stepper
        if kind == RPM:
            stepper.set_surface_rpm(value)
        elif kind == WOB:
            stepper.set_applied_weight(value)
        elif kind == HOOK_LOAD:
            stepper.set_hook_load(value)
        elif kind in ROCK_PROPERTIES:
            stepper.set_rock(**{ROCK_PROPERTIES[kind]: value})
        else:
            raise ValueError(f"unknown setpoint kind {kind!r}")
        self.applied.append(AppliedSetpoint(stepper.step_index, stepper.time, kind, value))

    def step_sample(self) -> tuple:
        """Advance one publish period and return the sample as a SAMPLE_DTYPE row."""
        stepper = self.stepper
        stepper.advance(stepper.steps_per_sample)
        self.samples_done += 1
        omega, torque, weight, rate = (stepper.angular_velocity, stepper.last_torque, stepper.last_weight,
                                       stepper.rate_of_penetration)
        mode = stepper.mode
        metrics = self.metrics
        metrics.push(omega, mode == STICK, weight * rate + torque * omega, rate)
        return (stepper.time, torque, weight, omega, stepper.last_depth_of_cut, rate, stepper.depth,
                stepper.string.torsional_stiffness * stepper.twist, stepper.top_speed, stepper.hook_load,
                mode, metrics.severity, metrics.stick_fraction, metrics.mse, stepper.motor_torque)

    def run(self, samples: int, scenario: Scenario | None = None) -> np.ndarray:
        """``samples`` output samples; a scenario's setpoints take effect at the sample boundaries."""
        rows = []
        for _ in range(samples):
            if scenario is not None:
                self.follow(scenario)
            rows.append(self.step_sample())
        return np.array(rows, dtype=SAMPLE_DTYPE)

    def replay(self, samples: int, setpoints: Sequence[AppliedSetpoint]) -> np.ndarray:
        """``samples`` output samples, applying each logged setpoint at the step it applied before."""
        pending = sorted(setpoints, key=lambda setpoint: setpoint.step)
        rows = []
        index = 0
        for _ in range(samples):
            while index < len(pending) and pending[index].step <= self.stepper.step_index:
                self.apply(pending[index].kind, pending[index].value)
                index += 1
            rows.append(self.step_sample())
        return np.array(rows, dtype=SAMPLE_DTYPE)

    def follow(self, scenario: Scenario) -> None:
        """Apply the scenario's setpoints for the current time where they differ from the applied ones.

        The weight goes in as a hook load (W_s - W_o), as it would on a rig.
        """
        stepper = self.stepper
        time = stepper.time
        rpm = scenario.rpm(time)
        if rpm * RPM_TO_RAD_S != stepper.surface_speed:
            self.apply(RPM, rpm)
        weight = scenario.applied_weight(time)
        if not math.isclose(weight, stepper.applied_weight, rel_tol=0.0, abs_tol=1e-9):
            self.apply(HOOK_LOAD, stepper.string.submerged_weight - weight)
