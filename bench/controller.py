"""The README's controller table: the default field case at 60 rpm / 80 kN, the node at 6x real time,
a controller switched on at 30 s, stick fraction and severity over 10-30 s and 70-90 s; and the 3000 m
distributed string from rest at 120 rpm, the node at 3x, the controller on at 45 s, over 25-45 s and
70-90 s. All through topics in separate processes (the same runs as test/test_controller.py).
Prints, never asserts.

    .venv/bin/python bench/controller.py
"""
from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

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
    with tempfile.TemporaryDirectory() as tmp:
        for number, (label, (overrides, controller, extra, loop)) in enumerate(SETUPS.items()):
            run = Path(tmp) / f"run{number}"
            run.mkdir()
            before, after = phases(run_rigs(run, {"": (overrides, controller)}, extra=extra, loop=loop)[""], loop)
            (stick_before, severity_before), (stick_after, severity_after) = stats(before), stats(after)
            print(f"{label}: before stick {stick_before:.2f}, severity {severity_before:.2f}; "
                  f"after stick {stick_after:.2f}, severity {severity_after:.2f}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
