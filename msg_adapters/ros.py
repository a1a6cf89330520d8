"""ROS message classes and the messages the node builds from model values."""
from __future__ import annotations

import importlib
from typing import Any, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from msg_adapters.definitions import split_type


def message_class(msgtype: str) -> Any:
    """'std_msgs/msg/Float64' -> the generated Python class."""
    package, name = split_type(msgtype)
    return getattr(importlib.import_module(f"{package}.msg"), name)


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
