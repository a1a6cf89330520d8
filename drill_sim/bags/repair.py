"""Make a bag whole again after its writer was killed: summaries, indexes and metadata.yaml."""
from __future__ import annotations

from pathlib import Path

import yaml

from .errors import BagError
from .reader import BagReader, TopicInfo, mcap_files
from .writer import BagWriter, write_metadata_yaml


def repair_file(source: Path) -> tuple[int, str, list[tuple[str, str, list[dict], int]], int, int]:
    """Rewrite one MCAP file with every message that reached the disk, keeping the damaged one beside it
    as NAME.mcap.damaged when it was not whole. Returns the messages kept, what was wrong, and the
    file's topics with counts, start and duration (for metadata.yaml)."""
    work = source.parent / f".{source.stem}.repairing"
    if work.exists():
        raise BagError(work, "left over from an earlier repair; remove it first")
    with BagReader(source) as reader:
        whole = reader.complete
        problem = reader.problem
        with BagWriter(work) as writer:
            channels: dict[int, int] = {}

            def channel(info: TopicInfo) -> int:
                if info.channel_id not in channels:
                    qos = yaml.safe_load(info.metadata.get("offered_qos_profiles", "") or "[]") or None
                    channels[info.channel_id] = writer.add_topic(info.topic, info.msgtype, qos, info.definition)
                return channels[info.channel_id]

            for info, log_time, publish_time, data in reader.timed_messages():
                writer.write(channel(info), log_time, data, publish_time)
            whole = whole and reader.complete
            problem = reader.problem or problem
            for info in reader.topics.values():
                channel(info)
            for name, data in reader.metadata.items():
                writer.add_metadata(name, data)
    if not whole:
        source.replace(source.with_name(source.name + ".damaged"))
        (work / writer.mcap_path.name).replace(source)
    for leftover in work.iterdir():
        leftover.unlink()
    work.rmdir()
    return (writer.message_count, problem if not whole else "", writer.topic_counts(), writer.first_log_time,
            writer.duration)


def repair(path: str | Path) -> list[tuple[Path, int, str]]:
    """Repair every damaged MCAP file of a bag (all its split files) and rewrite metadata.yaml from
    what the files hold. Returns (file, messages, what was wrong or '') for each file."""
    files = mcap_files(path)
    results, listing = [], []
    totals: dict[tuple[str, str], list] = {}
    for source in files:
        count, problem, topics, start, duration = repair_file(source)
        results.append((source, count, problem))
        listing.append((source.name, start, duration, count))
        for name, msgtype, qos, topic_count in topics:
            entry = totals.setdefault((name, msgtype), [name, msgtype, qos, 0])
            entry[3] += topic_count
    if Path(path).is_dir():
        started = [start for _, start, _, count in listing if count]
        start = min(started, default=0)
        end = max((s + d for _, s, d, count in listing if count), default=0)
        write_metadata_yaml(Path(path), listing, [tuple(t) for t in totals.values()], start, end - start)
    return results
