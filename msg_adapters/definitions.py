"""Message definitions in the ``ros2msg`` form that rosbag2 stores as MCAP schemas.

A definition is the type's own ``.msg`` text followed by each type it depends
on, depth first, behind a line of 80 ``=`` and ``MSG: pkg/Type``: what
``ros2 bag record`` writes, and what mcap-ros2-support and Foxglove parse.
The ``.msg`` files come from the installed share directories, so any type on
the machine can be recorded, not only the ones this project publishes.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
SEPARATOR = "=" * 80


class UnknownMessageType(LookupError):
    """No ``.msg`` file for the type in any install prefix."""


def install_prefixes() -> list[Path]:
    """AMENT_PREFIX_PATH, then the running interpreter's prefix (a venv of ROS wheels)."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return prefixes + [Path(sys.prefix)]


def split_type(msgtype: str) -> tuple[str, str]:
    """'geometry_msgs/msg/Wrench' or 'geometry_msgs/Wrench' -> ('geometry_msgs', 'Wrench')."""
    parts = msgtype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise UnknownMessageType(f"not a message type name: {msgtype!r}")


def interface_file(msgtype: str, suffix: str) -> Path | None:
    """share/<package>/msg/<Type><suffix> in the first install prefix that has it."""
    package, name = split_type(msgtype)
    for prefix in install_prefixes():
        path = prefix / "share" / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


@lru_cache(maxsize=None)
def msg_text(msgtype: str) -> str:
    path = interface_file(msgtype, ".msg")
    if path is None:
        package, name = split_type(msgtype)
        raise UnknownMessageType(f"no definition of {package}/msg/{name} under "
                                 f"{', '.join(map(str, install_prefixes()))}")
    return path.read_text(encoding="utf-8")


def field_types(text: str, package: str) -> list[str]:
    """Complex field types used by a .msg text, as 'pkg/Type', in order of appearance."""
    found: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = re.sub(r"\[.*\]$", "", line.split()[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES or "=" in line.split()[0]:
            continue
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
        if base not in found:
            found.append(base)
    return found


@lru_cache(maxsize=None)
def message_definition(msgtype: str) -> str:
    """The full ``ros2msg`` schema text of ``msgtype``, dependencies included."""
    package, name = split_type(msgtype)
    ordered: list[str] = []

    def visit(dep: str) -> None:
        dep_package, _ = split_type(dep)
        for child in field_types(msg_text(dep), dep_package):
            if child not in ordered:
                ordered.append(child)
                visit(child)

    visit(f"{package}/{name}")
    parts = [msg_text(f"{package}/{name}").rstrip("\n")]
    for dep in ordered:
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


@lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash rosbag2 stores per topic, from the installed ``.json``; '' if absent."""
    path = interface_file(msgtype, ".json")
    if path is None:
        return ""
    package, name = split_type(msgtype)
    for entry in json.loads(path.read_text(encoding="utf-8")).get("type_hashes", []):
        if entry.get("type_name") == f"{package}/msg/{name}":
            return str(entry.get("hash_string", ""))
    return ""
