"""Closed loops through topics: the simulator and a reference controller in separate processes."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
from helpers import cli_env, config
from ros_helpers import Client, NodeProcess
from rosgraph_msgs.msg import Clock
from test_replay import bag_messages

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.config import load_params
from drill_sim.model.lumped import drillstring_from
from drill_sim.model.metrics import stick_fraction, stick_slip_severity
from drill_sim.model.stepper import STICK
from msg_adapters.cdr import float64_value

FACTOR = 6.0  # a Python controller keeps up with every sample here (at 15 it sees about half)
SWITCH_ON = 30.0
END = 90.0
ZETA_P = drillstring_from(load_params(config("default.yaml"))).pipe_impedance


def controller(*args: str, namespace: str = "") -> subprocess.Popen:
    command = ["drill_sim_controller", *args[:2], "--params", str(config("default.yaml")), "--ros-args", *args[2:]]
    if namespace:
        command += ["-r", f"__ns:={namespace}", "-r", f"/clock:={namespace}/clock"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=cli_env())


def run_rigs(tmp_path, rigs: dict[str, tuple[list[str], list[str]]], extra: tuple[str, ...] = ()
             ) -> dict[str, np.ndarray]:
    """Run one simulator per namespace ('' = root) with its controller arguments until t = END."""
    nodes, controllers = {}, {}
    client = Client("closed_loop")
    clocks = {}
    try:
        for namespace, (node_overrides, controller_args) in rigs.items():
            clock_topic = f"{namespace}/clock" if namespace else "/clock"
            clocks[namespace] = client.subscribe(clock_topic, Clock)
            ros_args = extra + (("-r", f"/clock:={clock_topic}") if namespace else ())
            nodes[namespace] = NodeProcess(tmp_path, f"sim.real_time_factor:={FACTOR}",
                                           f"record.path:={tmp_path / (namespace.strip('/') or 'root')}",
                                           *node_overrides, namespace=namespace, extra_ros_args=ros_args)
            if controller_args:
                controllers[namespace] = controller(*controller_args, namespace=namespace)
        for namespace, clock in clocks.items():
            client.wait_for(lambda: clock and clock[-1][1].clock.sec >= END + 1, 3 * END / FACTOR + 30,
                            f"t = {END} s on {namespace or '/'}")
    finally:
        for process in controllers.values():
            process.terminate()
            process.wait(timeout=20)
        codes = {namespace: node.stop() for namespace, node in nodes.items()}
        client.close()
    assert all(code == 0 for code in codes.values()), codes
    return {namespace: tmp_path / (namespace.strip("/") or "root") for namespace in rigs}


def phases(bag) -> tuple[np.ndarray, np.ndarray]:
    rows = read_samples(bag).rows
    t = np.round(rows["time"], 6)  # sample times are whole multiples of 10 ms, up to round-off
    before = rows[(t > SWITCH_ON - 20) & (t <= SWITCH_ON)]
    after = rows[(t > END - 20) & (t <= END)]
    assert len(before) == len(after) == 2000
    return before, after


def stats(rows: np.ndarray) -> tuple[float, float]:
    return stick_fraction(rows["mode"] == STICK), stick_slip_severity(rows["angular_velocity"])


FEEDBACK = ["--mode", "torque_feedback", "-p", f"enable_at_time:={SWITCH_ON}"]


@pytest.mark.parametrize("top_drive", ["ideal", "pi"])
def test_torque_feedback_removes_stick_slip(tmp_path, top_drive):
    bags = run_rigs(tmp_path, {"": ([f"top_drive.model:={top_drive}"], FEEDBACK)})
    before, after = phases(bags[""])
    stick_before, severity_before = stats(before)
    stick_after, severity_after = stats(after)
    # README: open loop stick 0.16-0.19, severity 1.21-1.22; closed loop stick 0, severity 0.09-0.10
    assert stick_before > 0.14 and severity_before > 1.1
    assert stick_after == 0.0 and severity_after < 0.15
    setpoints = [float64_value(d) for _, d in bag_messages(bags[""])["/surface/rpm_setpoint"]]
    assert len(setpoints) > 5000 and min(setpoints) >= 0.0


def test_a_quarter_of_the_pipe_impedance_destabilises_the_loop(tmp_path):
    bags = run_rigs(tmp_path, {"": ([], FEEDBACK + ["-p", f"impedance:={ZETA_P / 4!r}"])})
    before, after = phases(bags[""])
    # README: stick 0.19 -> 0.60, severity 1.21 -> 2.16: far more sticking than without the controller
    assert stats(after)[0] > stats(before)[0] + 0.25 and stats(after)[1] > stats(before)[1] + 0.5


def test_the_soft_top_drive_alone_leaves_the_stick_slip(tmp_path):
    """The README's soft top-drive row: stick 0.14 -> 0.17, severity 1.20 -> 1.25, through topics."""
    soft = ("--params-file", str(config("top_drive_soft.yaml")))
    bags = run_rigs(tmp_path, {"": ([], [])}, extra=soft)
    before, after = phases(bags[""])
    for phase in (before, after):
        stick, severity = stats(phase)
        assert stick > 0.1 and severity > 1.1
    rows = read_samples(bags[""]).rows
    assert np.std(rows["surface_speed"][rows["time"] > 10]) > 0.05 * np.mean(rows["surface_speed"])


def test_two_rigs_in_their_own_namespaces_do_not_cross_talk(tmp_path):
    bags = run_rigs(tmp_path, {
        "/rig1": ([], FEEDBACK),
        "/rig2": ([], ["--mode", "passthrough", "-p", "rpm_reference:=120.0"]),
    })
    rig1 = [float64_value(d) for _, d in bag_messages(bags["/rig1"])["/rig1/surface/rpm_setpoint"]]
    rig2 = [float64_value(d) for _, d in bag_messages(bags["/rig2"])["/rig2/surface/rpm_setpoint"]]
    assert rig2 and set(rig2) == {120.0}
    assert rig1 and 120.0 not in rig1 and abs(np.mean(rig1) - 60.0) < 5.0
    assert stats(phases(bags["/rig1"])[1])[0] == 0.0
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

