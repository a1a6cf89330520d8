"""Closed loops through topics, shared by test/test_controller.py and bench/controller.py: a simulator
node per namespace and a reference controller in separate processes, run to a simulated time."""
from __future__ import annotations

import subprocess

import numpy as np
from helpers import cli_env, config
from ros_helpers import Client, NodeProcess
from rosgraph_msgs.msg import Clock

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.config import load_params
from drill_sim.model.lumped import drillstring_from
from drill_sim.model.metrics import stick_fraction, stick_slip_severity
from drill_sim.model.stepper import STICK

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
