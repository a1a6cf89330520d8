"""The controller benchmark's scorecards and its cost (prints figures, never asserts).

    .venv/bin/python bench/benchmark.py

`drill_sim benchmark` end to end (a new process, compile cache warm) on config/well_a.yaml and on the
default field case: the scorecard, and the wall time of its 15 runs of 120 s. Then the kernel's cost per
step of each controller on the drive with inertia against the plain PI loop, on well_a.
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.drive import CONTROLLERS  # noqa: E402
from drill_sim.model.stepper import Stepper  # noqa: E402


def scorecard(config: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "drill_sim.cli", "benchmark", "--params", str(ROOT / "config" / config),
                        "-o", tmp, "--quiet"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        elapsed = time.perf_counter() - started
        table = (Path(tmp) / "scorecard.md").read_text().splitlines()[2:]
    print("\n".join(table))
    print(f"benchmark of {config}: 15 runs of 120 s end to end in {elapsed:.1f} s (process start included)")


def controller_cost(config: str, steps: int = 200_000) -> None:
    costs = {}
    for controller in CONTROLLERS:
        stepper = Stepper(load_params(ROOT / "config" / config, ["top_drive.model=pi", f"top_drive.controller={controller}"]))
        stepper.advance(10)
        best = min(_timed(stepper, steps) for _ in range(3))
        costs[controller] = best / steps * 1e9
    for controller, cost in costs.items():
        print(f"{config}, {controller}: {cost:7.1f} ns per step, {cost / costs['pi']:.3f} x the plain pi loop")


def _timed(stepper: Stepper, steps: int) -> float:
    started = time.perf_counter()
    stepper.advance(steps)
    return time.perf_counter() - started


def main() -> None:
    for config in ("well_a.yaml", "default.yaml"):
        scorecard(config)
    controller_cost("well_a.yaml")
    controller_cost("default.yaml", 1_000_000)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
