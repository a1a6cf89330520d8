"""Fuzzing every input boundary with hypothesis (docs/testing.md), a fixed-seed subset; bench/fuzz.py runs
more than 1000 cases per boundary. Each case ends in a one-line reason (exit 2), the value refused and
counted, or whatever could be read; never a traceback, never a NaN in an output."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from fuzz_targets import (
    check_bag_bytes,
    check_command_line,
    check_params_file,
    check_scenario_file,
    check_setpoint_value,
    command_lines,
    damaged_copies,
    params_files,
    scenario_files,
    setpoint_values,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_helpers import Client, NodeProcess
from std_msgs.msg import Float64

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.model.parameters import PARAMETERS

FIXED = settings(derandomize=True, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@settings(FIXED, max_examples=150)
@given(content=params_files())
def test_params_files(tmp_path, content):
    check_params_file(tmp_path / "params.yaml", content)


@settings(FIXED, max_examples=100)
@given(content=scenario_files())
def test_scenario_files(tmp_path, content):
    check_scenario_file(tmp_path / "scenario.yaml", content)


@settings(FIXED, max_examples=300)
@given(kind=st.sampled_from(["rpm", "wob", "hook_load"]), value=setpoint_values())
def test_setpoint_values(kind, value):
    check_setpoint_value(kind, value)  # accepted exactly when finite and within [0, its limit by hand]


def test_the_setpoint_oracle_refuses_what_is_over_a_limit():
    """The oracle itself, on values worked by hand: it must be able to fail."""
    assert [check_setpoint_value("rpm", v) for v in (0.0, 400.0, 400.0001, -1e-9)] == [
        "accepted", "accepted", "refused", "refused"]
    assert [check_setpoint_value("wob", v) for v in (900e3, 900e3 * (1 + 1e-12))] == ["accepted", "refused"]
    assert [check_setpoint_value("hook_load", v) for v in (1.8e6, 1.9e6, math.nan)] == ["accepted", "refused", "refused"]


@settings(FIXED, max_examples=40)
@given(argv=command_lines())
def test_command_lines(tmp_path_factory, argv):
    check_command_line(argv, tmp_path_factory.mktemp("cli"))


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    from drill_sim.tools.cli import main
    bag = tmp_path_factory.mktemp("fuzzbag") / "bag"
    assert main(["simulate", "--duration", "2", "-o", str(bag), "--quiet"]) == 0
    return next(bag.glob("*.mcap"))


@settings(FIXED, max_examples=80)
@given(seed=st.integers(0, 2 ** 32))
def test_damaged_bags(tmp_path, small_bag, seed):
    check_bag_bytes(tmp_path / "damaged.mcap", damaged_copies(small_bag.read_bytes(), seed))


RUNTIME = [spec for spec in PARAMETERS if spec.runtime]


def parameter_message(name: str, value) -> ParameterMsg:
    if isinstance(value, bool):
        content = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, int):
        content = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    elif isinstance(value, float):
        content = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        content = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterMsg(name=name, value=content)


@pytest.mark.live(alone=False)  # order, values and exits: the same on a busy machine (conftest.py)
def test_the_parameter_service_and_setpoint_topics_of_a_live_node(tmp_path):
    """Random calls on the parameter service and a 10 kHz burst of bad setpoints: every bad value is
    refused with a reason or counted; the node keeps publishing finite outputs."""
    bag = tmp_path / "fuzzed"
    node = NodeProcess(tmp_path, "sim.real_time_factor:=5.0", f"record.path:={bag}")
    client = Client("fuzzer")
    torque = client.subscribe("/bit/torque", Float64)
    surface_rpm = client.subscribe("/surface/rpm", Float64)
    service = client.node.create_client(SetParameters, "/drill_sim/set_parameters")
    publishers = {kind: client.publisher(f"/surface/{kind}_setpoint", Float64) for kind in ("rpm", "hook_load", "wob")}
    refused = accepted = 0
    try:
        client.wait_for(lambda: len(torque) > 10, 20.0, "outputs")
        assert service.wait_for_service(timeout_sec=10.0)
        rng = np.random.default_rng(7)
        strange = [math.nan, math.inf, -math.inf, -1.0, 1e300, 0.0, 5e-324, "x", True, 2 ** 62, -3]
        for _ in range(60):
            spec = RUNTIME[rng.integers(len(RUNTIME))]
            value = strange[rng.integers(len(strange))] if rng.random() < 0.7 else float(rng.uniform(0, 2) * (
                spec.maximum or 1) / 2)
            future = service.call_async(SetParameters.Request(parameters=[parameter_message(spec.name, value)]))
            client.wait_for(future.done, 10.0, "a parameter reply")
            result = future.result().results[0]
            if result.successful:
                accepted += 1
            else:
                refused += 1
                # ours name the parameter and its range; rclpy refuses a wrong type before they are asked
                assert result.reason and "\n" not in result.reason
                assert spec.name in result.reason or "Wrong parameter type" in result.reason
        # back to a known pace and rpm limit, which the random calls may have moved, for the checks below
        for name, value in (("sim.real_time_factor", 5.0), ("limits.max_rpm", 400.0)):
            assert client.set_parameter("/drill_sim", name, value).successful, name
        for publisher in publishers.values():
            client.wait_for_subscribers(publisher)
        bad = [math.nan, math.inf, -math.inf, -5.0, 1e12]
        started = time.monotonic()
        for count in range(2000):  # about 10 kHz from this loop
            publishers[("rpm", "hook_load", "wob")[count % 3]].publish(Float64(data=bad[count % len(bad)]))
            while time.monotonic() < started + count * 1e-4:
                pass
        # a good rpm setpoint after the burst: once the node applies it, it has taken every message before it
        publishers["rpm"].publish(Float64(data=75.0))
        client.wait_for(lambda: any(abs(m.data - 75.0) < 1e-9 for _, m in surface_rpm), 20.0,
                        "the rpm setpoint after the burst")
        samples_before = len(torque)
        client.wait_for(lambda: len(torque) > samples_before + 50, 20.0, "outputs after the burst")
    finally:
        assert node.stop() == 0
        client.close()
    assert refused >= 30 and accepted >= 1
    rows = read_samples(bag).rows
    assert len(rows) > 100
    for name in ("torque", "weight", "angular_velocity", "depth_of_cut", "rate_of_penetration", "surface_torque",
                 "surface_speed", "hook_load"):
        assert np.isfinite(rows[name]).all(), name
    assert "rejected" in node.output
