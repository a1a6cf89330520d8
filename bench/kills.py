"""SIGKILL a recording node at 10 random moments; each bag must repair, hold every sample up to 1 s
before the kill and resimulate bit for bit. Prints what each kept.

    .venv/bin/python bench/kills.py [--kills 10] [--seed 1]
"""
from __future__ import annotations

import argparse
import random
import tempfile
from pathlib import Path

from harness import use_test_helpers

use_test_helpers()

from kill_targets import RETENTION, kill_and_repair  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--kills", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    passed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for number in range(args.kills):
            delay = rng.uniform(0.2, 8.0)
            try:
                result = kill_and_repair(Path(tmp), delay, f"kill{number}")
                passed += 1
                print(f"kill {number + 1:2d} at {delay:4.1f} s: {result['seen']} samples seen by a client, "
                      f"{result['older']} of them older than {RETENTION} s, {result['kept']} in the repaired bag; "
                      "resimulated bit for bit")
            except AssertionError as error:
                print(f"kill {number + 1:2d} at {delay:4.1f} s: FAILED: {error}")
    print(f"{passed} of {args.kills} kills left a bag that repaired whole and resimulated bit for bit")


if __name__ == "__main__":
    main()
