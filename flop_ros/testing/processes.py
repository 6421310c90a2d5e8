"""Console scripts of the installed suite as processes.

Each is started in a session of its own with a log file and stopped with SIGINT (SIGKILL after a
grace period); exit codes are returned.

The plugin's fixture `launcher` is a Launcher on the test's tmp_path.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

#: the directory of this interpreter's console scripts (rclpy works only inside the venv it was installed in)
BIN = Path(sys.executable).parent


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
