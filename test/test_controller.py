"""Closed loops through topics: the simulator and a reference controller in separate processes."""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from closed_loop import DEFAULT, FEEDBACK, FIELD_3000M, TWO_RIGS, ZETA_P, phases, run_rigs, stats
from helpers import bag_messages, cli_env, config

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.config import load_params
from drill_sim.feedback import BandPass, TorqueFeedback, run_closed_loop
from drill_sim.model.distributed import first_torsional_frequency
from drill_sim.model.simulation import Simulation
from msg_adapters.cdr import float64_value


def longest_setpoint_gap(bag, start: float, end: float) -> float:
    """The longest stretch of simulated time (s) between start and end with no rpm setpoint from the
    controller applied: how long the controller, a Python process, was held up."""
    times = np.array([t for t, _ in bag_messages(bag)["/surface/rpm_setpoint"]]) * 1e-9
    times = np.concatenate([[start], times[(times > start) & (times <= end)], [end]])
    return float(np.max(np.diff(times)))


@pytest.mark.parametrize("top_drive", ["ideal", "pi"])
def test_torque_feedback_removes_stick_slip(tmp_path, top_drive):
    """docs/controllers.md: open loop stick 0.16-0.19, severity 1.21-1.22; with Z = zeta_p from 30 s on no
    sticking and severity 0.09-0.10 over 70-90 s (bench/controller.py, five runs of each drive). The
    controller runs in its own process and now and then is held up (twelve gaps of 50-94 ms wall between
    torque callbacks in 15 s in one instrumented run, each 0.3-0.56 s of simulated time at 6x); after such a
    stall a run was left in a large oscillation (severity 0.37, 0.83). So the stated figure (severity below
    0.2, twice the spread's top) is asked of a run whose controller kept up, as the bag shows (no stretch of
    0.3 s of simulated time without a setpoint from switch-on to the end; suite runs show 0.16-0.27 s at 6x);
    of any run, the loop's effect: a tenth of the open loop's sticking at most and a severity below 0.9."""
    bags = run_rigs(tmp_path, {"": ([f"top_drive.model:={top_drive}"], FEEDBACK)})
    before, after = phases(bags[""])
    stick_before, severity_before = stats(before)
    stick_after, severity_after = stats(after)
    assert 0.14 < stick_before < 0.21 and 1.1 < severity_before < 1.35
    assert stick_after <= 0.1 * stick_before and severity_after < 0.9
    if longest_setpoint_gap(bags[""], DEFAULT.switch_on, DEFAULT.end) < 0.3:
        assert stick_after == 0.0 and severity_after < 0.2, (stick_after, severity_after)
    setpoints = [float64_value(d) for _, d in bag_messages(bags[""])["/surface/rpm_setpoint"]]
    assert len(setpoints) > 5000 and min(setpoints) >= 0.0


@pytest.mark.parametrize("lag", [1, 2, 3, 5])
def test_a_quarter_of_the_pipe_impedance_does_not_remove_the_sticking(lag):
    """Offline (drill_sim.feedback, the controller's law and filter with each setpoint applied ``lag``
    samples after its torque sample): through topics the outcome varies with the controller's stalls
    (runs of the suite and of bench/controller.py: after stick 0.017-0.16, severity 0.96-1.32), so the
    claim is checked where the delay is fixed. The matched Z removes the sticking at every lag; four
    times the gain leaves a stick-slip as violent as the open loop's (offline after: stick 0.0005-0.15,
    severity 1.19-1.52; before 0.19 and 1.21; matched Z after: stick 0, severity about 0.1)."""
    def after_switch_on(impedance: float) -> tuple[tuple[float, float], tuple[float, float]]:
        sim = Simulation(load_params(config("default.yaml")))
        centre = first_torsional_frequency(sim.stepper.string, sim.stepper.pipe_grid)
        law = TorqueFeedback(impedance, BandPass(centre, 0.7, 1.0 / sim.publish_rate))
        rows = run_closed_loop(sim, law, 60.0, round(90.0 * sim.publish_rate), 30.0, lag)
        return stats(rows[(rows["time"] > 10.0) & (rows["time"] <= 30.0)]), stats(rows[rows["time"] > 70.0])
    (stick_open, severity_open), matched = after_switch_on(ZETA_P)
    _, (stick_after, severity_after) = after_switch_on(ZETA_P / 4)
    assert stick_open > 0.15 and severity_open > 1.1
    assert matched[0] == 0.0 and matched[1] < 0.2
    assert severity_after > 1.1 and severity_after > 5 * matched[1]
    if lag < 5:  # at five samples' delay the bit only grazes zero (stick 0.0005) in a cycle as violent
        assert stick_after > 0.05


