"""docs/validation.md's case: drill_sim fit on the laboratory stick-slip rig of Real et al. (2018) and Lobo et al.
(2020), with the recording those authors published (github.com/thiagoritto/drillstring, 175_completo_1.mat).

    .venv/bin/python docs/validation_lobo.py PATH/TO/175_completo_1.mat [-o runs/validation_lobo]

The recording's licence is not stated, so drill_sim ships neither it nor anything drawn from it but the figures
quoted in docs/validation.md: give this script your own copy. It cuts the 1 kHz recording into CSV logs
(time, top speed as SRPM, bit speed, torque and weight on bit), fits the model on the window the authors
calibrated on (37-41 s) and validates it on three windows of other phases of the test (9-12 s, 30-33 s, 51-54 s:
each simulated from 2 s before it, driven by the measured top speed and weight), printing each window's figures
beside the measured ones; DIR holds the fit's report and fit.png.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drill_sim.bags.simulation_bag import read_samples  # noqa: E402
from drill_sim.formats import read_log  # noqa: E402
from drill_sim.tools.fit import CHANNELS, clean, window_figures  # noqa: E402

BASE = """/**:
  ros__parameters:
    bit: {model: friction, friction_radius: 0.01, friction_law: exponential, static_friction: 0.5,
          kinetic_friction: 0.3, friction_velocity: 2.0}
    string: {inertia: 0.01, torsional_stiffness: 2.0, internal_damping: 0.01}
    surface: {rpm: 100.0, wob: 550.0}
    sim: {publish_rate: 1000.0, time_step: 1.0e-4, initial_state: steady}
"""
FREE = ("string.inertia=2e-4:0.05,string.torsional_stiffness=0.2:20,string.internal_damping=1e-4:0.5,"
        "bit.static_friction=0.1:1.5,bit.kinetic_friction=0.01:1.0,bit.friction_velocity=0.1:30")
FIT = (34.5, 42.0, "37:41")          # the excerpt, and the fit window (the authors' calibration window)
VALIDATIONS = ((7.0, 12.0, (9.0, 12.0)), (28.0, 33.0, (30.0, 33.0)), (49.0, 54.0, (51.0, 54.0)))
MATCH = ("bit/rpm", "bit/torque")


def excerpt(data: dict, start: float, end: float, path: Path, repaired: bool = False) -> None:
    """The recording from ``start`` to ``end`` as a CSV log; ``repaired``: the top speed's spikes replaced as the
    fit replaces them and its small negative readings as 0, so that ``simulate --drive`` takes it."""
    time = data["Time_Sample_175_complete"].ravel()
    keep = (time >= start - 1e-9) & (time <= end + 1e-9)
    columns = [data[name].ravel()[keep] for name in ("Top_Speed_Sample_175_complete", "Bit_Speed_Sample_175_complete",
                                                       "Bit_Torque_Sample_175_complete", "WOB_Sample_175_complete")]
    if repaired:
        columns[0] = np.maximum(clean(columns[0]).values, 0.0)
    with path.open("w") as out:
        out.write("time [s],SRPM [rpm],BIT_RPM [rpm],BIT_TORQUE [N.m],WOB [N]\n")
        for row in zip(time[keep], *columns):
            out.write("%.3f,%.6f,%.6f,%.6f,%.4f\n" % row)


def drill_sim(*args: str) -> str:
    return subprocess.run([str(Path(sys.executable).parent / "drill_sim"), *args], check=True, capture_output=True,
                          text=True).stdout


def main() -> None:
    import scipy.io

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", help="175_completo_1.mat")
    parser.add_argument("-o", "--output", default="runs/validation_lobo")
    args = parser.parse_args()
    data = scipy.io.loadmat(args.recording)
    work = Path(args.output)
    work.mkdir(parents=True, exist_ok=True)
    (work / "base.yaml").write_text(BASE)
    excerpt(data, FIT[0], FIT[1], work / "fit.csv")
    print(drill_sim("fit", str(work / "fit.csv"), "--params", str(work / "base.yaml"), "--free", FREE, "--drive",
                    "surface/rpm,bit/weight", "--match", ",".join(MATCH), "--window", FIT[2], "--validate", "41:42",
                    "-o", str(work / "fit")))
    report = json.loads((work / "fit" / "report.json").read_text())
    rows = [("fit", report["windows"][0]["window"], report["windows"][0]["channels"]),
            ("validate", report["windows"][1]["window"], report["windows"][1]["channels"])]
    for start, end, window in VALIDATIONS:
        log = work / f"validate_{window[0]:g}.csv"
        excerpt(data, start, end, log, repaired=True)
        bag = work / f"validate_{window[0]:g}"
        drill_sim("simulate", "--params", str(work / "base.yaml"), "--params", str(work / "fit" / "fitted.yaml"),
                  "--drive", str(log), "--duration", f"{end - start:g}", "-o", str(bag), "--quiet")
        measured, samples = read_log(log), read_samples(bag).rows
        times = measured.time - measured.time[0]
        figures = {}
        for channel in MATCH:
            cleaned = clean(measured.channels[CHANNELS[channel][0]])
            figures[channel] = window_figures(times, cleaned.values, cleaned.good, samples["time"],
                                              samples[CHANNELS[channel][1]], channel,
                                              (window[0] - start, window[1] - start))
        rows.append(("validate", list(window), figures))
    print("| window | channel | NRMSE | correlation | mean | p5 | p95 | stick | f_dom (Hz) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kind, window, channels in rows:
        for channel, f in channels.items():
            m = f["measured"]
            stick = "" if f["stick_fraction"] is None else f"{f['stick_fraction']:.2f} / {m['stick_fraction']:.2f}"
            print(f"| {kind} {window[0]:g}-{window[1]:g} s | {channel} | {f['nrmse']:.3f} | {f['correlation']:.2f} | "
                  f"{f['mean']:.3g} / {m['mean']:.3g} | {f['p5']:.3g} / {m['p5']:.3g} | {f['p95']:.3g} / "
                  f"{m['p95']:.3g} | {stick} | {f['dominant_frequency']:.2f} / {m['dominant_frequency']:.2f} |")


if __name__ == "__main__":
    main()
