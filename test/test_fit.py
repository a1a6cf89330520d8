"""drill_sim fit on logs drill_sim makes itself (docs/fit.md): F1 each free parameter recovered from a start 30 %
off (3 % noise-free, 10 % with sensor noise), one the channels cannot determine reported as such; F2 the fitted
model beats the base on every validation window and a window after a change of the rock is flagged; F4 the
same seed, the same fitted.yaml; spikes in the drive do not steer it; simulate --drive reproduces the report;
bad input is one line and exit 2."""
from __future__ import annotations

import csv
import json
import subprocess

import numpy as np
import pytest
from helpers import cli_env, config

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.formats import read_log
from drill_sim.tools.fit import CHANNELS, clean, window_figures

LAB = {  # a laboratory rig: a shaft (inertia, stiffness, its own damping) on a rubbing disc
    "bit.model": "friction", "bit.friction_radius": 0.05, "bit.friction_law": "exponential",
    "bit.static_friction": 0.5, "bit.kinetic_friction": 0.25, "bit.friction_velocity": 3.0,
    "string.inertia": 0.002, "string.torsional_stiffness": 1.5, "string.internal_damping": 0.001,
    "surface.rpm": 60.0, "surface.wob": 100.0, "sim.publish_rate": 1000.0, "sim.initial_state": "rest",
    "sim.time_step": 1e-4,
}
LAB_DRIVE = "- {t: 0, rpm: 60, wob: 100}\n- {t: 1.0, rpm: 40, ramp: 1.0}\n- {t: 2.5, rpm: 70, ramp: 0.5}\n"
LAB_FREE = {"string.inertia": (1e-3, 5e-3), "string.torsional_stiffness": (0.5, 3.0),
            "bit.static_friction": (0.3, 0.9)}
RGD_DRIVE = "- {t: 0, rpm: 60, wob: 80000}\n- {t: 8.0, rpm: 90, ramp: 2.0}\n- {t: 16.0, rpm: 50, ramp: 2.0}\n"
RGD_TRUTH = {"rock.intrinsic_specific_energy": 60e6, "rock.friction_coefficient": 0.6,
             "string.torsional_stiffness": 938.818}  # the last: default.yaml's C, drill_sim info
RGD_FREE = {"rock.intrinsic_specific_energy": (20e6, 200e6), "rock.friction_coefficient": (0.2, 1.0),
            "string.torsional_stiffness": (300.0, 3000.0)}


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(["drill_sim", *args], capture_output=True, text=True, env=cli_env(), timeout=600)
    assert not check or result.returncode == 0, result.stderr
    return result


def params_file(path, values: dict) -> str:
    lines = ["/**:", "  ros__parameters:"] + [f"    {name}: {value!r}" if not isinstance(value, str) else
                                              f"    {name}: {value}" for name, value in values.items()]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


DRIVE_COLUMNS = ("surface_rpm [rpm]", "hook_load [N]")


def made_log(tmp_path, name: str, params: list[str], drive: str, duration: float) -> str:
    """A log drill_sim makes: simulate the scenario, export the bag as CSV, and date it as a rig's log is dated.
    The export's row k holds the state at its time, the end of sample k, and the setpoints held through sample k,
    since its start. A log's row holds what was measured at its time, the state there and the drive from there on:
    so row k of the log is the time k dt, the state of the export's row k - 1 (row 0: the start, the export's
    first state) and the drive of its row k. Driven by it from its time 0, the model then sees exactly the
    scenario's setpoints from the very initial state, and each of its samples meets the log's row of its time."""
    scenario = tmp_path / f"{name}.yaml"
    scenario.write_text(drive)
    bag = tmp_path / f"{name}_bag"
    run("simulate", *params, "--scenario", str(scenario), "--duration", str(duration), "-o", str(bag), "--quiet")
    exported = tmp_path / f"{name}_export.csv"
    run("export", str(bag), "-o", str(exported))
    with open(exported) as source:
        header, *rows = list(csv.reader(source))
    time, utc = header.index("sim_time [s]"), header.index("time_utc")
    drives = [header.index(column) for column in DRIVE_COLUMNS]
    interval = float(rows[1][time]) - float(rows[0][time])
    dated = []
    for k in range(len(rows)):
        row = list(rows[max(0, k - 1)])
        row[time] = repr(round(k * interval, 9))
        for column in drives:
            row[column] = rows[k][column]
        dated.append([cell for index, cell in enumerate(row) if index != utc])
    with open(tmp_path / f"{name}.csv", "w", newline="") as target:
        csv.writer(target).writerows([[cell for index, cell in enumerate(header) if index != utc], *dated])
    return str(tmp_path / f"{name}.csv")


