"""Replay and recording tools with real processes and real topics (docs/interfaces.md, §4, §6)."""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from helpers import TYPESTORE, bag_messages, config, stamp_ns, start, tool, typestore
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.parameter import Parameter
from ros_helpers import Client, ClockObserverProcess, NodeProcess
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from drill_sim.bags.reader import BagReader
from drill_sim.bags.simulation_bag import read_samples
from drill_sim.topics import SAMPLE_TOPICS
from msg_adapters.cdr import float64_value

HERE = Path(__file__).resolve().parent


def finish(process: subprocess.Popen, signum: int | None = signal.SIGINT, timeout: float = 30) -> tuple[int, str]:
    if signum is not None and process.poll() is None:
        process.send_signal(signum)
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out + err


def play_to(name: str, topics: dict[str, type], *args: str,
            heard: Callable[[list[list]], bool]) -> tuple[subprocess.CompletedProcess, list[list]]:
    """``drill_sim_play ARGS`` to the end, heard by a client subscribed to ``topics`` (name: message class)
    from before it starts, until ``heard(received)`` says the last messages reached its callbacks; the
    messages each subscription received. (The callers give --delay 4: a loaded fresh-clone run did not match
    the player's publisher to the client within 1.5 s, and the first messages were lost.)"""
    client = Client(name)
    received = [client.subscribe(topic, kind) for topic, kind in topics.items()]
    try:
        result = tool("drill_sim_play", *args)
        if result.returncode == 0:
            client.wait_for(lambda: heard(received), 10.0, "the last played messages")
    finally:
        client.close()
    return result, received


@pytest.fixture(scope="module")
def node_bag(tmp_path_factory):
    """A bag recorded by the live node at factor 10 while setpoints and a formation change arrived."""
    tmp = tmp_path_factory.mktemp("node_bag")
    bag = tmp / "live"
    node = NodeProcess(tmp, "sim.real_time_factor:=10.0", f"record.path:={bag}")
    client = Client("replay_setup")
    clock = client.subscribe("/clock", Clock)
    rpm = client.publisher("/surface/rpm_setpoint", Float64)
    try:
        client.wait_for(lambda: len(clock) > 100, 15.0, "/clock")
        client.wait_for_subscribers(rpm)
        rpm.publish(Float64(data=90.0))
        client.wait_for_sim_time(clock, stamp_ns(clock[-1][1].clock) / 1e9 + 1.5, 15.0)
        assert client.set_parameter("/drill_sim", "rock.intrinsic_specific_energy", 80e6).successful
        client.wait_for_sim_time(clock, stamp_ns(clock[-1][1].clock) / 1e9 + 1.5, 15.0)
        rpm.publish(Float64(data=150.0))
        sent = stamp_ns(clock[-1][1].clock)
        client.wait_for(lambda: stamp_ns(clock[-1][1].clock) > sent + 3e9, 15.0, "3 s after the last setpoint")
    finally:
        assert node.stop() == 0
        client.close()
    return bag


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("short") / "short"
    result = tool("drill_sim", "simulate", "--params", str(config("default.yaml")), "--duration", "2", "-o", str(bag),
                  "--quiet")
    assert result.returncode == 0, result.stderr
    return bag


