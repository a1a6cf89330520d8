"""``drill_sim sweep``: stick-slip over a grid of operating points, run as one vectorised ensemble."""
from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from drill_sim.config import ConfigError
from drill_sim.model.ensemble import Ensemble
from drill_sim.model.lumped import (
    RPM_TO_RAD_S,
    axial_critical_speed,
    bit_rock_from,
    characteristic_time,
    dimensionless_groups,
    drillstring_from,
)
from drill_sim.model.parameters import SPECS, ParameterError, Value, check_consistency

AXES = {"rpm": "surface.rpm", "wob": "surface.wob"}
COLUMNS = ("severity", "stick_fraction", "mean_bit_rpm", "mean_rop_m_per_h", "mean_torque", "mean_depth_of_cut",
           "mse")


@dataclass(frozen=True)
class Axis:
    """One swept parameter: N values from A to B."""

    name: str       # parameter name, e.g. surface.rpm
    label: str      # column name in the CSV, e.g. rpm
    values: tuple[float, ...]


def parse_range(label: str, name: str, text: str) -> Axis:
    """'A:B:N' -> N evenly spaced values, each checked against the parameter table."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ConfigError(f"--{label} {text}: expected A:B:N, e.g. 40:200:9") from None
    well_formed = math.isfinite(start) and math.isfinite(stop) and count >= 1
    if not well_formed or (count == 1 and start != stop) or (count > 1 and not start < stop):
        raise ConfigError(f"--{label} {text}: expected A < B and a whole number N >= 2 of values (or A:A:1)")
    values = tuple(np.linspace(start, stop, count).tolist())
    try:
        for value in values:
            SPECS[name].validate(int(value) if SPECS[name].kind is int else value)
    except ParameterError as error:
        raise ConfigError(f"--{label} {text}: {error}") from None
    return Axis(name, label, values)


def parse_param_range(text: str) -> Axis:
    """'name=A:B:N' for any numeric parameter."""
    name, sep, spec = text.partition("=")
    if not sep or name not in SPECS or SPECS[name].kind is str:
        raise ConfigError(f"--param {text}: expected name=A:B:N with a numeric parameter name")
    return parse_range("param", name, spec)


def grid(params: Mapping[str, Value], axes: Sequence[Axis]) -> list[dict[str, Value]]:
    """Every combination of the axes' values, as full parameter sets."""
    cases = []
    for combination in itertools.product(*(axis.values for axis in axes)):
        case = dict(params)
        for axis, value in zip(axes, combination):
            case[axis.name] = int(value) if SPECS[axis.name].kind is int else value
        try:
            check_consistency(case)
        except ParameterError as error:
            raise ConfigError(f"sweep case {combination}: {error}") from None
        cases.append(case)
    return cases


def run_sweep(params: Mapping[str, Value], axes: Sequence[Axis], duration: float, settle: float,
              progress: Callable[[float], None] | None = None) -> tuple[list[dict[str, Value]], dict[str, np.ndarray]]:
    """The table of the sweep: statistics over the samples after ``settle`` x duration."""
    cases = grid(params, axes)
    ensemble = Ensemble(cases)
    samples = max(1, round(duration * ensemble.publish_rate))
    stats = ensemble.statistics(samples, min(samples - 1, round(settle * samples)), progress)
    mean_speed = stats.speed_sum / stats.count
    mean_rate = stats.rate_sum / stats.count
    with np.errstate(divide="ignore", invalid="ignore"):
        severity = np.where(mean_speed > 0, (stats.speed_max - stats.speed_min) / (2 * mean_speed), 0.0)
        mse = np.where(mean_rate > 0, (stats.power_sum / stats.count) / (math.pi * ensemble.bit_radius ** 2
                                                                           * mean_rate), math.inf)
    table = {
        "severity": severity,
        "stick_fraction": stats.stuck / stats.count,
        "mean_bit_rpm": mean_speed / RPM_TO_RAD_S,
        "mean_rop_m_per_h": mean_rate * 3600.0,
        "mean_torque": stats.torque_sum / stats.count,
        "mean_depth_of_cut": stats.depth_of_cut_sum / stats.count,
        "mse": mse,
    }
    return cases, table


def write_csv(path: Path, axes: Sequence[Axis], cases: Sequence[Mapping[str, Value]],
              table: Mapping[str, np.ndarray]) -> None:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([axis.label if axis.label != "param" else axis.name for axis in axes] + list(COLUMNS))
        for index, case in enumerate(cases):
            writer.writerow([repr(float(case[axis.name])) for axis in axes]
                            + [repr(float(table[column][index])) for column in COLUMNS])


def critical_rpm(params: Mapping[str, Value]) -> float:
    """The rpm below which steady drilling is axially unstable (psi does not depend on rpm or W_o)."""
    bit, string = bit_rock_from(params), drillstring_from(params)
    groups = dimensionless_groups(bit, string, float(params["surface.wob"]), 1.0)
    return axial_critical_speed(groups, characteristic_time(string)) / RPM_TO_RAD_S
