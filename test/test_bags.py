"""Bags from `drill_sim simulate` are standard rosbag2/MCAP and hold exactly the in-memory run."""
from __future__ import annotations

import subprocess
import time
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import TYPESTORE, bag_messages, cli_env, config
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.reader import read_ros2_messages
from rosbags.rosbag2 import Reader

from drill_sim.bags import reader as reader_module
from drill_sim.bags import simulation_bag
from drill_sim.bags.reader import BagReader
from drill_sim.bags.simulation_bag import PARAMETERS_METADATA, SimulationBagWriter, decode_parameters
from drill_sim.bags.writer import BagWriter
from drill_sim.config import load_params, load_scenario
from drill_sim.model.lumped import RPM_TO_RAD_S
from drill_sim.model.scenario import RPM, Scenario
from drill_sim.model.simulation import Simulation
from drill_sim.topics import BAG_TOPICS, DIAGNOSTICS, FLOAT64, SAMPLE_TOPICS
from msg_adapters import cdr

DURATION = 40.0


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A `drill_sim simulate` bag of the rpm step, and the same run in memory."""
    bag = tmp_path_factory.mktemp("bags") / "rpm_step"
    result = subprocess.run(
        ["drill_sim", "simulate", "--params", str(config("default.yaml")), "--scenario",
         str(config("scenarios/rpm_step.yaml")), "--duration", str(DURATION), "-o", str(bag), "--quiet"],
        capture_output=True, text=True, env=cli_env(), timeout=120)
    assert result.returncode == 0, result.stderr
    params = load_params(config("default.yaml"))
    sim = Simulation(params)
    ws = sim.stepper.string.submerged_weight
    scenario = Scenario(load_scenario(config("scenarios/rpm_step.yaml"), params, ws), 60.0, 80000.0, ws)
    rows = sim.run(round(DURATION * sim.publish_rate), scenario)
    return bag, rows, sim, result.stdout


def test_summary_is_printed(simulated):
    """The printed numbers against the in-memory run, computed here from its samples."""
    import re

    bag, rows, _, stdout = simulated
    match = re.search(r"whole run: bit ([\d.]+) rpm, severity ([\d.]+), stick fraction ([\d.]+), ROP ([\d.]+) m/h, "
                      r"WOB ([\d.]+) kN, torque ([\d.]+) kN m", stdout)
    assert match, stdout
    omega = rows["angular_velocity"]
    expected = (np.mean(omega) * 60 / (2 * np.pi), (omega.max() - omega.min()) / (2 * np.mean(omega)),
                np.mean(rows["mode"] == 1), np.mean(rows["rate_of_penetration"]) * 3600,
                np.mean(rows["weight"]) / 1e3, np.mean(rows["torque"]) / 1e3)
    for printed, value, digits in zip(match.groups(), expected, (1, 2, 2, 1, 1, 2)):
        assert float(printed) == pytest.approx(value, abs=0.51 * 10 ** -digits)
    assert f"bag: {bag}" in stdout


def test_rosbags_reads_topics_types_counts_times_and_values(simulated):
    bag, rows, sim, _ = simulated
    with Reader(bag) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {t.in_namespace("/"): t.msgtype for t in BAG_TOPICS}
        counts = {c.topic: c.msgcount for c in reader.connections}
        for topic in SAMPLE_TOPICS:
            assert counts[topic.in_namespace("/")] == len(rows) == 4000
        torque, times, wrench_z, rpm_setpoints = [], [], [], []
        for connection, timestamp, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            if connection.topic == "/bit/torque":
                torque.append(msg.data)
                times.append(timestamp)
            elif connection.topic == "/bit/wrench":
                wrench_z.append((msg.wrench.force.z, msg.wrench.torque.z, msg.header.frame_id,
                                 msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec, timestamp))
            elif connection.topic == "/surface/rpm_setpoint":
                rpm_setpoints.append((timestamp, msg.data))
    assert times == [10_000_000 * (i + 1) for i in range(len(rows))]
    np.testing.assert_array_equal(torque, rows["torque"])
    force, moment, frames, stamps, logs = zip(*wrench_z)
    np.testing.assert_array_equal(force, rows["weight"])
    np.testing.assert_array_equal(moment, rows["torque"])
    assert set(frames) == {"bit"} and stamps == logs
    applied = [(round(s.time * 1e9), s.value) for s in sim.applied if s.kind == "rpm"]
    assert rpm_setpoints == applied
    assert rpm_setpoints[0][0] == 30_000_000_000 + 10_000_000 and rpm_setpoints[-1] == (35_000_000_000, 180.0)


def test_mcap_ros2_support_decodes_every_message(simulated):
    bag, rows, _, _ = simulated
    counts: dict[str, int] = {}
    rpm = []
    for message in read_ros2_messages(str(next(bag.glob("*.mcap")))):
        counts[message.channel.topic] = counts.get(message.channel.topic, 0) + 1
        if message.channel.topic == "/bit/rpm":
            rpm.append(message.ros_msg.data)
        if message.channel.topic == "/clock" and counts["/clock"] == 7:
            assert message.ros_msg.clock.sec == 0 and message.ros_msg.clock.nanosec == 70_000_000
    assert counts["/bit/twist"] == counts["/metrics/mse"] == len(rows)
    np.testing.assert_allclose(rpm, rows["angular_velocity"] / RPM_TO_RAD_S, rtol=1e-15)


def test_mcap_summary_qos_and_stored_parameters(simulated):
    bag, rows, _, _ = simulated
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("reliability: reliable" in c.metadata["offered_qos_profiles"] for c in summary.channels.values())
        assert summary.statistics.message_count == sum(1 for _ in reader.iter_messages())
        stored = {m.name: m.metadata for m in reader.iter_metadata()}
    params = decode_parameters(stored[PARAMETERS_METADATA])
    assert params == load_params(config("default.yaml"))


@pytest.mark.parametrize("msgtype", ["std_msgs/msg/Float64", "geometry_msgs/msg/WrenchStamped",
                                     "geometry_msgs/msg/TwistStamped", "rosgraph_msgs/msg/Clock"])
def test_cdr_templates_equal_rclpy_serialization(msgtype):
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    stamps = np.array([0, 1_234_567_891, 86_400 * 10 ** 9 + 5])
    a, b = np.array([1.5, -2.25e5, 3e-9]), np.array([-7.0, 0.0, 1e300])
    for i, stamp in enumerate(stamps):
        time_msg = Time(sec=int(stamp // 10 ** 9), nanosec=int(stamp % 10 ** 9))
        if msgtype.endswith("Float64"):
            ours, theirs = cdr.float64_batch(a)[i].tobytes(), serialize_message(Float64(data=float(a[i])))
            assert cdr.float64_cdr(float(a[i])) == theirs
        elif msgtype.endswith("Clock"):
            ours, theirs = cdr.clock_batch(stamps)[i].tobytes(), serialize_message(Clock(clock=time_msg))
        elif msgtype.endswith("WrenchStamped"):
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = time_msg, "bit"
            msg.wrench.force.z, msg.wrench.torque.z = float(a[i]), float(b[i])
            ours, theirs = cdr.stamped_z_batch(stamps, a, b)[i].tobytes(), serialize_message(msg)
        else:
            msg = TwistStamped()
            msg.header.stamp, msg.header.frame_id = time_msg, "bit"
            msg.twist.linear.z, msg.twist.angular.z = float(a[i]), float(b[i])
            ours, theirs = cdr.stamped_z_batch(stamps, a, b)[i].tobytes(), serialize_message(msg)
        assert ours == theirs


def test_the_node_encoder_gives_what_rclpy_serializes_and_the_bag_batch():
    """The node publishes one sample at a time through SampleEncoder: each topic's bytes are those of the
    rclpy message built from the sample as docs/interfaces.md describes the topic, and those of the bag's batch."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from drill_sim.model.simulation import SAMPLE_DTYPE

    rng = np.random.default_rng(3)
    rows = np.zeros(40, dtype=SAMPLE_DTYPE)
    for name in SAMPLE_DTYPE.names:
        rows[name] = rng.integers(0, 3, len(rows)) if name == "mode" else rng.normal(0.0, 1e4, len(rows))
    rows["time"] = np.arange(len(rows)) * 0.01 + rng.integers(0, 4, len(rows)) * 0.25e-9
    rows["time"][:2] = [0.0, 86_400.123456789]

    def expected(row) -> dict[str, bytes]:
        rpm = 60.0 / (2.0 * np.pi)
        plain = {"bit/torque": row["torque"], "bit/weight": row["weight"],
                 "bit/angular_velocity": row["angular_velocity"], "bit/rpm": row["angular_velocity"] * rpm,
                 "bit/depth_of_cut": row["depth_of_cut"], "bit/rate_of_penetration": row["rate_of_penetration"],
                 "bit/depth": row["depth"], "surface/torque": row["surface_torque"],
                 "surface/rpm": row["surface_speed"] * rpm, "surface/hook_load": row["hook_load"],
                 "bit/stick_slip_severity": row["severity"], "metrics/stick_fraction": row["stick_fraction"],
                 "metrics/mse": row["mse"], "surface/motor_torque": row["motor_torque"],
                 "surface/hook_velocity": row["hook_velocity"]}
        out = {name: serialize_message(Float64(data=float(value))) for name, value in plain.items()}
        stamp = int(np.rint(row["time"] * 1e9))
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = stamp // 10 ** 9, stamp % 10 ** 9
        wrench, twist = WrenchStamped(), TwistStamped()
        for msg in (wrench, twist):
            msg.header.stamp, msg.header.frame_id = clock.clock, "bit"
        wrench.wrench.force.z, wrench.wrench.torque.z = float(row["weight"]), float(row["torque"])
        twist.twist.linear.z, twist.twist.angular.z = float(row["rate_of_penetration"]), float(row["angular_velocity"])
        out.update({"bit/wrench": serialize_message(wrench), "bit/twist": serialize_message(twist),
                    "/clock": serialize_message(clock)})
        return out

    encoder = cdr.SampleEncoder(SAMPLE_DTYPE.names)
    # the node hands it the kernel's rows, a float per field, not records: the same bytes
    floats = np.column_stack([rows[name].astype(float) for name in SAMPLE_DTYPE.names])
    assert list(encoder.messages(floats)) == list(encoder.messages(rows))
    batch = [payload.tobytes() for payload in cdr.sample_payloads(rows)]
    for i, messages in enumerate(encoder.messages(rows)):
        assert len(messages) == len(SAMPLE_TOPICS)
        hand = expected(rows[i])
        for topic, data, payloads in zip(SAMPLE_TOPICS, messages, batch):
            size = len(payloads) // len(rows)
            assert data == payloads[i * size:(i + 1) * size], topic.name
            # rclpy's float64 of the rpm topics may round the product differently from our division
            if topic.name.endswith("rpm"):
                assert abs(cdr.float64_value(data) - cdr.float64_value(hand[topic.name])) <= 1e-12 * abs(
                    cdr.float64_value(hand[topic.name])), topic.name
            else:
                assert data == hand[topic.name], topic.name


