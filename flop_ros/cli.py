"""`flop`: the command-line tool for a suite that runs without ros2cli (pip install).

    flop pressure 100 0 0 --kpa            publish one pressure command (add --rate 50 to repeat)
    flop setpoint 4 0 44 --mm              publish a tip setpoint
    flop wrench 0.2 0 0                    publish a tip load on external_wrench (--topic wrench_setpoint)
    flop echo tip_pose --count 3           print messages of a topic
    flop solve --pressures 100 0 0 --kpa   set the static solver's parameters, call ~/solve, print the JSON
    flop diagnostics                       print every node's diagnostics

and ros2cli's verbs with ros2cli's output (flop_ros.cli_graph): `flop topic list|info|echo|hz|pub`,
`flop node list|info`, `flop param list|get|set|describe|dump`, `flop service list|call`,
`flop lifecycle get|set`, and `flop bag info|play|record` (flop_bag info, flop_player, flop_recorder).

Every command takes --namespace NS (the suite's namespace; `--ros-args -r __ns:=NS` works too) and
--timeout S (how long to wait for a subscriber, a publisher or a service before saying that nothing
answered; exit code 2 then). Other errors (an unknown node, type or transition) are one line, exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from flop_ros import cli_graph
from flop_ros.bags.errors import BagError
from flop_ros.bags.info import bag_info
from flop_ros.nodes.common import use_fast_discovery
from msg_bridges import point_msg, pressure_msg, status_values, wrench_msg

#: the suite's topics (DESIGN.md section 4) and their types; other topics are looked up in the graph
TOPIC_TYPES: dict[str, Any] = {
    'tip_pose': PoseStamped, 'state': JointState, 'backbone': Path, 'markers': MarkerArray,
    'applied_pressure': Float64MultiArray, 'applied_wrench': WrenchStamped, 'contact_wrench': WrenchStamped,
    'diagnostics': DiagnosticArray,
    'pressure_command': Float64MultiArray, 'external_wrench': WrenchStamped, 'tip_setpoint': PointStamped,
    'wrench_setpoint': WrenchStamped, 'estimated_wrench': WrenchStamped, '/clock': Clock,
    'flop_static_solver/equilibrium/tip_pose': PoseStamped, 'flop_static_solver/equilibrium/backbone': Path,
}
SOLVER = 'flop_static_solver'
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
EXIT_NO_ANSWER = 2


class NoAnswerError(RuntimeError):
    """Nothing answered within the timeout (the message says what and what to check)."""


class Tool:
    """One rclpy node in a private context, spun in a thread; bounded waits."""

    def __init__(self, namespace: str, timeout: float, ros_args: Sequence[str] = ()) -> None:
        self.timeout = timeout
        self.context = Context()
        use_fast_discovery()
        rclpy.init(args=['flop', *ros_args], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        # hidden (a leading '_', as ros2cli's own node), so `flop node list` does not show it
        self.node = Node(f'_flop_cli_{int(time.time() * 1e3) % 10**9}', namespace=namespace or None,
                         context=self.context, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    def poll(self, predicate: Callable[[], object], timeout: float | None = None) -> bool:
        """True as soon as predicate() holds, False once the timeout (default: the tool's) has passed."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not predicate():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def no_answer(self, what: str, timeout: float | None = None) -> NoAnswerError:
        """The error for `what` not turning up within the timeout (default: the tool's)."""
        return NoAnswerError(f'no {what} after {self.timeout if timeout is None else timeout:g} s (is the suite '
                             'running, on this ROS_DOMAIN_ID and namespace?)')

    def wait(self, predicate: Callable[[], object], what: str, timeout: float | None = None) -> None:
        """Return once predicate() holds; NoAnswerError naming `what` after the timeout."""
        if not self.poll(predicate, timeout):
            raise self.no_answer(what, timeout)

    def resolve(self, topic: str) -> str:
        """The full name of a topic in the tool's namespace."""
        return self.node.resolve_topic_name(topic)

    def call(self, srv_type: Any, name: str, request: Any) -> Any:
        """Call a service (waiting for it, bounded) and return the response."""
        client = self.node.create_client(srv_type, name)
        full = self.node.resolve_service_name(name)
        self.wait(client.service_is_ready, f'service {full}')
        future = client.call_async(request)
        answered = threading.Event()
        future.add_done_callback(lambda _: answered.set())
        if not answered.wait(self.timeout):
            msg = f'no response from {full} after {self.timeout:g} s (is the node busy or stuck?)'
            raise NoAnswerError(msg)
        return future.result()


# --- publishing --------------------------------------------------------------------------------------

def publish(tool: Tool, topic: str, msg_type: Any, make: Callable[[], Any], rate: float | None, count: int | None,
            duration: float | None) -> int:
    """Publish make() once (after a subscriber matched) or at `rate` until count/duration/Ctrl-C."""
    publisher = tool.node.create_publisher(msg_type, topic, 10)
    tool.wait(lambda: publisher.get_subscription_count() > 0, f'subscriber on {tool.resolve(topic)}')
    sent, start = 0, time.monotonic()
    try:
        while True:
            publisher.publish(make())
            sent += 1
            if rate is None or (count is not None and sent >= count) or \
                    (duration is not None and time.monotonic() - start >= duration):
                break
            time.sleep(max(0.0, start + sent / rate - time.monotonic()))
    except KeyboardInterrupt:
        pass
    publisher.wait_for_all_acked(Duration(seconds=min(tool.timeout, 2.0)))
    print(f'published {sent} message(s) on {tool.resolve(topic)}')
    return 0


def header(frame: str) -> Header:
    """A header in `frame` stamped 0, which the driver (loads) and the controller (setpoints) apply at once.

    A wall-clock stamp would be hours ahead of a sim-time suite, which would hold it back or refuse it.
    """
    return Header(frame_id=frame)


# --- echo ----------------------------------------------------------------------------------------------

def plain(value: Any) -> Any:
    """A message as plain dicts, lists and numbers (for printing as YAML)."""
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return [plain(v) for v in (value.tolist() if hasattr(value, 'tolist') else value)]
    return value


def message_type(tool: Tool, topic: str) -> Any:
    """The type of a topic: from the suite's table, else from the graph (bounded wait)."""
    if topic.lstrip('/') in TOPIC_TYPES or topic in TOPIC_TYPES:
        return TOPIC_TYPES.get(topic, TOPIC_TYPES.get(topic.lstrip('/')))
    full = tool.resolve(topic)
    found: list[str] = []

    def lookup() -> bool:
        found[:] = [t for name, types in tool.node.get_topic_names_and_types() if name == full for t in types]
        return bool(found)
    tool.wait(lookup, f'publisher of {full} (known suite topics: {", ".join(TOPIC_TYPES)})')
    package, _, name = found[0].split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def echo(tool: Tool, topic: str, count: int | None) -> int:
    """Print messages of a topic as YAML documents."""
    msg_type = message_type(tool, topic)
    full = tool.resolve(topic)
    tool.wait(lambda: tool.node.get_publishers_info_by_topic(full), f'publisher of {full}')
    # a latched topic (the static solver's equilibrium) needs a transient-local subscription to get the last message
    latched = all(info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                  for info in tool.node.get_publishers_info_by_topic(full))
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    received: list[Any] = []
    lock = threading.Lock()

    def on_message(msg: Any) -> None:
        with lock:
            received.append(msg)
    tool.node.create_subscription(msg_type, topic, on_message, qos)
    printed = 0
    try:
        tool.wait(lambda: received, f'message on {full}')
        while count is None or printed < count:
            with lock:
                batch, received[:] = list(received), []
            for msg in batch[:None if count is None else count - printed]:
                print(yaml.safe_dump(plain(msg), sort_keys=False, default_flow_style=None, width=120).rstrip())
                print('---', flush=True)
                printed += 1
            time.sleep(0.01)
    except KeyboardInterrupt:
        pass
    return 0


# --- solve and diagnostics ------------------------------------------------------------------------

def solve(tool: Tool, node: str, values: dict[str, Any]) -> int:
    """Set the solver's parameters atomically, call ~/solve, print its JSON; exit 0 when it converged."""
    if values:
        request = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        result = tool.call(SetParametersAtomically, f'{node}/set_parameters_atomically', request).result
        if not result.successful:
            print(f'{node} refused the parameters: {result.reason}', file=sys.stderr)
            return 1
    response = tool.call(Trigger, f'{node}/solve', Trigger.Request())
    try:
        answer = json.loads(response.message)
        print('{\n' + ',\n'.join(f'  {json.dumps(k)}: {json.dumps(v)}' for k, v in answer.items()) + '\n}')
    except (json.JSONDecodeError, AttributeError):
        print(response.message)
    return 0 if response.success else 1


def diagnostics(tool: Tool, name: str | None, window: float) -> int:
    """Collect `diagnostics` for `window` seconds and print the latest status of every node."""
    latest: dict[str, Any] = {}
    lock = threading.Lock()

    def on_message(msg: DiagnosticArray) -> None:
        with lock:
            for status in msg.status:
                if name is None or name in status.name:
                    latest[status.name] = status
    topic = tool.resolve('diagnostics')
    tool.node.create_subscription(DiagnosticArray, 'diagnostics', on_message, 10)
    tool.wait(lambda: latest, f'diagnostics on {topic}' + (f' from a status named like {name!r}' if name else ''))
    time.sleep(window)
    with lock:
        statuses = dict(latest)
    for status_name, status in sorted(statuses.items()):
        level = LEVELS.get(status.level[0] if isinstance(status.level, bytes) else int(status.level), '?')
        print(f'{status_name} [{level}] {status.message}')
        for key, value in status_values(status).items():
            print(f'    {key}: {value}')
    return 0


# --- command line ---------------------------------------------------------------------------------

def parser() -> argparse.ArgumentParser:
    """The argument parser (one sub-command per job)."""
    in_namespace = argparse.ArgumentParser(add_help=False)
    in_namespace.add_argument('--namespace', '-n', default='', help="the suite's namespace (default: none)")
    common = argparse.ArgumentParser(add_help=False, parents=[in_namespace])
    common.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='wait at most S seconds for the suite to answer (default 10)')
    repeat = argparse.ArgumentParser(add_help=False)
    repeat.add_argument('--rate', type=float, metavar='HZ', help='publish repeatedly at HZ (default: once)')
    repeat.add_argument('--count', type=int, metavar='N', help='with --rate: stop after N messages')
    repeat.add_argument('--duration', type=float, metavar='S', help='with --rate: stop after S seconds')
    repeat.add_argument('--frame', default='flop_base', help='frame_id of the message (default flop_base)')

    top = argparse.ArgumentParser(prog='flop', description='Talk to a running flop_ros suite.',
                                  epilog='`flop COMMAND --help` for the options of one command.')
    sub = top.add_subparsers(dest='command', required=True, metavar='COMMAND')
    p = sub.add_parser('pressure', parents=[common, repeat], help='publish a pressure command [Pa]',
                       description='Publish pressure_command: 3 values per module, [m0_p1, m0_p2, m0_p3, ...].')
    p.add_argument('pressures', type=float, nargs='+', metavar='P')
    p.add_argument('--kpa', action='store_true', help='the values are in kPa')
    p = sub.add_parser('setpoint', parents=[common, repeat], help='publish a tip setpoint [m]',
                       description='Publish tip_setpoint (PointStamped in flop_base).')
    p.add_argument('point', type=float, nargs=3, metavar='C', help='X Y Z')
    p.add_argument('--mm', action='store_true', help='the values are in mm')
    p = sub.add_parser('wrench', parents=[common, repeat], help='publish a tip wrench [N, N m]',
                       description='Publish a WrenchStamped: the tip load (external_wrench) or wrench_setpoint.')
    p.add_argument('wrench', type=float, nargs='+', metavar='F', help='FX FY FZ [TX TY TZ]')
    p.add_argument('--topic', default='external_wrench', choices=('external_wrench', 'wrench_setpoint'))
    p = sub.add_parser('echo', parents=[common], help='print messages of a topic',
                       description=f'Print messages of a topic as YAML. Suite topics: {", ".join(TOPIC_TYPES)}; '
                       'others are looked up in the graph.')
    p.add_argument('topic')
    p.add_argument('--count', type=int, metavar='N', help='stop after N messages (default: until Ctrl-C)')
    p.add_argument('--once', action='store_const', const=1, dest='count', help='print one message')
    p = sub.add_parser('solve', parents=[common], help='ask the static solver for an equilibrium',
                       description='Set the parameters of flop_static_solver (those given) and call its ~/solve; '
                       'prints the JSON answer; exit code 1 when the solve did not converge.')
    p.add_argument('--pressures', type=float, nargs='+', metavar='P', help='[Pa], 3 per module')
    p.add_argument('--kpa', action='store_true', help='--pressures are in kPa')
    p.add_argument('--force', type=float, nargs=3, metavar=('FX', 'FY', 'FZ'), help='tip force [N]')
    p.add_argument('--torque', type=float, nargs=3, metavar=('TX', 'TY', 'TZ'), help='tip torque [N m]')
    p.add_argument('--method', help='dynamics (default), ritz, ritz_galerkin, cosserat or constant_curvature')
    p.add_argument('--node', default=SOLVER, help=f'the solver node (default {SOLVER})')
    p = sub.add_parser('diagnostics', parents=[common], help="print the nodes' diagnostics",
                       description='Collect the diagnostics topic for a while and print the latest status per node.')
    p.add_argument('--name', help='only statuses whose name contains this')
    p.add_argument('--window', type=float, default=1.5, metavar='S',
                   help='keep collecting S seconds after the first status (default 1.5; nodes publish at 1 Hz)')
    cli_graph.add_parsers(sub, common)
    p = sub.add_parser('bag', help='recordings (ros2 bag): info, play, record',
                       description='Inspect, play and record rosbag2 MCAP recordings.')
    bag = p.add_subparsers(dest='verb', required=True, metavar='VERB')
    p = bag.add_parser('info', help='what ros2 bag info prints', description='Print what `ros2 bag info BAG` prints.')
    p.add_argument('bag')
    p = bag.add_parser('play', parents=[common], help='publish a bag (flop_player)',
                       description='Publish the messages of a bag with their timing (flop_player); exits at the end. '
                       '--timeout: the longest wait for subscribers before the first message (at most 60 s).')
    p.add_argument('bag')
    p.add_argument('--rate', type=float, default=1.0, help='speed relative to the recording (default 1)')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again')
    p.add_argument('--clock', action='store_true', help='publish /clock with the recorded times')
    p = bag.add_parser('record', parents=[in_namespace], help='record topics (flop_recorder)',
                       description='Record topics to a rosbag2 MCAP directory (flop_recorder) until Ctrl-C; '
                       'topics are found as they appear, so there is nothing to time out on.')
    p.add_argument('topics', nargs='*', help='topics to record (default: every suite topic)')
    p.add_argument('-o', '--output', default='', help='bag directory to create (default bags/flop_<UTC time>)')
    return top


