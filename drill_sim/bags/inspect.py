"""What a bag holds: topics with types, counts and rates, time span, stored parameters, completeness."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .reader import BagReader
from .simulation_bag import stored_parameters


@dataclass
class TopicSummary:
    topic: str
    msgtype: str
    count: int = 0
    first: int = 0
    last: int = 0

    @property
    def rate(self) -> float:
        """Messages per second of log time (0 for fewer than two messages)."""
        return (self.count - 1) / ((self.last - self.first) * 1e-9) if self.count > 1 and self.last > self.first else 0.0


@dataclass
class BagSummary:
    path: Path
    size: int
    complete: bool
    problem: str
    topics: list[TopicSummary] = field(default_factory=list)
    parameters: dict = field(default_factory=dict)

    @property
    def count(self) -> int:
        return sum(topic.count for topic in self.topics)

    @property
    def start(self) -> int:
        return min((t.first for t in self.topics if t.count), default=0)

    @property
    def end(self) -> int:
        return max((t.last for t in self.topics if t.count), default=0)


def summarize_bag(path: str | Path) -> BagSummary:
    """Read every message once (a damaged file as far as it goes)."""
    with BagReader(path) as reader:
        by_channel = {column.info.channel_id: TopicSummary(column.info.topic, column.info.msgtype, len(column.log_time),
                                                           int(column.log_time.min()), int(column.log_time.max()))
                      for column in reader.columns().values()}
        for channel_id, info in reader.topics.items():
            by_channel.setdefault(channel_id, TopicSummary(info.topic, info.msgtype))
        params = stored_parameters(reader)
        return BagSummary(reader.path, sum(file.stat().st_size for file in reader.files), reader.complete, reader.problem,
                          sorted(by_channel.values(), key=lambda t: t.topic),
                          params)
