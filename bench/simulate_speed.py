"""Speed of the model and of `drill_sim simulate` (prints ratios, never asserts).

    .venv/bin/python bench/simulate_speed.py [--duration 600]

End to end: `simulate` on config/default.yaml at 60 rpm / 80 kN (stick-slip), every output
topic at 100 Hz into a bag. Stepper alone: the same run without outputs.
"""
from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.stepper import Stepper  # noqa: E402
from drill_sim.topics import SAMPLE_TOPICS  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    args = parser.parse_args()
    params = load_params(ROOT / "config" / "default.yaml")

    stepper = Stepper(params)
    steps = round(args.duration / stepper.dt)
    started = time.perf_counter()
    stepper.advance(steps)
    elapsed = time.perf_counter() - started
    print(f"stepper alone: {args.duration / elapsed:8.0f} simulated s per wall s, "
          f"{elapsed / steps * 1e9:6.0f} ns per step ({1 / stepper.dt:.0f} steps per simulated s)")

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench"
        command = [sys.executable, "-m", "drill_sim.cli", "simulate", "--params", str(ROOT / "config" / "default.yaml"),
                   "--duration", str(args.duration), "-o", str(bag), "--quiet"]
        started = time.perf_counter()
        subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        elapsed = time.perf_counter() - started
        size = sum(f.stat().st_size for f in bag.iterdir())
    messages = round(args.duration * 100) * len(SAMPLE_TOPICS)
    print(f"simulate end to end (process start, {len(SAMPLE_TOPICS)} topics at 100 Hz into the bag): "
          f"{args.duration / elapsed:8.0f} simulated s per wall s, {messages / elapsed:9.0f} messages per wall s, "
          f"bag {size / 1e6:.1f} MB")
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
