"""Read rosbag2 directories with MCAP storage: metadata, the file's index, raw messages in time order.

The MCAP records are read by `columns` (the one MCAP reading layer of the bag tools); this module
adds the rosbag2 directory: metadata.yaml, checked against the file's index.

Every failure (no such bag, a recording that was killed, a truncated or corrupt file) raises
BagError with one line naming the bag and what to do, never a parser's traceback.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from flop_ros.bags.columns import indexed_counts, scan_bag
from flop_ros.bags.errors import BagError
from flop_ros.bags.writer import METADATA_FILE, BagSummary, TopicRecord


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, type, receive time [ns] and its serialized (CDR) bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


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
    """metadata.yaml checked against the MCAP file's own index (the message counts of its summary).

    Raises BagError when either is missing, truncated or corrupt, or when they disagree.
    """
    bag = Path(bag)
    summary = read_metadata(bag)
    path = mcap_path(bag)
    counts = indexed_counts(path)
    if counts is None:
        raise BagError(f'{path} has no index (the recording was killed or the file was cut): '
                       f'run `flop_bag repair {bag}`')
    for topic in summary.topics:
        if counts.get(topic.name, 0) != topic.message_count:
            raise BagError(f'{bag}: metadata.yaml counts {topic.message_count} messages on {topic.name}, '
                           f'the MCAP file {counts.get(topic.name, 0)}')
    return summary


def iter_messages(bag: str | Path, topics: list[str] | None = None) -> Iterator[RawMessage]:
    """The raw messages of `bag` (all topics, or those in `topics`) in receive-time order.

    The whole file is read (`columns.scan_bag`, chunk CRCs checked) before the first message is
    returned, so a damaged chunk raises BagError before anything was used.
    """
    bag = Path(bag)
    if open_bag(bag).message_count == 0:
        return
    path = mcap_path(bag)
    selected = None if topics is None else set(topics)
    scan = scan_bag(path, wanted=lambda topic, _: selected is None or topic in selected)
    if scan.warnings:
        raise BagError(f'{path} is truncated or corrupt ({scan.warnings[0]})')
    chosen = [t for t in scan.topics.values() if selected is None or t.topic in selected]
    for topic, i in scan.in_log_order(chosen):
        yield RawMessage(topic.topic, topic.msgtype, topic.log_ns[i], topic.payload(i))