def test_writer_flushes_at_least_once_a_second(tmp_path):
    writer = BagWriter(tmp_path / "flushing", flush_interval=1.0)
    channel = writer.add_topic("/x", FLOAT64)
    for i in range(10):
        writer.write(channel, i, cdr.float64_cdr(float(i)))
    time.sleep(1.1)
    writer.write(channel, 10, cdr.float64_cdr(10.0))
    # Not closed, as if the process had been killed: the disk already holds every message.
    with BagReader(writer.mcap_path) as reader:
        values = [cdr.float64_value(data) for _, _, data in reader.messages()]
        assert not reader.complete
    assert values == [float(i) for i in range(11)]
    writer.close()
    with Reader(tmp_path / "flushing") as reader:
        assert reader.message_count == 11


def test_chunks_written_by_the_chunk_thread_keep_their_order_and_indexes(tmp_path):
    """Tiny chunks whose compression takes an uneven time, so that several wait for the chunk thread at
    once: an independent reader sees every message once, in file order (the chunk indexes as written)."""
    with BagWriter(tmp_path / "many", chunk_size=200) as writer:
        compress, delays = writer._compress, iter(np.random.default_rng(3).uniform(0.0, 0.002, 10_000))
        writer._compress = lambda data: (time.sleep(next(delays)), compress(data))[1]
        channels = [writer.add_topic(f"/x{k}", FLOAT64) for k in range(3)]
        for i in range(3000):
            writer.write(channels[i % 3], i, cdr.float64_cdr(float(i)))
    path = tmp_path / "many" / "many_0.mcap"
    with path.open("rb") as stream:
        in_file_order = [(record.channel_id, record.log_time, cdr.float64_value(record.data))
                         for record in StreamReader(stream).records if isinstance(record, Message)]
    with path.open("rb") as stream:
        reader = make_reader(stream)
        chunks = len(reader.get_summary().chunk_indexes)
        indexed = [(channel.id, message.log_time, cdr.float64_value(message.data))
                   for _, channel, message in reader.iter_messages()]
    expected = [(channels[i % 3], i, float(i)) for i in range(3000)]
    assert chunks > 100 and in_file_order == expected and indexed == expected


