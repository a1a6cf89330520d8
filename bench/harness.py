"""Set up a benchmark that drives the suite's process helpers (test/): import paths, this venv's
executables first on PATH, DDS discovery on loopback and a domain of its own."""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def use_test_helpers() -> None:
    sys.path[:0] = [str(ROOT), str(ROOT / "test")]
    from helpers import claim_domain  # a domain no concurrent test run or benchmark holds

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
