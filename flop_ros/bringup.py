"""`flop_bringup CONFIG`: start the nodes a bringup file names, watch them, stop them all cleanly.

ros2 launch is not available with the pip wheels; this plays its part. A bringup file::

    name: suite                       # optional, default: the file's stem
    description: what the run is      # optional
    namespace: /arm1                  # optional: every node in this namespace (topics follow, all are relative)
    params_files: [stiff_flop.yaml]   # default; shared by every node (a path, beside this file, or shipped)
    parameters: {use_sim_time: true}  # optional: given to every node, after the params files
    record: false                     # true, or {output: DIR, topics: [...], compression: zstd}: flop_recorder too
                                      # (its log times on the wall clock, as `ros2 bag record`; stamps carry sim time)
    stop_timeout: 5.0                 # [s] from SIGINT to SIGTERM, and from SIGTERM to SIGKILL
    nodes:
      - executable: stiff_flop_driver # a console script of the suite
        name: driver                  # optional: the node's name (`__node` remap) and log prefix
        namespace: /other             # optional: overrides the file's namespace
        parameters: {rate_hz: 250.0}  # optional: this node's parameters (write doubles as 250.0); they
                                      # win over the params files (the file's `parameters` too)
        params_files: []              # optional: more params files for this node
        remaps: {tip_pose: /mocap/tip}  # optional: topic remaps
        on_exit: fail                 # 'fail' (default): exiting ends the run as a failure;
                                      # 'stop' (default for flop_scenario): exit 0 ends the run normally

Every node is a process of its own (the venv's console script, the environment copied, loopback
discovery unless the environment says otherwise), with its output prefixed `[name]`. A node that
exits ends the run: exit code 1 with a message naming it, or 0 when it is an `on_exit: stop` node
that finished cleanly (a scenario at its end). Ctrl-C or SIGTERM stops the run: every node gets
SIGINT, then SIGTERM and SIGKILL after `stop_timeout`; the exit code is 1 if any node had to be
killed or exited with an error. `--one-process` runs the nodes instead in this process on one
executor (run_node's: less CPU and memory, one failure takes all down). At the end a summary line
per node gives its CPU time.
"""

from __future__ import annotations

import argparse
import copy
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from flop_ros.config_files import ConfigFileError, MappingReader, read_yaml

PACKAGE = 'flop_ros'
SCENARIO_EXE = 'flop_scenario'
RECORDER_EXE = 'flop_recorder'
VIEWER_EXE = 'flop_viewer'
VIEWER_PORT = 8080
TOP_LEVEL_KEYS = frozenset({'name', 'description', 'namespace', 'params_files', 'parameters', 'record',
                            'stop_timeout', 'nodes'})
NODE_KEYS = frozenset({'executable', 'name', 'namespace', 'parameters', 'params_files', 'remaps', 'on_exit'})
ON_EXIT = ('fail', 'stop')
DEFAULT_PARAMS_FILES = ('stiff_flop.yaml',)
POLL = 0.05


class BringupError(ConfigFileError):
    """A bringup file is malformed or names something that does not exist."""


@dataclass
class NodeSpec:
    """One node of a bringup file."""

    executable: str
    label: str
    node_name: str | None = None
    namespace: str = ''
    parameters: dict[str, Any] = field(default_factory=dict)
    params_files: list[Path] = field(default_factory=list)
    remaps: dict[str, str] = field(default_factory=dict)
    on_exit: str = 'fail'

    def ros_args(self, generated: Path) -> list[str]:
        """`--ros-args ...` of this node: params files, its generated parameters, name, namespace, remaps."""
        args = ['--ros-args']
        for path in (*self.params_files, generated):
            args += ['--params-file', str(path)]
        if self.node_name:
            args += ['-r', f'__node:={self.node_name}']
        if self.namespace:
            args += ['-r', f'__ns:={self.namespace}']
        for src, dst in self.remaps.items():
            args += ['-r', f'{src}:={dst}']
        return args


@dataclass
class Bringup:
    """A parsed bringup file."""

    name: str
    description: str
    nodes: list[NodeSpec]
    stop_timeout: float
    source: str


def find_file(name: str, beside: Path) -> Path:
    """A file given in a bringup file: an existing path, one beside the bringup file, or a shipped config.

    Raises:
        FileNotFoundError: none of them.
    """
    from flop_ros.nodes.common import find_config
    path = Path(name).expanduser()
    if path.is_file():
        return path.resolve()
    if (beside / name).is_file():
        return (beside / name).resolve()
    return find_config(name)


