"""CDR (little-endian, XCDR1) encodings of the fixed-size messages drill_sim writes.

Each message type is a packed numpy dtype whose bytes are exactly what rclpy's
``serialize_message`` produces (a test checks this), so a whole batch of
samples becomes bag payloads without a per-message Python call.
"""
from __future__ import annotations

import operator
import struct
from collections.abc import Iterator, Sequence
from functools import lru_cache

import numpy as np

from drill_sim.model.lumped import RPM_TO_RAD_S
from drill_sim.topics import (
    BIT_ANGULAR_VELOCITY,
    BIT_DEPTH,
    BIT_DEPTH_OF_CUT,
    BIT_ECD,
    BIT_FRAME,
    BIT_ROP,
    BIT_RPM,
    BIT_TORQUE,
    BIT_TWIST,
    BIT_WEIGHT,
    BIT_WRENCH,
    BLOCK_POSITION,
    BLOCK_VELOCITY,
    CLOCK,
    FLOW_OUT,
    FLOW_RATE,
    HOLE_DEPTH,
    MSE,
    ON_BOTTOM,
    SAMPLE_TOPICS,
    STANDPIPE_PRESSURE,
    STICK_FRACTION,
    STICK_SLIP_SEVERITY,
    SURFACE_HOOK_LOAD,
    SURFACE_HOOK_VELOCITY,
    SURFACE_MOTOR_TORQUE,
    SURFACE_RPM,
    SURFACE_TORQUE,
    SURFACE_WOB,
    Topic,
)

ENCAPSULATION = 0x00000100  # bytes 00 01 00 00: CDR little-endian, no options
FLOAT64 = np.dtype([("cdr", "<u4"), ("data", "<f8")])
BOOL = np.dtype([("cdr", "<u4"), ("data", "?"), ("pad", "V3")])  # rclpy pads the message to 8 bytes
CLOCK_DTYPE = np.dtype([("cdr", "<u4"), ("sec", "<i4"), ("nanosec", "<u4")])
_FLOAT64_STRUCT = struct.Struct("<Id")


def float64_cdr(value: float) -> bytes:
    """One std_msgs/Float64."""
    return _FLOAT64_STRUCT.pack(ENCAPSULATION, value)


def float64_value(data: bytes) -> float:
    return _FLOAT64_STRUCT.unpack_from(data)[1]


def fixed_rows(messages: Sequence[bytes] | np.ndarray) -> np.ndarray | None:
    """Messages of one size as the rows of a byte array (as given, or joined), to decode a topic's messages at
    once; None where their sizes differ (decode them one by one)."""
    if isinstance(messages, np.ndarray):
        return messages
    if not messages or any(len(message) != len(messages[0]) for message in messages):
        return None
    return np.frombuffer(b"".join(messages), dtype=np.uint8).reshape(len(messages), len(messages[0]))


def float64_values(messages: Sequence[bytes] | np.ndarray) -> np.ndarray:
    """``float64_value`` of each message."""
    rows = fixed_rows(messages)
    if rows is None or rows.shape[1] < FLOAT64.itemsize:
        return np.array([float64_value(message) for message in messages], dtype=np.float64)
    return rows[:, 4:12].copy().view("<f8")[:, 0]


def string_cdr(text: str) -> bytes:
    """One std_msgs/String."""
    raw = text.encode("utf-8") + b"\0"
    return struct.pack("<II", ENCAPSULATION, len(raw)) + raw


def string_value(data: bytes) -> str:
    (length,) = struct.unpack_from("<I", data, 4)
    return data[8:8 + length - 1].decode("utf-8")


@lru_cache(maxsize=16)
def stamped_vectors_dtype(frame_id: str) -> np.dtype:
    """Header (stamp, frame_id) then two Vector3: WrenchStamped (force, torque) or TwistStamped (linear, angular)."""
    length = len(frame_id.encode("utf-8")) + 1
    padding = (-(12 + length)) % 8
    fields = [("cdr", "<u4"), ("sec", "<i4"), ("nanosec", "<u4"), ("frame_length", "<u4"),
              ("frame", f"S{length + padding}")]
    fields += [(name, "<f8") for name in ("ax", "ay", "az", "bx", "by", "bz")]
    return np.dtype(fields)


