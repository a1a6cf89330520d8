"""The simulator's bag: every output topic, the applied setpoints and the resolved parameters.

``resimulate`` needs nothing else to reproduce a run bit for bit: the parameters
fix dt and the initial state, and each setpoint's log time names the step from
which it applied.
"""
from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drill_sim.model.lumped import bit_rock_from
from drill_sim.model.parameters import Value, defaults
from drill_sim.model.scenario import HOOK_LOAD, RPM, WOB
from drill_sim.model.simulation import (
    ROCK_PROPERTIES,
    SAMPLE_DTYPE,
    AppliedSetpoint,
    Simulation,
)
from drill_sim.model.stepper import CONTACT_LOST, CUTTING, OFF_BOTTOM, STICK
from drill_sim.topics import (
    BIT_RPM,
    BIT_TORQUE,
    HOOK_LOAD_SETPOINT,
    PARAMETER_CHANGES,
    PROFILE_TOPICS,
    RPM_SETPOINT,
    SAMPLE_TOPICS,
    WOB_SETPOINT,
    Topic,
)
from msg_adapters.cdr import (
    FLOAT64_FIELDS,
    float64_cdr,
    float64_value,
    multi_array_batch,
    sample_payloads,
    stamps_ns,
    string_cdr,
    string_value,
)

from .errors import BagError
from .reader import BagReader
from .writer import BagWriter

PARAMETERS_METADATA = "drill_sim.parameters"
SETPOINT_TOPICS = {RPM: RPM_SETPOINT, WOB: WOB_SETPOINT, HOOK_LOAD: HOOK_LOAD_SETPOINT}


def encode_parameters(params: Mapping[str, Value]) -> dict[str, str]:
    """Each value as JSON, which keeps floats exact (repr) and types apart."""
    return {name: json.dumps(value) for name, value in params.items()}


def decode_parameters(data: Mapping[str, str]) -> dict[str, Value]:
    return {name: json.loads(text) for name, text in data.items()}


def profile_label(params: Mapping[str, Value]) -> str:
    """The dimension label of the string profiles: where along the pipe the points lie."""
    return f"depth_from_top_0_to_{float(params['string.pipe_length']):g}_m_evenly_spaced"


class SimulationBagWriter:
    """A BagWriter set up with the simulator's topics, in ``namespace``."""

    def __init__(self, path: str | Path, params: Mapping[str, Value], namespace: str = "/") -> None:
        self.bag = BagWriter(path)
        self.sample_channels = [self.bag.add_topic(t.in_namespace(namespace), t.msgtype) for t in SAMPLE_TOPICS]
        self.setpoint_channels = {kind: self.bag.add_topic(t.in_namespace(namespace), t.msgtype)
                                  for kind, t in SETPOINT_TOPICS.items()}
        self.parameter_channel = self.bag.add_topic(PARAMETER_CHANGES.in_namespace(namespace), PARAMETER_CHANGES.msgtype)
        self.bag.add_metadata(PARAMETERS_METADATA, encode_parameters(params))
        self.extra_channels: dict[str, int] = {}
        self.profile_channels: list[int] = []
        self.profile_label = ""
        if params.get("string.model") == "distributed":
            self.profile_channels = [self.bag.add_topic(t.in_namespace(namespace), t.msgtype) for t in PROFILE_TOPICS]
            self.profile_label = profile_label(params)

    @property
    def path(self) -> Path:
        return self.bag.path

    def write(self, samples: np.ndarray, applied: Iterable[AppliedSetpoint] = ()) -> None:
        """Samples and setpoints in log-time order; a sample stamped t precedes a setpoint applied at t."""
        times = samples["time"]
        done = 0
        for setpoint in applied:
            upto = int(np.searchsorted(times, setpoint.time, side="right"))
            self._write_samples(samples[done:upto])
            done = max(done, upto)
            log_time = int(stamps_ns(setpoint.time))
            if setpoint.kind in ROCK_PROPERTIES:
                self.bag.write(self.parameter_channel, log_time, string_cdr(f"{setpoint.kind}={setpoint.value!r}"))
            else:
                self.bag.write(self.setpoint_channels[setpoint.kind], log_time, float64_cdr(setpoint.value))
        self._write_samples(samples[done:])

    def write_profiles(self, profiles: Sequence[tuple[float, np.ndarray]]) -> None:
        """String profiles (time, [torque, speed] x points) of the distributed string."""
        if profiles and self.profile_channels:
            times = np.array([time for time, _ in profiles])
            values = np.stack([profile for _, profile in profiles])
            self.bag.write_fixed(stamps_ns(times), self.profile_channels,
                                 [multi_array_batch(self.profile_label, values[:, 0]),
                                  multi_array_batch(self.profile_label, values[:, 1])])

    def write_message(self, topic: Topic, namespace: str, log_time: int, data: bytes) -> None:
        """Any other message the node publishes (its diagnostics), on a channel made on first use."""
        name = topic.in_namespace(namespace)
        if name not in self.extra_channels:
            self.extra_channels[name] = self.bag.add_topic(name, topic.msgtype)
        self.bag.write(self.extra_channels[name], log_time, data)

    def _write_samples(self, samples: np.ndarray) -> None:
        if len(samples):
            self.bag.write_fixed(stamps_ns(samples["time"]), self.sample_channels, sample_payloads(samples))

    def close(self) -> None:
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


