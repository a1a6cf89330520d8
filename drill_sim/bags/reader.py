"""Read rosbag2 MCAP bags, whole or truncated.

A complete file is read through its summary, in log-time order. A file without
a usable summary (a writer killed before closing, a truncated copy) is read
record by record up to the first damaged byte: every whole chunk before it is
kept, and ``complete`` is False with ``problem`` saying what stopped the read.
"""
from __future__ import annotations

import heapq
import struct
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, Iterator

import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from zstandard import ZstdError

from .errors import BagError

# What the mcap reader raises on damaged bytes, wherever in a record the damage falls (found by
# test/test_fuzz.py: a flipped length byte overflows, a flipped chunk byte fails zstd).
OP_MESSAGE = 0x05
MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
READ_ERRORS = (McapError, EOFError, ValueError, KeyError, IndexError, OSError, MemoryError, struct.error,
               OverflowError, ZstdError, RuntimeError)


@dataclass
class TopicInfo:
    """One channel of the bag."""

    channel_id: int
    topic: str
    msgtype: str
    definition: str
    encoding: str
    metadata: dict[str, str]
    count: int = 0


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag directory in order (as metadata.yaml lists them, else by split number),
    or the file itself."""
    path = Path(path)
    if not path.exists():
        raise BagError(path, "no such file or directory")
    if not path.is_dir():
        return [path]
    files = sorted(path.glob("*.mcap"), key=_split_number)
    if not files:
        raise BagError(path, "not a bag: no .mcap file in the directory")
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        listed = [path / name for name in info["rosbag2_bagfile_information"]["relative_file_paths"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
        listed = []
    if listed and all(file.is_file() for file in listed):
        return listed + [file for file in files if file not in listed]
    return files


def _split_number(path: Path) -> tuple[int, str]:
    stem = path.stem
    number = stem.rsplit("_", 1)[-1]
    return (int(number), stem) if number.isdigit() else (-1, stem)


class BagReader:
    """Messages, topics and metadata of one bag (all its split files, in order); a context manager.

    Topics are merged over the files by name and type, so a topic keeps one TopicInfo (and one
    channel id, the first file's) for the whole bag.
    """

    def __init__(self, path: str | Path) -> None:
        self.files = mcap_files(path)
        self.path = Path(path) if Path(path).is_dir() and len(self.files) > 1 else self.files[0]
        self.topics: dict[int, TopicInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.problem = ""
        self._parts = [_FileReader(file) for file in self.files]
        self._by_name: dict[tuple[str, str], TopicInfo] = {}
        for part in self._parts:
            for info in part.topics.values():
                self._merge(info).count += info.count
            for name, data in part.metadata.items():
                self.metadata.setdefault(name, data)
        self.problem = "; ".join(f"{p.path.name}: {p.problem}" for p in self._parts if p.problem) if len(
            self._parts) > 1 else self._parts[0].problem

    @property
    def complete(self) -> bool:
        return all(part.complete for part in self._parts)

    def _merge(self, info: TopicInfo) -> TopicInfo:
        key = (info.topic, info.msgtype)
        merged = self._by_name.get(key)
        if merged is None:
            merged = self._by_name[key] = TopicInfo(info.channel_id, info.topic, info.msgtype, info.definition,
                                                    info.encoding, dict(info.metadata), 0)
            while merged.channel_id in self.topics:  # another topic took this id in an earlier file
                merged.channel_id += 1 << 16
            self.topics[merged.channel_id] = merged
        return merged

    def messages(self) -> Iterator[tuple[TopicInfo, int, bytes]]:
        """(topic, log time in ns, serialized data), file after file, in log-time order within each."""
        for info, log_time, _, data in self.timed_messages():
            yield info, log_time, data

    def timed_messages(self) -> Iterator[tuple[TopicInfo, int, int, bytes]]:
        """As ``messages`` with each message's publish time (ns) after its log time: rosbag2 and
        drill_sim_record store the publisher's DDS source timestamp there, the simulator its log time."""
        counted: dict[int, int] = {}
        for part in self._parts:
            for info, log_time, publish_time, data in part.timed_messages():
                merged = self._merge(info)
                counted[merged.channel_id] = counted.get(merged.channel_id, 0) + 1
                yield merged, log_time, publish_time, data
            for name, data in part.metadata.items():
                self.metadata.setdefault(name, data)
            for info in part.topics.values():  # channels a scan found, messages or not
                self._merge(info)
        for channel_id, count in counted.items():
            self.topics[channel_id].count = count
        self.problem = "; ".join(f"{p.path.name}: {p.problem}" for p in self._parts if p.problem) if len(
            self._parts) > 1 else self._parts[0].problem

    def close(self) -> None:
        for part in self._parts:
            part.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


def _chunk_messages(chunk: Chunk) -> Iterator[tuple[int, int, int, bytes]]:
    """(channel id, log time, publish time, data) of each message record in a chunk, in file order."""
    if chunk.compression == "zstd":
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:  # another compression: mcap's own parser
        for record in breakup_chunk(chunk):
            if isinstance(record, Message):
                yield record.channel_id, record.log_time, record.publish_time, record.data
        return
    view, position, end = memoryview(data), 0, len(data)
    while position + 9 <= end:
        opcode, length = data[position], int.from_bytes(data[position + 1:position + 9], "little")
        body, position = position + 9, position + 9 + length
        if position > end:
            raise EOFError("a record runs past the end of its chunk")
        if opcode == OP_MESSAGE:
            channel_id, _, log_time, publish_time = MESSAGE_HEAD.unpack_from(data, body)
            yield channel_id, log_time, publish_time, bytes(view[body + MESSAGE_HEAD.size:position])


class _FileReader:
    """One MCAP file, whole or truncated."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._stream: BinaryIO = self.path.open("rb")
        except OSError as error:
            raise BagError(self.path, f"cannot open: {error.strerror}") from None
        self.topics: dict[int, TopicInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.complete = True
        self.problem = ""
        self._summary = None
        magic = self._stream.read(8)
        if magic != b"\x89MCAP0\r\n":
            self._stream.close()
            raise BagError(self.path, "not an MCAP file (bad magic bytes)")
        try:
            self._stream.seek(0)
            self._summary = make_reader(self._stream).get_summary()
        except READ_ERRORS as error:
            self._summary = None
            self.complete = False
            self.problem = f"no valid summary ({type(error).__name__}); read up to the damage"
        if self._summary is None:
            self.complete = False
            self.problem = self.problem or "no summary; read up to the damage"
        else:
            schemas = self._summary.schemas
            for channel in self._summary.channels.values():
                self._add_topic(channel, schemas.get(channel.schema_id))
            stats = self._summary.statistics
            if stats is not None:
                for channel_id, count in stats.channel_message_counts.items():
                    if channel_id in self.topics:
                        self.topics[channel_id].count = count
            self._stream.seek(0)
            try:
                self.metadata = {m.name: dict(m.metadata) for m in make_reader(self._stream).iter_metadata()}
            except READ_ERRORS:
                self.metadata = {}

    def _add_topic(self, channel: Channel, schema: Schema | None) -> None:
        self.topics[channel.id] = TopicInfo(
            channel_id=channel.id, topic=channel.topic, msgtype=schema.name if schema else "",
            definition=schema.data.decode("utf-8", "replace") if schema else "",
            encoding=schema.encoding if schema else "", metadata=dict(channel.metadata))

    def timed_messages(self) -> Iterator[tuple[TopicInfo, int, int, bytes]]:
        """(topic, log time, publish time in ns, serialized data), in log-time order when the summary allows."""
        self._stream.seek(0)
        if self._summary is not None:
            try:
                if self._summary.chunk_indexes:
                    yield from self._merged_chunks()
                else:
                    for _, channel, message in make_reader(self._stream).iter_messages(log_time_order=True):
                        yield self.topics[channel.id], message.log_time, message.publish_time, message.data
                return
            except READ_ERRORS as error:
                self.complete = False
                self.problem = f"damaged data ({type(error).__name__}); stopped there"
                return
        yield from self._scan()

    def _merged_chunks(self) -> Iterator[tuple[TopicInfo, int, int, bytes]]:
        """The chunks in file order, merged by log time: a message goes out once no chunk still to come
        starts before it (the summary's chunk indexes say where each starts). Plain tuples on a heap and a
        struct parse of each chunk: mcap's own ordered reader compares objects in Python, several times
        slower on a node's bag, whose chunks overlap by the seconds a tick's messages span."""
        indexes = sorted(self._summary.chunk_indexes, key=lambda index: index.chunk_start_offset)
        later_start = [0] * len(indexes)  # the earliest start of the chunks after each
        earliest = 2 ** 64
        for k in range(len(indexes) - 1, -1, -1):
            later_start[k] = earliest
            earliest = min(earliest, indexes[k].message_start_time)
        heap: list[tuple[int, int, int, int, bytes]] = []
        order = 0
        chunk = 0
        for record in StreamReader(self._stream, emit_chunks=True).records:
            if isinstance(record, Chunk):
                for channel_id, log_time, publish_time, data in _chunk_messages(record):
                    heapq.heappush(heap, (log_time, order, channel_id, publish_time, data))
                    order += 1
                bound = later_start[chunk] if chunk < len(later_start) else 2 ** 64
                chunk += 1
                while heap and heap[0][0] <= bound:
                    log_time, _, channel_id, publish_time, data = heapq.heappop(heap)
                    yield self.topics[channel_id], log_time, publish_time, data
            elif isinstance(record, Message):  # outside any chunk
                heapq.heappush(heap, (record.log_time, order, record.channel_id, record.publish_time, record.data))
                order += 1
        while heap:
            log_time, _, channel_id, publish_time, data = heapq.heappop(heap)
            yield self.topics[channel_id], log_time, publish_time, data

    def _scan(self) -> Iterator[tuple[TopicInfo, int, int, bytes]]:
        schemas: dict[int, Schema] = {}
        counts_from_scan: dict[int, int] = {}
        try:
            for record in StreamReader(self._stream, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.id not in self.topics:
                        self._add_topic(record, schemas.get(record.schema_id))
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Message) and record.channel_id in self.topics:
                    info = self.topics[record.channel_id]
                    counts_from_scan[record.channel_id] = counts_from_scan.get(record.channel_id, 0) + 1
                    info.count = counts_from_scan[record.channel_id]
                    yield info, record.log_time, record.publish_time, record.data
        except READ_ERRORS as error:
            self.problem = f"truncated or damaged after the last whole chunk ({type(error).__name__})"
        if not self.topics:
            raise BagError(self.path, "truncated before its first topic: nothing could be read")

    def close(self) -> None:
        self._stream.close()
