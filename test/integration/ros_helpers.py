"""Helpers for tests against real nodes: a private rclpy context spun in a thread, message collectors,
bounded waits, service calls and console-script processes.

Every wait is bounded (`wait_for` raises AssertionError naming what it waited for); nothing sleeps to
synchronise. The conftest fixtures `ros` (a RosSession) and `launcher` (a Launcher) wrap these.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

DEFAULT_TIMEOUT = 10.0
BIN = Path(sys.executable).parent


DOMAINS = range(60, 100)  # test sessions' domains (Makefile and .ci use 42 and 57 for demo and bench)
_claimed: list[Any] = []  # the lock file of this process's domain, held open until it exits


def claim_domain() -> int:
    """A ROS domain id no other test run on this machine is using: the first of DOMAINS whose lock file
    this process can lock (flock, released when the process ends, even when it is killed)."""
    directory = Path(tempfile.gettempdir()) / 'flop_ros_test_domains'
    directory.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAINS)
    for i in range(len(DOMAINS)):
        domain = DOMAINS[(start + i) % len(DOMAINS)]
        handle = (directory / f'{domain}.lock').open('w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _claimed.append(handle)
        return domain
    msg = f'every test domain {DOMAINS.start}-{DOMAINS.stop - 1} is in use by another test run'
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


def ros_arg(value: Any) -> str:
    """A parameter value as `-p name:=value` text (doubles keep their decimal point)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(ros_arg(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """A console script started in a new session, its output in a log file."""

    def __init__(self, argv: Sequence[str], log_path: Path, env: Mapping[str, str]) -> None:
        self.argv = list(argv)
        self.log_path = log_path
        self._log = log_path.open('wb')
        self.popen = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT, env=dict(env),
                                      start_new_session=True)

    def output(self) -> str:
        """What the process printed so far."""
        return self.log_path.read_text(errors='replace')

    def running(self) -> bool:
        """True while the process has not exited."""
        return self.popen.poll() is None

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT, then SIGKILL after `grace` seconds; the exit code (negative: killed by that signal)."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(timeout=grace)
        self._log.close()
        return int(self.popen.returncode)


class Launcher:
    """Starts console scripts of the venv (`BIN/<exe> --ros-args ...`) and stops what is left at teardown."""

    def __init__(self, log_dir: Path, env: Mapping[str, str] | None = None) -> None:
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.processes: list[NodeProcess] = []

    def start(self, exe: str, params: Mapping[str, Any] | None = None, namespace: str | None = None,
              params_files: Iterable[Path | str] = (), remaps: Mapping[str, str] | None = None,
              extra_args: Sequence[str] = ()) -> NodeProcess:
        """Start `exe` with `-p name:=value` for params, a namespace, params files and remaps."""
        argv = [str(BIN / exe), *extra_args, '--ros-args']
        for f in params_files:
            argv += ['--params-file', str(f)]
        for k, v in (params or {}).items():
            argv += ['-p', f'{k}:={ros_arg(v)}']
        if namespace:
            argv += ['-r', f'__ns:={namespace}']
        for src, dst in (remaps or {}).items():
            argv += ['-r', f'{src}:={dst}']
        proc = NodeProcess(argv, self.log_dir / f'{exe}-{len(self.processes)}.log', self.env)
        self.processes.append(proc)
        return proc

    def stop_all(self) -> list[int]:
        """Stop every process still running; their exit codes."""
        return [p.stop() for p in self.processes]
