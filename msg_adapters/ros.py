"""ROS message classes and the messages the node builds from model values."""
from __future__ import annotations

import importlib
from typing import Any, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters.definitions import UnknownMessageType, split_type

# docs/interfaces.md: reliable, keep-last 10, volatile for every drill_sim topic.
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


def message_class(msgtype: str) -> Any:
    """'std_msgs/msg/Float64' -> the generated Python class; UnknownMessageType if not installed."""
    package, name = split_type(msgtype)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise UnknownMessageType(f"message type {msgtype} is not installed here") from None


def stamp(time_ns: int) -> Time:
    return Time(sec=time_ns // 1_000_000_000, nanosec=time_ns % 1_000_000_000)


def diagnostics(time_ns: int, name: str, level: int, message: str, values: Mapping[str, object]) -> DiagnosticArray:
    """One DiagnosticStatus in a DiagnosticArray, values as strings (floats with 6 significant digits)."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id="drill_sim")
    status.values = [KeyValue(key=key, value=f"{value:.6g}" if isinstance(value, float) else str(value))
                     for key, value in values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp(time_ns)
    return array


_INFINITE_SEC = 9223372036


def _duration_dict(duration: Duration) -> dict[str, int]:
    nanoseconds = duration.nanoseconds
    if nanoseconds >= _INFINITE_SEC * 1_000_000_000 or nanoseconds <= 0:
        return {"sec": _INFINITE_SEC, "nsec": 854775807}
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def qos_to_dict(qos: QoSProfile) -> dict:
    """One offered QoS profile in rosbag2's metadata-version-9 form."""
    return {
        "history": qos.history.name.lower(),
        "depth": qos.depth,
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": _duration_dict(qos.deadline),
        "lifespan": _duration_dict(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": _duration_dict(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def _policy(enum: type, value: object, default: object) -> object:
    """A policy from a version-9 name ('reliable') or a version-8 number (1)."""
    try:
        return enum[str(value).upper()] if isinstance(value, str) else enum(int(value))
    except (KeyError, ValueError, TypeError):
        return default


def qos_for_profiles(profiles: list[dict] | None, default: QoSProfile) -> QoSProfile:
    """One profile that every recorded publisher's QoS is compatible with, as rosbag2 adapts it:
    reliable only if all were reliable, transient-local only if all were, the largest depth."""
    if not profiles:
        return default
    reliabilities = {_policy(ReliabilityPolicy, p.get("reliability"), ReliabilityPolicy.RELIABLE) for p in profiles}
    durabilities = {_policy(DurabilityPolicy, p.get("durability"), DurabilityPolicy.VOLATILE) for p in profiles}
    depth = max(int(p.get("depth", default.depth) or default.depth) for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if reliabilities == {ReliabilityPolicy.RELIABLE}
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durabilities == {DurabilityPolicy.TRANSIENT_LOCAL}
        else DurabilityPolicy.VOLATILE)
