"""`drill_sim benchmark`: the scores on traces made by hand, and the command from a user's point of view."""
from __future__ import annotations

import csv
import math
import subprocess

import numpy as np
import pytest
from helpers import bag_messages, claim_domain, cli_env, config

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.benchmark import BUILT_IN, SCORES, built_in_scenarios, case_parameters, run_case, score
from drill_sim.config import load_params
from drill_sim.model.lumped import RPM_TO_RAD_S
from drill_sim.model.simulation import SAMPLE_DTYPE
from drill_sim.model.stepper import CUTTING, STICK
from msg_adapters.cdr import float64_value

RATE = 100.0


def trace(seconds: float, speed_rpm) -> np.ndarray:
    """Samples at 100 Hz with the bit speed given (rpm, a function of time), the rest steady by hand."""
    rows = np.zeros(round(seconds * RATE), dtype=SAMPLE_DTYPE)
    rows["time"] = (np.arange(len(rows)) + 1) / RATE
    rows["angular_velocity"] = speed_rpm(rows["time"]) * RPM_TO_RAD_S
    rows["mode"] = np.where(rows["angular_velocity"] == 0.0, STICK, CUTTING)
    return rows


def test_a_sine_of_the_bit_speed_scores_its_amplitude_over_its_mean():
    rows = trace(60.0, lambda t: 100.0 + 30.0 * np.sin(2 * math.pi * 0.5 * t))
    scores = score(rows, 0.108)
    assert scores["severity"] == pytest.approx(30.0 / 100.0, rel=1e-3)  # (max - min) / (2 mean) = 0.3
    assert scores["stick_fraction"] == 0.0 and scores["time_to_mitigate"] == 0.0  # never above 0.5
    assert scores["peak_bit_rpm"] == pytest.approx(130.0, rel=1e-4)


def test_a_stuck_interval_scores_its_share_and_the_time_it_took_to_leave_it():
    # stuck half of every 4 s until 30 s, then a steady 60 rpm: the 20-s severity falls below 0.5 once
    # the window holds no sticking, 20 s after the last stuck sample (29.99 s), counted from switch-on at 10 s
    def speed(t):
        slipping = np.where((t % 4.0) < 2.0, 0.0, 120.0)
        return np.where(t < 30.0, slipping, 60.0)

    rows = trace(90.0, speed)
    scores = score(rows, 0.108, switch_on=10.0)
    run = rows[rows["time"] >= 10.0]
    assert scores["stick_fraction"] == pytest.approx(np.sum(run["time"] < 30.0) / 2 / len(run), abs=2 / len(run))
    assert scores["time_to_mitigate"] == pytest.approx(30.0 + 20.0 - 10.0, abs=0.02)
    assert scores["severity"] == 0.0
    still_stuck = score(trace(90.0, lambda t: np.where((t % 4.0) < 2.0, 0.0, 120.0)), 0.108)
    assert math.isinf(still_stuck["time_to_mitigate"])
    held = score(trace(60.0, lambda t: np.where(t < 5.0, 60.0, 0.0)), 0.108)
    assert math.isinf(held["severity"]) and math.isinf(held["time_to_mitigate"])  # a bit held fast: not mitigated


def test_the_top_drive_energy_and_the_peaks_are_integrals_and_maxima_worked_by_hand():
    rows = trace(10.0, lambda t: 60.0 + 0 * t)
    rows["motor_torque"], rows["surface_speed"] = 5000.0, 2 * math.pi  # 5 kN m at 60 rpm: 31.4 kW
    rows["surface_torque"] = np.linspace(1e3, 7e3, len(rows))
    rows["rate_of_penetration"], rows["weight"], rows["torque"] = 0.01, 1e5, 2e3
    scores = score(rows, 0.1)
    assert scores["top_drive_energy"] == pytest.approx(5000 * 2 * math.pi * 10 / 1e6, rel=1e-9)
    assert scores["peak_surface_torque"] == pytest.approx(7.0)
    assert scores["mean_rop"] == pytest.approx(36.0)
    # MSE = (W V + T Omega) / (pi a^2 V) = (1e5 * 0.01 + 2e3 * 2 pi) / (pi 0.01 0.01) Pa
    assert scores["mse"] == pytest.approx((1e3 + 2e3 * 2 * math.pi) / (math.pi * 1e-4) / 1e6, rel=1e-9)