def test_the_reader_gives_mcaps_log_time_order_and_only_the_topics_asked_for(tmp_path, monkeypatch):
    """Small chunks whose log times overlap (messages written up to 0.3 s out of order, as a node's tick
    spans) and a topic in only a few chunks: BagReader gives every message in mcap's own log-time order
    (its ordered reader, equal times in file order), and with ``topics`` exactly those of them."""
    rng = np.random.default_rng(7)
    times = np.arange(4000) * 10_000_000 + rng.integers(0, 30, 4000) * 10_000_000
    with BagWriter(tmp_path / "overlap", chunk_size=500) as writer:
        channels = [writer.add_topic(f"/x{k}", FLOAT64) for k in range(3)]
        for i, log_time in enumerate(times.tolist()):
            writer.write(channels[2 if i % 500 == 0 else i % 2], log_time, cdr.float64_cdr(float(i)))
    with (tmp_path / "overlap" / "overlap_0.mcap").open("rb") as stream:
        reader = make_reader(stream)
        chunks = reader.get_summary().chunk_indexes
        expected = [(channel.topic, message.log_time, cdr.float64_value(message.data))
                    for _, channel, message in reader.iter_messages(log_time_order=True)]
    holding_x2 = [c for c in chunks if channels[2] in c.message_index_offsets]
    assert len(chunks) > 100 and 0 < len(holding_x2) <= 8
    with BagReader(tmp_path / "overlap") as bag:
        read = [(info.topic, log_time, cdr.float64_value(data)) for info, log_time, data in bag.messages()]
        some = [(info.topic, log_time, cdr.float64_value(data)) for info, log_time, data in bag.messages(["/x2", "/x0"])]
        parsed = []
        chunk_messages = reader_module._chunk_messages
        monkeypatch.setattr(reader_module, "_chunk_messages", lambda *a: parsed.append(1) or chunk_messages(*a))
        rare = [(info.topic, log_time, cdr.float64_value(data)) for info, log_time, data in bag.messages({"/x2"})]
        assert bag.complete and len(parsed) == len(holding_x2)  # the other chunks are not decompressed
    assert read == expected
    assert some == [m for m in expected if m[0] in ("/x2", "/x0")] and len(some) > 1900
    assert rare == [m for m in expected if m[0] == "/x2"] and len(rare) == 8


