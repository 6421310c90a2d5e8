"""The ros2cli verbs a pip install lacks, as `flop` sub-commands, printing what ros2cli prints.

    flop topic list [-t] | info T [-v] | echo T [--once] | hz T [--window N] [--count N] | pub T TYPE VALUES
    flop node list | info NODE
    flop param list [NODE] [--param-type] | get NODE NAME | set NODE NAME VALUE | describe NODE NAME... | dump NODE
    flop service list [-t] | call NAME TYPE [VALUES]
    flop lifecycle get NODE | set NODE TRANSITION
    flop bag info BAG | play BAG [--rate R] [--loop] [--clock] | record [-o DIR] [TOPIC ...]

The formats are copied from ros2cli's source (ros2/ros2cli 0.36.1): `topic hz` prints "average rate: X" then
"min: Xs max: Xs std dev: Xs window: N" every second; `param get` "Double value is: 250.0"; `lifecycle
get` "active [3]"; `node info` the Subscribers/Publishers/Service Servers/... sections. Node and topic
names are resolved in the tool's namespace (`--namespace NS` or `--ros-args -r __ns:=NS`), so
`flop param get flop_controller rate_hz -n /arm1` reads /arm1/flop_controller. Values on the command
line are YAML, as for ros2cli (`flop param set stiff_flop_driver noise_std 0.001`); an integer given
for a double parameter is sent as a double. Nothing found within --timeout: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import yaml
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.action import get_action_client_names_and_types_by_node, get_action_server_names_and_types_by_node
from rclpy.duration import Duration
from rclpy.parameter import Parameter, parameter_value_to_python

if TYPE_CHECKING:
    from flop_ros.cli import Tool

TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: 'boolean', ParameterType.PARAMETER_INTEGER: 'integer',
    ParameterType.PARAMETER_DOUBLE: 'double', ParameterType.PARAMETER_STRING: 'string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'byte array', ParameterType.PARAMETER_BOOL_ARRAY: 'boolean array',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array', ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array',
    ParameterType.PARAMETER_STRING_ARRAY: 'string array', ParameterType.PARAMETER_NOT_SET: 'not set',
}
#: ros2 param get's label of each value type
VALUE_LABELS = {
    ParameterType.PARAMETER_BOOL: 'Boolean value is:', ParameterType.PARAMETER_INTEGER: 'Integer value is:',
    ParameterType.PARAMETER_DOUBLE: 'Double value is:', ParameterType.PARAMETER_STRING: 'String value is:',
    ParameterType.PARAMETER_BYTE_ARRAY: 'Byte values are:', ParameterType.PARAMETER_BOOL_ARRAY: 'Boolean values are:',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'Integer values are:',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'Double values are:',
    ParameterType.PARAMETER_STRING_ARRAY: 'String values are:',
}
SETTLE = 0.5  # [s] a graph query waits until the node list has not changed for this long


class CommandError(RuntimeError):
    """A request the graph cannot answer (unknown node, topic, type or transition): one line, exit code 1."""


# --- graph -------------------------------------------------------------------------------------------

def is_hidden(name: str) -> bool:
    """True for hidden names (a token starting with '_', as ros2cli hides them)."""
    return any(token.startswith('_') for token in name.split('/'))


def node_names(tool: Tool) -> list[str]:
    """The sorted full names of the visible nodes the tool knows now."""
    return sorted(full_name(n, ns) for n, ns in tool.node.get_node_names_and_namespaces() if not is_hidden(n))


def discover(tool: Tool) -> list[str]:
    """The full names of the other nodes once discovery has settled (NoAnswerError when there are none)."""
    seen: list[list[str]] = [[]]
    stable_since = [time.monotonic()]

    def settled() -> bool:
        names = node_names(tool)
        if names != seen[0]:
            seen[0], stable_since[0] = names, time.monotonic()
        return bool(names) and time.monotonic() - stable_since[0] >= SETTLE
    if not tool.poll(settled) and not seen[0]:
        raise tool.no_answer('node in the graph')
    return seen[0]


def full_name(name: str, namespace: str) -> str:
    """'/ns/name' from a node's name and namespace."""
    return f'{namespace.rstrip("/")}/{name}'


