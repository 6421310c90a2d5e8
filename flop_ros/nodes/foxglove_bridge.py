"""`flop_foxglove`: the suite's topics, live, over the Foxglove WebSocket protocol (foxglove-sdk), at ws://127.0.0.1:8765.

Every topic is relayed as it travels: the serialized ROS 2 message (CDR, from a raw subscription) on a
channel whose schema is the complete `ros2msg` definition (the one the recorder writes into bags,
`flop_ros.bags.definitions.message_definition`), so Foxglove or Lichtblick decode it natively and the
shipped layout (config/foxglove_layout.json) opens live data and recorded bags alike.

Parameters: `host` (127.0.0.1), `port` (8765; 0 = any free port), `topics` (string array; empty = every
topic in the node's namespace, /clock included, ROS infrastructure excluded), `discovery_period` (the
search for new topics and for topics gone). A topic that appears is advertised to the clients; one whose
publishers have all gone is unadvertised, and advertised again when it comes back.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node

from flop_ros.bags.definitions import message_definition
from flop_ros.bags.errors import BagError
from flop_ros.model import ConfigError
from flop_ros.nodes.bag_topics import (
    TopicSelection,
    message_class,
    qos_to_dict,
    reader_qos,
)
from flop_ros.nodes.common import Param, declare_parameters, run_node

NODE_NAME = 'flop_foxglove'
PARAMS = [
    Param('host', '127.0.0.1', 'address the WebSocket server listens on', read_only=True),
    Param('port', 8765, 'WebSocket server port (0 = any free port)', '', 0, 65535, read_only=True),
    Param('discovery_period', 0.5, 'period of the search for new and vanished topics', 's', 0.05, 10.0,
          read_only=True),
    Param('queue_depth', 50, 'subscription queue depth per topic', '', 1, 10000, read_only=True),
]


@dataclass
class Relay:
    """One relayed topic: its subscription, its Foxglove channel and how many messages went out."""

    msgtype: str
    subscription: Any
    channel: Any
    messages: int = 0
    bytes: int = 0


class FoxgloveBridge(Node):
    """The bridge (see the module docstring). kwargs go to rclpy's Node (context, parameter_overrides ...).

    Attributes:
        relays: topic -> Relay of what is being relayed now. port: the server's port.
    """

    def __init__(self, **kwargs: Any) -> None:
        import foxglove

        super().__init__(NODE_NAME, **kwargs)
        values = declare_parameters(self, PARAMS)
        self._relays = TopicSelection(self, 'relay')
        self._depth = int(values['queue_depth'])
        self._foxglove = foxglove
        self.context_fg = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f'flop_ros{self.get_namespace()}', host=values['host'],
                                                port=values['port'], context=self.context_fg)
        except Exception as err:  # the SDK raises its own error types (a port in use, a bad address)
            msg = f'cannot start the Foxglove server on {values["host"]}:{values["port"]}: {err}'
            raise ConfigError(msg) from None
        self.port = int(self.server.port)
        self.relays: dict[str, Relay] = {}
        self._skipped: set[str] = set()
        self.create_timer(float(values['discovery_period']), self.discover)
        self.discover()
        self.get_logger().info(f'Foxglove WebSocket at ws://{values["host"]}:{self.port}' + self._relays.describe())

    def discover(self) -> None:
        """Relay the wanted topics that appeared since the last call; stop relaying those without publishers."""
        graph = dict(self.get_topic_names_and_types())
        for topic in [t for t in self.relays if not self.count_publishers(t)]:
            self._drop(topic)
        for topic, types in graph.items():
            if topic in self.relays or topic in self._skipped or not self._relays(topic):
                continue
            if not self.count_publishers(topic):
                continue  # only subscribers so far (a controller waiting for a setpoint): nothing to relay
            try:
                msg_class = message_class(types[0])
                definition = message_definition(types[0])
            except (ConfigError, BagError) as err:
                self.get_logger().warning(f'not relaying {topic}: {err}')
                self._skipped.add(topic)
                continue
            schema = self._foxglove.Schema(name=types[0], encoding='ros2msg', data=definition.encode())
            channel = self._foxglove.Channel(topic, schema=schema, message_encoding='cdr', context=self.context_fg)
            offered = [qos_to_dict(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]
            relay = Relay(types[0], None, channel)
            relay.subscription = self.create_subscription(msg_class, topic, self._forward(relay),
                                                          reader_qos(offered, self._depth), raw=True)
            self.relays[topic] = relay

    def _forward(self, relay: Relay) -> Callable[[bytes], None]:
        log = relay.channel.log

        def forward(data: bytes) -> None:
            log(data, log_time=time.time_ns())
            relay.messages += 1
            relay.bytes += len(data)
        return forward

    def _drop(self, topic: str) -> None:
        relay = self.relays.pop(topic)
        self.destroy_subscription(relay.subscription)
        relay.channel.close()

    def destroy_node(self) -> None:
        """Stop the server, close every channel."""
        for topic in list(self.relays):
            self._drop(topic)
        self.server.stop()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_foxglove`."""
    return run_node(FoxgloveBridge, args)


if __name__ == '__main__':
    raise SystemExit(main())
