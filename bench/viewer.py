"""The web cockpit and the Foxglove bridge attached to the real-time suite (`flop_bringup live --view`).

One run of the closed-loop suite in real time (driver at 250 Hz, controller, observer, static solver,
the circle scenario) with `flop_viewer` (default rates: scene 30 Hz, plots 5 Hz) and `flop_foxglove`:

- window 1 (IDLE_S): nobody looks: the viewer's and the bridge's CPU with no client;
- window 2 (WATCH_S): headless Chromium shows the cockpit and a Foxglove WebSocket client subscribes
  to every channel: the viewer's CPU (target <= 0.15 cores), the scene update rate and the latency
  tip_pose -> page measured in the browser (each animation frame reads the panel's "newest stamp"
  field; a new value's arrival time minus the stamp, which in real time is the wall clock the
  driver stamped with), and the bridge's CPU and throughput (messages and bytes per second relayed);
- over both, the driver's missed periods (target 0) from its diagnostics.
CPU is user + system time of the process over the window (psutil), in cores.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import threading
import time
from typing import Any

import numpy as np
import psutil

from flop_ros.bringup import executable_path, suite_environment

IDLE_S = 8.0
WATCH_S = 15.0
CPU_TARGET = 0.15
STARTUP_TIMEOUT = 90.0
#: the browser's page script: on every animation frame, the arrival time of a new "newest stamp" value
STAMP_PROBE = """
window.__stamps = [];
let last = '', input = null;
function probe() {
  if (!input || !input.isConnected) {
    const label = [...document.querySelectorAll('label')].find(l => l.textContent === 'newest stamp [s]');
    let row = label;
    while (row && !row.querySelector('input')) row = row.parentElement;
    input = row ? row.querySelector('input') : null;
  }
  if (input && input.value !== last) { last = input.value; window.__stamps.push([Date.now() / 1000, last]); }
  requestAnimationFrame(probe);
}
requestAnimationFrame(probe);
"""


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return int(sock.getsockname()[1])


def process_cpu(process: psutil.Process) -> float:
    """User + system CPU time of a process so far [s]."""
    times = process.cpu_times()
    return float(times.user + times.system)


class Lines:
    """The output lines of a process, collected by a thread; `wait(text)` for one containing text."""

    def __init__(self, popen: subprocess.Popen[bytes]) -> None:
        self.lines: list[str] = []
        assert popen.stdout is not None
        stream = popen.stdout
        threading.Thread(target=lambda: [self.lines.append(raw.decode(errors='replace').rstrip())
                                         for raw in iter(stream.readline, b'')], daemon=True).start()

    def wait(self, text: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            found = next((line for line in list(self.lines) if text in line), None)
            if found is not None:
                return found
            time.sleep(0.1)
        raise RuntimeError(f'no line with {text!r} within {timeout:g} s; last lines: {self.lines[-5:]}')


def driver_missed(diagnostics: list[Any]) -> int | None:
    """missed_periods of the driver's newest diagnostics, None before the first."""
    for msg in reversed(diagnostics):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'missed_periods' in values and status.name.startswith('stiff_flop_driver'):
                return int(values['missed_periods'])
    return None


async def foxglove_client(url: str, seconds: float) -> tuple[int, int]:
    """Subscribe to every advertised channel for `seconds`; (messages, bytes) received."""
    from websockets.asyncio.client import connect

    count = size = 0
    async with connect(url, subprotocols=['foxglove.sdk.v1'], max_size=None) as ws:
        deadline = time.monotonic() + seconds
        next_id = 1
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get('op') == 'advertise':
                    subs = [{'id': next_id + i, 'channelId': c['id']} for i, c in enumerate(op['channels'])]
                    next_id += len(subs)
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
            elif frame[:1] == b'\x01':
                count += 1
                size += len(frame) - 13
    return count, size


