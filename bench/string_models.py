"""The lumped spring against the distributed pipe at the same operating points (prints, never asserts).

    .venv/bin/python bench/string_models.py

`drill_sim simulate`'s model for 300 s of each case, statistics over the last 200 s: the period of the
bit speed's strongest spectral line, the stick fraction, the severity (max - min)/(2 mean) and the
peak bit speed.
"""
from __future__ import annotations

import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.kernel import STICK  # noqa: E402
from drill_sim.model.metrics import dominant_period, stick_fraction, stick_slip_severity  # noqa: E402
from drill_sim.model.simulation import Simulation  # noqa: E402

STRINGS = {"lumped spring, 1000 m": "default.yaml", "distributed, 1000 m": "default_distributed.yaml",
           "distributed, 3000 m": "field_3000m_distributed.yaml"}


def main() -> None:
    for label, config in STRINGS.items():
        for rpm in (60, 120):
            sim = Simulation(load_params(ROOT / "config" / config, [f"surface.rpm={rpm}", "surface.wob=80000"]))
            rows = sim.run(30000)
            tail = rows[rows["time"] > 100.0]
            omega = tail["angular_velocity"]
            print(f"{label}, {rpm} rpm / 80 kN: period {dominant_period(omega, 0.01):.2f} s, "
                  f"stick {stick_fraction(tail['mode'] == STICK):.2f}, severity {stick_slip_severity(omega):.2f}, "
                  f"peak {omega.max() * 60 / (2 * math.pi):.0f} rpm, mean torque {np.mean(tail['torque']):.0f} N m")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
