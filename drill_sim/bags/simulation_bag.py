"""The simulator's bag: every output topic, the applied setpoints and the resolved parameters.

``resimulate`` needs nothing else to reproduce a run bit for bit: the parameters
fix dt and the initial state, and each setpoint's log time names the step from
which it applied.
"""
from __future__ import annotations

import json
import struct
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from drill_sim.model import kernel
from drill_sim.model.lumped import bit_rock_from
from drill_sim.model.parameters import Value, defaults
from drill_sim.model.scenario import (
    BLOCK_VELOCITY,
    CHOICE_PARAMETERS,
    FLOW,
    HOOK_LOAD,
    ROP,
    RPM,
    TORQUE,
    WOB,
    choice_index,
    choice_name,
)
from drill_sim.model.sensors import Measurements, channel_names
from drill_sim.model.simulation import (
    SAMPLE_DTYPE,
    AppliedSetpoint,
    Simulation,
)
from drill_sim.topics import (
    BIT_FRAME,
    BIT_RPM,
    BIT_TORQUE,
    BLOCK_VELOCITY_SETPOINT,
    CLOCK,
    DRAWWORKS_TOPICS,
    FLOW_RATE_SETPOINT,
    HOOK_LOAD_SETPOINT,
    PARAMETER_CHANGES,
    PROFILE_TOPICS,
    PUMP_TOPICS,
    ROP_SETPOINT,
    RPM_SETPOINT,
    NORMAL_FORCE_PROFILE,
    SPEED_PROFILE,
    TORQUE_PROFILE,
    TORQUE_SETPOINT,
    WOB_SETPOINT,
    FLOAT64,
    MEASURED_PREFIX,
    Topic,
    measured_topic,
    sample_topics,
)
from msg_adapters.cdr import (
    BOOL_FIELDS,
    FLOAT64_FIELDS,
    STAMPED_FIELDS,
    bool_values,
    fixed_rows,
    float64_batch,
    float64_cdr,
    float64_value,
    float64_values,
    multi_array_batch,
    multi_array_values,
    sample_payloads,
    stamped_vectors_dtype,
    stamps_ns,
    string_cdr,
    string_value,
)

from .errors import BagError
from .reader import BagReader
from .writer import BagWriter

PARAMETERS_METADATA = "drill_sim.parameters"
# Setpoints the bag keeps on their own topics; every other applied kind (rock, controllers, the machines' limits, the
# slips, a tare) goes on the parameter-change topic as "name=value". The machines' are there only where they are
# modelled.
SETPOINT_TOPICS = {RPM: RPM_SETPOINT, WOB: WOB_SETPOINT, HOOK_LOAD: HOOK_LOAD_SETPOINT, TORQUE: TORQUE_SETPOINT}
MACHINE_SETPOINT_TOPICS = {BLOCK_VELOCITY: BLOCK_VELOCITY_SETPOINT, ROP: ROP_SETPOINT, FLOW: FLOW_RATE_SETPOINT}
ALL_SETPOINT_TOPICS = {**SETPOINT_TOPICS, **MACHINE_SETPOINT_TOPICS}


def setpoint_topics(params: Mapping[str, Value]) -> dict[str, Topic]:
    """The setpoint kinds a run with ``params`` keeps on topics of their own."""
    modelled = {BLOCK_VELOCITY: params.get("hoist.model") == "drawworks", ROP: params.get("hoist.model") == "drawworks",
                FLOW: params.get("pumps.model") == "hydraulics"}
    return {**SETPOINT_TOPICS, **{kind: topic for kind, topic in MACHINE_SETPOINT_TOPICS.items() if modelled[kind]}}


def parameter_change_text(kind: str, value: float) -> str:
    """A runtime parameter change as the bag's string message: "name=value", a controller by its name."""
    return f"{kind}={choice_name(kind, value)}" if kind in CHOICE_PARAMETERS else f"{kind}={value!r}"


def parameter_change_value(name: str, text: str) -> float:
    """The value ``Simulation.apply`` takes for a "name=value" message of the bag."""
    return choice_index(name, text) if name in CHOICE_PARAMETERS else float(text)


def encode_parameters(params: Mapping[str, Value]) -> dict[str, str]:
    """Each value as JSON, which keeps floats exact (repr) and types apart."""
    return {name: json.dumps(value) for name, value in params.items()}


