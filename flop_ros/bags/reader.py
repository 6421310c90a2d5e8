"""Read rosbag2 directories with MCAP storage: metadata, the file's index, raw messages in time order.

Every failure (no such bag, a recording that was killed, a truncated or corrupt file) raises
BagError with one line naming the bag and what to do, never a parser's traceback.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import SeekingReader
from mcap.stream_reader import StreamReader, breakup_chunk

from flop_ros.bags.errors import BagError
from flop_ros.bags.writer import METADATA_FILE, BagSummary, TopicRecord


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, type, receive time [ns] and its serialized (CDR) bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@contextlib.contextmanager
def _corrupt_as_bag_error(what: str) -> Iterator[None]:
    """Turn whatever a parser of damaged bytes raises (struct, zstd, CRC, EOF...) into one BagError."""
    try:
        yield
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of the parser means a damaged file
        reason = str(exc) or type(exc).__name__
        raise BagError(f'{what} is truncated or corrupt ({reason})') from None


def mcap_path(bag: str | Path) -> Path:
    """The MCAP file of bag directory `bag` (the one metadata.yaml names, else the only .mcap in it)."""
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag directory')
    meta = bag / METADATA_FILE
    if meta.is_file():
        files = _bag_info(bag).get('relative_file_paths') or []
        if len(files) != 1:
            raise BagError(f'{bag}: metadata.yaml must name exactly one storage file, it names {len(files)}')
        path = bag / str(files[0])
        if not path.is_file():
            raise BagError(f'{bag}: storage file {files[0]} named in metadata.yaml is missing')
        return path
    found = sorted(bag.glob('*.mcap'))
    if len(found) != 1:
        raise BagError(f'{bag}: expected one .mcap file in a bag without metadata.yaml, found {len(found)}')
    return found[0]


def _bag_info(bag: Path) -> dict[str, Any]:
    try:
        loaded = yaml.safe_load((bag / METADATA_FILE).read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagError(f'{bag}: metadata.yaml cannot be read ({type(exc).__name__})') from None
    info = loaded.get('rosbag2_bagfile_information') if isinstance(loaded, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{bag}: metadata.yaml has no rosbag2_bagfile_information')
    if info.get('storage_identifier') != 'mcap':
        raise BagError(f'{bag}: storage {info.get("storage_identifier")!r} is not supported (mcap only)')
    return info


def read_metadata(bag: str | Path) -> BagSummary:
    """The bag's metadata.yaml as a BagSummary; a bag without one (killed recording) raises BagError."""
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag directory')
    if not (bag / METADATA_FILE).is_file():
        killed = bool(list(bag.glob('*.mcap')))
        hint = f' (the recording was not closed: run `flop_bag repair {bag}`)' if killed else ''
        raise BagError(f'{bag}: no metadata.yaml{hint}')
    info = _bag_info(bag)
    try:
        topics = [TopicRecord(name=t['topic_metadata']['name'], msgtype=t['topic_metadata']['type'],
                              offered_qos_profiles=_qos_list(t['topic_metadata'].get('offered_qos_profiles')),
                              type_hash=t['topic_metadata'].get('type_description_hash', ''),
                              serialization_format=t['topic_metadata'].get('serialization_format', 'cdr'),
                              message_count=int(t['message_count']))
                  for t in info.get('topics_with_message_count') or []]
        start = int(info['starting_time']['nanoseconds_since_epoch'])
        duration = int(info['duration']['nanoseconds'])
        files = info['relative_file_paths']
    except (KeyError, TypeError, ValueError) as exc:
        raise BagError(f'{bag}: metadata.yaml is incomplete ({type(exc).__name__}: {exc})') from None
    return BagSummary(str(files[0]) if files else '', start, start + duration, topics,
                      str(info.get('ros_distro') or ''))


