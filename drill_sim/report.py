"""Human-readable summaries of a run, shared by `simulate` and the scenario driver."""
from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise

import numpy as np

from drill_sim.model.metrics import summarize


def summary_line(label: str, samples: np.ndarray, bit_radius: float) -> str:
    s = summarize(samples, bit_radius)
    return (f"{label}: bit {s['mean_bit_rpm']:.1f} rpm, severity {s['severity']:.2f}, "
            f"stick fraction {s['stick_fraction']:.2f}, ROP {s['mean_rop_m_per_h']:.1f} m/h, "
            f"WOB {s['mean_wob'] / 1e3:.1f} kN, torque {s['mean_torque'] / 1e3:.2f} kN m")


def phase_summaries(samples: np.ndarray, change_times: Sequence[float], bit_radius: float,
                    window: float = 20.0) -> list[str]:
    """One line per phase between setpoint changes, over its last ``window`` seconds.

    The samples are in time order, so a phase is a slice (a view: an hour's samples are 50 MB)."""
    times = samples["time"]
    bounds = [0.0] + [t for t in change_times if 0.0 < t < times[-1]] + [math.inf]
    lines = []
    for start, end in pairwise(bounds):
        first, stop = np.searchsorted(times, [start, end], side="right")  # start < t <= end
        if first == stop:
            continue
        first = max(first, int(np.searchsorted(times, times[stop - 1] - window, side="right")))
        last = samples[first:stop]
        label = f"t = {last['time'][0]:.0f}..{last['time'][-1]:.0f} s"
        lines.append(summary_line(label, last, bit_radius))
    return lines
