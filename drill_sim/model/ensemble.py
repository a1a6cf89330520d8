"""Many RGD trajectories at once: the members' kernel arrays stacked, run in parallel by the kernel.

Member m is exactly the single run of its parameters (its own time step, rock grid
and pipe grid): the rows of the stacked arrays are what ``Stepper`` builds, padded to
the widest member, and ``kernel.ensemble_statistics`` steps each row with the same
``advance`` a single run uses. So a member's numbers do not depend on which other
members share its ensemble, which is what lets a sweep be cut into chunks anywhere.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import kernel
from .metrics import METRICS_WINDOW
from .parameters import Value
from .stepper import Stepper


@dataclass
class EnsembleStatistics:
    """Per-member sums over the samples from ``start`` on, for the sweep's table."""

    count: np.ndarray
    speed_sum: np.ndarray
    speed_max: np.ndarray
    speed_min: np.ndarray
    stuck: np.ndarray
    rate_sum: np.ndarray
    torque_sum: np.ndarray
    depth_of_cut_sum: np.ndarray
    power_sum: np.ndarray


class Ensemble:
    """K parameter sets stepped together, each with its own time step."""

    def __init__(self, param_sets: Sequence[Mapping[str, Value]]) -> None:
        rates = {float(params["sim.publish_rate"]) for params in param_sets}
        if len(rates) != 1:
            raise ValueError("every member needs the same sim.publish_rate")
        self.publish_rate = rates.pop()
        members = [Stepper(params) for params in param_sets]
        self.size = len(members)
        self.bit_radius = np.array([m.bit.bit_radius for m in members])
        self.P = np.stack([m.p for m in members])
        self.S = np.stack([m.s for m in members])
        self.RING = np.zeros((self.size, max(len(m.surface) for m in members)))
        self.PIPE = np.zeros((self.size, kernel.PIPE_ROWS, max(m.pipe.shape[1] for m in members)))
        for row, member in enumerate(members):
            self.RING[row, : len(member.surface)] = member.surface
            self.PIPE[row, :, : member.pipe.shape[1]] = member.pipe
        self.samples_done = 0

    def statistics(self, samples: int, start: int, progress: Callable[[float], None] | None = None,
                   blocks: int = 20) -> EnsembleStatistics:
        """Run ``samples`` samples and keep per-member sums over those from ``start`` on."""
        stats = kernel.new_statistics(self.size)
        block = max(1, math.ceil(samples / blocks))
        done = 0
        while done < samples:
            count = min(block, samples - done)
            kernel.ensemble_statistics(self.P, self.S, self.RING, self.PIPE, count, start, done, stats)
            done += count
            if progress is not None:
                progress(done / samples)
        self.samples_done += samples
        columns = (kernel.STAT_COUNT, kernel.STAT_SPEED, kernel.STAT_MAX, kernel.STAT_MIN, kernel.STAT_STUCK,
                   kernel.STAT_RATE, kernel.STAT_TORQUE, kernel.STAT_DEPTH_OF_CUT, kernel.STAT_POWER)
        return EnsembleStatistics(*(stats[:, column].copy() for column in columns))

    def samples(self, surface_speed: np.ndarray, applied_weight: np.ndarray) -> np.ndarray:
        """Every member through the same per-sample setpoints (rad/s, N), in parallel: members x samples x the
        fields of a sample row, each member's rows exactly a single run's (``kernel.run_samples``)."""
        length = max(1, round(METRICS_WINDOW * self.publish_rate))  # the sliding metrics' window, as Simulation's
        out = np.empty((self.size, len(surface_speed), len(kernel.SAMPLE_FIELDS)))
        kernel.ensemble_samples(self.P, self.S, self.RING, self.PIPE, np.zeros((self.size, kernel.M_SIZE)),
                                np.zeros((self.size, length, 4)), np.zeros((self.size, 2, length + 1, 2)),
                                np.ascontiguousarray(surface_speed, dtype=float),
                                np.ascontiguousarray(applied_weight, dtype=float), out,
                                np.empty((0, kernel.PROFILE_ROWS, kernel.PROFILE_POINTS)))
        self.samples_done += len(surface_speed)
        return out
