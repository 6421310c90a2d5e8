"""A bag read into per-topic columns for analysis: a tolerant MCAP scan plus fixed-layout CDR decoding.

Analysis needs a few numbers out of hundreds of thousands of small messages, so this module does not
build message objects. `scan_bag` walks the MCAP records once (chunks decompressed, schemas and
channels collected, the payloads of each channel appended to one buffer) and stops cleanly at the first
truncated or corrupt record, saying where. `decode_numeric` turns the payloads of one stamped or
numeric topic into arrays: every message type used here ends with its float64 values
(PoseStamped: pose; PointStamped: point; WrenchStamped: wrench; Float64MultiArray: data) and stamped
ones start with header.stamp, so equal-length payloads share one layout, which is checked against
rosbags' own deserialisation of the first and last message of each length and then sliced out of all of
them at once with numpy. A layout that does not check out falls back to rosbags, message by message.

Runs without ROS: rosbags' Jazzy typestore is the only message knowledge used.
"""

from __future__ import annotations

import functools
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flop_ros.bags.errors import BagError

Array = NDArray[np.float64]

MAGIC = b'\x89MCAP0\r\n'
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_RECORD = struct.Struct('<BQ')
_OP_MESSAGE_INDEX, _OP_STATISTICS = 0x07, 0x0B
_MESSAGE_HEAD = np.dtype([('length', '<u8'), ('channel', '<u2'), ('sequence', '<u4'), ('log_time', '<u8'),
                          ('publish_time', '<u8')])
_HEAD = struct.Struct('<BQHIQQ')  # opcode, record length, then a message's channel, sequence, log and publish time
_CHUNK = struct.Struct('<QQQI')
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_STAMP = np.dtype([('sec', '<i4'), ('nanosec', '<u4')])
_CDR_LE = b'\x00\x01'


@dataclass
class TopicData:
    """Raw messages of one topic, in file order.

    Attributes:
        topic: full topic name, e.g. '/arm1/tip_pose'.
        msgtype: ROS type, e.g. 'geometry_msgs/msg/PoseStamped'.
        log_ns: receive (log) time of each message [ns].
        sizes: CDR payload size of each message [bytes] (0 for a topic whose payloads were not kept).
        data: the payloads, back to back.
        publish_ns: publish time of each message [ns] (scans with `publish_times` only).
        schema: the channel's schema (encoding, definition text), e.g. ('ros2msg', b'...').
        metadata: the channel's metadata (rosbag2: offered_qos_profiles, topic_type_hash).
    """

    topic: str
    msgtype: str
    log_ns: list[int] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    data: bytearray = field(default_factory=bytearray)
    publish_ns: list[int] = field(default_factory=list)
    schema: tuple[str, bytes] = ('', b'')
    metadata: dict[str, str] = field(default_factory=dict)

    def append(self, log_ns: int, payload: bytes, publish_ns: int | None = None) -> None:
        """Add one message."""
        self.log_ns.append(log_ns)
        self.publish_ns.append(log_ns if publish_ns is None else publish_ns)
        self.sizes.append(len(payload))
        self.data += payload

    @functools.cached_property
    def offsets(self) -> NDArray[np.int64]:
        """Start of each payload in `data`, shape (n,) (computed once, after the scan)."""
        sizes = np.asarray(self.sizes, dtype=np.int64)
        out: NDArray[np.int64] = np.concatenate([[0], np.cumsum(sizes)[:-1]]) if len(sizes) else sizes
        return out

    def payload(self, i: int) -> bytes:
        """The CDR payload of message i."""
        start = int(self.offsets[i])
        return bytes(self.data[start:start + self.sizes[i]])

    def header_stamps(self) -> Array:
        """header.stamp of every message [s] (the 8 bytes after the CDR header), NaN where a payload is short."""
        n = len(self.sizes)
        out = np.full(n, np.nan)
        ok = np.flatnonzero(np.asarray(self.sizes, dtype=np.int64) >= 12)
        if len(ok):
            raw = np.frombuffer(self.data, dtype=np.uint8)[self.offsets[ok, None] + np.arange(4, 12)]
            st = np.ascontiguousarray(raw).view(_STAMP).ravel()
            out[ok] = st['sec'] + st['nanosec'] * 1e-9
        return out

    @functools.cached_property
    def log_time(self) -> Array:
        """Log time of each message [s], shape (n,) (computed once, after the scan)."""
        out: Array = np.asarray(self.log_ns, dtype=np.int64).astype(np.float64) * 1e-9
        return out


