"""Several nodes of the suite in one process, on one executor (run_node's; no network hop between them).

`NODE_CLASSES` maps an executable name to its node class ('module:Class', imported only when that node
is built; `flop_bringup --one-process` uses the same map); `node_class(name)` imports one;
`build(names, **kwargs)` makes the nodes (kwargs such as `context` and `parameter_overrides` go to
every node), and `run(names, args)` is a main() that spins them together with `run_node` (the same
signal handling and exit codes as one node; `--ros-args` apply to every node: params files with
per-node sections, remaps, namespace).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from rclpy.node import Node

from flop_ros.model import ConfigError
from flop_ros.nodes.common import run_node

#: executable name -> 'module:Class' of every node of the suite that can share a process
NODE_CLASSES: dict[str, str] = {
    'stiff_flop_driver': 'flop_ros.nodes.driver:StiffFlopDriver',
    'flop_controller': 'flop_ros.nodes.controller:ControllerNode',
    'flop_observer': 'flop_ros.nodes.observer:ObserverNode',
    'flop_static_solver': 'flop_ros.nodes.static_solver:StaticSolverNode',
    'flop_scenario': 'flop_ros.nodes.scenario:ScenarioNode',
    'flop_recorder': 'flop_ros.nodes.recorder:Recorder',
}


def node_class(name: str) -> type[Node]:
    """The node class of executable `name`.

    Raises:
        ConfigError: an unknown name (the message lists the known ones).
    """
    if name not in NODE_CLASSES:
        msg = f'cannot compose {name!r}: known nodes are {sorted(NODE_CLASSES)}'
        raise ConfigError(msg)
    module, cls = NODE_CLASSES[name].split(':')
    found: type[Node] = getattr(importlib.import_module(module), cls)
    return found


def build(names: Sequence[str], **kwargs: Any) -> list[Node]:
    """The named nodes, in order (kwargs to every constructor).

    Raises:
        ConfigError: an unknown name (the message lists the known ones) or a node's bad parameter.
    """
    unknown = [n for n in names if n not in NODE_CLASSES]
    if unknown:
        msg = f'cannot compose {unknown}: known nodes are {sorted(NODE_CLASSES)}'
        raise ConfigError(msg)
    return [node_class(name)(**kwargs) for name in names]


def run(names: Sequence[str], args: Sequence[str] | None = None) -> int:
    """Spin the named nodes in this process until SIGINT/SIGTERM; the exit code of `run_node`."""
    return run_node(lambda: build(names), args)
