"""drill_sim fit's speed (prints, never asserts): F3, 4-6 free parameters on 4 s of 1 kHz data in 60 s or less.

    .venv/bin/python bench/fit_speed.py

A laboratory rig (a shaft on a rubbing disc, stick-slip, 1 kHz) made by drill_sim itself, fitted from a start
30 % off with 4, 5 and 6 free parameters; prints each fit's seconds, evaluations, their ratio to the 60 s of F3,
and the largest parameter error; the kernel compiled (or loaded) before the first is timed.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAB = {"bit.model": "friction", "bit.friction_radius": 0.05, "bit.friction_law": "exponential",
       "bit.static_friction": 0.5, "bit.kinetic_friction": 0.25, "bit.friction_velocity": 3.0,
       "string.inertia": 0.002, "string.torsional_stiffness": 1.5, "string.internal_damping": 0.001,
       "surface.rpm": 60.0, "surface.wob": 100.0, "sim.publish_rate": 1000.0, "sim.initial_state": "rest",
       "sim.time_step": 1e-4}
FREE = [("string.inertia", 1e-3, 5e-3), ("string.torsional_stiffness", 0.5, 3.0), ("bit.static_friction", 0.3, 0.9),
        ("bit.kinetic_friction", 0.1, 0.3), ("string.internal_damping", 2e-4, 5e-3),
        ("bit.friction_velocity", 1.0, 10.0)]
DRIVE = "- {t: 0, rpm: 60, wob: 100}\n- {t: 1.0, rpm: 40, ramp: 1.0}\n- {t: 2.5, rpm: 70, ramp: 0.5}\n"


def params_file(path: Path, values: dict) -> str:
    path.write_text("/**:\n  ros__parameters:\n" + "".join(f"    {k}: {v}\n" for k, v in values.items()))
    return str(path)


def drill_sim(*args: str) -> None:
    subprocess.run([str(Path(sys.executable).parent / "drill_sim"), *args], check=True, capture_output=True)


def main() -> None:
    with tempfile.TemporaryDirectory() as directory:
        work = Path(directory)
        (work / "drive.yaml").write_text(DRIVE)
        drill_sim("simulate", "--params", params_file(work / "truth.yaml", LAB), "--scenario", str(work / "drive.yaml"),
                  "--duration", "4", "-o", str(work / "bag"), "--quiet")
        drill_sim("export", str(work / "bag"), "-o", str(work / "lab.csv"))
        for count in (4, 5, 6):
            free = FREE[:count]
            start = {name: LAB[name] * (1.3 if i % 2 else 0.7) for i, (name, _, _) in enumerate(free)}
            base = params_file(work / "base.yaml", {**LAB, **start})
            started = time.monotonic()
            drill_sim("fit", str(work / "lab.csv"), "--params", base, "--free",
                      ",".join(f"{n}={lo:g}:{hi:g}" for n, lo, hi in free), "--match", "bit/rpm,surface/torque",
                      "--window", "0:4", "-o", str(work / f"fit{count}"))
            wall = time.monotonic() - started
            report = json.loads((work / f"fit{count}" / "report.json").read_text())
            worst = max(abs(p["value"] / LAB[name] - 1.0) for name, p in report["parameters"].items())
            print(f"{count} free parameters, 4 s of 1 kHz: {report['seconds']:.1f} s of search "
                  f"({wall:.1f} s with the process), {report['evaluations']} evaluations, "
                  f"{report['seconds'] / 60.0:.2f} of F3's 60 s; largest parameter error {worst:.2%}")


if __name__ == "__main__":
    main()
