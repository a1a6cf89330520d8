"""Soak: the node at real-time factor 20 for 10 wall minutes with a controller and a client in other
processes. Prints RSS over time (growth after the first minute), CPU over time, samples published
against samples recorded, and the samples a /clock client missed. Prints, never asserts.

    .venv/bin/python bench/soak.py [--minutes 10] [--factor 20]
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
from harness import use_test_helpers  # noqa: E402  (a DDS domain no concurrent run holds)

use_test_helpers()
BIN = Path(sys.executable).parent

from drill_sim.bags.reader import BagReader  # noqa: E402
from helpers import rss_mb  # noqa: E402  (test/ is on the path: use_test_helpers)

CLIENT = """
import sys, rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from msg_adapters.ros import QOS
rclpy.init()
node = rclpy.create_node("soak_client")
stamps = []
node.create_subscription(Clock, "/clock", lambda m: stamps.append(m.clock.sec * 10**9 + m.clock.nanosec), QOS)
executor = SingleThreadedExecutor(); executor.add_node(node)
try:
    executor.spin()
except BaseException:
    pass
gaps = sum(max(0, round((b - a) / 1e7) - 1) for a, b in zip(stamps, stamps[1:]))
print(f"client received {len(stamps)} samples, missed {gaps}", flush=True)
"""


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--factor", type=float, default=20.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "soak"
        log = (Path(tmp) / "node.log").open("w")
        node = subprocess.Popen([str(BIN / "drill_sim_node"), "--ros-args", "--params-file",
                                 str(ROOT / "config" / "default.yaml"), "-p", f"sim.real_time_factor:={args.factor}",
                                 "-p", f"record.path:={bag}"], stdout=log, stderr=subprocess.STDOUT)
        controller = subprocess.Popen([str(BIN / "drill_sim_controller"), "--mode", "torque_feedback", "--params",
                                       str(ROOT / "config" / "default.yaml")], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
        client = subprocess.Popen([sys.executable, "-c", CLIENT], stdout=subprocess.PIPE, text=True, cwd=ROOT)
        started = time.monotonic()
        samples = []
        try:
            while time.monotonic() - started < args.minutes * 60:
                time.sleep(30.0 if args.minutes >= 2 else 10.0)
                samples.append((time.monotonic() - started, rss_mb(node.pid), cpu_seconds(node.pid)))
                elapsed, rss, cpu = samples[-1]
                previous = samples[-2] if len(samples) > 1 else (0.0, rss, 0.0)
                print(f"t = {elapsed:5.0f} s: node RSS {rss:6.1f} MB, CPU "
                      f"{100 * (cpu - previous[2]) / (elapsed - previous[0]):5.1f} % of a core", flush=True)
        finally:
            for process in (client, controller, node):
                process.send_signal(signal.SIGINT)
            out, _ = client.communicate(timeout=60)
            controller.wait(timeout=30)
            node.wait(timeout=60)
            log.close()
        text = (Path(tmp) / "node.log").read_text()
        published = int(re.search(r"published (\d+) samples", text).group(1))
        with BagReader(bag) as reader:  # the count from the files' summaries, without reading every message
            recorded = next(info.count for info in reader.topics.values() if info.topic == "/clock")
        first = next((rss for t, rss, _ in samples if t >= 60), samples[0][1])
        print(f"RSS growth after the first minute: {samples[-1][1] - first:+.1f} MB "
              f"({first:.1f} -> {samples[-1][1]:.1f} MB)")
        print(f"samples published {published}, recorded {recorded} ({'equal' if published == recorded else 'DIFFER'})")
        print(out.strip())
        print(f"factor {args.factor:g} for {args.minutes:g} min; machine: {platform.machine()}, {os.cpu_count()} cores, "
              f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