def off(truth: dict, factor: float) -> dict:
    return {name: value * factor for name, value in truth.items()}


def fit(tmp_path, log: str, params: list[str], free: dict, match: str, window: str, *extra: str,
        output: str = "out", check: bool = True) -> tuple[dict, subprocess.CompletedProcess]:
    free_text = ",".join(f"{name}={low:g}:{high:g}" for name, (low, high) in free.items())
    result = run("fit", log, *params, "--free", free_text, "--match", match, "--window", window, *extra, "-o",
                 str(tmp_path / output), check=check)
    report = json.loads((tmp_path / output / "report.json").read_text()) if result.returncode == 0 else {}
    return report, result


def errors(report: dict, truth: dict) -> dict:
    return {name: abs(report["parameters"][name]["value"] / value - 1.0) for name, value in truth.items()}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The laboratory rig's log (4 s at 1 kHz, stick-slip), and its fit from a start 30 % off."""
    tmp_path = tmp_path_factory.mktemp("lab")
    truth = {name: LAB[name] for name in LAB_FREE}
    log = made_log(tmp_path, "lab", ["--params", params_file(tmp_path / "truth.yaml", LAB)], LAB_DRIVE, 4.0)
    base = params_file(tmp_path / "base.yaml", {**LAB, **off(truth, 1.3)})
    report, _ = fit(tmp_path, log, ["--params", base], LAB_FREE, "bit/rpm,surface/torque", "0:3", "--validate",
                    "3:4", "--seed", "3")
    return tmp_path, log, base, truth, report


def test_f1_a_laboratory_rigs_inertia_stiffness_and_friction_are_recovered_noise_free(lab):
    tmp_path, log, base, truth, report = lab
    assert all(error < 0.03 for error in errors(report, truth).values()), errors(report, truth)
    assert all(p["identifiable"] and not p["at_bound"] for p in report["parameters"].values())
    for window in report["windows"]:  # F2 on the held-out second too
        assert window["beats_base"] and window["explained"], window["kind"]
    assert (tmp_path / "out" / "fit.png").stat().st_size > 10_000 and "| string.inertia |" in (
        tmp_path / "out" / "report.md").read_text()


def test_f1_the_laboratory_rig_with_its_sensors_noise_within_10_percent(lab, tmp_path):
    """The laboratory rig's log with its sensors' noise (2 rpm on the bit's speed, 0.03 N m on the torque, about
    1 % of their ranges, a rig's figures): each parameter within 10 %."""
    _, log, base, truth, _ = lab
    with open(log) as source:
        header, *rows = list(csv.reader(source))
    rng = np.random.default_rng(5)
    for name, noise in (("bit_rpm [rpm]", 2.0), ("surface_torque [N.m]", 0.03)):
        column = header.index(name)
        for row in rows:
            row[column] = repr(float(row[column]) + rng.normal(0.0, noise))
    noisy = tmp_path / "noisy_lab.csv"
    with open(noisy, "w", newline="") as target:
        csv.writer(target).writerows([header, *rows])
    report, _ = fit(tmp_path, str(noisy), ["--params", base], LAB_FREE, "bit/rpm,surface/torque", "0:3")
    assert all(error < 0.10 for error in errors(report, truth).values()), errors(report, truth)


def test_f4_the_same_seed_gives_the_same_fitted_yaml(lab):
    tmp_path, log, base, truth, report = lab
    fit(tmp_path, log, ["--params", base], LAB_FREE, "bit/rpm,surface/torque", "0:3", "--validate", "3:4",
        "--seed", "3", output="again")
    assert (tmp_path / "again" / "fitted.yaml").read_bytes() == (tmp_path / "out" / "fitted.yaml").read_bytes()