def test_the_benchmark_writes_the_scorecard_of_its_runs(tmp_path):
    result = subprocess.run(["drill_sim", "benchmark", "--params", str(config("well_a.yaml")), "--controllers",
                             "stiff,z_torque", "--scenarios", "startup_off_bottom,formation", "--duration", "60",
                             "-o", str(tmp_path), "--quiet"], capture_output=True, text=True, env=cli_env(), timeout=300)
    assert result.returncode == 0, result.stderr
    with open(tmp_path / "scorecard.csv") as file:
        table = list(csv.DictReader(file))
    assert list(table[0]) == ["scenario", "controller", "stick_fraction", "severity", "time_to_mitigate [s]",
                              "peak_surface_torque [kN m]", "peak_bit_rpm [rpm]", "mean_rop [m/h]", "mse [MPa]",
                              "top_drive_energy [MJ]"]
    assert [(row["scenario"], row["controller"]) for row in table] == [
        ("startup_off_bottom", "stiff"), ("startup_off_bottom", "z_torque"), ("formation", "stiff"),
        ("formation", "z_torque")]
    params = load_params(config("well_a.yaml"))
    scenarios = built_in_scenarios(params)
    for row in table:  # each row is the score of its run, run again here
        scenario = scenarios[row["scenario"]]
        rows = run_case(case_parameters(params, row["controller"], scenario), row["controller"], scenario, 60.0)
        expected = score(rows, 0.108, scenario.switch_on)
        for (name, unit, _), column in zip(SCORES, list(row)[2:]):
            assert float(row[column]) == pytest.approx(expected[name], rel=1e-12, nan_ok=True) or \
                math.isinf(expected[name])
    markdown = (tmp_path / "scorecard.md").read_text()
    assert markdown.count("\n| startup_off_bottom |") == 2 and "time to mitigate, s" in markdown
    assert (tmp_path / "startup_off_bottom.png").stat().st_size > 10_000 and (tmp_path / "formation.png").exists()
    assert set(BUILT_IN) == set(scenarios)


@pytest.mark.parametrize("args,words", [
    (["--controllers", "stiff,pid"], "--controllers stiff,pid: expected some of pi, stiff, soft_torque, z_torque"),
    (["--scenarios", "kick"], "--scenarios kick: expected one of startup_off_bottom"),
    (["--scenarios", "/no/such.yaml"], "/no/such.yaml: no such file"),
    (["--duration", "-1"], "--duration: -1 is out of range"),
    (["--duration", "20"], "--duration 20: the run ends before rpm_step switches the controller on at 30 s"),
])
def test_bad_benchmark_arguments_are_one_line(tmp_path, args, words):
    result = subprocess.run(["drill_sim", "benchmark", "-o", str(tmp_path / "out"), *args], capture_output=True,
                            text=True, env=cli_env(), timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and words in result.stderr, result.stderr


@pytest.mark.live
def test_the_benchmark_scores_an_external_controller_from_the_live_node(tmp_path):
    """``--external``: the live node runs the scenario, the user's node (here the reference controller in
    passthrough, which sets the surface rpm to controller/rpm_reference) commands it, and its row, scored
    from the node's bag, stands beside the built-in one. The controller followed the scenario's doubling of
    the rpm at 60 s over the reference topic alone; the row's stick fraction is the bag's share of stuck
    samples after switch-on, counted here."""
    env = cli_env(ROS_DOMAIN_ID=str(claim_domain()))
    user = subprocess.Popen(["drill_sim_controller", "--mode", "passthrough", "--params", str(config("default.yaml"))],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        result = subprocess.run(["drill_sim", "benchmark", "--params", str(config("default.yaml")), "--set",
                                 "sim.real_time_factor=20", "--controllers", "stiff", "--scenarios", "rpm_step",
                                 "--duration", "70", "--external", "-o", str(tmp_path), "--quiet"],
                                capture_output=True, text=True, env=env, timeout=300)
    finally:
        user.terminate()
        user.communicate(timeout=30)
    assert result.returncode == 0, result.stderr
    assert "scenario rpm_step (1 of 1)" in result.stderr
    with open(tmp_path / "scorecard.csv") as file:
        table = list(csv.DictReader(file))
    assert [(row["scenario"], row["controller"]) for row in table] == [("rpm_step", "stiff"), ("rpm_step", "external")]
    bag = tmp_path / "external" / "rpm_step"
    commanded = [float64_value(data) for _, data in bag_messages(bag)["/surface/rpm_setpoint"]]
    rpm = load_params(config("default.yaml"))["surface.rpm"]
    assert commanded[0] == pytest.approx(rpm) and commanded[-1] == pytest.approx(2 * rpm)
    rows = read_samples(bag).rows
    after = rows[rows["time"] >= 30.0]
    assert rows["time"][-1] >= 70.0 - 1e-9
    assert float(table[1]["stick_fraction"]) == pytest.approx(np.count_nonzero(after["angular_velocity"] == 0.0)
                                                              / len(after))
    assert "| rpm_step | external |" in (tmp_path / "scorecard.md").read_text()


def test_an_external_benchmark_without_a_controller_gives_up_in_one_line(tmp_path):
    result = subprocess.run(["drill_sim", "benchmark", "--set", "sim.real_time_factor=10", "--controllers", "stiff",
                             "--scenarios", "rpm_step", "--duration", "40", "--external", "--wait", "2", "-o",
                             str(tmp_path), "--quiet"], capture_output=True, text=True,
                            env=cli_env(ROS_DOMAIN_ID=str(claim_domain())), timeout=300)
    lines = [line for line in result.stderr.splitlines() if "scenario rpm_step (1 of 1)" not in line]
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert "rpm_step: no command on surface/rpm_setpoint or surface/torque_setpoint within 2 s" in lines[0]
