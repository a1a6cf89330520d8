"""Speed of the compiled stepper and of `drill_sim simulate` (prints ratios, never asserts).

    .venv/bin/python bench/simulate_speed.py [--duration 600] [--long 3600]

Stepper alone: the kernel's advance, warm, for the lumped and the distributed string (default
config at 60 rpm / 80 kN: stick-slip; lossless, and the 3000 m string with damping per metre).
End to end: `drill_sim simulate` as a new process (compile cache warm), every output topic at
100 Hz into a bag, for --duration and for --long simulated seconds (the fixed costs of a process,
~0.6 s of start, imports and loading the cached kernel, weigh less in a long run). Each figure is the
best of three runs. The old pure-Python stepper measured 915 ns/step on this machine. The deviated wells
add the wall friction's cost per pipe node. A scenario with the rig's machines (connection.yaml, whose ramps
change a setpoint every sample) end to end for --duration.
"""
from __future__ import annotations

import argparse
import math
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
from drill_sim.model import kernel as k  # noqa: E402
from drill_sim.model.stepper import Stepper  # noqa: E402
from drill_sim.topics import SAMPLE_TOPICS  # noqa: E402

CASES = {
    "lumped (the paper)": ("default.yaml", []),
    "distributed, lossless": ("default.yaml", ["string.model=distributed"]),
    "distributed 3000 m, k_t = 0.5, k_a = 50": ("field_3000m_distributed.yaml",
                                                ["string.pipe_torsional_damping=0.5", "string.pipe_axial_damping=50"]),
    "well_a, off bottom, stiff drive": ("well_a.yaml", ["top_drive.controller=stiff"]),
    "well_b, off bottom": ("well_b.yaml", []),
}

# a scenario with the rig's machines: its ramps change a setpoint every sample (70 s of it), each a block of
# its own through the kernel and a setpoint into the bag
SCENARIO_CASES = {
    "default.yaml, drawworks and pumps, connection.yaml": (
        "default.yaml", ["hoist.model=drawworks", "pumps.model=hydraulics"], "scenarios/connection.yaml"),
}

ROUNDS = 3  # every figure is the best of this many runs: a neighbour on these shared machines can halve a run


def simulate(config: str, overrides: list[str], duration: float, scenario: str | None = None) -> tuple[float, int]:
    best, size = math.inf, 0
    for _ in range(ROUNDS):
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / "bench"
            command = [sys.executable, "-m", "drill_sim.tools.cli", "simulate", "--params", str(ROOT / "config" / config),
                       "--duration", str(duration), "-o", str(bag), "--quiet"]
            for override in overrides:
                command += ["--set", override]
            if scenario is not None:
                command += ["--scenario", str(ROOT / "config" / scenario)]
            started = time.perf_counter()
            subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - started)
            size = sum(f.stat().st_size for f in bag.iterdir())
    return best, size


def stepper_time(config: str, overrides: list[str], duration: float) -> tuple[float, int, Stepper]:
    """(wall s, steps) of the kernel's advance over ``duration`` from the configured start, best of ROUNDS."""
    best = math.inf
    for _ in range(ROUNDS):
        stepper = Stepper(load_params(ROOT / "config" / config, overrides))
        stepper.advance(10)  # load the compiled kernel
        steps = round(duration / stepper.dt)
        started = time.perf_counter()
        stepper.advance(steps)
        best = min(best, time.perf_counter() - started)
    return best, steps, stepper


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--long", type=float, default=3600.0, help="simulated seconds of the long end-to-end runs")
    args = parser.parse_args()
    for name, (config, overrides) in CASES.items():
        elapsed, steps, stepper = stepper_time(config, overrides, args.duration)
        per_node = ""
        if stepper.on_wall:  # wall friction: the cost per pipe node and step, both modes' nodes counted
            grid, p = stepper.pipe_grid, stepper.p
            nodes = grid.torsional_nodes + grid.axial_nodes
            resolved = nodes - int(p[k.P_WALL_FIRST_T]) - int(p[k.P_WALL_FIRST_A])  # below the vertical top
            per_node = (f", {elapsed / steps * 1e9 / nodes:.2f} ns per node-step ({nodes} pipe nodes; "
                        f"{elapsed / steps * 1e9 / resolved:.2f} per node resolved against the wall, {resolved})")
        print(f"stepper, {name}: {elapsed / steps * 1e9:6.1f} ns per step, {args.duration / elapsed:8.0f}x real time "
              f"({1 / stepper.dt:.0f} steps per simulated s){per_node}")
    for duration in (args.duration, args.long):
        for name, (config, overrides) in CASES.items():
            elapsed, size = simulate(config, overrides, duration)
            messages = round(duration * 100) * len(SAMPLE_TOPICS)
            print(f"simulate {duration:g} s end to end, {name} ({len(SAMPLE_TOPICS)} topics at 100 Hz into the bag, "
                  f"process start included): {duration / elapsed:7.0f}x real time, {messages / elapsed:9.0f} messages "
                  f"per wall s, bag {size / 1e6:.1f} MB")
    for name, (config, overrides, scenario) in SCENARIO_CASES.items():
        elapsed, size = simulate(config, overrides, args.duration, scenario)
        print(f"simulate {args.duration:g} s end to end, {name} (process start included): "
              f"{args.duration / elapsed:7.0f}x real time, bag {size / 1e6:.1f} MB")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
