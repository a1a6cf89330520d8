"""How evenly drill_sim_play spaces a recording at --rate 1, next to the noise of this machine.

    .venv/bin/python bench/play_timing.py

A 20 s simulator bag (every output topic at 100 Hz) is played; a client in another process takes the
DDS arrival time of each /clock. The spacing error is |arrival gap - recorded gap|. In the same run a
bare Python loop sleeping 10 ms measures how late this machine wakes a sleeping thread. Prints, never
asserts (the suite compares the two as a ratio: test_replay.py).
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
sys.path.insert(0, str(ROOT))

from msg_adapters.ros import QOS  # noqa: E402


def percentiles(values: np.ndarray) -> str:
    return f"p50 {np.percentile(values, 50) * 1e3:.2f} ms, p99 {np.percentile(values, 99) * 1e3:.2f} ms"


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "play"
        subprocess.run([str(BIN / "drill_sim"), "simulate", "--duration", "20", "-o", str(bag), "--quiet"], check=True,
                       stdout=subprocess.DEVNULL)
        rclpy.init()
        node = rclpy.create_node("play_timing")
        arrivals: list[float] = []
        node.create_subscription(Clock, "/clock", lambda m, info: arrivals.append(info["received_timestamp"] * 1e-9),
                                 QOS)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        subprocess.run([str(BIN / "drill_sim_play"), str(bag), "--delay", "2"], check=True,
                       stderr=subprocess.DEVNULL)
        time.sleep(0.5)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    error = np.abs(np.diff(np.array(arrivals)) - 0.01)
    lags = []
    for _ in range(500):
        started = time.monotonic()
        time.sleep(0.01)
        lags.append(time.monotonic() - started - 0.01)
    print(f"drill_sim_play --rate 1, /clock spacing error over {len(error)} gaps: {percentiles(error)}")
    print(f"baseline: a bare Python loop sleeping 10 ms wakes late by {percentiles(np.array(lags))}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
