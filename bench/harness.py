"""Set up a benchmark that drives the suite's process helpers (test/): import paths, this venv's
executables first on PATH, DDS discovery on loopback and a domain of its own."""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def use_test_helpers() -> None:
    sys.path[:0] = [str(ROOT), str(ROOT / "test")]
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
