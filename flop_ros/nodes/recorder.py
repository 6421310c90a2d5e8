"""`flop_recorder`: record topics to a rosbag2 directory with MCAP storage, from the serialized bytes.

Parameters: `output` (bag directory to create; default bags/flop_<UTC time>), `topics` (string array;
empty = every topic in the recorder's namespace, /clock included, ROS infrastructure excluded),
`compression` (none | zstd), `chunk_interval` [s] and `chunk_size` [bytes] (a SIGKILL loses at most the
open chunk), `queue_depth`, `discovery_period` [s]. Topics that appear later are picked up.
SIGINT/SIGTERM finalise the bag (index + metadata.yaml).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node

from flop_ros.bags.errors import BagError
from flop_ros.bags.writer import COMPRESSIONS, DEFAULT_CHUNK_INTERVAL, DEFAULT_CHUNK_SIZE, BagWriter
from flop_ros.model import ConfigError
from flop_ros.nodes.bag_topics import (
    TopicSelection,
    message_class,
    qos_to_dict,
    reader_qos,
)
from flop_ros.nodes.common import Param, declare_parameters, run_node

NODE_NAME = 'flop_recorder'
DRAIN_TIMEOUT = 1.0  # [s] longest time spent at the end taking messages still queued
PARAMS = [
    Param('output', '', 'bag directory to create (must not exist); empty = bags/flop_<UTC time>', read_only=True),
    Param('compression', 'none', 'MCAP chunk compression', read_only=True, choices=COMPRESSIONS),
    Param('chunk_interval', DEFAULT_CHUNK_INTERVAL, 'longest time a chunk stays open (bounds the loss on SIGKILL)',
          's', 0.01, 10.0, read_only=True),
    Param('chunk_size', DEFAULT_CHUNK_SIZE, 'largest chunk of serialized messages', 'bytes', 1024, 64 * 2**20,
          read_only=True),
    Param('queue_depth', 1000, 'depth of every subscription queue', '', 1, 100000, read_only=True),
    Param('discovery_period', 0.5, 'period of the search for new topics', 's', 0.05, 10.0, read_only=True),
]


def default_output() -> str:
    """bags/flop_<UTC time>, the default recording directory."""
    return str(Path('bags') / time.strftime('flop_%Y%m%d_%H%M%S', time.gmtime()))


class Recorder(Node):
    """Records every message's bytes to a BagWriter.

    The node itself holds the parameters. The subscriptions, the search for new topics and the
    chunk timer live on a second node, `flop_recorder_sink`, spun by rclpy's EventsExecutor in a
    thread of its own: it takes a message for about a fifth of the CPU time the SingleThreadedExecutor
    needs (17 against 85 us measured at 10 x 1 kHz), and every access to the writer happens in that
    one thread.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_parameters(self, PARAMS)
        self._records = TopicSelection(self, 'record')
        self._depth = int(values['queue_depth'])
        output = values['output'] or default_output()
        try:
            self.writer = BagWriter(output, compression=values['compression'], chunk_size=int(values['chunk_size']),
                                    chunk_interval=float(values['chunk_interval']))
        except BagError as err:
            raise ConfigError(str(err)) from None
        self._now: Callable[[], int] = (
            (lambda: self.get_clock().now().nanoseconds) if self.get_parameter('use_sim_time').value else time.time_ns)
        self._recorded: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._closed = False
        self._sink = Node(f'{NODE_NAME}_sink', context=self.context, namespace=self.get_namespace(),
                          use_global_arguments=False, start_parameter_services=False)
        self._sink.create_timer(float(values['discovery_period']), self.discover)
        self._sink.create_timer(float(values['chunk_interval']) / 2.0, self.writer.flush_if_due)
        self.discover()
        self._executor = EventsExecutor(context=self.context)
        self._executor.add_node(self._sink)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin_sink, name='flop_recorder_sink', daemon=True)
        self._thread.start()
        self.get_logger().info(f'recording to {self.writer.path}'
                               + self._records.describe())

    def _spin_sink(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self._executor.spin_once(timeout_sec=0.1)

    def discover(self) -> None:
        """Subscribe to every wanted topic that has appeared in the graph since the last call."""
        for topic, types in self._sink.get_topic_names_and_types():
            if topic in self._recorded or topic in self._skipped or not self._records(topic):
                continue
            try:
                msg_class = message_class(types[0])
            except ConfigError as err:
                self.get_logger().warning(f'not recording {topic}: {err}')
                self._skipped.add(topic)
                continue
            publishers = self._sink.get_publishers_info_by_topic(topic)
            offered = [qos_to_dict(info.qos_profile) for info in publishers]
            type_hashes = [info.topic_type_hash for info in publishers if info.topic_type_hash.version == 1]
            topic_id = self.writer.add_topic(
                topic, types[0], offered_qos_profiles=offered,
                topic_type_hash=f'RIHS01_{type_hashes[0].value.hex()}' if type_hashes else None)
            self._recorded[topic] = self._sink.create_subscription(
                msg_class, topic, self._writer_callback(topic_id), reader_qos(offered, self._depth), raw=True)

    def _writer_callback(self, topic_id: int) -> Callable[[bytes], None]:
        write, now = self.writer.write, self._now

        def record(data: bytes) -> None:
            write(topic_id, now(), data)
        return record

    def _drain(self) -> None:
        """Write what DDS has delivered but no callback has taken yet (at most DRAIN_TIMEOUT seconds)."""
        deadline = time.monotonic() + DRAIN_TIMEOUT
        while time.monotonic() < deadline:
            before = self.writer.message_count
            for _ in range(50):
                self._executor.spin_once(timeout_sec=0.0)
            if self.writer.message_count == before:
                break

    def destroy_node(self) -> None:
        """Take the messages still queued, finalise the bag (index, metadata.yaml), destroy the nodes."""
        if not self._closed:
            self._closed = True
            self._stop.set()
            self._thread.join(timeout=5.0)
            try:
                if self.context.ok():
                    self._drain()
            finally:
                summary = self.writer.close()
                self.get_logger().info(f'wrote {summary.message_count} messages on {len(summary.topics)} topics '
                                       f'to {self.writer.path}')
                self._executor.shutdown(timeout_sec=1.0)
                self._sink.destroy_node()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_recorder`."""
    return run_node(Recorder, args)


if __name__ == '__main__':
    sys.exit(main())