@dataclass
class BagScan:
    """Everything `scan_bag` read.

    Attributes:
        path: the bag as given.
        topics: TopicData by full topic name.
        files: the MCAP files read, in order.
        warnings: what was skipped or cut short (a truncated or corrupt tail), one sentence each.
        bytes_total: size of the files [bytes].
        compression: compression of the first chunk ('' none, 'zstd', 'lz4').
    """

    path: Path
    topics: dict[str, TopicData]
    files: list[Path]
    warnings: list[str]
    bytes_total: int
    compression: str = ''

    @property
    def complete(self) -> bool:
        """True when every file was read to its end without a problem."""
        return not self.warnings

    @property
    def message_count(self) -> int:
        """Number of messages read."""
        return sum(len(t.log_ns) for t in self.topics.values())

    def in_log_order(self, topics: Iterable[TopicData]) -> Iterator[tuple[TopicData, int]]:
        """(topic, message index) of every message of `topics`, by log time (ties: in the order given)."""
        chosen = [t for t in topics if t.log_ns]
        if not chosen:
            return
        which = np.concatenate([np.full(len(t.log_ns), k) for k, t in enumerate(chosen)])
        row = np.concatenate([np.arange(len(t.log_ns)) for t in chosen])
        order = np.argsort(np.concatenate([np.asarray(t.log_ns, dtype=np.int64) for t in chosen]), kind='stable')
        for k, i in zip(which[order].tolist(), row[order].tolist(), strict=True):
            yield chosen[k], i


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a bag: a rosbag2 directory (metadata.yaml order, else every *.mcap) or one .mcap file.

    Raises:
        BagError: the path does not exist or holds no MCAP file.
    """
    if path.is_file():
        return [path]
    if not path.is_dir():
        msg = f'{path}: no such bag (neither a rosbag2 directory nor an .mcap file)'
        raise BagError(msg)
    listed = _metadata_files(path / 'metadata.yaml')
    files = [path / name for name in listed if (path / name).is_file()] if listed else []
    if not files:
        files = sorted(p for p in path.iterdir() if p.suffix == '.mcap' and p.is_file())
    if not files:
        msg = f'{path}: no .mcap file in the bag directory'
        raise BagError(msg)
    return files


def _metadata_files(meta: Path) -> list[str]:
    """relative_file_paths of a metadata.yaml; [] when it is missing or unreadable (a killed recording)."""
    if not meta.is_file():
        return []
    import yaml
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        return [str(name) for name in info['relative_file_paths']]
    except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
        return []


def scan_bag(path: Path | str, wanted: Callable[[str, str], bool] | None = None,
             progress: Callable[[int, int], None] | None = None, *, publish_times: bool = False) -> BagScan:
    """Read every message record of a bag into per-topic payload lists.

    Args:
        path: a rosbag2 directory or an .mcap file.
        wanted: (topic, msgtype) -> keep its payloads; others are only counted (sizes 0).
        progress: called as progress(bytes_done, bytes_total) after each chunk.
        publish_times: also keep every message's publish time (TopicData.publish_ns).

    Returns:
        The scan; a truncated or corrupt file ends it early with a warning, not an exception.

    Raises:
        BagError: no MCAP file, a file that is not MCAP, or not a single message readable.
    """
    files = bag_files(Path(path))
    scan = BagScan(path=Path(path), topics={}, files=files, warnings=[],
                   bytes_total=sum(f.stat().st_size for f in files))
    done = 0
    for file in files:
        data = _file_bytes(file, scan.warnings)
        if data[:len(MAGIC)] != MAGIC:
            if not scan.warnings:
                scan.warnings.append(f'{file.name}: not an MCAP file (bad magic bytes)')
            continue
        walker = _Walker(scan, wanted or (lambda topic, msgtype: True), publish_times)
        before = scan.message_count
        try:
            walker.walk(data, len(MAGIC), len(data), top_level=True, done_before=done, progress=progress)
        except _CorruptError as err:
            scan.warnings.append(f'{file.name}: {err}; read {scan.message_count - before} messages before it')
        done += len(data)
    if scan.message_count == 0:
        reason = '; '.join(scan.warnings) or 'the bag holds no messages'
        msg = f'{path}: nothing readable ({reason})'
        raise BagError(msg)
    return scan


def indexed_counts(file: Path) -> dict[str, int] | None:
    """Messages per topic from the summary section (Statistics and Channel records) that closes `file`.

    Returns None when the file has no intact summary (a killed recording, a cut file).

    Raises:
        BagError: the file is not an MCAP file.
    """
    data = file.read_bytes()
    if data[:len(MAGIC)] != MAGIC:
        msg = f'{file}: not an MCAP file (bad magic bytes)'
        raise BagError(msg)
    footer = len(data) - len(MAGIC) - 29
    if footer < len(MAGIC) or data[-len(MAGIC):] != MAGIC or data[footer] != _OP_FOOTER:
        return None
    summary_start, _, crc = struct.unpack_from('<QQI', data, footer + 9)
    if not len(MAGIC) <= summary_start <= footer or (crc and zlib.crc32(data[summary_start:footer + 25]) != crc):
        return None
    topics: dict[int, str] = {}
    counts: dict[int, int] | None = None
    pos = summary_start
    while pos + 9 <= footer:
        op, length = _RECORD.unpack_from(data, pos)
        body, pos = pos + 9, pos + 9 + length
        if pos > footer:
            return None
        if op == _OP_CHANNEL:
            channel_id, = _U16.unpack_from(data, body)
            topics[channel_id] = _string(data, body + 4)[0]
        elif op == _OP_STATISTICS:
            n, = _U32.unpack_from(data, body + 42)  # after the counts and the start and end times
            rows = struct.iter_unpack('<HQ', data[body + 46:body + 46 + n])
            counts = dict(rows)
    if counts is None or pos != footer:
        return None
    return {topics.get(cid, f'<channel {cid}>'): n for cid, n in counts.items()}


def _file_bytes(file: Path, warnings: list[str]) -> bytes:
    data = file.read_bytes()
    if file.suffix == '.zstd':  # rosbag2 file compression
        import zstandard
        try:
            out: bytes = zstandard.ZstdDecompressor().decompressobj().decompress(data)
            return out
        except zstandard.ZstdError as err:
            warnings.append(f'{file.name}: zstd decompression failed ({err})')
            return b''
    return data


class _CorruptError(Exception):
    """Where and why a walk stopped."""


class _Walker:
    """One pass over the records of one file (chunks recursed into)."""

    def __init__(self, scan: BagScan, wanted: Callable[[str, str], bool], publish_times: bool) -> None:
        self.scan = scan
        self.wanted = wanted
        self.publish_times = publish_times
        self.schemas: dict[int, tuple[str, str, bytes]] = {}  # id -> (name, encoding, definition)
        self.channels: dict[int, tuple[TopicData, bool]] = {}

    def walk(self, buf: bytes, pos: int, end: int, *, top_level: bool, done_before: int = 0,
             progress: Callable[[int, int], None] | None = None, log_range: tuple[int, int] = (0, 2**63 - 1)) -> None:
        # the hot loop: one unpack reads a record header plus, for a message, its channel and log time
        head, record, channels = _HEAD.unpack_from, _RECORD.unpack_from, self.channels
        publish_times = self.publish_times
        log_lo, log_hi = log_range
        view = memoryview(buf)
        while pos < end:
            if end - pos >= _HEAD.size:
                op, length, channel_id, _, log_ns, publish_ns = head(buf, pos)
            elif end - pos >= 9:
                (op, length), channel_id, log_ns, publish_ns = record(buf, pos), -1, 0, 0
            else:  # a partial record header
                raise _CorruptError(f'truncated at byte {pos}' if top_level
                               else f'corrupt chunk (record header past its end at byte {pos})')
            body, pos = pos + 9, pos + 9 + length
            if pos > end:
                where = 'truncated' if top_level else 'corrupt chunk'
                raise _CorruptError(f'{where} (record of {length} bytes at byte {body - 9} runs past the end)')
            if op == _OP_MESSAGE:
                entry = channels.get(channel_id)
                if entry is None or length < 22 or not log_lo <= log_ns <= log_hi:
                    raise _CorruptError(f'bad message record (channel {channel_id}, {length} bytes) at byte {body - 9}')
                topic = entry[0]
                topic.log_ns.append(log_ns)
                if publish_times:
                    topic.publish_ns.append(publish_ns)
                if entry[1]:
                    topic.data += view[body + 22:pos]
                    topic.sizes.append(pos - body - 22)
                else:
                    topic.sizes.append(0)
            elif op == _OP_CHUNK:
                self._chunk_or_skip(buf, body, pos, _message_index(buf, pos, end))
                if progress is not None:
                    progress(done_before + pos, self.scan.bytes_total)
            elif op == _OP_CHANNEL:
                self._channel(buf, body)
            elif op == _OP_SCHEMA:
                self._schema(buf, body)
            elif op == _OP_FOOTER:  # only the closing magic bytes follow
                return
            elif op == 0x00:
                raise _CorruptError(f'corrupt record (opcode 0) at byte {body - 9}')

    def _chunk_or_skip(self, buf: bytes, body: int, end: int, index: dict[int, NDArray[np.uint64]] | None) -> None:
        """Read one chunk; a corrupt one is skipped whole (with a warning), the file's later chunks still count."""
        before = {topic.topic: (len(topic.log_ns), len(topic.data)) for topic, _ in self.channels.values()}
        try:
            self._chunk(buf, body, end, index)
        except _CorruptError as err:
            for topic, _ in self.channels.values():  # back to where the chunk started (new channels: empty)
                n, size = before.get(topic.topic, (0, 0))
                del topic.log_ns[n:], topic.publish_ns[n:], topic.sizes[n:], topic.data[size:]
            text = str(err) if str(err).startswith('corrupt chunk') else f'corrupt chunk at byte {body - 9} ({err})'
            self.scan.warnings.append(f'{text}: skipped it')

    def _chunk(self, buf: bytes, body: int, end: int, index: dict[int, NDArray[np.uint64]] | None) -> None:
        start_ns, end_ns, size, crc = _CHUNK.unpack_from(buf, body)
        compression, at = _string(buf, body + 28)
        self.scan.compression = self.scan.compression or compression
        n, = _U64.unpack_from(buf, at)
        compressed = buf[at + 8:at + 8 + n]
        if at + 8 + n > end:
            raise _CorruptError(f'corrupt chunk at byte {body - 9} (data runs past the record)')
        try:
            records = _decompress(compressed, compression, size)
        except Exception as err:  # zstd/lz4 raise their own types; all mean a bad chunk
            raise _CorruptError(f'corrupt chunk at byte {body - 9} ({compression}: {err})') from None
        if len(records) != size or (crc and zlib.crc32(records) != crc):
            raise _CorruptError(f'corrupt chunk at byte {body - 9} (size or CRC mismatch)')
        if index is None or not self._indexed(records, index, (start_ns, end_ns)):
            self.walk(records, 0, size, top_level=False, log_range=(start_ns, end_ns))

    def _indexed(self, records: bytes, index: dict[int, NDArray[np.uint64]], log_range: tuple[int, int]) -> bool:
        """Read a chunk's messages through the message index that follows it, without a per-record loop.

        Returns False, having added no message, when the index does not describe the chunk exactly (a
        message it misses, an offset that is not a message of its channel, overlapping records).
        """
        size = len(records)
        raw = np.frombuffer(records, dtype=np.uint8)
        channel = np.concatenate([np.full(len(e), cid, dtype=np.int64) for cid, e in index.items()])
        entries = np.concatenate(list(index.values()))
        order = np.argsort(entries[:, 1], kind='stable')
        channel, log, off = channel[order], entries[order, 0], entries[order, 1].astype(np.int64)
        if len(off) == 0 or off[0] < 0 or off[-1] > size - 31 or any(c not in self.channels for c in index):
            return False
        head = _rows(raw, off, 31)
        fields = head[:, 1:].view(_MESSAGE_HEAD).ravel()
        ends = off + 9 + fields['length'].astype(np.int64)
        if not ((head[:, 0] == _OP_MESSAGE).all() and (fields['channel'] == channel).all()
                and (fields['log_time'] == log).all() and (fields['length'] >= 22).all()
                and (ends[:-1] <= off[1:]).all() and ends[-1] <= size
                and ((log >= log_range[0]) & (log <= log_range[1])).all()):
            return False
        gaps = np.flatnonzero(np.concatenate([[off[0] > 0], ends[:-1] < off[1:], [ends[-1] < size]]))
        starts = np.concatenate([[0], ends])[gaps]
        stops = np.concatenate([off, [size]])[gaps]
        if not all(self._definitions(records, int(a), int(b)) for a, b in zip(starts, stops, strict=True)):
            return False
        for cid in np.unique(channel).tolist():
            topic, keep = self.channels[cid]
            mine = channel == cid
            topic.log_ns.extend(log[mine].tolist())
            if self.publish_times:
                topic.publish_ns.extend(fields['publish_time'][mine].tolist())
            if not keep:
                topic.sizes.extend([0] * int(mine.sum()))
                continue
            first, sizes = off[mine] + 31, ends[mine] - off[mine] - 31
            if sizes.min() == sizes.max():
                topic.data += _rows(raw, first, int(sizes[0])).tobytes()
            else:
                for a, n in zip(first.tolist(), sizes.tolist(), strict=True):
                    topic.data += records[a:a + n]
            topic.sizes.extend(sizes.tolist())
        return True

    def _definitions(self, records: bytes, pos: int, end: int) -> bool:
        """Read the schema and channel records between indexed messages; False on anything else there."""
        while pos < end:
            if end - pos < 9:
                return False
            op, length = _RECORD.unpack_from(records, pos)
            body, pos = pos + 9, pos + 9 + length
            if pos > end or op in (_OP_MESSAGE, _OP_CHUNK, 0x00):
                return False
            if op == _OP_CHANNEL:
                self._channel(records, body)
            elif op == _OP_SCHEMA:
                self._schema(records, body)
        return True

    def _schema(self, buf: bytes, body: int) -> None:
        schema_id, = _U16.unpack_from(buf, body)
        name, at = _string(buf, body + 2)
        encoding, at = _string(buf, at)
        n, = _U32.unpack_from(buf, at)
        self.schemas[schema_id] = (name, encoding, bytes(buf[at + 4:at + 4 + n]))

    def _channel(self, buf: bytes, body: int) -> None:
        channel_id, schema_id = struct.unpack_from('<HH', buf, body)
        topic, at = _string(buf, body + 4)
        _, at = _string(buf, at)  # message encoding (cdr)
        n, = _U32.unpack_from(buf, at)
        metadata, at, end = {}, at + 4, at + 4 + n
        while at < end:
            key, at = _string(buf, at)
            metadata[key], at = _string(buf, at)
        msgtype, encoding, definition = self.schemas.get(schema_id, ('', '', b''))
        known = self.scan.topics.get(topic)
        if known is None:
            known = self.scan.topics[topic] = TopicData(topic, msgtype, schema=(encoding, definition),
                                                        metadata=metadata)
        self.channels[channel_id] = (known, self.wanted(topic, msgtype))