def test_two_rigs_in_their_own_namespaces_do_not_cross_talk(tmp_path):
    bags = run_rigs(tmp_path, {
        "/rig1": ([], TWO_RIGS.feedback),
        "/rig2": ([], ["--mode", "passthrough", "-p", "rpm_reference:=120.0"]),
    }, loop=TWO_RIGS)
    rig1 = [float64_value(d) for _, d in bag_messages(bags["/rig1"])["/rig1/surface/rpm_setpoint"]]
    rig2 = [float64_value(d) for _, d in bag_messages(bags["/rig2"])["/rig2/surface/rpm_setpoint"]]
    assert rig2 and set(rig2) == {120.0}
    assert rig1 and 120.0 not in rig1 and abs(np.mean(rig1) - 60.0) < 5.0
    assert stats(phases(bags["/rig1"], TWO_RIGS)[1])[0] == 0.0
    rows = read_samples(bags["/rig2"]).rows
    late = rows["time"] > rows["time"][-1] / 2  # once the controller is certainly connected
    assert np.mean(rows["surface_speed"][late]) * 60 / (2 * np.pi) == pytest.approx(120.0)


def test_feedback_needs_an_impedance_when_the_geometry_is_overridden():
    result = subprocess.run(["drill_sim_controller", "--mode", "torque_feedback", "--params",
                             str(config("paper_fig12_c.yaml"))], capture_output=True, text=True, env=cli_env(),
                            timeout=30)
    assert result.returncode == 2
    assert "impedance" in result.stderr and "string.torsional_stiffness" in result.stderr
    assert "Traceback" not in result.stderr



def test_torque_feedback_removes_stick_slip_on_the_3000m_distributed_string(tmp_path):
    """Issue 10's closed loop: the 3000 m pipe at 120 rpm / 80 kN from rest, ideal drive, Z = zeta_p."""
    loop = FIELD_3000M
    bags = run_rigs(tmp_path, {"": ([], loop.feedback)}, loop=loop)
    before, after = phases(bags[""], loop)
    # the same string left alone keeps sticking in the late window (offline, the same kernel)
    alone = Simulation(load_params(config(loop.params))).run(round(loop.end * 100))
    alone = alone[alone["time"] > loop.end - loop.window + 1e-6]
    # offline (the same kernel): open loop stick 0.14 over 25-45 s and 0.17 over 70-90 s; closed loop stick 0
    assert stats(before)[0] > 0.1 and stats(alone)[0] > 0.05
    # docs/controllers.md: severity 0.06 after over five runs (bench/controller.py); the stated figure, with
    # room for twice it, where the controller kept up (see test_torque_feedback_removes_stick_slip)
    assert stats(after)[0] == 0.0 and stats(after)[1] < stats(before)[1]
    if longest_setpoint_gap(bags[""], loop.switch_on, loop.end) < 0.3:  # 0.04-0.07 s at 3x
        assert stats(after)[1] < 0.12, stats(after)


def test_the_band_pass_passes_its_centre_and_follows_the_analog_response():
    """The controller's filter against |H| = 1 / sqrt(1 + Q^2 (f/f0 - f0/f)^2) of the analog band-pass."""
    from drill_sim.feedback import BandPass

    centre, quality, interval = 0.21, 0.7, 0.01
    for ratio in (1.0, 0.2, 5.0):
        band = BandPass(centre, quality, interval)
        t = np.arange(round(200 / centre / interval)) * interval  # 200 periods of the centre
        out = np.array([band(1000.0 + math.sin(2 * math.pi * ratio * centre * x)) for x in t])
        settled = out[len(out) // 2:]
        gain = (settled.max() - settled.min()) / 2
        expected = 1 / math.sqrt(1 + quality ** 2 * (ratio - 1 / ratio) ** 2)
        assert gain == pytest.approx(expected, rel=0.01), ratio
        assert abs(np.mean(settled)) < 1e-3  # the 1000 N m offset is blocked