def run() -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from test.integration import browser

    env = suite_environment()
    port, ws_port = free_port(), free_port()
    bringup = subprocess.Popen([str(executable_path('flop_bringup')), 'live', '--view', str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    bridge = subprocess.Popen([str(executable_path('flop_foxglove')), '--ros-args', '-p', f'port:={ws_port}'],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    out, bridge_out = Lines(bringup), Lines(bridge)
    rclpy.init()
    node = rclpy.create_node('bench_viewer')
    diagnostics: list[Any] = []
    node.create_subscription(DiagnosticArray, 'diagnostics', diagnostics.append, 50)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinning = threading.Event()

    def spin() -> None:
        while not spinning.is_set():
            executor.spin_once(timeout_sec=0.05)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        out.wait('cockpit at', STARTUP_TIMEOUT)
        bridge_out.wait('Foxglove WebSocket at', STARTUP_TIMEOUT)
        viewer = next(p for p in psutil.Process(bringup.pid).children(recursive=True)
                      if any('flop_viewer' in part for part in p.cmdline()))
        relay = psutil.Process(bridge.pid)
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while driver_missed(diagnostics) is None and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)  # past the start transients
        missed_start = driver_missed(diagnostics)

        cpu = (process_cpu(viewer), process_cpu(relay))
        time.sleep(IDLE_S)
        idle = [(process_cpu(p) - c0) / IDLE_S for p, c0 in zip((viewer, relay), cpu, strict=True)]

        with browser.chromium((1000, 700)) as page:
            page.execute_cdp_cmd('Page.addScriptToEvaluateOnNewDocument', {'source': STAMP_PROBE})
            page.get(f'http://127.0.0.1:{port}')
            deadline = time.monotonic() + STARTUP_TIMEOUT
            while time.monotonic() < deadline and len(page.execute_script('return window.__stamps || []')) < 5:
                time.sleep(0.2)
            cpu = (process_cpu(viewer), process_cpu(relay))
            page.execute_script('window.__stamps = [];')
            start = time.monotonic()
            received, size = asyncio.run(foxglove_client(f'ws://127.0.0.1:{ws_port}', WATCH_S))
            elapsed = time.monotonic() - start
            watched = [(process_cpu(p) - c0) / elapsed for p, c0 in zip((viewer, relay), cpu, strict=True)]
            stamps = page.execute_script('return window.__stamps')
        missed_end = driver_missed(diagnostics)
    finally:
        spinning.set()
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
        for process in (bridge, bringup):
            try:
                os.killpg(process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for process in (bridge, bringup):
            try:
                process.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()

    arrival = np.array([float(a) for a, _ in stamps])
    stamp = np.array([float(s) for _, s in stamps])
    latency_ms = 1e3 * (arrival - stamp)
    rate = (len(stamps) - 1) / (arrival[-1] - arrival[0]) if len(stamps) > 1 else 0.0
    missed = None if missed_start is None or missed_end is None else missed_end - missed_start
    print(f'flop_viewer (scene 30 Hz, plots 5 Hz) on the real-time suite, {IDLE_S:g} s without and '
          f'{elapsed:.0f} s with a browser (machine load average {os.getloadavg()[0]:.1f} on '
          f'{os.cpu_count()} cores):')
    print(f'  viewer CPU, no client       {idle[0]:.3f} cores')
    print(f'  viewer CPU, browser open    {watched[0]:.3f} cores   (target <= {CPU_TARGET} cores: '
          f'{"PASS" if watched[0] <= CPU_TARGET else "FAIL"})')
    print(f'  scene updates in the page   {rate:.1f} per s ({len(stamps)} new stamps seen by the browser)')
    if len(latency_ms):
        print(f'  latency tip_pose -> page    median {np.median(latency_ms):.1f} ms, p90 '
              f'{np.percentile(latency_ms, 90):.1f} ms, max {latency_ms.max():.1f} ms '
              '(driver stamp to the browser frame that shows it)')
    print(f'  driver missed periods       {missed} over the run (target 0: '
          f'{"PASS" if missed == 0 else "FAIL"})')
    print(f'flop_foxglove, one client subscribed to every channel for {elapsed:.0f} s:')
    print(f'  bridge CPU, no client       {idle[1]:.3f} cores')
    print(f'  bridge CPU, client          {watched[1]:.3f} cores')
    print(f'  throughput                  {received / elapsed:.0f} messages/s, {size / elapsed / 1e3:.0f} kB/s')
