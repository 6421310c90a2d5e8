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

from flop_ros.bags.errors import BagError
from flop_ros.bags.reader import FileOrderScan, mcap_path, open_bag, scan_file_order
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
    scan, messages = scan_file_order(source)
    staging = bag / '.repair'
    if staging.exists():
        shutil.rmtree(staging)
    topic_ids: dict[int, int] = {}
    try:
        writer = BagWriter(staging, compression='zstd' if scan.compression == 'zstd' else 'none')
        try:
            for channel_id, log_time, publish_time, data in messages:
                if channel_id not in topic_ids:
                    topic_ids[channel_id] = _add_channel(writer, scan, channel_id)
                writer.write(topic_ids[channel_id], log_time, data, publish_time)
        finally:
            written = writer.close()
        if not scan.has_header:
            raise BagError(f'{source} is not an MCAP file ({scan.stop_reason})')
        if not scan.schemas and not scan.complete:
            raise BagError(f'{source} holds no complete chunk (the recorder was killed within its first '
                           'chunk): nothing to recover')
        (staging / written.mcap_name).replace(source)
        written.mcap_name = source.name
        write_metadata(bag, written)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    open_bag(bag)
    return RepairReport(bag, {t.name: t.message_count for t in written.topics}, repaired=True,
                        stop_reason=scan.stop_reason)


def _add_channel(writer: BagWriter, scan: FileOrderScan, channel_id: int) -> int:
    topic, schema_id, metadata = scan.channels[channel_id]
    name, encoding, data = scan.schemas.get(schema_id, ('', '', b''))
    qos_text = metadata.get('offered_qos_profiles', '')
    qos = yaml.safe_load(qos_text) if qos_text.strip() else []
    return writer.add_topic(topic, name, offered_qos_profiles=qos if isinstance(qos, list) else [],
                            topic_type_hash=metadata.get('topic_type_hash', ''), definition=(encoding, data))