def test_simulate_with_the_fitted_fragment_reproduces_the_reports_validation_figures(lab):
    """simulate --params BASE --params DIR/fitted.yaml --drive LOG: the validation window's figures, computed
    again from the bag against the log, are the report's within 1 %."""
    tmp_path, log, base, truth, report = lab
    bag = tmp_path / "replayed"
    run("simulate", "--params", base, "--params", str(tmp_path / "out" / "fitted.yaml"), "--drive", log,
        "--duration", "4", "-o", str(bag), "--quiet")
    rows = read_samples(bag).rows
    measured = read_log(log)
    times = measured.time - measured.time[0]
    [validation] = [w for w in report["windows"] if w["kind"] == "validate"]
    span = (validation["window"][0] - measured.time[0], validation["window"][1] - measured.time[0])
    for channel, reported in validation["channels"].items():
        field = CHANNELS[channel][0]
        cleaned = clean(measured.channels[field])
        again = window_figures(times, cleaned.values, cleaned.good, rows["time"], rows[field], channel, span)
        for key in ("nrmse", "mean", "p5", "p95"):
            assert again[key] == pytest.approx(reported[key], rel=0.01, abs=1e-6), (channel, key)


def test_spikes_in_the_drive_do_not_steer_the_fit(lab, tmp_path):
    """1 % of the drive's samples replaced by -200 rpm (an encoder's glitch) and a few matched samples by -9999: the
    fit's errors stay within twice the clean fit's (or 0.5 %), and the report counts what it left out."""
    _, log, base, truth, clean_report = lab
    with open(log) as source:
        rows = list(csv.reader(source))
    header = rows[0]
    rpm, torque = header.index("surface_rpm [rpm]"), header.index("surface_torque [N.m]")
    rng = np.random.default_rng(7)
    glitched = rng.choice(np.arange(1, len(rows)), size=(len(rows) - 1) // 100, replace=False)
    for row in glitched:
        rows[row][rpm] = "-200.0"
    for row in rng.choice(np.arange(1, len(rows)), size=5, replace=False):
        rows[row][torque] = "-9999"
    spiky = tmp_path / "spiky.csv"
    with open(spiky, "w", newline="") as target:
        csv.writer(target).writerows(rows)
    report, _ = fit(tmp_path, str(spiky), ["--params", base], LAB_FREE, "bit/rpm,surface/torque", "0:3",
                    "--seed", "3")
    assert report["cleaning"]["surface_speed"]["spikes"] == len(glitched)
    assert report["cleaning"]["surface_torque"]["missing"] == 5
    for name, error in errors(report, truth).items():
        assert error <= max(2.0 * errors(clean_report, truth)[name], 0.005), (name, error)


def test_f1_the_default_strings_rock_and_stiffness_are_recovered_and_an_idle_parameter_is_flagged(tmp_path):
    """The default string's RGD bit drilling through rpm steps: epsilon, mu and C from 30 % off within 3 %;
    string.youngs_modulus, which acts on nothing the lumped string under the force hook does, has a flat profile
    and is reported as not identifiable."""
    log = made_log(tmp_path, "rgd", ["--params", str(config("default.yaml"))], RGD_DRIVE, 24.0)
    base = params_file(tmp_path / "base.yaml", off(RGD_TRUTH, 0.7))
    report, _ = fit(tmp_path, log, ["--params", str(config("default.yaml")), "--params", base],
                    {**RGD_FREE, "string.youngs_modulus": (100e9, 300e9)}, "bit/rpm,surface/torque,bit/weight",
                    "0:16", "--validate", "16:24")
    assert all(error < 0.03 for error in errors(report, RGD_TRUTH).values()), errors(report, RGD_TRUTH)
    assert [name for name, p in report["parameters"].items() if not p["identifiable"]] == ["string.youngs_modulus"]
    assert report["parameters"]["string.youngs_modulus"]["uncertainty"] is None


def test_f1_with_a_rigs_sensor_noise_within_10_percent(tmp_path):
    """The typical land rig's sensors: the surface torque as its drive reads it (10 Hz, 300 N m of noise, 10 N m
    steps, lag and delay), mapped onto surface/torque, and the bit's rpm and weight from a downhole recorder with
    1 rpm and 500 N of noise: each parameter within 10 %."""
    log = made_log(tmp_path, "noisy", ["--params", str(config("default.yaml")), "--params",
                                       str(config("sensors/typical_land_rig.yaml"))], RGD_DRIVE, 24.0)
    with open(log) as source:
        rows = list(csv.reader(source))
    rng = np.random.default_rng(11)
    for name, noise in (("bit_rpm [rpm]", 1.0), ("wob [N]", 500.0)):
        column = rows[0].index(name)
        for row in rows[1:]:
            row[column] = repr(float(row[column]) + rng.normal(0.0, noise))
    with open(log, "w", newline="") as target:
        csv.writer(target).writerows(rows)
    base = params_file(tmp_path / "base.yaml", off(RGD_TRUTH, 1.3))
    report, _ = fit(tmp_path, log, ["--params", str(config("default.yaml")), "--params", base], RGD_FREE,
                    "bit/rpm,surface/torque,bit/weight", "0:16", "--map", "surface/torque=measured_surface_torque")
    assert all(error < 0.10 for error in errors(report, RGD_TRUTH).values()), errors(report, RGD_TRUTH)


def test_f2_a_window_after_the_rock_changed_is_flagged_and_the_fit_beats_the_base_everywhere(tmp_path):
    """The wear flats' friction rises from 0.6 to 0.8 at 18 s: fitted on 0:12, the window 12:18 is explained, the
    window 19:24 (the new rock) is not, and the fitted model beats the base on both."""
    drive = RGD_DRIVE + "- {t: 18.0, rock.friction_coefficient: 0.8}\n"
    log = made_log(tmp_path, "changed", ["--params", str(config("default.yaml"))], drive, 24.0)
    base = params_file(tmp_path / "base.yaml", off(RGD_TRUTH, 0.7))
    report, result = fit(tmp_path, log, ["--params", str(config("default.yaml")), "--params", base], RGD_FREE,
                         "bit/rpm,surface/torque,bit/weight", "0:12", "--validate", "12:18", "--validate", "19:24")
    flags = {tuple(w["window"]): (w["explained"], w["beats_base"]) for w in report["windows"] if w["kind"] ==
             "validate"}
    assert flags == {(12.0, 18.0): (True, True), (19.0, 24.0): (False, True)}, flags
    assert "validate 19:24 s" in result.stdout and "NOT EXPLAINED" in result.stdout.split("validate 19:24 s")[1]


@pytest.mark.parametrize("args,said", [
    (["--free", "rock.hardness=1:2"], "--free rock.hardness=1:2: rock.hardness is not a parameter"),
    (["--free", "rock.friction_coefficient=0.9:0.3"], "--free rock.friction_coefficient=0.9:0.3: LO must be below HI"),
    (["--free", "bit.blades=4:8"], "bit.blades is not a number parameter"),
    (["--free", "bit.model=1:2"], "bit.model is not a number parameter"),
    (["--free", "rock.friction_coefficient=low:0.9"], "LO and HI must be numbers"),
    (["--free", "rock.friction_coefficient=0.1:9"], "9.0 is out of range"),
    (["--match", "bit/torque"], "--match bit/torque: "),
    (["--match", "bit/speed"], "--match bit/speed: not a channel"),
    (["--window", "10:90"], "--window 10:90: outside the log, which runs from"),
    (["--window", "2:2"], "--window 2:2: expected T0:T1 with T0 < T1"),
    (["--validate", "3:40"], "--validate 3:40: outside the log"),
    (["--map", "bit/rpm=Bit Speed"], "--map bit/rpm=Bit Speed: no such column"),
])
def test_bad_fit_input_is_one_line_and_exit_2(tmp_path, args, said):
    log = tmp_path / "small.csv"  # time, surface rpm, WOB and bit rpm: no torque at all
    log.write_text("time [s],SRPM [rpm],WOB [N],BIT_RPM [rpm]\n" + "".join(
        f"{i * 0.1:.1f},60,80000,{60 + i % 3}\n" for i in range(50)))
    given = {"--free": "rock.friction_coefficient=0.3:0.9", "--match": "bit/rpm", "--window": "0:4"}
    for flag, value in zip(args[::2], args[1::2]):
        given[flag] = value
    extra = [item for flag, value in given.items() for item in (flag, value)]
    result = run("fit", str(log), "--params", str(config("default.yaml")), *extra, "-o", str(tmp_path / "o"),
                 check=False)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and said in result.stderr, result.stderr