# --- play --------------------------------------------------------------------------------
@pytest.mark.live
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_play_delivers_every_message_in_order_with_the_recorded_spacing(node_bag, rate):
    """From half a second before the first setpoint on (--start-offset: the node ran some 20 s of simulated time
    before the client that sent them had found it), every message in order at the recorded spacing."""
    everything = bag_messages(node_bag)
    first = min(t for messages in everything.values() for t, _ in messages)
    offset = round((everything["/surface/rpm_setpoint"][0][0] - first) * 1e-9 - 0.5, 2)
    recorded = {topic: [(t, data) for t, data in messages if t >= first + round(offset * 1e9)]
                for topic, messages in everything.items()}
    client = Client(f"play_rate_{int(rate)}")
    clock = client.subscribe_received("/clock", Clock)
    wrench = client.subscribe("/bit/wrench", WrenchStamped)
    torque = client.subscribe("/bit/torque", Float64)
    rpm_setpoints = client.subscribe("/surface/rpm_setpoint", Float64)
    player = start("drill_sim_play", str(node_bag), "--rate", str(rate), "--delay", "1.5", "--start-offset",
                   str(offset))
    try:
        total = len(recorded["/clock"])
        client.wait_for(lambda: len(clock) == total, 30.0 / rate + 10, "every /clock message")
        client.wait_for(lambda: len(torque) == len(recorded["/bit/torque"]), 5.0, "every /bit/torque message")
        code, output = finish(player, None)
    finally:
        if player.poll() is None:
            player.kill()
        client.close()
    assert code == 0, output
    assert [stamp_ns(m.clock) for _, m in clock] == [t for t, _ in recorded["/clock"]]
    assert [stamp_ns(m.header.stamp) for _, m in wrench] == [t for t, _ in recorded["/bit/wrench"]]
    assert [m.data for _, m in torque] == [float64_value(d) for _, d in recorded["/bit/torque"]]
    assert [m.data for _, m in rpm_setpoints] == [90.0, 150.0]
    received = np.array([t for t, _ in clock])
    logged = np.array([t for t, _ in recorded["/clock"]]) * 1e-9
    error = np.abs(np.diff(received) - np.diff(logged) / rate)
    # No absolute wall-clock figure (docs/testing.md): the spacing error is compared with the wake-up lag of a
    # bare Python sleep loop measured now, on the same machine, with the same subscriber spinning.
    baseline = sleep_loop_lag(0.01, 200)
    # The player has stalls of its own of about 25 ms at p99 on this machine (bench/play_timing.py; the
    # cause is not found yet, see the README): p99 within 5x the loop's plus five played periods.
    period = float(np.median(np.diff(logged))) / rate  # the recorded spacing, played
    assert np.percentile(error, 99) <= 5.0 * np.percentile(baseline, 99) + 5.0 * period
    assert np.median(error) <= 3.0 * np.median(baseline) + 0.1 * period
    # the whole span: the player keeps to deadlines from its start, so the last message is as late as one
    # wake-up, not the sum of them; the same bound as a single spacing
    span_error = abs((received[-1] - received[0]) - (logged[-1] - logged[0]) / rate)
    assert span_error <= 5.0 * np.percentile(baseline, 99) + 5.0 * period


def sleep_loop_lag(period: float, count: int) -> np.ndarray:
    """How late each wake-up of a plain ``time.sleep(period)`` loop is, in seconds: the machine's own noise."""
    lags = []
    for _ in range(count):
        started = time.monotonic()
        time.sleep(period)
        lags.append(time.monotonic() - started - period)
    return np.array(lags)


@pytest.mark.live
def test_play_loop_repeats(short_bag):
    count = len(bag_messages(short_bag)["/clock"])
    client = Client("play_loop")
    clock = client.subscribe("/clock", Clock)
    player = start("drill_sim_play", str(short_bag), "--loop", "--rate", "4", "--topics", "/clock", "--delay", "1")
    try:
        client.wait_for(lambda: len(clock) > 2 * count, 30.0, "a second loop")
    finally:
        code, output = finish(player)
        client.close()
    assert code == 0 and "Traceback" not in output
    stamps = [stamp_ns(m.clock) for _, m in clock]
    assert stamps[:count] == stamps[count:2 * count]


@pytest.mark.live
def test_play_topics_and_remap_select_and_rename(short_bag):
    recorded = bag_messages(short_bag)
    mcap = next(short_bag.glob("*.mcap"))  # a single .mcap file plays as well as the bag directory
    result, (replayed, original, clock) = play_to(
        "play_remap", {"/replay/rpm": Float64, "/bit/rpm": Float64, "/clock": Clock},
        str(mcap), "--topics", "/bit/rpm", "--remap", "/bit/rpm:=/replay/rpm", "--rate", "2", "--delay", "4",
        heard=lambda r: len(r[0]) == len(recorded["/bit/rpm"]))
    assert result.returncode == 0, result.stderr
    assert [m.data for _, m in replayed] == [float64_value(d) for _, d in recorded["/bit/rpm"]]
    assert not original and not clock


@pytest.mark.live
def test_play_resolves_relative_topic_names_as_ros_does(short_bag):
    recorded = bag_messages(short_bag)
    result, (replayed,) = play_to("play_relative", {"/replay/torque": Float64}, str(short_bag), "--topics",
                                  "bit/torque", "--remap", "bit/torque:=replay/torque", "--rate", "4", "--delay", "4",
                                  heard=lambda r: len(r[0]) == len(recorded["/bit/torque"]))
    assert result.returncode == 0, result.stderr
    assert [m.data for _, m in replayed] == [float64_value(d) for _, d in recorded["/bit/torque"]]
    assert f"published {len(recorded['/bit/torque'])} messages" in result.stderr