def decode_parameters(data: Mapping[str, str]) -> dict[str, Value]:
    """The stored values, lists (the survey) back as the tuples the table makes of them."""
    values = {name: json.loads(text) for name, text in data.items()}
    return {name: tuple(value) if isinstance(value, list) else value for name, value in values.items()}


def stored_parameters(reader: BagReader) -> dict[str, Value]:
    """The parameters a simulator bag stores ({} for other bags); damaged ones are a BagError."""
    try:
        return decode_parameters(reader.metadata.get(PARAMETERS_METADATA, {}))
    except ValueError:
        raise BagError(reader.path, "the stored parameters are damaged (not JSON)") from None


PROFILE_LABEL = ("depth_from_top_0_to_", "_m_evenly_spaced")  # around the pipe length in m


def profile_label(params: Mapping[str, Value]) -> str:
    """The dimension label of the string profiles: where along the pipe the points lie."""
    prefix, suffix = PROFILE_LABEL
    return f"{prefix}{float(params['string.pipe_length']):g}{suffix}"


def profile_length(label: str) -> float | None:
    """The pipe length (m) a ``profile_label`` names, or None for any other label."""
    prefix, suffix = PROFILE_LABEL
    if not (label.startswith(prefix) and label.endswith(suffix)):
        return None
    try:
        return float(label[len(prefix):-len(suffix)])
    except ValueError:
        return None


