"""Shared helpers of the test suite: configs, runs and the ROS environment of a test run."""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from drill_sim.config import load_params
from drill_sim.model.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
PAPER_TO_M = 3.6e6  # zeta eps a I / C of the paper configs: psi = PAPER_TO_M / M


def config(name: str) -> Path:
    return CONFIG / name


def rpm_for(omega_o: float, t_star: float = 1.0) -> float:
    """Surface rpm giving dimensionless speed omega_o (paper configs have t* = 1 s)."""
    return omega_o / t_star * 60.0 / (2.0 * math.pi)


def simulate(config_name: str, *overrides: str, duration: float, rigid_torsion: bool = False
             ) -> tuple[Simulation, np.ndarray]:
    sim = Simulation(load_params(config(config_name), overrides), rigid_torsion=rigid_torsion)
    return sim, sim.run(round(duration * sim.publish_rate))


def last(rows: np.ndarray, seconds: float) -> np.ndarray:
    return rows[rows["time"] > rows["time"][-1] - seconds]


def cli_env(**extra: str) -> dict[str, str]:
    """Environment for child processes: this interpreter's venv first on PATH, DDS on loopback."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env