def test_play_of_a_topic_not_in_the_bag_exits_2_naming_the_bag_topics(short_bag):
    result = tool("drill_sim_play", str(short_bag), "--topics", "bit/pressure")
    assert result.returncode == 2
    first = result.stderr.splitlines()[0]
    assert "no topic /bit/pressure in the bag" in first and "/bit/torque" in first and "/clock" in first
    assert "Traceback" not in result.stderr


@pytest.mark.live
def test_play_clock_drives_a_use_sim_time_client(short_bag):
    client = Client("sim_time_client")
    client.node.set_parameters([Parameter("use_sim_time", value=True)])
    seen: list[int] = []
    client.node.create_timer(0.05, lambda: seen.append(client.node.get_clock().now().nanoseconds))
    player = start("drill_sim_play", str(short_bag), "--clock", "200", "--topics", "/bit/rpm", "--delay", "1")
    try:
        code, output = finish(player, None)
    finally:
        client.close()
    assert code == 0, output
    # Timers on a sim-time clock only fire as /clock moves, and the clock stays inside the bag's time.
    assert len(seen) > 10
    assert all(0 < t <= 2_000_000_000 for t in seen)
    assert seen == sorted(seen) and seen[-1] - seen[0] > 1_000_000_000


@pytest.mark.live
def test_play_a_bag_written_by_another_tool(tmp_path):
    bag = tmp_path / "imu"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=TYPESTORE)
        Imu_ = TYPESTORE.types["sensor_msgs/msg/Imu"]
        Header = TYPESTORE.types["std_msgs/msg/Header"]
        Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
        Quaternion = TYPESTORE.types["geometry_msgs/msg/Quaternion"]
        Vector3 = TYPESTORE.types["geometry_msgs/msg/Vector3"]
        for i in range(50):
            msg = Imu_(header=Header(stamp=Time(sec=0, nanosec=i * 20_000_000), frame_id="imu"),
                       orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
                       angular_velocity=Vector3(x=0.0, y=0.0, z=float(i)), angular_velocity_covariance=np.zeros(9),
                       linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))
            writer.write(connection, i * 20_000_000, TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/Imu"))
    result, (imu,) = play_to("imu_client", {"/imu": Imu}, str(bag), "--delay", "4", heard=lambda r: len(r[0]) == 50)
    assert result.returncode == 0, result.stderr
    assert [m.angular_velocity.z for _, m in imu] == [float(i) for i in range(50)]
    assert imu[-1][1].header.frame_id == "imu"


# --- record ------------------------------------------------------------------------------
@pytest.mark.live
def test_record_five_topics_at_1khz_for_10_s_loses_nothing(tmp_path):
    bag = tmp_path / "load"
    recorder = start("drill_sim_record", "-o", str(bag), "--topics", *[f"/load/topic_{j}" for j in range(5)])
    publisher = tool(sys.executable, str(HERE / "publisher_process.py"), "5", "1000", "10000", timeout=120)
    assert publisher.returncode == 0, publisher.stderr
    code, output = finish(recorder)
    assert code == 0, output
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {f"/load/topic_{j}": 10000 for j in range(5)}
        values = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()
                  if c.topic == "/load/topic_3"]
    assert values == [float(i) for i in range(10000)]
    decoded = sum(1 for _ in read_ros2_messages(str(next(bag.glob("*.mcap")))))
    assert decoded == 50000
    with BagReader(bag) as reader:
        qos = {info.topic: info.metadata["offered_qos_profiles"] for info in reader.topics.values()}
        definitions = {info.msgtype: info.definition for info in reader.topics.values()}
    assert all("reliability: reliable" in text and "durability: volatile" in text for text in qos.values())
    assert definitions["std_msgs/msg/Float64"].strip().endswith("float64 data")