def resolve_node(tool: Tool, name: str) -> str:
    """The full name of a node given relative (to the tool's namespace) or absolute."""
    if name.startswith('/'):
        return name
    return f'{tool.node.get_namespace().rstrip("/")}/{name}'


def find_node(tool: Tool, name: str) -> str:
    """The full name of a node that is in the graph (bounded wait); CommandError naming the known ones."""
    full = resolve_node(tool, name)
    if not tool.poll(lambda: full in node_names(tool)):
        msg = f'Node not found: {full} (nodes: {", ".join(node_names(tool)) or "none"})'
        raise CommandError(msg)
    return full


def import_type(name: str, kind: str) -> Any:
    """The class of 'pkg/msg/Name' or 'pkg/Name' ('msg' or 'srv' for kind); CommandError if there is none."""
    parts = name.split('/')
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    try:
        if len(parts) != 3 or parts[1] != kind:
            raise ValueError
        return getattr(importlib.import_module(f'{parts[0]}.{kind}'), parts[2])
    except (AttributeError, ModuleNotFoundError, ValueError):
        msg = f'unknown {"message" if kind == "msg" else "service"} type {name!r} (write it as pkg/{kind}/Name)'
        raise CommandError(msg) from None


def field_value(current: Any, value: object, where: str) -> Any:
    """The value for a field, checked against the type of its current value (rosidl's own checks are off)."""
    if isinstance(current, (bool, str)):
        ok = isinstance(value, type(current))
    elif isinstance(current, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(current, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok else value
    else:  # a sequence field (list, array.array, numpy array)
        ok = isinstance(value, list)
    if not ok:
        msg = f'bad value for {where}: {value!r} (expected {type(current).__name__})'
        raise CommandError(msg)
    return value


def fill(message: Any, values: object, where: str = '') -> None:
    """Set the fields of message from a mapping (nested mappings fill nested messages); CommandError on a bad one."""
    if values is None:
        return
    if not isinstance(values, Mapping):
        msg = f'{where or "values"} must be a mapping of field names, got {values!r}'
        raise CommandError(msg)
    fields = message.get_fields_and_field_types()
    for key, value in values.items():
        if key not in fields:
            msg = f"{type(message).__name__} has no field '{where}{key}' (fields: {', '.join(fields)})"
            raise CommandError(msg)
        current = getattr(message, key)
        if hasattr(current, 'get_fields_and_field_types'):
            fill(current, value, f'{where}{key}.')
            continue
        try:
            setattr(message, key, field_value(current, value, f'{where}{key}'))
        except (AssertionError, TypeError, ValueError) as err:
            msg = f'bad value for {where}{key}: {value!r} ({err})'
            raise CommandError(msg) from None


def parse_values(text: str | None) -> object:
    """YAML values from the command line (ros2cli's format: "{data: 1.0}")."""
    try:
        return yaml.safe_load(text) if text else None
    except yaml.YAMLError as err:
        msg = f'values are not YAML: {str(err).splitlines()[0]}'
        raise CommandError(msg) from None


# --- topic -------------------------------------------------------------------------------------------

def topic_types(tool: Tool, topic: str) -> list[str]:
    """The types of a topic in the graph (bounded wait); CommandError when it is unknown."""
    full = tool.resolve(topic)
    found: list[str] = []

    def lookup() -> bool:
        found[:] = [t for name, types in tool.node.get_topic_names_and_types() if name == full for t in types]
        return bool(found)
    if not tool.poll(lookup):
        msg = f"Unknown topic '{full}'"
        raise CommandError(msg)
    return found


def print_names(tool: Tool, query: Callable[[], list[tuple[str, list[str]]]], show_types: bool, count: bool) -> int:
    """ros2 topic/service list: the visible names query() gives once discovery settled ([types] with -t; -c)."""
    discover(tool)
    names = [(name, types) for name, types in query() if not is_hidden(name)]
    if count:
        print(len(names))
    for name, types in [] if count else names:
        print(f'{name} [{", ".join(types)}]' if show_types else name)
    return 0


def topic_info(tool: Tool, topic: str, verbose: bool) -> int:
    """ros2 topic info [-v]: the type and the publisher and subscription counts (and endpoints)."""
    types = topic_types(tool, topic)
    full = tool.resolve(topic)
    end = '\n\n' if verbose else '\n'
    print(f'Type: {types[0] if len(types) == 1 else types}', end=end)
    print(f'Publisher count: {tool.node.count_publishers(full)}', end=end)
    for info in tool.node.get_publishers_info_by_topic(full) if verbose else []:
        print(info, end=end)
    print(f'Subscription count: {tool.node.count_subscribers(full)}', end=end)
    for info in tool.node.get_subscriptions_info_by_topic(full) if verbose else []:
        print(info, end=end)
    return 0


def hz_report(intervals: Sequence[float]) -> str:
    """ros2 topic hz's report of a window of intervals [s] between messages."""
    n = len(intervals)
    mean = sum(intervals) / n
    rate = 1.0 / mean if mean > 0.0 else 0.0
    std_dev = math.sqrt(sum((x - mean) ** 2 for x in intervals) / n)
    return (f'average rate: {rate:.3f}\n\tmin: {min(intervals):.3f}s max: {max(intervals):.3f}s '
            f'std dev: {std_dev:.5f}s window: {n}')


def topic_hz(tool: Tool, topic: str, window: int, reports: int | None) -> int:
    """ros2 topic hz: every second, the rate of the last `window` messages (receive times, steady clock)."""
    types = topic_types(tool, topic)
    msg_type = import_type(types[0], 'msg')
    stamps: list[float] = []
    lock = threading.Lock()

    def on_message(_: Any) -> None:
        with lock:
            stamps.append(time.monotonic())
            del stamps[:-window - 1]
    tool.node.create_subscription(msg_type, topic, on_message, 100, raw=True)
    tool.wait(lambda: len(stamps) >= 2, f'messages on {tool.resolve(topic)}')
    printed = 0
    try:
        while reports is None or printed < reports:
            time.sleep(1.0)
            with lock:
                times = list(stamps)
            print(hz_report([b - a for a, b in zip(times, times[1:], strict=False)]), flush=True)
            printed += 1
    except KeyboardInterrupt:
        pass
    return 0


def topic_pub(tool: Tool, topic: str, type_name: str, values: str | None, rate: float, times: int | None,
              matching: int) -> int:
    """ros2 topic pub: publish a message (fields from YAML) at `rate` Hz, `times` times (--once: 1).

    Publishing starts once `matching` subscriptions are matched.
    """
    msg_type = import_type(type_name, 'msg')
    message = msg_type()
    fill(message, parse_values(values))
    publisher = tool.node.create_publisher(msg_type, topic, 10)
    tool.wait(lambda: publisher.get_subscription_count() >= matching,
              f'{matching} subscriber(s) on {tool.resolve(topic)}')
    print('publisher: beginning loop')
    sent, start = 0, time.monotonic()
    try:
        while True:
            publisher.publish(message)
            sent += 1
            print(f'publishing #{sent}: {message!r}\n', flush=True)
            if times is not None and sent >= times:
                break
            time.sleep(max(0.0, start + sent / rate - time.monotonic()))
    except KeyboardInterrupt:
        pass
    publisher.wait_for_all_acked(Duration(seconds=min(tool.timeout, 2.0)))
    return 0


# --- node --------------------------------------------------------------------------------------------

def node_list(tool: Tool, count: bool) -> int:
    """ros2 node list [-c]."""
    names = discover(tool)
    print(len(names)) if count else print(*names, sep='\n')
    return 0


def node_info(tool: Tool, name: str) -> int:
    """ros2 node info: the node's topics, services and actions by kind."""
    full = find_node(tool, name)
    namespace, _, node_name = full.rpartition('/')
    namespace = namespace or '/'
    g = tool.node
    sections: list[tuple[str, Callable[[], list[tuple[str, list[str]]]]]] = [
        ('Subscribers', lambda: g.get_subscriber_names_and_types_by_node(node_name, namespace)),
        ('Publishers', lambda: g.get_publisher_names_and_types_by_node(node_name, namespace)),
        ('Service Servers', lambda: g.get_service_names_and_types_by_node(node_name, namespace)),
        ('Service Clients', lambda: g.get_client_names_and_types_by_node(node_name, namespace)),
        ('Action Servers', lambda: get_action_server_names_and_types_by_node(g, node_name, namespace)),
        ('Action Clients', lambda: get_action_client_names_and_types_by_node(g, node_name, namespace)),
    ]
    print(full)
    for title, query in sections:
        print(f'  {title}:')
        print(*[f'    {topic}: {", ".join(types)}' for topic, types in query() if not is_hidden(topic)], sep='\n')
    return 0


# --- param -------------------------------------------------------------------------------------------

def param_names(tool: Tool, node: str) -> list[str]:
    """The sorted parameter names of a node."""
    return sorted(tool.call(ListParameters, f'{node}/list_parameters', ListParameters.Request()).result.names)


def describe(tool: Tool, node: str, names: Sequence[str]) -> list[Any]:
    """The ParameterDescriptors of names."""
    return list(tool.call(DescribeParameters, f'{node}/describe_parameters',
                          DescribeParameters.Request(names=list(names))).descriptors)


def param_list(tool: Tool, node: str | None, with_types: bool) -> int:
    """ros2 param list [NODE] [--param-type]."""
    nodes = [find_node(tool, node)] if node else discover(tool)
    for full in nodes:
        names = param_names(tool, full)
        if node is None and names:
            print(f'{full}:')
        types = {d.name: TYPE_NAMES.get(d.type, '?') for d in describe(tool, full, names)} if with_types else {}
        for name in names:
            print(f'  {name} (type: {types[name]})' if with_types else f'  {name}')
    return 0


def python_value(value: Any) -> Any:
    """A ParameterValue as a plain Python value (arrays as lists)."""
    python = parameter_value_to_python(value)
    if hasattr(python, 'tolist'):
        return python.tolist()
    return list(python) if isinstance(python, Sequence) and not isinstance(python, str) else python


def get_values(tool: Tool, node: str, names: Sequence[str]) -> list[Any]:
    """The ParameterValues of names."""
    return list(tool.call(GetParameters, f'{node}/get_parameters', GetParameters.Request(names=list(names))).values)


def param_get(tool: Tool, node: str, name: str, hide_type: bool) -> int:
    """ros2 param get: 'Double value is: 250.0'."""
    full = find_node(tool, node)
    values = get_values(tool, full, [name])
    if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
        msg = f'Parameter not set: {name} on {full}'
        raise CommandError(msg)
    value = python_value(values[0])
    print(value if hide_type else f'{VALUE_LABELS[values[0].type]} {value}')
    return 0


def param_set(tool: Tool, node: str, name: str, text: str) -> int:
    """ros2 param set: the value as YAML (an int for a double parameter is sent as a double)."""
    full = find_node(tool, node)
    value = parse_values(text)
    declared = describe(tool, full, [name])
    kind = declared[0].type if declared else ParameterType.PARAMETER_NOT_SET
    if kind == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif kind == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list):
        value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    try:
        parameter = Parameter(name, value=value).to_parameter_msg()
    except (TypeError, ValueError) as err:
        raise CommandError(f'cannot send {text!r} as a parameter value ({err})') from None
    request = SetParameters.Request(parameters=[parameter])
    result = tool.call(SetParameters, f'{full}/set_parameters', request).results[0]
    if not result.successful:
        print('Setting parameter failed' + (f': {result.reason}' if result.reason else ''), file=sys.stderr)
        return 1
    print('Set parameter successful' + (f': {result.reason}' if result.reason else ''))
    return 0


def param_describe(tool: Tool, node: str, names: Sequence[str]) -> int:
    """ros2 param describe: name, type, description and constraints of each parameter."""
    full = find_node(tool, node)
    for d in describe(tool, full, names):
        print('Parameter name:', d.name)
        print('  Type:', TYPE_NAMES.get(d.type, '?'))
        if d.description:
            print('  Description:', d.description)
        print('  Constraints:')
        if d.read_only:
            print('    Read only: true')
        ranges = [*d.floating_point_range, *d.integer_range]
        if ranges:
            print('    Min value:', ranges[0].from_value)
            print('    Max value:', ranges[0].to_value)
            if ranges[0].step:
                print('    Step:', ranges[0].step)
        if d.additional_constraints:
            print('    Additional constraints:', d.additional_constraints)
    return 0


def param_dump(tool: Tool, node: str) -> int:
    """ros2 param dump: the node's parameters as a params file ({node: {ros__parameters: ...}})."""
    full = find_node(tool, node)
    names = param_names(tool, full)
    tree: dict[str, Any] = {}
    for name, value in zip(names, get_values(tool, full, names), strict=True):
        place = tree
        *parents, leaf = name.split('.')
        for part in parents:
            place = place.setdefault(part, {})
        place[leaf] = python_value(value)
    print(yaml.dump({full: {'ros__parameters': tree}}, default_flow_style=False))
    return 0


# --- service -----------------------------------------------------------------------------------------

def service_call(tool: Tool, name: str, type_name: str, values: str | None) -> int:
    """ros2 service call: print the request and the response as ros2cli does."""
    srv_type = import_type(type_name, 'srv')
    request = srv_type.Request()
    fill(request, parse_values(values))
    print(f'requester: making request: {request!r}\n')
    response = tool.call(srv_type, name, request)
    print(f'response:\n{response!r}\n')
    return 0


# --- lifecycle ---------------------------------------------------------------------------------------

def lifecycle_get(tool: Tool, node: str) -> int:
    """ros2 lifecycle get: 'active [3]'."""
    full = find_node(tool, node)
    state = tool.call(GetState, f'{full}/get_state', GetState.Request()).current_state
    print(f'{state.label} [{state.id}]')
    return 0


def lifecycle_set(tool: Tool, node: str, transition: str) -> int:
    """ros2 lifecycle set: a transition by label or id; the available ones when it is not one of them."""
    full = find_node(tool, node)
    available = [t.transition for t in tool.call(GetAvailableTransitions, f'{full}/get_available_transitions',
                                                 GetAvailableTransitions.Request()).available_transitions]
    chosen = next((t for t in available if transition in (t.label, str(t.id))), None)
    if chosen is None:
        msg = ('Unknown transition requested, available ones are: '
               + ', '.join(f'{t.label} [{t.id}]' for t in available))
        raise CommandError(msg)
    request = ChangeState.Request(transition=Transition(id=chosen.id, label=chosen.label))
    if not tool.call(ChangeState, f'{full}/change_state', request).success:
        print('Transitioning failed', file=sys.stderr)
        return 1
    print('Transitioning successful')
    return 0


# --- command line ------------------------------------------------------------------------------------

def add_parsers(sub: Any, common: argparse.ArgumentParser) -> None:
    """The topic, node, param, service and lifecycle sub-commands (bag is in flop_ros.cli)."""
    def group(name: str, text: str) -> Any:
        p = sub.add_parser(name, help=text, description=text)
        return p.add_subparsers(dest='verb', required=True, metavar='VERB')

    def listing(verbs: Any, things: str, types: bool = True) -> None:
        p = verbs.add_parser('list', parents=[common], help=f'the {things}', description=f'List the {things}.')
        if types:
            p.add_argument('-t', '--show-types', action='store_true', help='with their types')
        p.add_argument('-c', f'--count-{things}', action='store_true', dest='count', help='only their number')

    topic = group('topic', 'topics of the graph (ros2 topic)')
    listing(topic, 'topics')
    p = topic.add_parser('info', parents=[common], help='type and endpoint counts of a topic',
                         description='Print the type and the publisher and subscription counts of a topic.')
    p.add_argument('topic')
    p.add_argument('-v', '--verbose', action='store_true', help='every endpoint with its QoS')
    p = topic.add_parser('echo', parents=[common], help='print messages of a topic',
                         description='Print messages of a topic as YAML.')
    p.add_argument('topic')
    p.add_argument('--count', type=int, metavar='N', help='stop after N messages (default: until Ctrl-C)')
    p.add_argument('--once', action='store_const', const=1, dest='count', help='print one message')
    p = topic.add_parser('hz', parents=[common], help='the publishing rate of a topic',
                         description='Print the rate of a topic every second, as ros2 topic hz does.')
    p.add_argument('topic')
    p.add_argument('-w', '--window', type=int, default=10000, metavar='N', help='messages in the window')
    p.add_argument('--count', type=int, metavar='N', help='stop after N reports (default: until Ctrl-C)')
    p = topic.add_parser('pub', parents=[common], help='publish a message',
                         description='Publish a message whose fields are given as YAML: '
                         "flop topic pub pressure_command std_msgs/msg/Float64MultiArray '{data: [1000.0, 0, 0]}'")
    p.add_argument('topic')
    p.add_argument('type', help='pkg/msg/Name')
    p.add_argument('values', nargs='?', help='the fields as YAML (default: all zero)')
    p.add_argument('-r', '--rate', type=float, default=1.0, metavar='HZ', help='publishing rate (default 1)')
    p.add_argument('-t', '--times', type=int, metavar='N', help='publish N messages, then exit')
    p.add_argument('-1', '--once', action='store_const', const=1, dest='times', help='publish one message')
    p.add_argument('-w', '--wait-matching-subscriptions', type=int, default=1, metavar='N', dest='matching',
                   help='wait for N matching subscriptions before publishing (default 1)')

    node = group('node', 'nodes of the graph (ros2 node)')
    listing(node, 'nodes', types=False)
    p = node.add_parser('info', parents=[common], help="a node's topics and services",
                        description="Print a node's subscribers, publishers, services and actions.")
    p.add_argument('node')

    param = group('param', 'parameters of nodes (ros2 param)')
    p = param.add_parser('list', parents=[common], help='parameter names', description='List parameter names.')
    p.add_argument('node', nargs='?', help='one node (default: every node)')
    p.add_argument('--param-type', action='store_true', help='with their types')
    p = param.add_parser('get', parents=[common], help='a parameter value', description='Print a parameter value.')
    p.add_argument('node')
    p.add_argument('name')
    p.add_argument('--hide-type', action='store_true', help='the value only')
    p = param.add_parser('set', parents=[common], help='set a parameter', description='Set a parameter (YAML value).')
    p.add_argument('node')
    p.add_argument('name')
    p.add_argument('value')
    p = param.add_parser('describe', parents=[common], help='describe parameters',
                         description='Print type, description and constraints of parameters.')
    p.add_argument('node')
    p.add_argument('names', nargs='+')
    p = param.add_parser('dump', parents=[common], help="a node's parameters as YAML",
                         description="Print a node's parameters as a params file.")
    p.add_argument('node')

    service = group('service', 'services of the graph (ros2 service)')
    listing(service, 'services')
    p = service.add_parser('call', parents=[common], help='call a service',
                           description='Call a service: flop service call stiff_flop_driver/reset std_srvs/srv/Trigger')
    p.add_argument('service')
    p.add_argument('type', help='pkg/srv/Name')
    p.add_argument('values', nargs='?', help='the request fields as YAML')

    lifecycle = group('lifecycle', 'managed nodes (ros2 lifecycle); the driver is one')
    p = lifecycle.add_parser('get', parents=[common], help='the state of a node',
                             description='Print the lifecycle state of a node.')
    p.add_argument('node')
    p = lifecycle.add_parser('set', parents=[common], help='trigger a transition',
                             description='Trigger a lifecycle transition (label or id: configure, activate, ...).')
    p.add_argument('node')
    p.add_argument('transition')


def run(tool: Tool, args: argparse.Namespace) -> int:
    """Execute one parsed topic/node/param/service/lifecycle command."""
    verbs: dict[tuple[str, str], Callable[[], int]] = {
        ('topic', 'list'): lambda: print_names(tool, tool.node.get_topic_names_and_types, args.show_types, args.count),
        ('topic', 'info'): lambda: topic_info(tool, args.topic, args.verbose),
        ('topic', 'hz'): lambda: topic_hz(tool, args.topic, args.window, args.count),
        ('topic', 'pub'): lambda: topic_pub(tool, args.topic, args.type, args.values, args.rate, args.times,
                                                 args.matching),
        ('node', 'list'): lambda: node_list(tool, args.count),
        ('node', 'info'): lambda: node_info(tool, args.node),
        ('param', 'list'): lambda: param_list(tool, args.node, args.param_type),
        ('param', 'get'): lambda: param_get(tool, args.node, args.name, args.hide_type),
        ('param', 'set'): lambda: param_set(tool, args.node, args.name, args.value),
        ('param', 'describe'): lambda: param_describe(tool, args.node, args.names),
        ('param', 'dump'): lambda: param_dump(tool, args.node),
        ('service', 'list'): lambda: print_names(tool, tool.node.get_service_names_and_types, args.show_types,
                                                 args.count),
        ('service', 'call'): lambda: service_call(tool, args.service, args.type, args.values),
        ('lifecycle', 'get'): lambda: lifecycle_get(tool, args.node),
        ('lifecycle', 'set'): lambda: lifecycle_set(tool, args.node, args.transition),
    }
    return verbs[(args.command, args.verb)]()