def _rows(raw: NDArray[np.uint8], starts: NDArray[np.int64], length: int) -> NDArray[np.uint8]:
    """raw[s:s + length] for every s in starts, as one (n, length) array (a row gather, no index matrix)."""
    out: NDArray[np.uint8] = np.lib.stride_tricks.sliding_window_view(raw, length)[starts]
    return out


def _message_index(buf: bytes, pos: int, end: int) -> dict[int, NDArray[np.uint64]] | None:
    """The MessageIndex records right after a chunk: channel -> (log_time, offset) rows; None if there are none."""
    index: dict[int, NDArray[np.uint64]] = {}
    while end - pos >= 15 and buf[pos] == _OP_MESSAGE_INDEX:
        length, = _U64.unpack_from(buf, pos + 1)
        channel_id, n_bytes = struct.unpack_from('<HI', buf, pos + 9)
        if pos + 9 + length > end or n_bytes % 16 or 6 + n_bytes > length:
            return None  # cut short (a killed recorder): read the chunk record by record
        rows = np.frombuffer(buf, dtype='<u8', count=n_bytes // 8, offset=pos + 15).reshape(-1, 2)
        index[channel_id] = np.concatenate([index[channel_id], rows]) if channel_id in index else rows
        pos += 9 + length
    return index or None


def _string(buf: bytes, at: int) -> tuple[str, int]:
    n, = _U32.unpack_from(buf, at)
    return bytes(buf[at + 4:at + 4 + n]).decode('utf-8', 'replace'), at + 4 + n


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        raw: bytes = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        return raw
    if compression == 'lz4':
        import lz4.frame
        out: bytes = lz4.frame.decompress(data)
        return out
    msg = f'unsupported compression {compression!r}'
    raise ValueError(msg)


# --- fixed-layout CDR ---------------------------------------------------------------------------

def _pose_values(msg: Any) -> list[float]:
    p, o = msg.pose.position, msg.pose.orientation
    return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]


