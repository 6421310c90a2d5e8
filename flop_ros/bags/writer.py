"""Write a rosbag2 directory (metadata.yaml + one MCAP file) from serialized (CDR) messages.

The MCAP file is written with the mcap library: profile ``ros2``, one ``ros2msg`` schema per type
holding the complete message definition, one ``cdr`` channel per topic whose metadata carries the
offered QoS profiles and the type hash, as rosbag2's MCAP storage writes them. Chunks are closed
when they reach `chunk_size` bytes or have been open for `chunk_interval` seconds, whichever comes
first, and handed to the operating system at once: a recorder killed with SIGKILL loses at most the
open chunk, and every chunk before it stays readable (``flop_bag repair`` rebuilds the index).
metadata.yaml (rosbag2 format version 9) is written by :meth:`BagWriter.close`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from flop_ros.bags.definitions import message_definition, type_hash
from flop_ros.bags.errors import BagError

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
COMPRESSIONS = ('none', 'zstd')
#: bytes of serialized messages after which the open chunk is closed
DEFAULT_CHUNK_SIZE = 256 * 1024
#: seconds after which the open chunk is closed, so a SIGKILL loses at most about this much data
DEFAULT_CHUNK_INTERVAL = 0.25
_MCAP_COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD}

QosDict = dict[str, Any]


@dataclass
class TopicRecord:
    """One topic of a bag: its name, type, QoS and how many messages were written."""

    name: str
    msgtype: str
    offered_qos_profiles: list[QosDict] = field(default_factory=list)
    type_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclass
class BagSummary:
    """What metadata.yaml says about a bag: its file, time span and topics."""

    mcap_name: str
    start_ns: int
    end_ns: int
    topics: list[TopicRecord]
    ros_distro: str = ROS_DISTRO

    @property
    def message_count(self) -> int:
        """Messages on all topics."""
        return sum(t.message_count for t in self.topics)


def mcap_file_name(bag: Path) -> str:
    """rosbag2's name for the first (only) storage file of the bag directory `bag`."""
    return f'{bag.name}_0.mcap'


def metadata_dict(summary: BagSummary) -> dict[str, Any]:
    """metadata.yaml content (rosbag2 format version 9) for `summary`."""
    duration = max(0, summary.end_ns - summary.start_ns) if summary.topics else 0
    start = summary.start_ns if summary.message_count else 0
    count = summary.message_count
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'relative_file_paths': [summary.mcap_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': t.offered_qos_profiles,
                                'type_description_hash': t.type_hash},
             'message_count': t.message_count}
            for t in summary.topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': summary.mcap_name,
                   'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration},
                   'message_count': count}],
        'custom_data': None,
        'ros_distro': summary.ros_distro,
    }}


def write_metadata(bag: Path, summary: BagSummary) -> None:
    """Write `bag`/metadata.yaml atomically (a temporary file renamed into place)."""
    tmp = bag / (METADATA_FILE + '.tmp')
    tmp.write_text(yaml.safe_dump(metadata_dict(summary), sort_keys=False), encoding='utf-8')
    tmp.replace(bag / METADATA_FILE)


class BagWriter:
    """Writes serialized messages to a new rosbag2 directory with MCAP storage.

    Use :meth:`add_topic` once per topic, :meth:`write` per message, and call :meth:`close` in a
    ``finally`` block (or use the writer as a context manager): close writes the MCAP summary and
    metadata.yaml. Raises BagError when `path` exists already or an argument is invalid.
    """

    def __init__(self, path: str | Path, *, compression: str = 'none', chunk_size: int = DEFAULT_CHUNK_SIZE,
                 chunk_interval: float = DEFAULT_CHUNK_INTERVAL) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f'`compression` must be one of {COMPRESSIONS}, got {compression!r}')
        if chunk_size <= 0 or not chunk_interval > 0.0:
            raise BagError(f'`chunk_size` ({chunk_size}) and `chunk_interval` ({chunk_interval}) must be positive')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists already; a recording needs a new directory')
        try:
            self.path.mkdir(parents=True)
            self._file = (self.path / mcap_file_name(self.path)).open('xb')
        except OSError as exc:
            raise BagError(f'cannot create bag {self.path}: {exc.strerror}') from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_MCAP_COMPRESSION[compression])
        self._writer.start(profile='ros2', library='flop_ros')
        self._file.flush()  # the header on disk at once: even a file killed before its first chunk is an MCAP file
        self._chunk_interval = chunk_interval
        self._chunk_opened: float | None = None
        self._schemas: dict[str, int] = {}
        self._topics: dict[int, TopicRecord] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False

    def add_topic(self, name: str, msgtype: str, *, offered_qos_profiles: list[QosDict] | None = None,
                  topic_type_hash: str | None = None, definition: tuple[str, bytes] | None = None) -> int:
        """Register topic `name` of type `msgtype` ('pkg/msg/Type'); returns its id for :meth:`write`.

        `definition` (schema encoding, data) overrides the definition looked up for the type, and
        `topic_type_hash` the Jazzy hash (repair passes what the killed file held).
        """
        if msgtype not in self._schemas:
            encoding, data = definition or ('ros2msg', message_definition(msgtype).encode())
            self._schemas[msgtype] = self._writer.register_schema(msgtype, encoding, data)
        record = TopicRecord(name, msgtype, list(offered_qos_profiles or []),
                             type_hash(msgtype) if topic_type_hash is None else topic_type_hash)
        qos_text = yaml.safe_dump(record.offered_qos_profiles, sort_keys=False).strip()  # '[]' when none
        channel_id = self._writer.register_channel(
            name, 'cdr', self._schemas[msgtype],
            {'offered_qos_profiles': qos_text, 'topic_type_hash': record.type_hash})
        self._topics[channel_id] = record
        return channel_id

    def write(self, topic_id: int, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one serialized message of topic `topic_id` received at `log_time_ns` [ns]."""
        record = self._topics[topic_id]
        publish_ns = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(topic_id, log_time_ns, data, publish_ns, record.message_count)
        record.message_count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        now = time.monotonic()
        if self._chunk_opened is None:
            self._chunk_opened = now
        elif now - self._chunk_opened >= self._chunk_interval:
            self.flush()

    def flush_if_due(self) -> None:
        """Close the open chunk if it has been open for `chunk_interval` (call it from a timer)."""
        if self._chunk_opened is not None and time.monotonic() - self._chunk_opened >= self._chunk_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the operating system."""
        self._writer.flush()
        self._chunk_opened = None

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.message_count for t in self._topics.values())

    def summary(self) -> BagSummary:
        """What metadata.yaml would say now."""
        return BagSummary(mcap_file_name(self.path), self._start_ns or 0, self._end_ns, list(self._topics.values()))

    def close(self) -> BagSummary:
        """Write the MCAP summary and metadata.yaml; returns what was written. Idempotent."""
        summary = self.summary()
        if self._closed:
            return summary
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()
        write_metadata(self.path, summary)
        return summary

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