def _qos_list(value: object) -> list[dict[str, Any]]:
    if isinstance(value, str):  # metadata version <= 8 stores the profiles as a YAML string
        value = yaml.safe_load(value) if value.strip() else []
    return [q for q in value if isinstance(q, dict)] if isinstance(value, list) else []


def open_bag(bag: str | Path) -> BagSummary:
    """metadata.yaml checked against the MCAP file's own index (summary, message counts).

    Raises BagError when either is missing, truncated or corrupt, or when they disagree.
    """
    bag = Path(bag)
    summary = read_metadata(bag)
    path = mcap_path(bag)
    with _corrupt_as_bag_error(str(path)), path.open('rb') as stream:
        index = SeekingReader(stream).get_summary()
    if index is None or index.statistics is None:
        raise BagError(f'{path} has no index (the recording was killed or the file was cut): '
                       f'run `flop_bag repair {bag}`')
    counts = {index.channels[cid].topic: n for cid, n in index.statistics.channel_message_counts.items()
              if cid in index.channels}
    for topic in summary.topics:
        if counts.get(topic.name, 0) != topic.message_count:
            raise BagError(f'{bag}: metadata.yaml counts {topic.message_count} messages on {topic.name}, '
                           f'the MCAP file {counts.get(topic.name, 0)}')
    return summary


def iter_messages(bag: str | Path, topics: list[str] | None = None) -> Iterator[RawMessage]:
    """The raw messages of `bag` (all topics, or those in `topics`) in receive-time order.

    Chunk CRCs are checked as the chunks are read: damage found part-way raises BagError then.
    """
    bag = Path(bag)
    open_bag(bag)
    path = mcap_path(bag)
    with _corrupt_as_bag_error(str(path)), path.open('rb') as stream:
        reader = SeekingReader(stream, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            yield RawMessage(channel.topic, schema.name if schema else '', message.log_time, message.data)


@dataclass
class FileOrderScan:
    """What a sequential read of a (possibly killed) MCAP file found before it stopped."""

    schemas: dict[int, tuple[str, str, bytes]]          # id -> (name, encoding, data)
    channels: dict[int, tuple[str, int, dict[str, str]]]  # id -> (topic, schema id, metadata)
    compression: str = ''
    has_header: bool = False     # the file starts like an MCAP file
    complete: bool = False       # the file ended with a footer
    stop_reason: str = ''        # why reading stopped early, if it did


def scan_file_order(path: Path) -> tuple[FileOrderScan, Iterator[tuple[int, int, int, bytes]]]:
    """Read `path` record by record in file order, as far as it is intact.

    Returns the scan state and an iterator of (channel id, log time, publish time, data) of every
    message in a complete chunk. The scan's schemas and channels fill up while iterating; when the
    iterator ends, `complete` tells whether the file was whole, and `stop_reason` where it broke.
    """
    scan = FileOrderScan({}, {})

    def messages() -> Iterator[tuple[int, int, int, bytes]]:
        from mcap.records import Channel, Chunk, Footer, Header, Message, Schema

        try:
            with path.open('rb') as stream:
                for record in StreamReader(stream, emit_chunks=True, validate_crcs=True).records:
                    inner = [record]
                    scan.has_header = scan.has_header or isinstance(record, Header)
                    if isinstance(record, Chunk):
                        scan.compression = scan.compression or record.compression
                        inner = breakup_chunk(record, validate_crc=True)
                    for item in inner:
                        if isinstance(item, Schema):
                            scan.schemas[item.id] = (item.name, item.encoding, item.data)
                        elif isinstance(item, Channel):
                            scan.channels[item.id] = (item.topic, item.schema_id, dict(item.metadata))
                        elif isinstance(item, Message) and item.channel_id in scan.channels:
                            yield item.channel_id, item.log_time, item.publish_time, item.data
                    if isinstance(record, Footer):
                        scan.complete = True
        except Exception as exc:  # noqa: BLE001 - the first damaged record ends the readable prefix
            scan.stop_reason = str(exc) or type(exc).__name__

    return scan, messages()
