"""`flop_player`: replay a rosbag2 MCAP bag with its original timing scaled by `rate`, raw bytes.

Parameters: `bag` (directory), `rate` (1.0 = recorded speed), `loop` (false), `topics` (string array;
empty = all), `remap` (string array of 'from:=to', recorded name to published name), `publish_clock`
(publish /clock with the recorded times; a recorded /clock is then not replayed), `clock_rate_hz`,
`wait_for_subscribers` [s] (before the first message, wait up to this long until every topic has a
matched subscriber), `queue_depth`. The messages' serialized bytes are published as they were
recorded (no re-serialisation). The process exits 0 when the bag has been played (not looping).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from flop_ros.bags.errors import BagError
from flop_ros.bags.reader import iter_messages, open_bag
from flop_ros.model import ConfigError
from flop_ros.nodes.bag_topics import declare_string_array, message_class, writer_qos
from flop_ros.nodes.common import Param, declare_parameters, run_node

NODE_NAME = 'flop_player'
CLOCK_TOPIC = '/clock'
ACK_TIMEOUT = 2.0  # [s] longest wait for subscribers to acknowledge the last messages
PARAMS = [
    Param('bag', '', 'bag directory to play', read_only=True),
    Param('rate', 1.0, 'playback speed relative to the recording', '', 0.01, 100.0, read_only=True),
    Param('loop', False, 'play the bag again and again', read_only=True),
    Param('publish_clock', False, 'publish /clock with the recorded receive times', read_only=True),
    Param('clock_rate_hz', 200.0, 'rate of /clock between messages when publish_clock is true', 'Hz', 1.0, 10000.0,
          read_only=True),
    Param('wait_for_subscribers', 5.0, 'longest wait for matched subscribers before the first message', 's',
          0.0, 60.0, read_only=True),
    Param('queue_depth', 1000, 'depth of every publisher queue', '', 1, 100000, read_only=True),
]


def parse_remaps(entries: Sequence[str]) -> dict[str, str]:
    """['/a:=/b', 'c:=d'] -> {'/a': '/b', '/c': 'd'}; ConfigError names a malformed entry."""
    remaps: dict[str, str] = {}
    for entry in entries:
        source, sep, target = entry.partition(':=')
        if not sep or not source or not target:
            msg = f'`remap` entries must be "from:=to", got {entry!r}'
            raise ConfigError(msg)
        remaps['/' + source.lstrip('/')] = target
    return remaps


class Player(Node):
    """Publishes the bag's raw messages from a thread that keeps the recorded timing."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_parameters(self, PARAMS)
        selected = {'/' + t.lstrip('/') for t in declare_string_array(self, 'topics', 'recorded topics to play; '
                                                                      'empty = all')}
        remaps = parse_remaps(declare_string_array(self, 'remap', "recorded topic renames, 'from:=to'"))
        if not values['bag']:
            msg = '`bag` must name the bag directory to play'
            raise ConfigError(msg)
        self._bag = Path(values['bag'])
        try:
            summary = open_bag(self._bag)
        except BagError as err:
            raise ConfigError(str(err)) from None
        self._rate = float(values['rate'])
        self._loop = bool(values['loop'])
        self._clock_period = 1.0 / float(values['clock_rate_hz'])
        self._wait = float(values['wait_for_subscribers'])
        depth = int(values['queue_depth'])
        unknown = selected - {t.name for t in summary.topics}
        if unknown:
            msg = f'`topics` names topics not in {self._bag}: {sorted(unknown)}'
            raise ConfigError(msg)
        self._clock_publisher: Publisher | None = None
        if values['publish_clock']:
            self._clock_publisher = self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(
                depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
        self._outputs: dict[str, Any] = {}
        for topic in summary.topics:
            replaced_clock = topic.name == CLOCK_TOPIC and self._clock_publisher is not None
            if (selected and topic.name not in selected) or replaced_clock:
                continue
            self._outputs[topic.name] = self.create_publisher(
                message_class(topic.msgtype), remaps.get(topic.name, topic.name),
                writer_qos(topic.offered_qos_profiles, depth))
        self.published = 0
        self._stop = threading.Event()
        self._error: str | None = None
        self._done = False
        self._thread = threading.Thread(target=self._play, name='flop_player', daemon=True)
        self._thread.start()

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self._wait
        publishers = [*self._outputs.values(), *([self._clock_publisher] if self._clock_publisher else [])]
        while not self._stop.is_set():
            unmatched = [p.topic_name for p in publishers if p.get_subscription_count() == 0]
            if not unmatched:
                return
            if time.monotonic() >= deadline:
                self.get_logger().info(f'playing although no subscriber matched {unmatched} '
                                       f'within {self._wait:g} s')
                return
            self._stop.wait(0.01)

    def _publish_clock(self, t_ns: int) -> None:
        assert self._clock_publisher is not None
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self._clock_publisher.publish(msg)

    def _sleep_until(self, wall: float, bag_t0_ns: int, wall_t0: float) -> None:
        """Wait until monotonic time `wall`, ticking /clock at clock_rate_hz meanwhile."""
        while not self._stop.is_set():
            left = wall - time.monotonic()
            if left <= 0.0:
                return
            if self._clock_publisher is None:
                self._stop.wait(left)
                continue
            self._stop.wait(min(left, self._clock_period))
            now = time.monotonic()
            if now < wall:
                self._publish_clock(bag_t0_ns + int((now - wall_t0) * self._rate * 1e9))

    def _play_once(self) -> None:
        wall_t0: float | None = None
        bag_t0 = 0
        topics = list(self._outputs) + ([CLOCK_TOPIC] if self._clock_publisher is not None else [])
        for message in iter_messages(self._bag, topics or None):
            if self._stop.is_set():
                return
            if wall_t0 is None:
                wall_t0, bag_t0 = time.monotonic(), message.log_time_ns
            self._sleep_until(wall_t0 + (message.log_time_ns - bag_t0) / 1e9 / self._rate, bag_t0, wall_t0)
            if self._clock_publisher is not None:
                self._publish_clock(message.log_time_ns)
            publisher = self._outputs.get(message.topic)
            if publisher is not None:
                publisher.publish(message.data)
                self.published += 1

    def _play(self) -> None:
        try:
            self._wait_for_subscribers()
            self._play_once()
            while self._loop and not self._stop.is_set():
                self._play_once()
            for publisher in self._outputs.values():  # let reliable subscribers take the last messages
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
            self.get_logger().info(f'played {self.published} messages of {self._bag}')
        except BagError as err:
            self._error = str(err)
        finally:
            self._done = True

    def exit_code(self) -> int | None:
        """None while playing; 0 when the bag has been played, 1 when it broke off (logged)."""
        if not self._done:
            return None
        if self._error is not None:
            self.get_logger().error(self._error)
            return 1
        return 0

    def destroy_node(self) -> None:
        """Stop the playing thread, then destroy the node."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_player`."""
    return run_node(Player, args)


if __name__ == '__main__':
    sys.exit(main())