class SimulationBagWriter:
    """A BagWriter set up with the simulator's topics, in ``namespace``.

    With a ``batch_period`` (wall s) samples, setpoints and profiles wait up to that long and go to
    the MCAP writer together: packing ten rows costs about what packing one does, and the node
    records one sample a tick (at 100 Hz, one row at a time was 2-3 % of a core). The wait adds to
    the writer's flush interval; both together stay inside docs/recordings.md's one second.
    """

    def __init__(self, path: str | Path, params: Mapping[str, Value], namespace: str = "/",
                 batch_period: float = 0.0) -> None:
        self.bag = BagWriter(path, max_bag_size=int(params.get("record.max_bag_size", 0)),
                             max_bag_duration=float(params.get("record.max_bag_duration", 0.0)))
        self.topics = sample_topics(params)
        self.sample_channels = [self.bag.add_topic(t.in_namespace(namespace), t.msgtype) for t in self.topics]
        self.setpoint_channels = {kind: self.bag.add_topic(t.in_namespace(namespace), t.msgtype)
                                  for kind, t in setpoint_topics(params).items()}
        self.parameter_channel = self.bag.add_topic(PARAMETER_CHANGES.in_namespace(namespace), PARAMETER_CHANGES.msgtype)
        self.measured_topics = [measured_topic(channel) for channel in channel_names(params)]
        self.measured_channels = np.array([self.bag.add_topic(t.in_namespace(namespace), t.msgtype)
                                           for t in self.measured_topics], dtype=np.int64)
        self.bag.add_metadata(PARAMETERS_METADATA, encode_parameters(params))
        self.extra_channels: dict[str, int] = {}
        self.profile_channels: list[int] = []
        self.profile_label = ""
        if params.get("string.model") == "distributed":
            self.profile_channels = [self.bag.add_topic(t.in_namespace(namespace), t.msgtype) for t in PROFILE_TOPICS]
            self.profile_label = profile_label(params)
        self.bag.flush()  # the parameters reach the disk first: a bag killed at once still resimulates
        self.batch_period = batch_period
        self._waiting_since: float | None = None
        self._samples: list[np.ndarray] = []
        self._applied: list[AppliedSetpoint] = []
        self._measured: list[Measurements] = []
        self._profiles: list[tuple[float, np.ndarray]] = []

    @property
    def path(self) -> Path:
        return self.bag.path

    def write(self, samples: np.ndarray, applied: Iterable[AppliedSetpoint] = (),
              measured: Measurements | None = None) -> None:
        """Samples, the setpoints applied and the sensors' read-outs since the last call (in the batch period, or
        now)."""
        self._samples.append(samples)
        self._applied.extend(applied)
        if measured is not None and len(measured):
            self._measured.append(measured)
        self._write_if_due()

    def write_profiles(self, profiles: Sequence[tuple[float, np.ndarray]]) -> None:
        """String profiles (time, one row per PROFILE_TOPICS x points) of the distributed string."""
        if self.profile_channels:
            self._profiles.extend(profiles)
        self._write_if_due()

    def write_waiting(self) -> None:
        """What waits for its batch, to the MCAP writer now: samples and setpoints, then profiles."""
        self._waiting_since = None
        if self._samples:  # setpoints come with the samples of their tick
            samples = self._samples[0] if len(self._samples) == 1 else np.concatenate(self._samples)
            self._write_rows(samples, self._applied, Measurements.joined(self._measured))
            self._samples, self._applied, self._measured = [], [], []
        if self._profiles:
            self._write_profile_rows(self._profiles)
            self._profiles = []

    def _write_if_due(self) -> None:
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = now
        if now - self._waiting_since >= self.batch_period:
            self.write_waiting()

    def _write_rows(self, samples: np.ndarray, applied: Iterable[AppliedSetpoint], measured: Measurements) -> None:
        """The samples, read-outs and setpoints of a batch, each kind in one go per file of a split bag: the
        samples first, then their read-outs, then the setpoints applied among them. A chunk need not be in
        log-time order: every reader here and rosbags sort it, equal times in file order, so a sample stamped
        t and its read-outs still come before a setpoint applied at t. (Writing each setpoint between the samples
        around it made a scenario's ramp, a setpoint a sample, ten times slower to write; cutting at every
        read-out, 14.)
        Each message goes into the file its log time falls in, as it would written on its own."""
        times, applied = samples["time"], list(applied)
        done, written, given = 0, 0, 0
        while done < len(samples):  # a bag split by duration: one stretch of samples per file
            split = self.bag.split_time(int(stamps_ns(times[done])))
            cut = len(samples) if split is None else min(len(samples), max(done + 1, int(np.searchsorted(
                stamps_ns(times[done:]), split)) + done))
            self._write_samples(samples[done:cut])
            until = int(np.searchsorted(measured.time, times[cut - 1], side="right"))
            self._write_readouts(measured, written, until)
            upto = given
            while upto < len(applied) and (split is None or int(stamps_ns(applied[upto].time)) < split):
                upto += 1
            self._write_setpoints(applied[given:upto])
            done, written, given = cut, max(written, until), upto
        self._write_readouts(measured, written, len(measured))  # any later than every sample given (none: each
        # read-out is at a sample)
        self._write_setpoints(applied[given:])  # with no sample in the batch

    def _write_setpoints(self, applied: Sequence[AppliedSetpoint]) -> None:
        for setpoint in applied:
            log_time = int(stamps_ns(setpoint.time))
            if setpoint.kind in self.setpoint_channels:
                self.bag.write(self.setpoint_channels[setpoint.kind], log_time, float64_cdr(setpoint.value))
            else:
                self.bag.write(self.parameter_channel, log_time, string_cdr(parameter_change_text(setpoint.kind,
                                                                                                  setpoint.value)))

    def _write_readouts(self, measured: Measurements, start: int, stop: int) -> None:
        """Read-outs ``start``..``stop`` of ``measured``: one batch for the channels read at the same times (the
        sensors of one rate, a telemetry frame's six values), as a batch costs about what one message does."""
        if stop <= start:
            return
        channel = measured.channel[start:stop]
        stamps = stamps_ns(measured.time[start:stop])
        values = measured.value[start:stop]
        groups: dict[bytes, list[int]] = {}  # the channels' read-out times -> the channels read at them
        for index in np.unique(channel).tolist():
            groups.setdefault(stamps[channel == index].tobytes(), []).append(index)
        for indices in groups.values():
            times = stamps[channel == indices[0]]
            self.bag.write_fixed(times, [int(self.measured_channels[index]) for index in indices],
                                 [float64_batch(values[channel == index]) for index in indices])

    def _write_profile_rows(self, profiles: Sequence[tuple[float, np.ndarray]]) -> None:
        times = np.array([stamp for stamp, _ in profiles])
        values = np.stack([profile for _, profile in profiles])
        self.bag.write_fixed(stamps_ns(times), self.profile_channels,
                             [multi_array_batch(self.profile_label, values[:, row]) for row in range(len(self.profile_channels))])

    def write_message(self, topic: Topic, namespace: str, log_time: int, data: bytes) -> None:
        """Any other message the node publishes (its diagnostics), on a channel made on first use;
        what waits for its batch goes first, so that the file stays in log-time order."""
        self.write_waiting()
        name = topic.in_namespace(namespace)
        if name not in self.extra_channels:
            self.extra_channels[name] = self.bag.add_topic(name, topic.msgtype)
        self.bag.write(self.extra_channels[name], log_time, data)

    def _write_samples(self, samples: np.ndarray) -> None:
        if len(samples):
            self.bag.write_fixed(stamps_ns(samples["time"]), self.sample_channels, sample_payloads(samples, self.topics))

    def close(self) -> None:
        self.write_waiting()
        self.bag.close()

    def __enter__(self) -> SimulationBagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class RecordedRun:
    """What a simulator bag says about its run: enough to run it again."""

    params: dict[str, Value]
    setpoints: list[AppliedSetpoint]
    samples: int
    namespace: str


