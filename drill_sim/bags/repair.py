"""Make a bag whole again after its writer was killed: summary, indexes and metadata.yaml."""
from __future__ import annotations

from pathlib import Path

import yaml

from .errors import BagError
from .reader import BagReader, TopicInfo, mcap_file
from .writer import BagWriter, write_metadata_yaml


def repair(path: str | Path) -> tuple[Path, int, str]:
    """Rewrite the bag with every message that reached the disk; the damaged file is kept beside it.

    Returns the repaired MCAP file, the number of messages kept and what was wrong.
    """
    source = mcap_file(path)
    in_bag_directory = Path(path).is_dir()
    bag_dir = source.parent
    work = bag_dir / f".{source.stem}.repairing"
    if work.exists():
        raise BagError(work, "left over from an earlier repair; remove it first")
    with BagReader(source) as reader:
        problem = reader.problem
        with BagWriter(work) as writer:
            channels: dict[int, int] = {}

            def channel(info: TopicInfo) -> int:
                if info.channel_id not in channels:
                    qos = yaml.safe_load(info.metadata.get("offered_qos_profiles", "") or "[]") or None
                    channels[info.channel_id] = writer.add_topic(info.topic, info.msgtype, qos, info.definition)
                return channels[info.channel_id]

            for info, log_time, data in reader.messages():
                writer.write(channel(info), log_time, data)
            for info in reader.topics.values():
                channel(info)
            for name, data in reader.metadata.items():
                writer.add_metadata(name, data)
            topics, start, duration, count = (writer.topic_counts(), writer.first_log_time, writer.duration,
                                              writer.message_count)
    damaged = source.with_name(source.name + ".damaged")
    source.replace(damaged)
    (work / writer.mcap_path.name).replace(source)
    for leftover in work.iterdir():
        leftover.unlink()
    work.rmdir()
    if in_bag_directory:
        write_metadata_yaml(bag_dir, source.name, topics, start, duration)
    return source, count, problem or "the file was already complete"
