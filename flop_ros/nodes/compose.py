"""Several nodes of the suite in one process, on one SingleThreadedExecutor (no DDS hop between them).

`NODE_CLASSES` maps an executable name to its node class; `build(names, **kwargs)` makes the nodes
(kwargs such as `context` and `parameter_overrides` go to every node), and `run(names, args)` is a
main() that spins them together with `run_node` (the same signal handling and exit codes as one node;
`--ros-args` apply to every node: params files with per-node sections, remaps, namespace).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.node import Node

from flop_ros.model import ConfigError
from flop_ros.nodes.common import run_node
from flop_ros.nodes.controller import ControllerNode
from flop_ros.nodes.driver import StiffFlopDriver
from flop_ros.nodes.observer import ObserverNode

#: executable name -> node class, for the nodes that can share a process
NODE_CLASSES: dict[str, type[Node]] = {
    'stiff_flop_driver': StiffFlopDriver,
    'flop_controller': ControllerNode,
    'flop_observer': ObserverNode,
}


def build(names: Sequence[str], **kwargs: Any) -> list[Node]:
    """The named nodes, in order (kwargs to every constructor).

    Raises:
        ConfigError: an unknown name (the message lists the known ones) or a node's bad parameter.
    """
    unknown = [n for n in names if n not in NODE_CLASSES]
    if unknown:
        msg = f'cannot compose {unknown}: known nodes are {sorted(NODE_CLASSES)}'
        raise ConfigError(msg)
    return [NODE_CLASSES[name](**kwargs) for name in names]


def run(names: Sequence[str], args: Sequence[str] | None = None) -> int:
    """Spin the named nodes in this process until SIGINT/SIGTERM; the exit code of `run_node`."""
    return run_node(lambda: build(names), args)