def _torque_topic(reader: BagReader) -> tuple[str, str]:
    """The bag's bit/torque topic and the namespace it sits in (how a simulator bag is recognised)."""
    topics = [t.topic for t in reader.topics.values() if t.topic.endswith("/" + BIT_TORQUE.name)]
    if not topics:
        raise BagError(reader.path, f"not a drill_sim simulator bag: no {BIT_TORQUE.name} topic")
    return topics[0], topics[0][: -len(BIT_TORQUE.name) - 1] or "/"


def require_complete(reader: BagReader) -> None:
    """What a damaged bag lacks is said before what it is not: a cut simulator bag needs repair."""
    if not reader.complete:
        raise BagError(reader.path, f"incomplete ({reader.problem}); run 'drill_sim repair' on it first")


def read_run(path: str | Path) -> RecordedRun:
    """Parameters, applied setpoints (with their steps) and the sample count of a whole simulator bag. Only the
    setpoint and parameter-change topics are read; the samples are counted in the summary's statistics (or read
    where a bag has none)."""
    with BagReader(path) as reader:
        suffixes = {"/" + t.name: kind for kind, t in ALL_SETPOINT_TOPICS.items()}
        counts = {t.topic: t.count for t in reader.topics.values() if t.topic.endswith("/" + BIT_TORQUE.name)}
        read = {t.topic for t in reader.topics.values()
                if t.topic.endswith(("/" + PARAMETER_CHANGES.name, *suffixes))
                or (t.topic in counts and not counts[t.topic])}
        logged = []  # (topic, log time, kind, value); the namespace is known once the topics are
        for info, log_time, data in reader.messages(read):
            if info.topic.endswith("/" + BIT_TORQUE.name):
                counts[info.topic] = counts.get(info.topic, 0) + 1
            elif info.topic.endswith("/" + PARAMETER_CHANGES.name):
                name, _, value = string_value(data).partition("=")
                try:
                    logged.append((info.topic, log_time, name, parameter_change_value(name, value)))
                except ValueError:
                    raise BagError(reader.path, f"a damaged parameter change {name}={value:.40}") from None
            else:
                kind = next((k for suffix, k in suffixes.items() if info.topic.endswith(suffix)), None)
                if kind is not None:
                    logged.append((info.topic, log_time, kind, float64_value(data)))
        require_complete(reader)
        if PARAMETERS_METADATA not in reader.metadata:
            raise BagError(reader.path, "not a drill_sim simulator bag: no stored parameters")
        params = stored_parameters(reader)
        torque_topic, namespace = _torque_topic(reader)
    wanted = {t.in_namespace(namespace) for t in (*ALL_SETPOINT_TOPICS.values(), PARAMETER_CHANGES)}
    logged = [(log_time, kind, value) for topic, log_time, kind, value in logged if topic in wanted]
    samples = counts.get(torque_topic, 0)
    dt = Simulation(params).stepper.dt
    setpoints = [AppliedSetpoint(round(log_time * 1e-9 / dt), log_time * 1e-9, kind, value)
                 for log_time, kind, value in logged]
    return RecordedRun(params, setpoints, samples, namespace)


PROFILE_QUANTITIES = {TORQUE_PROFILE: "torque", SPEED_PROFILE: "speed", NORMAL_FORCE_PROFILE: "normal_force"}


