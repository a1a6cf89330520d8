"""What the rig's machines cost per step (prints ratios, never asserts).

    .venv/bin/python bench/rig_speed.py [--chunks 40] [--samples 200]

Each case runs samples through ``Simulation.run_rows`` (the node's and simulate's path, where the pumps' law
runs once per sample) in the same process, chunk by chunk in turn, so that a slow spell of the machine falls
on every case alike; a figure is the least of its chunks. The baseline is the force hook and no pumps (the
model without the machines), and each case is measured against the one it adds to (MACHINES). well_a hangs off bottom turning at 60 rpm (its wall friction is most of a step), the default
string drills on bottom.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.simulation import Simulation  # noqa: E402

PUMPS = ("pumps.model=hydraulics", "surface.flow_rate=2000")
DRAWWORKS = ("hoist.model=drawworks", "hoist.controller=wob")
# (case, its overrides, the case it is measured against): the pumps do not act on the string, so each pair with
# and without them runs the same states; the drawworks moves the string otherwise than the force hook (on well_a
# the wall then holds its axial mode more often, which costs less), so that pair compares different states
MACHINES = {
    "force hook, no pumps": ((), None),
    "force hook, pumps": (PUMPS, "force hook, no pumps"),
    "drawworks + wob autodriller": (DRAWWORKS, "force hook, no pumps"),
    "drawworks + autodriller + pumps": ((*DRAWWORKS, *PUMPS), "drawworks + wob autodriller"),
}
CONFIGS = ("well_a.yaml", "default.yaml")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunks", type=int, default=40)
    parser.add_argument("--samples", type=int, default=200, help="samples per chunk (100 per simulated second)")
    args = parser.parse_args()
    for config in CONFIGS:
        sims = {name: Simulation(load_params(ROOT / "config" / config, list(overrides)))
                for name, (overrides, _) in MACHINES.items()}
        for sim in sims.values():
            sim.run_rows(10)  # the compiled kernel loaded
        best = {name: float("inf") for name in sims}
        for _ in range(args.chunks):
            for name, sim in sims.items():
                started = time.perf_counter()
                sim.run_rows(args.samples)
                best[name] = min(best[name], time.perf_counter() - started)
        per_step = {name: best[name] / (args.samples * sim.stepper.steps_per_sample) * 1e9 for name, sim in sims.items()}
        for name, (_, against) in MACHINES.items():
            versus = f", {per_step[name] / per_step[against]:.3f} x {against}" if against else ""
            print(f"{config}, {name}: {per_step[name]:7.1f} ns per step{versus}")


if __name__ == "__main__":
    main()
