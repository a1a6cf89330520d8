"""Wall time per simulated step per trajectory: the vectorised ensemble against the single stepper.

    .venv/bin/python bench/sweep_speed.py

Default config, members spread over 40-240 rpm and 40-120 kN (stick-slip and not), 3 s of
simulated time each (8100 steps) after 0.2 s of warm-up. Prints, never asserts.
"""
from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.ensemble import Ensemble  # noqa: E402
from drill_sim.model.stepper import Stepper  # noqa: E402


def members(count: int) -> list[dict]:
    base = load_params(ROOT / "config" / "default.yaml")
    rng = np.random.default_rng(1)
    return [{**base, "surface.rpm": float(rpm), "surface.wob": float(wob)}
            for rpm, wob in zip(rng.uniform(40, 240, count), rng.uniform(40e3, 120e3, count))]


def main() -> None:
    stepper = Stepper(load_params(ROOT / "config" / "default.yaml"))
    steps = round(3.0 / stepper.dt)
    stepper.advance(steps // 15)
    started = time.perf_counter()
    stepper.advance(steps)
    single = (time.perf_counter() - started) / steps * 1e9
    print(f"single-trajectory stepper: {single:8.0f} ns per step")
    for count in (1, 100, 1000, 4000):
        ensemble = Ensemble(members(count))
        ensemble.advance(steps // 15)
        started = time.perf_counter()
        ensemble.advance(steps)
        per = (time.perf_counter() - started) / steps / count * 1e9
        print(f"ensemble K = {count:5d}: {per:8.0f} ns per step per trajectory ({single / per:5.1f}x the single stepper)")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, {time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