@dataclass
class StringProfiles:
    """The distributed string along the pipe over time, as a bag holds it: each quantity time x depth, on the
    times of the torque profiles; a quantity the bag does not hold (or not at those times) is None."""

    time: np.ndarray                   # s, simulated
    depth: np.ndarray                  # m from the top, the points of each profile
    torque: np.ndarray                 # N m
    speed: np.ndarray | None = None    # rad/s
    normal_force: np.ndarray | None = None  # N/m, on the wall


@dataclass
class RecordedSamples:
    """The output samples found in a bag, on the simulated-time axis, and what was not there."""

    rows: np.ndarray                 # SAMPLE_DTYPE; a missing column is NaN
    params: dict[str, Value]         # stored parameters over the defaults
    missing: list[str]               # SAMPLE_DTYPE fields no topic of the bag gave
    profile_messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict, repr=False)  # quantity ->
    # (log time, CDR)
    clock: list[tuple[int, int]] = field(default_factory=list, repr=False)  # (log time, stamp) of /clock
    measured: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # measured/* topic (relative)
    # -> (simulated s, value) of each read-out
    unplaced: list[str] = field(default_factory=list)  # SAMPLE_DTYPE fields whose topic is in the bag but none of
    # whose messages can be put on a sample: no publish times, not logged at simulated time

    def measured_at(self, topic: str, times: np.ndarray) -> np.ndarray | None:
        """A measured topic held between its read-outs, at ``times`` (as a rig's screen shows it): the last
        read-out at or before each time, NaN before the first; None when the bag does not hold the topic."""
        if topic not in self.measured:
            return None
        at, values = self.measured[topic]
        index = np.searchsorted(at, np.asarray(times) + 1e-9, side="right") - 1
        return np.where(index >= 0, values[np.maximum(index, 0)], np.nan)

    @cached_property
    def profiles(self) -> StringProfiles | None:
        """The string/*_profile topics (distributed string) on simulated time, None without a torque profile;
        decoded on first use, as only the string panels of a plot need them (~10 us a message)."""
        return string_profiles(self.profile_messages, self.clock, self.params)


def _clock_value(data: bytes) -> int:
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def clock_stamps(messages: Sequence[bytes]) -> np.ndarray:
    """The time (ns) of each rosgraph_msgs/Clock."""
    rows = fixed_rows(messages)
    if rows is None or rows.shape[1] < 12:
        return np.array([_clock_value(message) for message in messages], dtype=np.int64)
    return (rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000
            + rows[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64))


def place_by_log_time(sample_log: np.ndarray, message_log: np.ndarray) -> np.ndarray:
    """The sample index of each message of an unstamped topic in a bag without publish times, or -1 for all.

    A bag written at simulated time (simulate's, the node's) logs each message at its sample's own time:
    where every message is so, that sample is the message's. A recorder's bag without publish times (an
    older recorder's, publish time = log time) holds only when each message arrived, and a recorder takes
    each topic a few ms late and not by the same amount, so nothing there tells a message's sample: its
    topic is left out, never placed a sample off (lining topics up by the gaps between their messages did
    that to a whole run in the suite: the recorder's own stalls, logged on every topic at the same wall
    time, matched best one sample away).
    """
    exact = np.searchsorted(sample_log, message_log)
    if len(message_log) and exact[-1] < len(sample_log) and np.array_equal(sample_log[exact], message_log) \
            and np.all(np.diff(exact) > 0):
        return exact.astype(np.int64)
    return np.full(len(message_log), -1, dtype=np.int64)


# a stamped message: its publish time, its sample's number (simulated time x rate) and topic position
PUBLISHED = np.dtype([("publish", "<i8"), ("sample", "<i8"), ("position", "<i8")])


