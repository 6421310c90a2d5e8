"""Turn a killed recording (an MCAP file without index, no metadata.yaml) into a normal bag.

The file is read in file order as far as it is intact (every complete chunk), its messages are
written to a fresh MCAP file with the same schemas, channels and chunk compression, which then
replaces the damaged one, and metadata.yaml is written. Nothing else is touched.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from flop_ros.bags.columns import MAGIC, BagScan, TopicData, scan_bag
from flop_ros.bags.errors import BagError
from flop_ros.bags.reader import mcap_path, open_bag
from flop_ros.bags.writer import BagWriter, write_metadata


@dataclass(frozen=True)
class RepairReport:
    """What a repair recovered: messages per topic, and whether the file had to be rebuilt."""

    bag: Path
    recovered: dict[str, int]
    repaired: bool
    stop_reason: str = ''

    @property
    def message_count(self) -> int:
        """Messages in the bag after the repair."""
        return sum(self.recovered.values())

    def describe(self) -> str:
        """One line for the user: what was recovered."""
        if not self.repaired:
            return f'{self.bag}: intact bag, nothing to repair ({self.message_count} messages)'
        topics = ', '.join(f'{t} {n}' for t, n in sorted(self.recovered.items())) or 'none'
        return (f'{self.bag}: recovered {self.message_count} messages on {len(self.recovered)} topics '
                f'({topics}); the last, unfinished chunk is lost')


def repair_bag(bag: str | Path) -> RepairReport:
    """Rebuild the index and metadata.yaml of `bag` if it lacks them; an intact bag is left as it is.

    Raises BagError when not even the file header can be read.
    """
    bag = Path(bag)
    try:
        summary = open_bag(bag)
        return RepairReport(bag, {t.name: t.message_count for t in summary.topics}, repaired=False)
    except BagError:
        pass
    source = mcap_path(bag)
    scan = _readable_prefix(source)
    staging = bag / '.repair'
    if staging.exists():
        shutil.rmtree(staging)
    try:
        writer = BagWriter(staging, compression='zstd' if scan.compression == 'zstd' else 'none')
        try:
            ids = {name: _add_topic(writer, topic) for name, topic in scan.topics.items() if topic.log_ns}
            for topic, i in scan.in_log_order(scan.topics.values()):
                writer.write(ids[topic.topic], topic.log_ns[i], topic.payload(i), topic.publish_ns[i])
        finally:
            written = writer.close()
        (staging / written.mcap_name).replace(source)
        written.mcap_name = source.name
        write_metadata(bag, written)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    open_bag(bag)
    return RepairReport(bag, {t.name: t.message_count for t in written.topics}, repaired=True,
                        stop_reason='; '.join(scan.warnings))


def _readable_prefix(source: Path) -> BagScan:
    """Every message of the complete chunks of `source`; BagError when there is none."""
    try:
        return scan_bag(source, publish_times=True)
    except BagError:
        if source.read_bytes()[:len(MAGIC)] != MAGIC:
            raise BagError(f'{source} is not an MCAP file (bad magic bytes)') from None
        raise BagError(f'{source} holds no complete chunk (the recorder was killed within its first '
                       'chunk): nothing to recover') from None


def _add_topic(writer: BagWriter, topic: TopicData) -> int:
    qos_text = topic.metadata.get('offered_qos_profiles', '')
    qos = yaml.safe_load(qos_text) if qos_text.strip() else []
    return writer.add_topic(topic.topic, topic.msgtype, offered_qos_profiles=qos if isinstance(qos, list) else [],
                            topic_type_hash=topic.metadata.get('topic_type_hash', ''), definition=topic.schema)