def bool_batch(values: np.ndarray) -> np.ndarray:
    """std_msgs/Bool of each value: true where it is not 0."""
    out = np.zeros(len(values), dtype=BOOL)
    out["cdr"] = ENCAPSULATION
    out["data"] = values != 0.0
    return out


def bool_value(data: bytes) -> bool:
    return len(data) > 4 and data[4] != 0


def bool_values(messages: Sequence[bytes] | np.ndarray) -> np.ndarray:
    """``bool_value`` of each message, as 0.0 and 1.0."""
    rows = fixed_rows(messages)
    if rows is None or rows.shape[1] <= 4:
        return np.array([float(bool_value(message)) for message in messages], dtype=np.float64)
    return (rows[:, 4] != 0).astype(np.float64)


def float64_batch(values: np.ndarray) -> np.ndarray:
    out = np.empty(len(values), dtype=FLOAT64)
    out["cdr"] = ENCAPSULATION
    out["data"] = values
    return out


def _stamp(out: np.ndarray, stamps_ns: np.ndarray) -> None:
    out["cdr"] = ENCAPSULATION
    out["sec"] = stamps_ns // 1_000_000_000
    out["nanosec"] = stamps_ns % 1_000_000_000


def clock_batch(stamps_ns: np.ndarray) -> np.ndarray:
    out = np.empty(len(stamps_ns), dtype=CLOCK_DTYPE)
    _stamp(out, stamps_ns)
    return out


def stamped_z_batch(stamps_ns: np.ndarray, first_z: np.ndarray, second_z: np.ndarray,
                    frame_id: str = BIT_FRAME) -> np.ndarray:
    """Stamped pair of vectors with only z set: (force.z, torque.z) or (linear.z, angular.z)."""
    out = np.zeros(len(stamps_ns), dtype=stamped_vectors_dtype(frame_id))
    _stamp(out, stamps_ns)
    out["frame_length"] = len(frame_id.encode("utf-8")) + 1
    out["frame"] = frame_id.encode("utf-8")
    out["az"] = first_z
    out["bz"] = second_z
    return out


def stamps_ns(times: np.ndarray) -> np.ndarray:
    """Simulated time in s to integer nanoseconds, the bags' log time and the message stamps."""
    return np.rint(np.asarray(times) * 1e9).astype(np.int64)


# Float64 sample topics: the SAMPLE_DTYPE field each carries, and what to divide it by for the topic's unit.
FLOAT64_FIELDS = {
    BIT_TORQUE: ("torque", 1.0),
    BIT_WEIGHT: ("weight", 1.0),
    BIT_ANGULAR_VELOCITY: ("angular_velocity", 1.0),
    BIT_RPM: ("angular_velocity", RPM_TO_RAD_S),
    BIT_DEPTH_OF_CUT: ("depth_of_cut", 1.0),
    BIT_ROP: ("rate_of_penetration", 1.0),
    BIT_DEPTH: ("depth", 1.0),
    SURFACE_TORQUE: ("surface_torque", 1.0),
    SURFACE_RPM: ("surface_speed", RPM_TO_RAD_S),
    SURFACE_HOOK_LOAD: ("hook_load", 1.0),
    STICK_SLIP_SEVERITY: ("severity", 1.0),
    STICK_FRACTION: ("stick_fraction", 1.0),
    MSE: ("mse", 1.0),
    SURFACE_MOTOR_TORQUE: ("motor_torque", 1.0),
    SURFACE_HOOK_VELOCITY: ("hook_velocity", 1.0),
    BLOCK_POSITION: ("block_position", 1.0),
    BLOCK_VELOCITY: ("block_velocity", 1.0),
    SURFACE_WOB: ("surface_wob", 1.0),
    HOLE_DEPTH: ("hole_depth", 1.0),
    FLOW_RATE: ("flow_rate", 1.0 / 60000.0),   # m^3/s per L/min
    STANDPIPE_PRESSURE: ("standpipe_pressure", 1.0),
    FLOW_OUT: ("flow_out", 1.0 / 60000.0),
    BIT_ECD: ("ecd", 1.0),
}
# Bool sample topics: the field each carries (true where it is not 0).
BOOL_FIELDS = {ON_BOTTOM: "on_bottom"}


