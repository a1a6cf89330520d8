"""Messages per second that drill_sim_record keeps without loss and drill_sim_play sustains.

    .venv/bin/python bench/bag_throughput.py

record: a separate process publishes 5 Float64 topics reliably at rising rates for 5 s each;
the recorder must store every message. play: a 300 s simulator bag (every output topic at 100 Hz,
about half a million messages) played at --rate 1000, which is more than the player can do, so its own
speed is the limit. Prints, never asserts.
"""
from __future__ import annotations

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
BIN = Path(sys.executable).parent
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
from harness import use_test_helpers  # noqa: E402  (a DDS domain no concurrent run holds)

use_test_helpers()
sys.path.insert(0, str(ROOT))

from drill_sim.bags.reader import BagReader  # noqa: E402

TOPICS = 5


def record_at(rate: float, tmp: Path) -> tuple[int, int, float]:
    bag = tmp / f"record_{int(rate)}"
    recorder = subprocess.Popen([str(BIN / "drill_sim_record"), "-o", str(bag), "--topics",
                                 *[f"/load/topic_{j}" for j in range(TOPICS)]],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    count = int(rate * 5)
    out = subprocess.run([sys.executable, str(ROOT / "test" / "publisher_process.py"), str(TOPICS), str(rate),
                          str(count)], capture_output=True, text=True, check=True).stdout.split()
    recorder.send_signal(signal.SIGINT)
    recorder.wait(timeout=60)
    with BagReader(bag) as reader:
        stored = sum(1 for _ in reader.messages())
    return TOPICS * int(out[0]), stored, float(out[1])


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        best = 0.0
        for rate in (1000, 2000, 4000, 6000, 8000):
            published, stored, seconds = record_at(rate, tmp)
            offered = published / seconds
            lossless = stored == published
            print(f"record: offered {offered:8.0f} messages/s ({TOPICS} topics), stored {stored} of {published}"
                  f"{'' if lossless else '  <- loss'}")
            if not lossless:
                break
            best = offered
        print(f"record: highest rate stored without loss: {best:.0f} messages/s")

        bag = tmp / "play"
        subprocess.run([str(BIN / "drill_sim"), "simulate", "--params", str(ROOT / "config" / "default.yaml"),
                        "--duration", "300", "-o", str(bag), "--quiet"], check=True, stdout=subprocess.DEVNULL)
        result = subprocess.run([str(BIN / "drill_sim_play"), str(bag), "--rate", "1000"], capture_output=True,
                                text=True, check=True)
        match = re.search(r"published (\d+) messages in ([\d.]+) s", result.stderr)
        count, seconds = int(match.group(1)), float(match.group(2))
        print(f"play: {count} messages at --rate 1000 in {seconds:.2f} s: {count / seconds:.0f} messages/s "
              f"(process start and bag opening included)")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
