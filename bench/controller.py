"""The README's controller table: the default field case at 60 rpm / 80 kN, the node at 6x real time,
a controller switched on at 30 s, stick fraction and severity over 10-30 s and 70-90 s; and the 3000 m
distributed string from rest at 120 rpm, the node at 3x, the controller on at 45 s, over 25-45 s and
70-90 s. All through topics in separate processes (the same runs as test/test_controller.py), each
setup ``--repeats`` times: the controller's stalls (a Python process held up now and then) make runs
differ, and the spread is what the tests' bounds are set from. Prints, never asserts.

    .venv/bin/python bench/controller.py [--repeats 5]
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import use_test_helpers

use_test_helpers()

from closed_loop import DEFAULT, FEEDBACK, FIELD_3000M, ZETA_P, phases, run_rigs, stats  # noqa: E402
from helpers import config  # noqa: E402

SETUPS = {
    "ideal top drive, torque_feedback, Z = zeta_p": ([], FEEDBACK, (), DEFAULT),
    "stiff pi top drive, torque_feedback, Z = zeta_p": (["top_drive.model:=pi"], FEEDBACK, (), DEFAULT),
    "ideal top drive, torque_feedback, Z = zeta_p/4": ([], FEEDBACK + ["-p", f"impedance:={ZETA_P / 4!r}"], (),
                                                       DEFAULT),
    "config/top_drive_soft.yaml, no controller": ([], [], ("--params-file", str(config("top_drive_soft.yaml"))),
                                                  DEFAULT),
    "3000 m distributed, ideal top drive, torque_feedback, Z = zeta_p": ([], FIELD_3000M.feedback, (), FIELD_3000M),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for number, (label, (overrides, controller, extra, loop)) in enumerate(SETUPS.items()):
            runs = []
            for repeat in range(args.repeats):
                run = Path(tmp) / f"run{number}_{repeat}"
                run.mkdir()
                bag = run_rigs(run, {"": (overrides, controller)}, extra=extra, loop=loop)[""]
                before, after = phases(bag, loop)
                runs.append((*stats(before), *stats(after)))
            first = runs[0]
            print(f"{label}: before stick {first[0]:.2f}, severity {first[1]:.2f}; "
                  f"after stick {first[2]:.2f}, severity {first[3]:.2f}")
            columns = np.array(runs)
            print(f"  over {len(runs)} runs: after stick {columns[:, 2].min():.3f}-{columns[:, 2].max():.3f}, "
                  f"severity {columns[:, 3].min():.2f}-{columns[:, 3].max():.2f} (before: stick "
                  f"{columns[:, 0].min():.2f}-{columns[:, 0].max():.2f}, severity {columns[:, 1].min():.2f}-"
                  f"{columns[:, 1].max():.2f})")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