def _point_values(msg: Any) -> list[float]:
    return [msg.point.x, msg.point.y, msg.point.z]


def _wrench_values(msg: Any) -> list[float]:
    f, t = msg.wrench.force, msg.wrench.torque
    return [f.x, f.y, f.z, t.x, t.y, t.z]


def _array_values(msg: Any) -> list[float]:
    return [float(x) for x in msg.data]


def _no_values(msg: Any) -> list[float]:
    return []


#: msgtype -> (has a stamp right after the CDR header, the float64 values that end the message)
NUMERIC_LAYOUTS: dict[str, tuple[bool, Callable[[Any], list[float]]]] = {
    'geometry_msgs/msg/PoseStamped': (True, _pose_values),
    'geometry_msgs/msg/PointStamped': (True, _point_values),
    'geometry_msgs/msg/WrenchStamped': (True, _wrench_values),
    'std_msgs/msg/Float64MultiArray': (False, _array_values),
    'rosgraph_msgs/msg/Clock': (True, _no_values),
}


@dataclass
class Numeric:
    """Decoded numeric columns of one topic.

    Attributes:
        log_time: receive time [s], shape (n,).
        stamp: header.stamp (Clock: the clock) [s], shape (n,); NaN for unstamped types.
        values: the float64 values that end each message, shape (n, k); messages with a different
            count than the first readable message, or that do not deserialise, are dropped.
        dropped: how many were dropped.
    """

    log_time: Array
    stamp: Array
    values: Array
    dropped: int = 0