# --- resimulate ----------------------------------------------------------------------------
@pytest.mark.live
def test_resimulate_reproduces_a_live_node_bag_bit_for_bit(node_bag, tmp_path):
    out = tmp_path / "again"
    result = tool("drill_sim", "resimulate", str(node_bag), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "bit for bit" in result.stdout
    original, again = bag_messages(node_bag), bag_messages(out)
    kinds = {"/surface/rpm_setpoint", "/drill_sim/parameter_changes"}
    assert [len(original[k]) for k in sorted(kinds)] == [1, 2]  # the formation change and two rpm setpoints
    for topic in SAMPLE_TOPICS:
        name = topic.in_namespace("/")
        assert again[name] == original[name], name
    for name in kinds:
        assert again[name] == original[name]


@pytest.mark.live
def test_resimulate_what_if_reports_the_differences(node_bag, tmp_path):
    result = tool("drill_sim", "resimulate", str(node_bag), "-o", str(tmp_path / "harder"),
                  "--set", "rock.contact_stress=90e6")
    assert result.returncode == 0, result.stderr
    assert "what-if: rock.contact_stress = 90000000.0 (was 60000000.0)" in result.stdout
    original, harder = read_samples(node_bag).rows, read_samples(tmp_path / "harder").rows
    match = re.search(r"/bit/torque: (\d+) of (\d+) samples differ", result.stdout)
    assert match and int(match.group(2)) == len(original) == len(harder) and int(match.group(1)) > 0.9 * len(original)
    # the wear flats carry a l sigma = 0.108 * 6 * 1.2e-3 * 90e6 = 69 984 N instead of 46 656 N: less is cut
    late = original["time"] > 5.0
    assert np.mean(harder["depth_of_cut"][late]) < 0.6 * np.mean(original["depth_of_cut"][late])


# --- SIGKILL and repair --------------------------------------------------------------------
@pytest.mark.live
@pytest.mark.parametrize("writer", ["node", "recorder"])
def test_repair_after_sigkill_recovers_all_but_the_last_second(tmp_path, writer):
    bag = tmp_path / "killed"
    observer = ClockObserverProcess(tmp_path, f"kill_{writer}")
    if writer == "node":
        process = NodeProcess(tmp_path, "sim.real_time_factor:=5.0", f"record.path:={bag}").process
        source = None
    else:
        source = NodeProcess(tmp_path, "sim.real_time_factor:=5.0")
        process = start("drill_sim_record", "-o", str(bag), "--topics", "/clock", "/bit/rpm")
    try:
        if source is not None:  # the recorder logs only from when it joins, which may take it seconds
            client = Client("kill_recorder")
            try:
                client.wait_for_readers("/bit/rpm")
            finally:
                client.close()
        # then 20 s of simulated time, 4 s at factor 5
        observer.wait_for(len(observer.received()) + 2000, 40.0)
        process.kill()
        killed_at = time.monotonic()
        process.wait(timeout=10)
    finally:
        if source is not None:
            source.stop()
        clock = observer.stop()
    before = BagReader(bag)
    assert not before.complete
    before.close()
    result = tool("drill_sim", "repair", str(bag))
    assert result.returncode == 0, result.stderr
    with Reader(bag) as reader:
        stored = {TYPESTORE.deserialize_cdr(raw, c.msgtype).clock.sec * 10 ** 9
                  + TYPESTORE.deserialize_cdr(raw, c.msgtype).clock.nanosec
                  for c, _, raw in reader.messages() if c.topic == "/clock"}
    # Everything the writer had logged more than 1 s before the kill (the recorder only logs from
    # when it joined the topic) is in the repaired bag.
    old = {stamp for received, stamp in clock if received < killed_at - 1.0 and stamp >= min(stored)}
    assert len(old) > 500 and old <= stored
    inspected = tool("drill_sim", "inspect", str(bag))
    assert "complete: yes" in inspected.stdout
    assert (bag / "killed_0.mcap.damaged").exists()
    if writer == "recorder":  # its publish times are the node's source timestamps, kept by the repair
        with (bag / "killed_0.mcap").open("rb") as stream:
            times = [(m.log_time, m.publish_time) for _, _, m in make_reader(stream).iter_messages()]
        assert all(0 < log - publish < 10 ** 9 for log, publish in times)


@pytest.mark.live
@pytest.mark.parametrize("delay", [0.9, 4.1])
def test_a_node_killed_at_any_moment_leaves_a_bag_that_repairs_and_resimulates(tmp_path, delay):
    """docs/node.md: after SIGKILL and repair the bag holds every sample the node published more than 0.6 s
    before the kill and re-runs bit for bit up to its end (bench/kills.py does 10 random moments). Every
    case kills late enough that some samples are that old (at factor 5, 500 a second of wall time)."""
    from kill_targets import kill_and_repair

    result = kill_and_repair(tmp_path, delay, f"killed_after_{delay}")
    assert result["older"] > 100 and result["kept"] >= result["older"]


# --- bad input ------------------------------------------------------------------------------
def truncated_copy(bag: Path, tmp_path: Path, fraction: float) -> Path:
    copy = tmp_path / f"cut_{int(fraction * 100)}"
    shutil.copytree(bag, copy)
    mcap = next(copy.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * fraction)])
    return copy