def _namespace(reader: MappingReader, key: str, default: str) -> str:
    value = reader.text(key, default)
    if value and not value.startswith('/'):
        value = '/' + value
    if value and not all(part and (part[0].isalpha() or part[0] == '_') and part.replace('_', '').isalnum()
                         for part in value[1:].split('/')):
        reader.fail(f'must be a ROS namespace such as /arm1, got {value!r}', key)
    return value


def parse_bringup(data: object, source: str, namespace: str | None = None, record: str | None = None) -> Bringup:
    """A Bringup from parsed YAML; `namespace` and `record` (an output directory) override the file's.

    Raises:
        BringupError: a missing, unknown or malformed key (named), or a params file that does not exist.
    """
    top = MappingReader(source, '', data, BringupError)
    top.check_keys(TOP_LEVEL_KEYS)
    beside = Path(source).resolve().parent

    def files(reader: MappingReader, key: str, default: Sequence[str] = ()) -> list[Path]:
        names = reader.strings(key) if key in reader.data else list(default)
        out = []
        for i, name in enumerate(names):
            try:
                out.append(find_file(name, beside))
            except FileNotFoundError as err:
                reader.fail(f'names a file that does not exist: {err}', f'{key}[{i}]')
        return out

    shared_files = files(top, 'params_files', DEFAULT_PARAMS_FILES)
    shared_params = top.mapping('parameters')
    file_namespace = _namespace(top, 'namespace', '') if namespace is None else namespace
    entries = top.data.get('nodes')
    if not isinstance(entries, list) or not entries:
        top.fail('must be a non-empty list of nodes', 'nodes')
    nodes: list[NodeSpec] = []
    labels: set[str] = set()
    for i, entry in enumerate(entries):
        reader = top.child(f'nodes[{i}]', entry)
        reader.check_keys(NODE_KEYS)
        exe = reader.text('executable', '')
        if not exe:
            reader.fail('is required (a console script such as stiff_flop_driver)', 'executable')
        node_name = reader.text('name', '') or None
        label = node_name or exe
        if label in labels:
            reader.fail(f'repeats {label!r}: give each node of the same executable its own `name`', 'name')
        labels.add(label)
        remaps = reader.mapping('remaps')
        if not all(isinstance(v, str) for v in remaps.values()):
            reader.fail(f'must map topic names to topic names, got {remaps!r}', 'remaps')
        on_exit = reader.text('on_exit', 'stop' if exe == SCENARIO_EXE else 'fail')
        if on_exit not in ON_EXIT:
            reader.fail(f'must be one of {list(ON_EXIT)}, got {on_exit!r}', 'on_exit')
        nodes.append(NodeSpec(
            executable=exe, label=label, node_name=node_name,
            namespace=_namespace(reader, 'namespace', file_namespace) if namespace is None else namespace,
            parameters={**shared_params, **reader.mapping('parameters')},
            params_files=shared_files + files(reader, 'params_files'), remaps=remaps, on_exit=on_exit))
    name = top.text('name', Path(source).stem)
    recorder = _recorder(top, name, record)
    if recorder is not None:
        recorder.namespace = file_namespace
        recorder.params_files = list(shared_files)
        # log times on the wall clock, as `ros2 bag record` without --use-sim-time: the stamps carry sim time,
        # so flop_analyze can tell how fast the run went
        recorder.parameters = {**shared_params, 'use_sim_time': False, **recorder.parameters}
        nodes.insert(0, recorder)
    return Bringup(name=name, description=top.text('description', ''), nodes=nodes,
                   stop_timeout=top.number('stop_timeout', 5.0, positive=True), source=source)


def _recorder(top: MappingReader, name: str, output: str | None) -> NodeSpec | None:
    """The flop_recorder node `record:` (or `--record DIR`) asks for, or None."""
    value = top.data.get('record', False)
    if output is None and value is False:
        return None
    params: dict[str, Any] = {}
    if isinstance(value, dict):
        reader = top.child('record', value)
        reader.check_keys(frozenset({'output', 'topics', 'compression'}))
        params = {'output': reader.text('output', ''), 'topics': reader.strings('topics'),
                  'compression': reader.text('compression', 'none')}
        if not params['output']:
            del params['output']
        if not params['topics']:
            del params['topics']
    elif not isinstance(value, bool):
        top.fail(f'must be true, false or {{output: DIR, topics: [...], compression: zstd}}, got {value!r}', 'record')
    if output is not None:
        params['output'] = output
    params.setdefault('output', str(Path('bags') / f'{name}_{time.strftime("%Y%m%d_%H%M%S")}'))
    return NodeSpec(executable=RECORDER_EXE, label='recorder', parameters=params)


