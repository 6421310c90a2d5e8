"""What the recorder and the player share at the ROS edge.

String-array parameters, message classes from type names, and QoS profiles as rosbag2's metadata
writes them.
"""

from __future__ import annotations

import importlib
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from flop_ros.model import ConfigError

#: topics of the ROS infrastructure, never recorded by default
INFRASTRUCTURE_TOPICS = frozenset({'/rosout', '/parameter_events'})


def declare_string_array(node: Node, name: str, description: str) -> list[str]:
    """Declare a read-only string-array parameter (empty by default) and return its value.

    An empty list default would be typed as a byte array by rclpy, so the type is declared explicitly.
    """
    descriptor = ParameterDescriptor(name=name, description=description, read_only=True)
    value = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor).value
    return [str(v) for v in value or [] if str(v)]


class TopicSelection:
    """The `topics` parameter of a node that takes topics from the graph (recorder, Foxglove bridge).

    Named topics resolve in the node's namespace; with none, every topic of the namespace and /clock
    is selected, ROS infrastructure (INFRASTRUCTURE_TOPICS, hidden `/_` names) excluded.

    Args:
        node: declares `topics` (a read-only string array).
        what: the verb of its description ('record', 'relay').
    """

    def __init__(self, node: Node, what: str) -> None:
        requested = declare_string_array(node, 'topics', f'topics to {what} (relative names resolve in the '
                                         'namespace); empty = every topic of the namespace and /clock')
        self.wanted = sorted({node.resolve_topic_name(t) for t in requested})
        self._namespace = node.get_namespace().rstrip('/') + '/'

    def __call__(self, topic: str) -> bool:
        """Whether `topic` (a full name) is selected."""
        if self.wanted:
            return topic in self.wanted
        if topic in INFRASTRUCTURE_TOPICS or '/_' in topic:
            return False
        return topic == '/clock' or topic.startswith(self._namespace)

    def describe(self) -> str:
        """' topics [...]' or ' (every topic)', for the start-up log line."""
        return f' topics {self.wanted}' if self.wanted else ' (every topic)'


def message_class(msgtype: str) -> Any:
    """The Python class of 'pkg/msg/Type'; ConfigError when the package is not installed."""
    parts = msgtype.split('/')
    if len(parts) != 3:
        msg = f'message type {msgtype!r} is not of the form package/msg/Type'
        raise ConfigError(msg)
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        msg = f'message type {msgtype!r} is not installed'
        raise ConfigError(msg) from None


def _duration_dict(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def qos_to_dict(profile: QoSProfile) -> dict[str, Any]:
    """A QoS profile as one entry of rosbag2's `offered_qos_profiles` (metadata version 9)."""
    return {
        'history': profile.history.name.lower(),
        'depth': profile.depth,
        'reliability': profile.reliability.name.lower(),
        'durability': profile.durability.name.lower(),
        'deadline': _duration_dict(profile.deadline),
        'lifespan': _duration_dict(profile.lifespan),
        'liveliness': profile.liveliness.name.lower(),
        'liveliness_lease_duration': _duration_dict(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def reader_qos(offered: list[dict[str, Any]], depth: int) -> QoSProfile:
    """A deep KEEP_LAST profile that matches every offered profile and keeps what they keep.

    Reliable only if every publisher is reliable (a reliable reader does not match a best-effort
    writer); transient-local only if every publisher is, so latched messages are received too.
    """
    reliable = all(q.get('reliability') == 'reliable' for q in offered)  # no publisher yet: reliable
    latched = bool(offered) and all(q.get('durability') == 'transient_local' for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                      liveliness=LivelinessPolicy.AUTOMATIC)


def writer_qos(offered: list[dict[str, Any]], depth: int) -> QoSProfile:
    """The profile a player offers for a recorded topic: its recorded reliability and durability, deep queue."""
    first = offered[0] if offered else {}
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.BEST_EFFORT if first.get('reliability') == 'best_effort'
                                   else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if first.get('durability') == 'transient_local'
                                  else DurabilityPolicy.VOLATILE))