def place_by_publish_time(stamped: np.ndarray, publish: np.ndarray, position: int) -> np.ndarray:
    """The sample number of each message of an unstamped topic from its publish time (the publisher's
    DDS source timestamp, as drill_sim_record and rosbag2 store it), or -1 where it cannot be told.

    The node publishes each sample's topics in one burst, in the order of SAMPLE_TOPICS (``position``),
    so a message lies between the stamped messages (``stamped``: PUBLISHED rows in publish order)
    published just before and just after it. After one of sample k at an earlier position it is of
    sample k or later, after a later position of k + 1 or later; before one of sample m at a later
    position it is of m or earlier, before an earlier position of m - 1 or earlier. Where the bounds
    meet, the sample is known, whatever the recorder lost or took late in a backlog; where they do
    not (every stamped message of its sample lost, an exact tie of publish times), it is left out.
    """
    times = stamped["publish"]
    after = np.searchsorted(times, publish, side="right")      # the first stamped published after it
    before = np.searchsorted(times, publish, side="left") - 1  # the last stamped published before it
    known = (before >= 0) & (after < len(stamped)) & (after == before + 1)
    previous, following = stamped[np.clip(before, 0, None)], stamped[np.clip(after, None, len(stamped) - 1)]
    lowest = previous["sample"] + (previous["position"] > position)
    highest = following["sample"] - (following["position"] < position)
    return np.where(known & (lowest == highest), lowest, -1)