def read_run(path: str | Path) -> RecordedRun:
    """Parameters, applied setpoints (with their steps) and the sample count of a simulator bag."""
    with BagReader(path) as reader:
        if PARAMETERS_METADATA not in reader.metadata:
            raise BagError(reader.path, "not a drill_sim simulator bag: no stored parameters")
        params = decode_parameters(reader.metadata[PARAMETERS_METADATA])
        torque_topic, namespace = _torque_topic(reader)
        kinds = {t.in_namespace(namespace): kind for kind, t in SETPOINT_TOPICS.items()}
        changes_topic = PARAMETER_CHANGES.in_namespace(namespace)
        dt = Simulation(params).stepper.dt
        setpoints, samples = [], 0
        for info, log_time, data in reader.messages():
            if info.topic == torque_topic:
                samples += 1
            elif info.topic in kinds:
                setpoints.append(AppliedSetpoint(round(log_time * 1e-9 / dt), log_time * 1e-9, kinds[info.topic],
                                                 float64_value(data)))
            elif info.topic == changes_topic:
                name, _, value = string_value(data).partition("=")
                setpoints.append(AppliedSetpoint(round(log_time * 1e-9 / dt), log_time * 1e-9, name, float(value)))
        if not reader.complete:
            raise BagError(reader.path, f"incomplete ({reader.problem}); run 'drill_sim repair' on it first")
    return RecordedRun(params, setpoints, samples, namespace)


def read_samples(path: str | Path) -> tuple[np.ndarray, dict[str, Value]]:
    """The output samples of a simulator bag as SAMPLE_DTYPE rows, and its stored parameters.

    The interaction mode is not a topic; it is inferred: stick where the bit speed is 0,
    off bottom where d < 0, contact lost where W is the cutting force alone, else cutting.
    """
    with BagReader(path) as reader:
        params = {**defaults(), **decode_parameters(reader.metadata.get(PARAMETERS_METADATA, {}))}
        _, namespace = _torque_topic(reader)
        # bit/rpm repeats bit/angular_velocity
        fields = {topic.in_namespace(namespace): spec for topic, spec in FLOAT64_FIELDS.items() if topic != BIT_RPM}
        columns: dict[str, dict[int, float]] = {}
        for info, log_time, data in reader.messages():
            spec = fields.get(info.topic)
            if spec is not None:
                columns.setdefault(spec[0], {})[log_time] = float64_value(data) * spec[1]
    times = sorted(columns.get("torque", {}))
    rows = np.zeros(len(times), dtype=SAMPLE_DTYPE)
    rows["time"] = np.array(times, dtype=np.int64) * 1e-9
    for name, values in columns.items():
        rows[name] = [values.get(t, np.nan) for t in times]
    rows["mode"] = infer_modes(rows, params)
    return rows, params


def infer_modes(rows: np.ndarray, params: Mapping[str, Value]) -> np.ndarray:
    bit = bit_rock_from(params)
    modes = np.full(len(rows), CUTTING, dtype=np.int8)
    cutting_only = np.isclose(rows["weight"], bit.cutting_weight_per_depth * rows["depth_of_cut"], rtol=1e-9)
    modes[(rows["depth_of_cut"] > 0) & cutting_only & (bit.friction_weight > 0)] = CONTACT_LOST
    modes[rows["depth_of_cut"] < 0] = OFF_BOTTOM
    modes[rows["angular_velocity"] == 0.0] = STICK
    return modes