# Stamped sample topics: the SAMPLE_DTYPE fields their two z components carry, (force, torque) or (linear, angular).
STAMPED_FIELDS = {
    BIT_WRENCH: ("weight", "torque"),
    BIT_TWIST: ("rate_of_penetration", "angular_velocity"),
}


def sample_payloads(samples: np.ndarray, topics: tuple[Topic, ...] = SAMPLE_TOPICS) -> list[np.ndarray]:
    """CDR payloads of each of ``topics`` (SAMPLE_TOPICS or ``sample_topics(params)``) for every sample, in order."""
    stamps = stamps_ns(samples["time"])
    payloads = []
    for topic in topics:
        if topic in FLOAT64_FIELDS:
            field, divisor = FLOAT64_FIELDS[topic]
            payloads.append(float64_batch(samples[field] / divisor))
        elif topic in BOOL_FIELDS:
            payloads.append(bool_batch(samples[BOOL_FIELDS[topic]]))
        elif topic in STAMPED_FIELDS:
            first, second = STAMPED_FIELDS[topic]
            payloads.append(stamped_z_batch(stamps, samples[first], samples[second]))
        else:
            assert topic == CLOCK, topic
            payloads.append(clock_batch(stamps))
    return payloads


_STRUCT_CODES = {("u", 4): "I", ("i", 4): "i", ("f", 8): "d", ("b", 1): "?"}


class SampleEncoder:
    """The payloads of ``sample_payloads`` one sample at a time, as one ``struct.pack`` per sample.

    The numpy batch costs some eighty array operations however few the samples; the node publishes
    one sample per tick at real-time factor 1, where this costs a fifth of it. The layouts and
    constant bytes are taken from ``sample_payloads`` itself, so the two cannot drift apart.
    """

    def __init__(self, names: tuple[str, ...], topics: tuple[Topic, ...] = SAMPLE_TOPICS) -> None:
        """``names``: the fields of the sample rows, in order (SAMPLE_DTYPE's); ``topics``: what to encode."""
        position = {name: i for i, name in enumerate(names)}
        templates = sample_payloads(np.zeros(1, dtype=[(name, "f8") for name in names]), topics)
        self._time = position["time"]
        self._sources: list[tuple[int, float]] = []  # (row position, divisor) of each value computed per sample
        constants: list[object] = []
        picks: list[tuple[str, int]] = []  # per packed field: a computed value, a stamp part or a constant
        formats = ["<"]
        self._bounds: list[tuple[int, int]] = []
        offset = 0
        for topic, template in zip(topics, templates):
            layout = template.dtype
            variable = {"data": FLOAT64_FIELDS[topic]} if topic in FLOAT64_FIELDS else {}
            if topic in BOOL_FIELDS:
                variable = {"data": (BOOL_FIELDS[topic], 1.0)}
            if topic in STAMPED_FIELDS:
                variable = {"az": (STAMPED_FIELDS[topic][0], 1.0), "bz": (STAMPED_FIELDS[topic][1], 1.0)}
            for name in layout.names:
                kind, size = layout.fields[name][0].kind, layout.fields[name][0].itemsize
                if kind == "V":
                    formats.append(f"{size}x")
                    continue
                formats.append(f"{size}s" if kind == "S" else _STRUCT_CODES[kind, size])
                if name in variable:
                    field, divisor = variable[name]
                    picks.append(("value", len(self._sources)))
                    self._sources.append((position[field], divisor))
                elif name in ("sec", "nanosec"):
                    picks.append((name, 0))
                else:
                    picks.append(("constant", len(constants)))
                    constants.append(template[0][name].item())
            self._bounds.append((offset, offset + layout.itemsize))
            offset += layout.itemsize
        self._struct = struct.Struct("".join(formats))
        assert self._struct.size == offset
        # the arguments of a sample are [computed values..., sec, nanosec, constants...]
        first = {"value": 0, "sec": len(self._sources), "nanosec": len(self._sources) + 1,
                 "constant": len(self._sources) + 2}
        self._pick = operator.itemgetter(*[first[source] + k for source, k in picks])  # the packing order
        self._constants = constants

    def messages(self, samples: np.ndarray) -> Iterator[list[bytes]]:
        """For each sample, the payloads of the encoder's topics in order."""
        pack, pick, sources, constants, bounds = self._struct.pack, self._pick, self._sources, self._constants, self._bounds
        for row in samples.tolist():
            second, nanosecond = divmod(round(row[self._time] * 1e9), 1_000_000_000)  # = stamps_ns: half to even
            arguments = [row[k] / divisor for k, divisor in sources]
            arguments += (second, nanosecond)
            arguments += constants
            payload = pack(*pick(arguments))
            yield [payload[start:end] for start, end in bounds]