def unknown_type_bag(tmp_path: Path) -> Path:
    bag = tmp_path / "unknown"
    store = typestore()
    store.register(get_types_from_msg("float64 depth\nstring formation\n", "rig_msgs/msg/Formation"))
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/formation", "rig_msgs/msg/Formation", typestore=store)
        Formation = store.types["rig_msgs/msg/Formation"]
        writer.write(connection, 1, store.serialize_cdr(Formation(depth=1.0, formation="shale"),
                                                        "rig_msgs/msg/Formation"))
    return bag


# resimulate needs a whole simulator bag: what it says where play and inspect say something else
RESIMULATE_WORDS = {"truncated": "incomplete (", "unknown_type": "not a drill_sim simulator bag: no stored parameters",
                    "header_only": "truncated before its first topic"}


@pytest.mark.parametrize("case", ["missing", "empty_dir", "random_bytes", "header_only", "truncated",
                                  "unknown_type"])
def test_bad_bags_give_one_line_and_exit_2(case, short_bag, tmp_path):
    if case == "missing":
        path, words = tmp_path / "nowhere", "no such file or directory"
    elif case == "empty_dir":
        path, words = tmp_path / "empty", "not a bag: no .mcap file"
        path.mkdir()
    elif case == "random_bytes":
        path, words = tmp_path / "noise.mcap", "not an MCAP file"
        path.write_bytes(os.urandom(5000))
    elif case == "header_only":
        path, words = truncated_copy(short_bag, tmp_path, 0.0005), "truncated before its first topic"
    elif case == "truncated":
        path, words = truncated_copy(short_bag, tmp_path, 0.6), "incomplete"
    else:
        path, words = unknown_type_bag(tmp_path), "rig_msgs/msg/Formation is not installed here"
    commands = [["drill_sim_play", str(path)], ["drill_sim", "resimulate", str(path), "-o", str(tmp_path / "o")],
                ["drill_sim", "inspect", str(path)]]
    for command in commands:
        result = tool(*command)
        lines = [line for line in result.stderr.splitlines() if line.strip() and "published" not in line]
        usable = case == "truncated" and command[-2:] != ["-o", str(tmp_path / "o")] or (
            case == "unknown_type" and "inspect" in command)
        assert "Traceback" not in result.stderr, command
        if usable:
            assert result.returncode == 0, (command, result.stderr)
        else:
            assert result.returncode == 2, (command, result.stdout, result.stderr)
            expected = RESIMULATE_WORDS.get(case, words) if command[1] == "resimulate" else words
            assert len(lines) == 1 and expected in lines[0], (command, lines)


@pytest.mark.live
def test_play_and_inspect_use_what_a_truncated_bag_holds(node_bag, tmp_path):
    full = bag_messages(node_bag)
    cut = truncated_copy(node_bag, tmp_path, 0.5)  # through the data: some chunks whole, one cut
    inspected = tool("drill_sim", "inspect", str(cut))
    assert inspected.returncode == 0
    assert "complete: NO" in inspected.stdout
    count = int(next(line for line in inspected.stdout.splitlines() if line.startswith("messages:")).split()[1])
    assert 0 < count < sum(len(messages) for messages in full.values())
    with BagReader(cut) as reader:
        readable = [float64_value(data) for info, _, data in reader.messages() if info.topic == "/bit/rpm"]
    assert 0 < len(readable) < len(full["/bit/rpm"])
    assert readable == [float64_value(d) for _, d in full["/bit/rpm"][:len(readable)]]  # the start of the bag
    result, (rpm,) = play_to("truncated_client", {"/bit/rpm": Float64}, str(cut), "--rate", "8", "--delay", "4",
                             heard=lambda r: bool(r[0]) and r[0][-1][1].data == readable[-1])  # the newest is kept
    assert result.returncode == 0 and "incomplete" in result.stderr, result.stderr
    assert f"published {count} messages" in result.stderr  # all that inspect found readable, and no more
    # The client hears those messages in order. A Python client can miss a few (reliable, keep-last 10, at
    # 800 messages a second: one fresh-clone run lost the first four, before its first callback ran).
    received, remaining = [m.data for _, m in rpm], iter(readable)
    assert all(any(value == candidate for candidate in remaining) for value in received), received[:5]
    assert len(received) >= 0.9 * len(readable), (len(received), len(readable))