def test_the_columns_are_the_messages_a_topic_at_a_time(tmp_path):
    """BagReader.columns (the chunks read through their message indexes, with numpy) against timed_messages
    (record by record, merged by log time): each topic's log times, publish times and data, in the same order, for
    small overlapping chunks with equal log times (file order then) and messages of two sizes on one topic, a bag
    split by duration, mcap's own writer with and without message indexes, lz4 chunks, and a copy cut short (the
    last three read record by record)."""
    from mcap.writer import CompressionType, IndexType
    from mcap.writer import Writer as McapWriter

    rng = np.random.default_rng(11)
    times = np.arange(3000) * 10_000_000 + rng.integers(0, 30, 3000) * 10_000_000  # many equal times
    with BagWriter(tmp_path / "overlap", chunk_size=700) as writer:
        channels = [writer.add_topic(f"/x{k}", FLOAT64) for k in range(2)]
        channels.append(writer.add_topic("/text", "std_msgs/msg/String"))
        for i, log_time in enumerate(times.tolist()):
            if i % 7 == 0:
                writer.write(channels[2], log_time, cdr.string_cdr("a" * (i % 3)), publish_time=log_time + i)
            else:
                writer.write(channels[i % 2], log_time, cdr.float64_cdr(float(i)), publish_time=log_time + 2 * i)
    with BagWriter(tmp_path / "split", max_bag_duration=int(7e9)) as writer:
        channel = writer.add_topic("/x", FLOAT64)
        for i, log_time in enumerate(times.tolist()):
            writer.write(channel, log_time, cdr.float64_cdr(float(i)))

    def by_mcap(name: str, **options) -> None:
        (tmp_path / name).mkdir()
        with (tmp_path / name / f"{name}_0.mcap").open("wb") as stream:
            writer = McapWriter(stream, chunk_size=2000, **options)
            writer.start("ros2", "test")
            schema = writer.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data")
            ids = [writer.register_channel(f"/y{k}", "cdr", schema) for k in range(3)]
            for i, log_time in enumerate(times.tolist()):
                writer.add_message(ids[i % 3], log_time, cdr.float64_cdr(float(i)), log_time, sequence=i)
            writer.finish()

    by_mcap("indexed")
    by_mcap("unindexed", index_types=IndexType.NONE)
    by_mcap("lz4", compression=CompressionType.LZ4)
    whole = next((tmp_path / "overlap").glob("*.mcap")).read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "cut_0.mcap").write_bytes(whole[: len(whole) * 2 // 3])
    bags = {"overlap": True, "split": True, "indexed": True, "unindexed": False, "lz4": False, "cut": False}
    for name, fast in bags.items():
        with BagReader(tmp_path / name) as bag:
            assert [part.columns() is not None for part in bag._parts] == [fast] * len(bag.files), name
            expected: dict[str, list] = {}
            for info, log_time, publish_time, data in bag.timed_messages():
                expected.setdefault(info.topic, []).append((log_time, publish_time, data))
        with BagReader(tmp_path / name) as bag:
            columns = bag.columns()
            complete, problem = bag.complete, bag.problem
        got = {topic: list(zip(c.log_time.tolist(), c.publish_time.tolist(), c.messages))
               for topic, c in columns.items()}
        assert got == expected and sum(map(len, got.values())) > 900, name
        assert (complete, bool(problem)) == (name != "cut", name == "cut")
        assert all(c.info.count == len(got[topic]) for topic, c in columns.items())
        if name == "overlap":
            assert isinstance(columns["/x0"].data, np.ndarray) and isinstance(columns["/text"].data, list)  # two sizes


def test_a_failure_in_the_chunk_thread_is_raised_in_the_writer(tmp_path):
    writer = BagWriter(tmp_path / "failing", chunk_size=100)
    channel = writer.add_topic("/x", FLOAT64)

    def full_disk(data):
        raise OSError(28, "No space left on device")

    writer._compress = full_disk
    with pytest.raises(OSError, match="No space left"):
        for i in range(100):
            writer.write(channel, i, cdr.float64_cdr(float(i)))
        writer.flush()


def test_samples_written_in_batches_are_the_samples_written_each_tick(tmp_path, monkeypatch):
    """The node's recorder (batch_period): the same messages as one write a tick, none waiting longer
    than the period, and a diagnostics message after every sample stamped before it in the file."""
    params = load_params(config("default_distributed.yaml"))  # with string profiles, 10 a second
    sim = Simulation(params)
    ticks = []
    for tick in range(400):
        if tick == 57:
            sim.apply(RPM, 90.0)
        if tick == 59:  # in the same batch as the rpm
            sim.apply("rock.intrinsic_specific_energy", 80e6)
        samples = sim.run(1)
        ticks.append((samples, sim.applied, sim.take_profiles()))
        sim.applied = []
    diagnostics_after = 250  # a diagnostics message once tick 250 is written, stamped at that sample
    stamp = round(float(ticks[diagnostics_after][0]["time"][0]) * 1e9)
    wall = [0.0]
    monkeypatch.setattr(simulation_bag, "time", SimpleNamespace(monotonic=lambda: wall[0]))

    def record(name: str, batch_period: float) -> list[int]:
        """Each tick 1/64 s of wall time (exact in binary); how many messages the MCAP writer held after each."""
        handed = []
        with SimulationBagWriter(tmp_path / name, params, batch_period=batch_period) as bag:
            for tick, (samples, applied, profiles) in enumerate(ticks):
                wall[0] = tick / 64
                bag.write(samples, applied)
                bag.write_profiles(profiles)
                if tick == diagnostics_after:
                    bag.write_message(DIAGNOSTICS, "/", stamp, b"\x00\x01\x00\x00")
                handed.append(bag.bag.message_count)
        return handed

    each_tick, batched = record("each_tick", 0.0), record("batched", 8 / 64)
    per_tick = len(SAMPLE_TOPICS)
    assert each_tick[:3] == [per_tick, 2 * per_tick, 3 * per_tick]
    # batched: the first eight ticks wait and go with the ninth; no sample waits 8 ticks or more
    assert batched[:9] == [0] * 8 + [9 * per_tick]
    assert all(batched[tick] >= (tick - 7) * per_tick for tick in range(len(ticks)))

    recorded = bag_messages(tmp_path / "batched")
    assert recorded == bag_messages(tmp_path / "each_tick") and len(recorded["/string/torque_profile"]) == 40
    path = next((tmp_path / "batched").glob("*.mcap"))
    with path.open("rb") as stream:
        channels = {channel.id: channel.topic for channel in make_reader(stream).get_summary().channels.values()}
    with path.open("rb") as stream:
        in_file_order = [(channels[record.channel_id], record.log_time) for record in StreamReader(stream).records
                         if isinstance(record, Message)]
    where = in_file_order.index((DIAGNOSTICS.name, stamp))
    clocks = [log_time for topic, log_time in in_file_order if topic == "/clock"]
    assert [log_time for topic, log_time in in_file_order[:where] if topic == "/clock"] == [
        t for t in clocks if t <= stamp]


def test_a_ramps_setpoints_go_in_with_their_samples_and_cost_no_packed_write_each(tmp_path, monkeypatch):
    """rpm_step's ramp (a setpoint every sample over 30-35 s) with the typical rig's read-outs, handed over in one
    batch, into a bag split every 33.3 s (inside the ramp): the messages of the node's way, a tick at a time (one
    sample, its read-outs, what was applied after it), each in the file its log time falls in, and a setpoint
    after every message of the sample stamped at its time. The packed writes are as many as without the
    setpoints (one stretch of samples a setpoint made 500 more)."""
    params = load_params([config("default.yaml"), config("sensors/typical_land_rig.yaml")],
                         ["record.max_bag_duration=33.3"])

    def run(ticks: int) -> list[tuple[np.ndarray, list, object]]:
        sim = Simulation(params, measure=True)
        ws = sim.stepper.string.submerged_weight
        scenario = Scenario(load_scenario(config("scenarios/rpm_step.yaml"), params, ws), 60.0, 80000.0, ws)
        blocks = []
        for _ in range(ticks):
            rows = sim.run(4000 // ticks, scenario)
            blocks.append((rows, sim.applied, sim.take_measurements()))
            sim.applied = []
        return blocks

    packed = []
    write_fixed = BagWriter.write_fixed
    monkeypatch.setattr(BagWriter, "write_fixed",
                        lambda self, *a: packed.append(self.path.name) or write_fixed(self, *a))

    def write(name: str, blocks: list, with_setpoints: bool = True) -> list[list[tuple[str, int, bytes]]]:
        """Each file's messages in mcap's log-time order."""
        with SimulationBagWriter(tmp_path / name, params) as bag:
            for rows, applied, measured in blocks:
                bag.write(rows, applied if with_setpoints else [], measured)
        files = []
        for path in sorted((tmp_path / name).glob("*.mcap")):
            with path.open("rb") as stream:
                files.append([(c.topic, m.log_time, m.data)
                              for _, c, m in make_reader(stream).iter_messages(log_time_order=True)])
        return files

    batch = run(1)
    ramp = [setpoint.time for setpoint in batch[0][1] if setpoint.kind == RPM]
    assert len(ramp) == 500 and 30.0 <= ramp[0] < ramp[-1] <= 35.0 and len(batch[0][2]) > 1000
    files, each_tick = write("batch", batch), write("ticks", run(4000))
    packed_with = packed.count("batch")
    write("without", batch, with_setpoints=False)
    assert packed_with == packed.count("without") < 20
    assert sorted(m for f in files for m in f) == sorted(m for f in each_tick for m in f)
    duration = round(33.3e9)
    assert len(files) == 2 and files[1][0][1] >= files[0][0][1] + duration
    setpoints_in = []
    for messages in files:
        times = [log_time for _, log_time, _ in messages]
        assert max(times) < min(times) + duration
        setpoints = [i for i, (topic, _, _) in enumerate(messages) if topic == "/surface/rpm_setpoint"]
        for i in setpoints:
            sample = [j for j, (topic, log_time, _) in enumerate(messages)
                      if log_time == messages[i][1] and topic != "/surface/rpm_setpoint"]
            assert len(sample) >= len(SAMPLE_TOPICS) and max(sample) < i  # its topics, and read-outs if any
        setpoints_in.append(len(setpoints))
    split = files[0][0][1] + duration
    assert setpoints_in == [sum(round(t * 1e9) < split for t in ramp), sum(round(t * 1e9) >= split for t in ramp)]
    assert 0 not in setpoints_in


def test_an_existing_output_is_refused(tmp_path):
    from drill_sim.bags.errors import BagError

    (tmp_path / "taken").mkdir()
    with pytest.raises(BagError, match="taken: already exists"):
        BagWriter(tmp_path / "taken")