def read_samples(path: str | Path) -> RecordedSamples:
    """The output samples of any bag holding the simulator's topics: its own bags, ``simulate`` bags
    and ``drill_sim_record`` bags of a live rig (where every topic has its own receive time).

    The samples are the simulated times stamped on /clock, bit/wrench and bit/twist; T, W, Omega and
    V come from the stamped messages, every other Float64 topic is placed among them by publish
    time (``place_by_publish_time``) where the bag holds the publisher's (its publish times are not
    its log times), else by its log time where that is simulated time (``place_by_log_time``); what
    cannot be placed is left missing, and a topic none of whose messages can be placed is named in
    ``unplaced``. The interaction mode is not a topic; it is inferred: stick where the bit speed is 0, off
    bottom where d < 0, contact lost where W is the cutting force alone, else cutting.
    """
    with BagReader(path) as reader:
        params = {**defaults(), **stored_parameters(reader)}
        namespace = _simulator_namespace(reader)
        fields = {topic.in_namespace(namespace): spec for topic, spec in FLOAT64_FIELDS.items() if topic != BIT_RPM}
        stamped = {topic.in_namespace(namespace): pair for topic, pair in STAMPED_FIELDS.items()}
        clock_topic = CLOCK.in_namespace(namespace)
        profile_topics = {topic.in_namespace(namespace): name for topic, name in PROFILE_QUANTITIES.items()}
        published_topics = sample_topics(_machines_of(params, {info.topic for info in reader.topics.values()}, namespace))
        positions = {topic.in_namespace(namespace): position for position, topic in enumerate(published_topics)}
        flags = {topic.in_namespace(namespace): name for topic, name in BOOL_FIELDS.items()}
        vectors = stamped_vectors_dtype(BIT_FRAME)
        columns = reader.columns()  # each topic's messages in log-time order, decoded a topic at a time below
    logged: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # field -> (log times, values, publish times)
    values: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # field -> (stamps, values) of the stamped messages
    profiles: dict[str, list[tuple[int, bytes]]] = {}
    readouts: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # measured topic -> (log times, values)
    clock = np.zeros((0, 2), dtype=np.int64)  # (log time, stamp) of /clock
    timed: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []  # (stamps, log, publish times, position) of
    # /clock and the stamped topics: they give the samples
    measured_prefix = MEASURED_PREFIX if namespace == "/" else namespace.strip("/") + "/" + MEASURED_PREFIX
    for topic, column in columns.items():
        log, publish, datas = column.log_time, column.publish_time, column.data
        if topic.lstrip("/").startswith(measured_prefix) and column.info.msgtype == FLOAT64:
            readouts[topic.lstrip("/")[len(measured_prefix) - len(MEASURED_PREFIX):]] = (log, float64_values(datas))
        elif topic in fields:
            name, scale = fields[topic]
            logged[name] = (log, float64_values(datas) * scale, publish)
        elif topic in flags:
            logged[flags[topic]] = (log, bool_values(datas), publish)
        elif topic in profile_topics:
            profiles[profile_topics[topic]] = list(zip(log.tolist(), column.messages))
        elif topic == clock_topic:
            stamp = clock_stamps(datas)
            clock = np.column_stack((log, stamp))
            timed.append((stamp, log, publish, positions[topic]))
        elif topic in stamped:
            messages = column.messages if isinstance(datas, list) or datas.shape[1] != vectors.itemsize else None
            whole = (np.ones(len(log), dtype=bool) if messages is None
                     else np.array([len(data) == vectors.itemsize for data in messages], dtype=bool))
            if not whole.any():
                continue
            decoded = (datas.reshape(-1).view(vectors) if messages is None else
                       np.frombuffer(b"".join(d for d, ok in zip(messages, whole) if ok), dtype=vectors))
            stamp = decoded["sec"].astype(np.int64) * 1_000_000_000 + decoded["nanosec"].astype(np.int64)
            first, second = stamped[topic]
            values[first], values[second] = (stamp, decoded["az"].copy()), (stamp, decoded["bz"].copy())
            timed.append((stamp, log[whole], publish[whole], positions[topic]))
    all_stamps = np.concatenate([t[0] for t in timed]) if timed else np.zeros(0, dtype=np.int64)
    all_logs = np.concatenate([t[1] for t in timed]) if timed else np.zeros(0, dtype=np.int64)
    source_timed = any(bool(np.any(t[2] != t[1])) for t in timed)  # publish times of the publisher's own (a
    # recorder's bag), not the log times again
    if not len(all_stamps) and "torque" in logged:  # a bag without stamped topics: bit/torque's log times are the
        all_stamps = all_logs = logged["torque"][0]  # samples
    by_stamp = np.lexsort((all_logs, all_stamps))
    order_stamps, first_of = np.unique(all_stamps[by_stamp], return_index=True)
    order = order_stamps.tolist()
    if source_timed:  # only a recorder's bag is placed by publish time; the simulator's are not
        rate = float(params["sim.publish_rate"])
        row_of = {round(stamp * 1e-9 * rate): row for row, stamp in enumerate(order)}  # sample number -> row
        stamped_rows = np.zeros(len(all_stamps), dtype=PUBLISHED)
        stamped_rows["publish"] = np.concatenate([t[2] for t in timed])
        stamped_rows["sample"] = np.round(all_stamps * 1e-9 * rate)
        stamped_rows["position"] = np.concatenate([np.full(len(t[0]), t[3]) for t in timed])
        stamped_rows = np.sort(stamped_rows, order=["publish", "position"])
        field_positions = {spec[0]: positions[name] for name, spec in fields.items() if name in positions}
        field_positions.update({name: positions[topic] for topic, name in flags.items() if topic in positions})
    sample_log = all_logs[by_stamp][first_of].astype(np.int64)
    rows = np.zeros(len(order), dtype=SAMPLE_DTYPE)
    rows["time"] = np.array(order, dtype=np.int64) * 1e-9
    missing, unplaced = [], []
    expected = {field for topic in published_topics for field in _fields_of(topic)}
    for name in SAMPLE_DTYPE.names:
        if name in ("time", "mode"):
            continue
        column = np.full(len(rows), np.nan)
        if name in values:  # T, W, Omega, V stamped: exact; of two messages with one stamp, the later
            stamps_here, found = values[name]
            last = len(stamps_here) - 1 - np.unique(stamps_here[::-1], return_index=True)[1]
            column[np.searchsorted(order_stamps, stamps_here[last])] = found[last]
        elif name in logged and len(rows):
            log, found, publish = (part[np.argsort(logged[name][0], kind="stable")] for part in logged[name])
            if source_timed:
                numbers = place_by_publish_time(stamped_rows, publish, field_positions[name])
                index = np.array([row_of.get(number, -1) for number in numbers.tolist()], dtype=np.int64)
            else:
                index = place_by_log_time(sample_log, log)
            keep = (index >= 0) & (index < len(rows))
            if not keep.any():
                unplaced.append(name)
            column[index[keep]] = found[keep]
        elif name in expected:
            missing.append(name)
        rows[name] = column
    rows["mode"] = infer_modes(rows, params)
    clock_pairs = [(int(log), int(stamp)) for log, stamp in clock]
    return RecordedSamples(rows, params, missing, profiles, clock_pairs, _on_simulated_time(readouts, clock), unplaced)