def load_bringup(config: str, namespace: str | None = None, record: str | None = None) -> Bringup:
    """Read a bringup file: a path, or the name of a shipped one (config/bringup/<name>.yaml).

    Raises:
        BringupError: missing or malformed.
    """
    path = Path(config).expanduser()
    if not path.is_file():
        from flop_ros.nodes.common import find_config
        shipped = config if config.endswith('.yaml') else f'{config}.yaml'
        try:
            path = find_config(f'bringup/{shipped}')
        except FileNotFoundError:
            msg = f'{config}: no such bringup file (nor config/bringup/{shipped} in the shipped configs)'
            raise BringupError(msg) from None
    if namespace:
        namespace = namespace if namespace.startswith('/') else '/' + namespace
    return parse_bringup(read_yaml(path, 'bringup file', BringupError), str(path), namespace, record)


def executable_path(exe: str) -> Path:
    """The console script `exe`: beside this interpreter (the venv), in lib/flop_ros of an install, or on PATH.

    Raises:
        FileNotFoundError: nowhere.
    """
    candidates = [Path(sys.executable).parent / exe, Path(sys.prefix) / 'lib' / PACKAGE / exe]
    candidates += [Path(p) / 'lib' / PACKAGE / exe for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                   if p]
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which(exe)
    if found is None:
        msg = f'executable {exe!r} not found (looked in {", ".join(str(c.parent) for c in candidates)} and PATH)'
        raise FileNotFoundError(msg)
    return Path(found)


def suite_environment() -> dict[str, str]:
    """The environment for the nodes: a copy of ours, loopback discovery and the fast-discovery profile by default."""
    from flop_ros.nodes.common import use_fast_discovery
    use_fast_discovery()
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env


def write_parameters(spec: NodeSpec, directory: Path) -> Path:
    """The node's own parameters as a params file, passed after every other params file of the node.

    Written twice: under `/**` (applies whatever the node's name) and under the node's full name (the
    suite's executables name their node after themselves), because rcl lets a node-specific section of
    any params file beat `/**`: so the bringup file's parameters win over a `flop_controller:` section.
    """
    path = directory / f'{spec.label}.yaml'
    full_name = f'{spec.namespace}/{spec.node_name or spec.executable}'
    sections = {key: {'ros__parameters': copy.deepcopy(spec.parameters)} for key in ('/**', full_name)}
    path.write_text(yaml.safe_dump(sections, default_flow_style=None))  # copies: rcl refuses YAML aliases
    return path


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a running process [s] (Linux /proc), or None when it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Output:
    """Prefixed, line-atomic printing of our messages and the nodes' output."""

    def __init__(self, stream: IO[str]) -> None:
        self._stream = stream
        self._lock = threading.Lock()

    def line(self, prefix: str, text: str) -> None:
        """Print `[prefix] text`."""
        with self._lock:
            self._stream.write(f'[{prefix}] {text}\n')
            self._stream.flush()

    def forward(self, prefix: str, pipe: IO[bytes]) -> threading.Thread:
        """Forward a node's output lines in a daemon thread until the pipe closes."""
        def pump() -> None:
            for raw in iter(pipe.readline, b''):
                self.line(prefix, raw.decode(errors='replace').rstrip('\n'))
            pipe.close()
        thread = threading.Thread(target=pump, name=f'output-{prefix}', daemon=True)
        thread.start()
        return thread


@dataclass
class Child:
    """A running node process."""

    spec: NodeSpec
    popen: subprocess.Popen[bytes]
    started: float
    output_thread: threading.Thread
    cpu: float = 0.0

    def sample_cpu(self) -> None:
        """Remember the latest CPU time (read while the process still exists)."""
        value = cpu_seconds(self.popen.pid)
        if value is not None:
            self.cpu = value


