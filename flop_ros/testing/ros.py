"""A private rclpy context spun in a thread, message collectors, bounded waits and service calls.

Every wait is bounded (`wait_for` raises AssertionError naming what it waited for); nothing sleeps to
synchronise. The plugin's fixture `ros` is a RosSession; `ros_environment` claims the domain
(`claim_domain`).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

DEFAULT_TIMEOUT = 10.0


DOMAINS = range(60, 100)  # test sessions' domains (Makefile and .ci use 42 and 57 for demo and bench)
_claimed: list[Any] = []  # the lock files of this process's domains, held open until it exits


def claim_domain(domains: range = DOMAINS) -> int:
    """A ROS domain id of `domains` no other process on this machine (and no earlier call here) is using.

    The first whose lock file this process can lock (flock, released when the process ends, even when it
    is killed); test runs and flop_sweep's workers share the lock files.

    Raises:
        RuntimeError: every domain of `domains` is taken.
    """
    directory = Path(tempfile.gettempdir()) / 'flop_ros_test_domains'
    directory.mkdir(exist_ok=True)
    start = os.getpid() % len(domains)
    for i in range(len(domains)):
        domain = domains[(start + i) % len(domains)]
        handle = (directory / f'{domain}.lock').open('w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _claimed.append(handle)
        return domain
    msg = f'every ROS domain {domains.start}-{domains.stop - 1} is in use by another process'
    raise RuntimeError(msg)


def wait_for(predicate: Callable[[], object], timeout: float = DEFAULT_TIMEOUT, what: str = 'condition',
             poll: float = 0.005) -> None:
    """Return as soon as predicate() is truthy; AssertionError after timeout [s] naming `what`."""
    deadline = time.monotonic() + timeout
    pause = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            msg = f'timed out after {timeout:g} s waiting for {what}'
            raise AssertionError(msg)
        pause.wait(poll)


class Collector:
    """Every message of one topic with its receive time [s, monotonic], thread-safe."""

    def __init__(self, node: Node, msg_type: Any, topic: str, depth: int = 100, qos: Any = None) -> None:
        self._lock = threading.Lock()
        self._items: list[tuple[float, Any]] = []
        self.topic = topic
        self.subscription = node.create_subscription(msg_type, topic, self._callback,
                                                     qos if qos is not None else depth)

    def _callback(self, msg: Any) -> None:
        with self._lock:
            self._items.append((time.monotonic(), msg))

    @property
    def messages(self) -> list[Any]:
        """A copy of the messages received so far."""
        with self._lock:
            return [m for _, m in self._items]

    @property
    def times(self) -> list[float]:
        """Receive times [s, monotonic] of the messages so far."""
        with self._lock:
            return [t for t, _ in self._items]

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)

    @property
    def latest(self) -> Any:
        """The last message (None before the first)."""
        with self._lock:
            return self._items[-1][1] if self._items else None

    def clear(self) -> None:
        """Forget what was received."""
        with self._lock:
            self._items.clear()

    def wait_count(self, n: int, timeout: float = DEFAULT_TIMEOUT) -> list[Any]:
        """Wait until n messages have arrived; return them all."""
        wait_for(lambda: len(self) >= n, timeout, f'{n} messages on {self.topic} (got {len(self)})')
        return self.messages

    def wait_until(self, predicate: Callable[[Any], bool], timeout: float = DEFAULT_TIMEOUT,
                   what: str = 'a matching message') -> Any:
        """Wait for a message (arriving from now on or already held) for which predicate is true; return it."""
        found: list[Any] = []

        def check() -> bool:
            for m in self.messages[::-1]:
                if predicate(m):
                    found.append(m)
                    return True
            return False
        wait_for(check, timeout, f'{what} on {self.topic}')
        return found[0]


class RosSession:
    """A fresh rclpy Context on the environment's ROS_DOMAIN_ID with one SingleThreadedExecutor in a daemon thread.

    Nodes made with `node()` or passed to `add()` are spun until `close()`, which stops the thread,
    destroys the nodes and shuts the context down.
    """

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._nodes: list[Node] = []
        self._helper: Node | None = None
        self._stop = threading.Event()
        self._errors: list[BaseException] = []
        self._thread = threading.Thread(target=self._spin, name='ros-session', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as err:  # surfaced by check()/close(): a callback raised
            self._errors.append(err)

    @property
    def nodes(self) -> list[Node]:
        """The nodes the session spins (a copy)."""
        return list(self._nodes)

    def node(self, name: str, **kwargs: Any) -> Node:
        """A plain helper node in this context, spun by the session."""
        return self.add(Node(name, context=self.context, **kwargs))

    def add(self, node: Node) -> Node:
        """Spin node (created with context=session.context) until close()."""
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        """Stop spinning node and destroy it."""
        self.executor.remove_node(node)
        self._nodes.remove(node)
        node.destroy_node()

    def collect(self, msg_type: Any, topic: str, depth: int = 100, qos: Any = None) -> Collector:
        """A Collector of topic on a helper node of its own."""
        helper = self.node(f'collector_{len(self._nodes)}_{os.getpid()}')
        return Collector(helper, msg_type, topic, depth, qos)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = DEFAULT_TIMEOUT) -> Any:
        """Call a service (waiting for it first) and return the response."""
        if self._helper is None:
            self._helper = self.node(f'test_client_{os.getpid()}')
        helper = self._helper
        client = helper.create_client(srv_type, name)
        try:
            wait_for(client.service_is_ready, timeout, f'service {name}')
            future = client.call_async(request)
            wait_for(future.done, timeout, f'response of {name}')
            return future.result()
        finally:
            helper.destroy_client(client)

    def set_parameters(self, node_name: str, values: Mapping[str, Any], timeout: float = DEFAULT_TIMEOUT) -> list[Any]:
        """Set parameters of a (remote) node through its parameter service; the SetParametersResult list."""
        from rcl_interfaces.srv import SetParameters
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        return list(self.call(SetParameters, f'{node_name}/set_parameters', request, timeout).results)

    def check(self) -> None:
        """Raise what a callback raised in the spin thread, if anything."""
        if self._errors:
            raise self._errors[0]

    def close(self) -> None:
        """Stop spinning, destroy every node, shut the context down; re-raise a callback's exception."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        for node in self._nodes[::-1]:
            self.executor.remove_node(node)
            node.destroy_node()
        self._nodes.clear()
        self.executor.shutdown(timeout_sec=1.0)
        self.context.try_shutdown()
        self.check()