@functools.lru_cache(maxsize=1)
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _store_for(topic: TopicData) -> Any:
    """A typestore for the topic's type: its own (ros2msg) schema from the bag, else rosbags' Jazzy store.

    The bag's definitions are a few types, parsed in milliseconds; the Jazzy store imports and builds
    every ROS 2 type, which costs a fresh `flop_analyze` a third of a second.
    """
    encoding, definition = topic.schema
    if encoding != 'ros2msg' or not definition:
        return _typestore()
    return _store_from_definition(topic.msgtype, definition) or _typestore()


@functools.lru_cache(maxsize=64)
def _store_from_definition(msgtype: str, definition: bytes) -> Any:
    """The typestore of `msgtype` as rosbag2 defines it (main text, `MSG: pkg/Type` sections); None if unparsable."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    try:
        main, *sections = definition.decode('utf-8').split('=' * 80 + '\n')
        types = dict(get_types_from_msg(main, msgtype))
        for section in sections:
            head, _, text = section.partition('\n')
            name = head.removeprefix('MSG:').strip()
            if '/msg/' not in name:
                name = name.replace('/', '/msg/', 1)
            types.update(get_types_from_msg(text, name))
        store = get_typestore(Stores.EMPTY)
        store.register(types)
    except Exception:  # an unusual or damaged definition: rosbags' own Jazzy types instead
        return None
    return store


def decode_numeric(topic: TopicData, typestore: Any | None = None) -> Numeric:
    """Stamp and float64 tail of every message of a topic whose type is in NUMERIC_LAYOUTS.

    Raises:
        ValueError: the topic's type has no numeric layout here.
    """
    if topic.msgtype not in NUMERIC_LAYOUTS:
        msg = f'`topic` {topic.topic}: type {topic.msgtype!r} has no numeric layout'
        raise ValueError(msg)
    store = typestore or _store_for(topic)
    stamped, values_of = NUMERIC_LAYOUTS[topic.msgtype]
    n = len(topic.sizes)
    width = _width(topic, store, values_of)
    stamp = np.full(n, np.nan)
    values = np.full((n, max(width, 0)), np.nan)
    keep = np.zeros(n, dtype=bool)
    lengths = np.asarray(topic.sizes, dtype=np.int64)
    raw = np.frombuffer(topic.data, dtype=np.uint8)
    if n and lengths.min() == lengths.max():
        groups = [np.arange(n)]
    else:
        by_length = np.argsort(lengths, kind='stable')
        groups = np.split(by_length, np.flatnonzero(np.diff(lengths[by_length])) + 1) if n else []
    for group in groups if width >= 0 else []:
        length = int(lengths[group[0]])
        ends = (int(group[0]), int(group[-1]))
        try:
            ref = [store.deserialize_cdr(topic.payload(i), topic.msgtype) for i in ends]
        except Exception:  # rosbags raises assorted errors on garbage; such rows are dropped
            ref = []
        if ref and length >= 12 + 8 * width and all(
                _matches(topic.payload(i), values_of(m), width, stamped, m) for i, m in zip(ends, ref, strict=True)):
            if len(group) == n:  # one layout for all: the buffer is the matrix
                block = raw.reshape(n, length)
            else:
                block = raw[topic.offsets[group, None] + np.arange(length)]
            if stamped:
                st = np.ascontiguousarray(block[:, 4:12]).view(_STAMP).ravel()
                stamp[group] = st['sec'] + st['nanosec'] * 1e-9
            values[group] = np.ascontiguousarray(block[:, length - 8 * width:]).view('<f8')
            keep[group] = True
            continue
        for i, m in decode_messages(topic, store, group.tolist(), with_index=True):
            vals = values_of(m)
            if len(vals) == width:
                values[i], keep[i] = vals, True
                if stamped:
                    stamp[i] = _stamp_of(m)
    return Numeric(log_time=topic.log_time[keep], stamp=stamp[keep], values=values[keep], dropped=int(n - keep.sum()))


def _width(topic: TopicData, store: Any, values_of: Callable[[Any], list[float]]) -> int:
    """Number of float64 values of the first message that deserialises (-1: none of the first 10 does)."""
    for i in range(min(10, len(topic.sizes))):
        try:
            return len(values_of(store.deserialize_cdr(topic.payload(i), topic.msgtype)))
        except Exception:  # garbage in a payload: try the next one
            continue
    return -1


def _stamp_of(msg: Any) -> float:
    t = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return float(t.sec + t.nanosec * 1e-9)


def _matches(payload: bytes, values: list[float], k: int, stamped: bool, msg: Any) -> bool:
    if payload[:2] != _CDR_LE:
        return False
    tail = np.frombuffer(payload[len(payload) - 8 * k:], dtype='<f8') if k else np.empty(0)
    if not np.array_equal(tail, np.asarray(values, dtype=float), equal_nan=True):
        return False
    if stamped:
        sec, nanosec = struct.unpack_from('<iI', payload, 4)
        return float(sec + nanosec * 1e-9) == _stamp_of(msg)
    return True


def decode_messages(topic: TopicData, typestore: Any | None = None, indices: Iterable[int] | None = None, *,
                    with_index: bool = False) -> list[tuple[Any, Any]]:
    """Deserialise the chosen messages (all by default) with rosbags; a garbled message is skipped.

    Returns:
        (log time [s], or with `with_index` the message's index; the message) per readable message.
    """
    store = typestore or _store_for(topic)
    out = []
    for i in range(len(topic.sizes)) if indices is None else indices:
        try:
            msg = store.deserialize_cdr(topic.payload(i), topic.msgtype)
        except Exception:  # a garbled message is skipped, the rest still count
            continue
        out.append((i if with_index else topic.log_ns[i] * 1e-9, msg))
    return out