class ProcessRun:
    """The nodes of a Bringup as processes; `run()` returns the exit code of the whole run."""

    def __init__(self, bringup: Bringup, output: Output, duration: float | None = None) -> None:
        self.bringup = bringup
        self.out = output
        self.duration = duration
        self.stop_requested = threading.Event()
        self.children: list[Child] = []

    def request_stop(self, *_: object) -> None:
        """Signal handler: stop the run (Ctrl-C, SIGTERM)."""
        self.stop_requested.set()

    def run(self) -> int:
        """Start every node, watch until one exits, the duration passes or a stop is requested; stop all."""
        env = suite_environment()
        start = time.monotonic()
        with tempfile.TemporaryDirectory(prefix='flop_bringup_') as tmp:
            try:
                for spec in self.bringup.nodes:
                    self.children.append(self._start(spec, Path(tmp), env))
            except FileNotFoundError as err:
                self.out.line('bringup', f'cannot start the run: {err}')
                self._stop_all()
                return 1
            self.out.line('bringup', f'{self.bringup.name}: started {len(self.children)} node(s): '
                          f'{", ".join(c.spec.label for c in self.children)}')
            code = self._watch(start)
            code = max(code, self._stop_all())
        self._summary(time.monotonic() - start)
        return code

    def _start(self, spec: NodeSpec, tmp: Path, env: dict[str, str]) -> Child:
        argv = [str(executable_path(spec.executable)), *spec.ros_args(write_parameters(spec, tmp))]
        popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 env=env, start_new_session=True)
        assert popen.stdout is not None
        return Child(spec, popen, time.monotonic(), self.out.forward(spec.label, popen.stdout))

    def _watch(self, start: float) -> int:
        """Wait for the first event; the run's exit code so far."""
        while not self.stop_requested.wait(POLL):
            for child in self.children:
                child.sample_cpu()
                code = child.popen.poll()
                if code is None:
                    continue
                if code == 0 and child.spec.on_exit == 'stop':
                    self.out.line('bringup', f'{child.spec.label} finished: stopping the run')
                    return 0
                self.out.line('bringup', f'{child.spec.label} (pid {child.popen.pid}) {describe_exit(code)}: '
                              'stopping the run')
                return 1
            if self.duration is not None and time.monotonic() - start >= self.duration:
                self.out.line('bringup', f'{self.duration:g} s passed: stopping the run')
                return 0
        self.out.line('bringup', 'stop requested: stopping the run')
        return 0

    def _stop_all(self) -> int:
        """SIGINT every node (the recorder after the others), SIGTERM then SIGKILL what is left; 1 if any failed."""
        recorder = [c for c in self.children if c.spec.executable == RECORDER_EXE]
        others = [c for c in self.children if c not in recorder]
        failed = False
        for wave in (others, recorder):
            for child in wave:
                child.sample_cpu()
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                running = [c for c in wave if c.popen.poll() is None]
                if not running:
                    break
                if sig != signal.SIGINT:
                    failed = True
                    self.out.line('bringup', f'{", ".join(c.spec.label for c in running)} still running: '
                                  f'sending {sig.name}')
                for child in running:
                    _signal(child.popen, sig)
                deadline = time.monotonic() + self.bringup.stop_timeout
                while time.monotonic() < deadline and any(c.popen.poll() is None for c in running):
                    time.sleep(POLL)
            for child in wave:
                child.popen.wait()
                child.output_thread.join(timeout=2.0)
                code = child.popen.returncode
                if code not in (0, -signal.SIGINT):
                    failed = True
                    self.out.line('bringup', f'{child.spec.label} {describe_exit(code)}')
        return 1 if failed else 0

    def _summary(self, wall: float) -> None:
        for child in self.children:
            self.out.line('bringup', f'{child.spec.label} {describe_exit(child.popen.returncode)}, '
                          f'CPU {child.cpu:.2f} s ({100 * child.cpu / max(wall, 1e-9):.0f} % of one core '
                          f'over {wall:.1f} s)')