def bag_node_args(args: argparse.Namespace, params: dict[str, str], ros_args: Sequence[str]) -> list[str]:
    """The command line of flop_player / flop_recorder for `flop bag play|record`."""
    argv = ['--ros-args', *[a for k, v in params.items() for a in ('-p', f'{k}:={v}')], *ros_args]
    return argv + (['-r', f'__ns:={args.namespace}'] if args.namespace else [])


def bag(args: argparse.Namespace, ros_args: Sequence[str]) -> int:
    """Flop bag info|play|record."""
    if args.verb == 'info':
        print(bag_info(args.bag))
        return 0
    if args.verb == 'play':
        from flop_ros.nodes.player import main as play
        return play(bag_node_args(args, {'bag': args.bag, 'rate': repr(float(args.rate)),
                                          'wait_for_subscribers': repr(min(float(args.timeout), 60.0)),
                                          'loop': str(args.loop).lower(),
                                          'publish_clock': str(args.clock).lower()}, ros_args))
    from flop_ros.nodes.recorder import main as record
    topics = '[' + ', '.join(json.dumps(t) for t in args.topics) + ']' if args.topics else None
    return record(bag_node_args(args, {'output': args.output, **({'topics': topics} if topics else {})}, ros_args))


def run(args: argparse.Namespace, ros_args: Sequence[str] = ()) -> int:
    """Execute one parsed command (ros_args: what followed --ros-args)."""
    if args.command == 'bag':
        return bag(args, ros_args)
    tool = Tool(args.namespace, args.timeout, ros_args)
    try:
        if args.command == 'topic' and args.verb == 'echo':
            return echo(tool, args.topic, args.count)
        if args.command in ('topic', 'node', 'param', 'service', 'lifecycle'):
            return cli_graph.run(tool, args)
        if args.command == 'pressure':
            values = [p * (1e3 if args.kpa else 1.0) for p in args.pressures]
            return publish(tool, 'pressure_command', Float64MultiArray, lambda: pressure_msg(values), args.rate,
                           args.count, args.duration)
        if args.command == 'setpoint':
            point = [v * (1e-3 if args.mm else 1.0) for v in args.point]
            return publish(tool, 'tip_setpoint', PointStamped, lambda: point_msg(point, header(args.frame)),
                           args.rate, args.count, args.duration)
        if args.command == 'wrench':
            if len(args.wrench) not in (3, 6):
                print('flop wrench: give FX FY FZ [N] or FX FY FZ TX TY TZ [N, N m]', file=sys.stderr)
                return 1
            w = [*args.wrench, 0.0, 0.0, 0.0][:6]
            return publish(tool, args.topic, WrenchStamped, lambda: wrench_msg(w[:3], w[3:], header(args.frame)),
                           args.rate, args.count, args.duration)
        if args.command == 'echo':
            return echo(tool, args.topic, args.count)
        if args.command == 'solve':
            values: dict[str, Any] = {}
            if args.pressures is not None:
                values['pressures'] = [p * (1e3 if args.kpa else 1.0) for p in args.pressures]
            if args.force is not None:
                values['tip_force'] = [float(v) for v in args.force]
            if args.torque is not None:
                values['tip_torque'] = [float(v) for v in args.torque]
            if args.method is not None:
                values['method'] = args.method
            return solve(tool, args.node, values)
        return diagnostics(tool, args.name, args.window)
    finally:
        tool.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Console script `flop`."""
    given = list(sys.argv[1:] if argv is None else argv)
    args_in = remove_ros_args(['flop', *given])[1:]
    ros_args = given[given.index('--ros-args'):] if '--ros-args' in given else []
    args = parser().parse_args(args_in)
    command = ' '.join([args.command, *([args.verb] if getattr(args, 'verb', None) else [])])
    try:
        return run(args, ros_args)
    except NoAnswerError as err:
        print(f'flop {command}: {err}', file=sys.stderr)
        return EXIT_NO_ANSWER
    except (cli_graph.CommandError, BagError) as err:
        print(f'flop {command}: {err}', file=sys.stderr)
        return 1
    except BrokenPipeError:  # `flop param dump NODE | head`: the reader left; stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    raise SystemExit(main())