def multi_array_dtype(label: str, size: int) -> np.dtype:
    """std_msgs/Float64MultiArray with one labelled dimension of ``size`` values, packed as CDR."""
    raw = label.encode("utf-8") + b"\0"
    label_end = 4 + 4 + len(raw)  # dim count, label length, label: CDR aligns from the end of the encapsulation
    label_pad = (-label_end) % 4
    data_count_end = label_end + label_pad + 4 + 4 + 4 + 4   # size, stride, data_offset, data count
    data_pad = (-data_count_end) % 8
    fields = [("cdr", "<u4"), ("dims", "<u4"), ("label_length", "<u4"), ("label", f"S{len(raw) + label_pad}"),
              ("size", "<u4"), ("stride", "<u4"), ("data_offset", "<u4"), ("count", "<u4")]
    if data_pad:
        fields.append(("pad", f"V{data_pad}"))
    fields.append(("data", "<f8", (size,)))
    return np.dtype(fields)


def multi_array_values(data: bytes) -> tuple[str, np.ndarray]:
    """(label, values) of a Float64MultiArray with one dimension, as ``multi_array_batch`` writes it
    and rclpy serializes it; ValueError for any other layout."""
    dims, length = struct.unpack_from("<II", data, 4) if len(data) >= 12 else (0, 0)
    if dims != 1 or not 0 < length <= len(data) - 12:
        raise ValueError("not a one-dimension Float64MultiArray")
    label = data[12:12 + length - 1].decode("utf-8", errors="replace")
    size_at = 12 + length + (-(12 + length - 4) % 4)  # aligned from the end of the encapsulation
    (size,) = struct.unpack_from("<I", data, size_at)
    layout = multi_array_dtype(label, size)
    if layout.itemsize != len(data):
        raise ValueError("not a one-dimension Float64MultiArray")
    return label, np.frombuffer(data, dtype=layout)[0]["data"].copy()


def multi_array_batch(label: str, values: np.ndarray) -> np.ndarray:
    """One Float64MultiArray per row of ``values`` (rows x size), dimension ``label``."""
    rows, size = values.shape
    out = np.zeros(rows, dtype=multi_array_dtype(label, size))
    out["cdr"] = ENCAPSULATION
    out["dims"] = 1
    out["label_length"] = len(label.encode("utf-8")) + 1
    out["label"] = label.encode("utf-8")
    out["size"] = size
    out["stride"] = size
    out["count"] = size
    out["data"] = values
    return out
