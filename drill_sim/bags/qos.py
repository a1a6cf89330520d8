"""QoS profiles as rosbag2 (metadata version 9) stores them per topic."""
from __future__ import annotations

import yaml

INFINITE = {"sec": 9223372036, "nsec": 854775807}

# docs/interfaces.md: reliable, keep-last 10, volatile, for every drill_sim topic.
DEFAULT_QOS: list[dict] = [{
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(INFINITE),
    "lifespan": dict(INFINITE),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(INFINITE),
    "avoid_ros_namespace_conventions": False,
}]


def qos_yaml(profiles: list[dict]) -> str:
    """The text form kept in the MCAP channel metadata ``offered_qos_profiles``."""
    return yaml.safe_dump(profiles, sort_keys=False).strip()
