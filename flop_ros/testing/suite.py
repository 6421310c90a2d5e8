"""The suite's nodes built in a test's process, and a relay that answers a lockstep driver for a user's node.

`build_nodes(session, names, time=...)` makes any of the suite's nodes (flop_ros.nodes.compose's
NODE_CLASSES) in a RosSession's context and spins them there, in one of three time modes:

- 'lockstep': the driver owns time and advances one control period per answered command
  (`lockstep`, `publish_clock`, `realtime_factor: 0.0`); every node runs on `use_sim_time`. Runs are
  deterministic and faster than real time.
- 'sim': the driver publishes /clock paced at `realtime_factor` (1.0 unless given); every node on sim time.
- 'real': the wall clock (the nodes' defaults).

Parameters are keyword arguments (`rate_hz=100.0`), given to every node that declares them (a node
ignores the others); `node_params={'flop_controller': {...}}` gives some to one node only.

`LockstepRelay` lets a controller that knows nothing of lockstep drive a lockstep driver: the driver
listens on `LOCKSTEP_COMMANDS` instead of `pressure_command`; the relay forwards the first
`pressure_command` published after each period's `state`, tagged as that period's answer
(msg_bridges.set_lockstep_tag), and drops the others. With the user's node in the same session (one
executor) the whole loop is deterministic: same inputs, bit-identical outputs.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from typing import Any, Literal

from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from flop_ros.model import ConfigError
from flop_ros.nodes.compose import NODE_CLASSES, node_class
from flop_ros.testing.ros import DEFAULT_TIMEOUT, RosSession, wait_for
from msg_bridges import set_lockstep_tag, stamp_ns

TimeMode = Literal['lockstep', 'sim', 'real']
DRIVER = 'stiff_flop_driver'
#: the topic a relayed lockstep driver takes its commands from
LOCKSTEP_COMMANDS = 'pressure_command_lockstep'

TIME_PARAMS: dict[str, dict[str, Any]] = {
    'lockstep': {'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0, 'use_sim_time': True},
    'sim': {'publish_clock': True, 'realtime_factor': 1.0, 'use_sim_time': True},
    'real': {},
}


def build_nodes(session: RosSession, names: Sequence[str], *, time: TimeMode = 'lockstep', namespace: str = '',
                node_params: Mapping[str, Mapping[str, Any]] | None = None,
                remaps: Mapping[str, Mapping[str, str]] | None = None, **params: Any) -> dict[str, Node]:
    """The named suite nodes, built in session's context and spun by it; {executable name: node}.

    Args:
        session: the RosSession whose context and executor the nodes join.
        names: executable names (`stiff_flop_driver`, `flop_controller`, ...).
        time: 'lockstep', 'sim' or 'real' (module docstring).
        namespace: the namespace of every node ('' = none).
        node_params: parameters for one node only, by executable name (over the common ones).
        remaps: topic remaps for one node only, by executable name ({'pressure_command': 'other'}).
        params: parameters for every node (doubles as floats: `rate_hz=100.0`).

    Raises:
        ConfigError: an unknown node name or time mode (the message lists the known ones).
    """
    if time not in TIME_PARAMS:
        msg = f'unknown time mode {time!r}: use one of {sorted(TIME_PARAMS)}'
        raise ConfigError(msg)
    unknown = sorted(set(names) - set(NODE_CLASSES)) + sorted(set(node_params or {}) - set(names))
    if unknown:
        msg = f'cannot build {unknown}: known nodes are {sorted(NODE_CLASSES)} (node_params only for built ones)'
        raise ConfigError(msg)
    nodes: dict[str, Node] = {}
    for name in names:
        values = {**TIME_PARAMS[time], **params, **(node_params or {}).get(name, {})}
        cli_args = ['--ros-args', *[a for src, dst in (remaps or {}).get(name, {}).items()
                                    for a in ('-r', f'{src}:={dst}')]]
        node = node_class(name)(context=session.context, namespace=namespace or None, cli_args=cli_args,
                                parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
        nodes[name] = session.add(node)
    return nodes


class LockstepRelay:
    """Answers a lockstep driver with the commands of a node that is not lockstep-aware (module docstring).

    Attributes:
        driver: the driver node (built by `start`).
        answered: periods answered so far (commands forwarded).
        dropped: commands not forwarded (a second one in a period, or one before the first state).
    """

    def __init__(self, session: RosSession, driver: Node, namespace: str = '') -> None:
        self.driver = driver
        self.answered = 0
        self.dropped = 0
        self._lock = threading.Lock()
        self._awaiting: int | None = None  # the stamp of the period waiting for its command
        self._last_answered = -1
        self._node = session.node(f'lockstep_relay_{len(session.nodes)}', namespace=namespace or None)
        self._publisher = self._node.create_publisher(Float64MultiArray, LOCKSTEP_COMMANDS, 10)
        self._node.create_subscription(JointState, 'state', self._on_state, 10)
        self._node.create_subscription(Float64MultiArray, 'pressure_command', self._on_command, 10)

    @classmethod
    def start(cls, session: RosSession, *, namespace: str = '', **params: Any) -> LockstepRelay:
        """A lockstep driver (params as keyword arguments) listening to a new relay."""
        nodes = build_nodes(session, [DRIVER], time='lockstep', namespace=namespace,
                            remaps={DRIVER: {'pressure_command': LOCKSTEP_COMMANDS}}, **params)
        return cls(session, nodes[DRIVER], namespace)

    def _on_state(self, msg: JointState) -> None:
        with self._lock:
            self._awaiting = stamp_ns(msg.header.stamp)

    def _on_command(self, msg: Float64MultiArray) -> None:
        with self._lock:
            if self._awaiting is None or self._awaiting <= self._last_answered:
                self.dropped += 1
                return
            set_lockstep_tag(msg, self._awaiting)
            self._last_answered = self._awaiting
            self.answered += 1
        self._publisher.publish(msg)

    def wait_periods(self, n: int, timeout: float = DEFAULT_TIMEOUT) -> None:
        """Wait until n periods in all have been answered (AssertionError after timeout [s])."""
        wait_for(lambda: self.answered >= n, timeout, f'{n} lockstep periods answered (got {self.answered})')