def _on_simulated_time(readouts: Mapping[str, tuple[np.ndarray, np.ndarray]],
                       clock: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read-outs carry no stamp: in the simulator's own bags their log time is the simulated time; in a recorder's
    it is the wall clock, put onto simulated time through /clock's (log time, stamp) rows (as the string profiles
    are)."""
    pairs = clock[np.lexsort((clock[:, 1], clock[:, 0]))]
    placed = {}
    for topic, (log, found) in readouts.items():
        logs = log.astype(np.float64)
        if len(pairs) and np.any(pairs[:, 0] != pairs[:, 1]):
            logs = np.interp(logs, pairs[:, 0], pairs[:, 1])
        placed[topic] = (logs * 1e-9, found)
    return placed


def string_profiles(messages: Mapping[str, list[tuple[int, bytes]]], clock: list[tuple[int, int]],
                    params: Mapping[str, Value]) -> StringProfiles | None:
    """The profile messages (quantity -> (log time, CDR)) of a bag on simulated time, or None without torque.

    Profiles carry no stamp: in the simulator's own bags their log time is the simulated time; in a
    recorder's bag it is the wall clock, put onto simulated time through /clock's log times (to within
    the recorder's delay, a sample or two; a picture at 10 per second does not show it).
    """
    decoded: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    label = ""
    for name, found_messages in messages.items():
        found: list[tuple[int, np.ndarray]] = []
        for log_time, data in found_messages:
            try:
                label_here, values = multi_array_values(data)
            except ValueError:
                continue
            label = label_here if name == "torque" else label or label_here
            found.append((log_time, values))
        found = [(log, values) for log, values in found if len(values) == len(found[-1][1])] if found else []
        if found:
            decoded[name] = (np.array([log for log, _ in found], dtype=np.int64), np.stack([v for _, v in found]))
    if "torque" not in decoded:
        return None
    logs, torque = decoded.pop("torque")
    times = logs.astype(np.float64)
    if clock:
        clock = sorted(clock)
        times = np.interp(times, [log for log, _ in clock], [stamp for _, stamp in clock])
    length = profile_length(label) or float(params["string.pipe_length"])
    others = {name: values for name, (_, values) in decoded.items() if values.shape == torque.shape}  # one a tick
    return StringProfiles(times * 1e-9, np.linspace(0.0, length, torque.shape[1]), torque, **others)


def _simulator_namespace(reader: BagReader) -> str:
    """The namespace of the simulator's topics in a bag; a bag without any exits with one line."""
    suffixes = [t.name for t in FLOAT64_FIELDS] + [BIT_TORQUE.name]
    for info in reader.topics.values():
        for suffix in suffixes:
            if info.topic.endswith("/" + suffix):
                return info.topic[: -len(suffix) - 1] or "/"
    raise BagError(reader.path, "no drill_sim output topics (bit/torque, bit/weight, ...) in this bag")


def _machines_of(params: Mapping[str, Value], topics: set[str], namespace: str) -> dict[str, Value]:
    """``params`` with the machines that the bag's topics show (a recorder's bag stores no parameters)."""
    machines = dict(params)
    if any(t.in_namespace(namespace) in topics for t in DRAWWORKS_TOPICS):
        machines["hoist.model"] = "drawworks"
    if any(t.in_namespace(namespace) in topics for t in PUMP_TOPICS):
        machines["pumps.model"] = "hydraulics"
    return machines


def _fields_of(topic: Topic) -> tuple[str, ...]:
    """The SAMPLE_DTYPE fields a sample topic carries."""
    if topic in FLOAT64_FIELDS:
        return (FLOAT64_FIELDS[topic][0],)
    if topic in BOOL_FIELDS:
        return (BOOL_FIELDS[topic],)
    return STAMPED_FIELDS.get(topic, ())


def infer_modes(rows: np.ndarray, params: Mapping[str, Value]) -> np.ndarray:
    """The interaction mode of each sample, which a bag does not carry, by the kernel's bit-rock laws."""
    bit = bit_rock_from(params)
    modes = np.empty(len(rows), dtype=np.int8)
    kernel.sample_modes(bit.cutting_weight_per_depth, bit.cutting_torque_per_depth, bit.friction_weight,
                        bit.friction_torque, np.ascontiguousarray(rows["weight"], dtype=float),
                        np.ascontiguousarray(rows["depth_of_cut"], dtype=float),
                        np.ascontiguousarray(rows["angular_velocity"], dtype=float), modes)
    return modes