def _signal(popen: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    try:
        if sig == signal.SIGKILL:
            os.killpg(popen.pid, sig)
        else:
            popen.send_signal(sig)
    except ProcessLookupError:
        pass


def describe_exit(code: int | None) -> str:
    """An exit code in words ('exited with code 2', 'was killed by SIGKILL')."""
    if code is None:
        return 'is running'
    if code < 0:
        try:
            return f'was killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'was killed by signal {-code}'
    return 'exited cleanly' if code == 0 else f'exited with code {code}'


class Deadline(Node):
    """A node without endpoints that ends a one-process run (exit code 0) once the monotonic clock passes deadline."""

    def __init__(self, deadline: float) -> None:
        super().__init__('flop_bringup_deadline', start_parameter_services=False)
        self.deadline = deadline

    def exit_code(self) -> int | None:
        """0 once the deadline has passed, else None."""
        return 0 if time.monotonic() >= self.deadline else None


def run_one_process(bringup: Bringup, output: Output, duration: float | None = None) -> int:
    """Every node in this process on one executor (flop_ros.nodes.common.run_node's)."""
    from flop_ros.nodes.common import run_node
    from flop_ros.nodes.compose import NODE_CLASSES, node_class
    known = sorted(NODE_CLASSES)
    missing = [s.executable for s in bringup.nodes if s.executable not in known]
    if missing:
        output.line('bringup', f'--one-process cannot build {missing}: it knows {known}')
        return 1
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    start = time.monotonic()
    cpu_start = time.process_time()
    with tempfile.TemporaryDirectory(prefix='flop_bringup_') as tmp:
        def build() -> list[Any]:
            nodes = []
            for spec in bringup.nodes:
                nodes.append(node_class(spec.executable)(cli_args=spec.ros_args(write_parameters(spec, Path(tmp)))))
            output.line('bringup', f'{bringup.name}: {len(nodes)} node(s) in one process '
                        f'({time.monotonic() - start:.2f} s to build): {", ".join(s.label for s in bringup.nodes)}')
            if duration is not None:
                nodes.append(Deadline(time.monotonic() + duration))
            return nodes
        code = run_node(build, [])
    wall = time.monotonic() - start
    cpu = time.process_time() - cpu_start
    output.line('bringup', f'one process: {describe_exit(code)}, CPU {cpu:.2f} s '
                f'({100 * cpu / max(wall, 1e-9):.0f} % of one core over {wall:.1f} s)')
    return code


def viewer_spec(bringup: Bringup, port: int) -> NodeSpec:
    """flop_viewer for a bringup (`--view`): the suite's namespace, shared params files and clock, on `port`."""
    suite = [spec for spec in bringup.nodes if spec.executable != RECORDER_EXE]
    shared = [path for path in suite[0].params_files if all(path in spec.params_files for spec in suite)]
    sim_time = any(spec.parameters.get('use_sim_time') for spec in suite)
    return NodeSpec(executable=VIEWER_EXE, label='viewer', namespace=suite[0].namespace, params_files=shared,
                    parameters={'port': port, 'use_sim_time': sim_time}, on_exit='fail')


def main(argv: Sequence[str] | None = None) -> int:
    """Console script `flop_bringup`."""
    args_in = remove_ros_args(list(sys.argv if argv is None else ['flop_bringup', *argv]))[1:]
    parser = argparse.ArgumentParser(
        prog='flop_bringup', description='Start the nodes of a bringup file (a path, or a shipped name: '
        'suite, sim_time, lockstep, ...), forward their output, stop them all cleanly.')
    parser.add_argument('config', help='bringup YAML file, or the name of one in config/bringup/')
    parser.add_argument('--namespace', help='run every node in this namespace (overrides the file)')
    parser.add_argument('--record', metavar='DIR', help='also record the run with flop_recorder into DIR')
    parser.add_argument('--duration', type=float, metavar='S', help='stop the run after S seconds (wall clock)')
    parser.add_argument('--one-process', action='store_true',
                        help='run the nodes in this process on one executor instead of one process each')
    parser.add_argument('--check', action='store_true', help='only validate the file and print the commands')
    parser.add_argument('--view', nargs='?', type=int, const=VIEWER_PORT, metavar='PORT',
                        help=f'add the live web cockpit (flop_viewer) at http://127.0.0.1:PORT (default {VIEWER_PORT})')
    args = parser.parse_args(args_in)
    output = Output(sys.stdout)
    try:
        bringup = load_bringup(args.config, args.namespace, args.record)
    except ConfigFileError as err:
        output.line('bringup', str(err))
        return 2
    if args.view is not None:
        bringup.nodes.append(viewer_spec(bringup, args.view))
        output.line('bringup', f'viewer: open http://127.0.0.1:{args.view} (the viewer logs its URL when it is up)')
    if args.check:
        for spec in bringup.nodes:
            output.line('bringup', f'{spec.label}: {spec.executable} {" ".join(spec.ros_args(Path("<params>")))} '
                        f'with {spec.parameters}')
        return 0
    if args.one_process:
        return run_one_process(bringup, output, args.duration)
    run = ProcessRun(bringup, output, args.duration)
    previous = {sig: signal.signal(sig, run.request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == '__main__':
    raise SystemExit(main())
