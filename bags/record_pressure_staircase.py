"""Record a sample bag with the real suite: stiff_flop_driver + flop_recorder as processes, driven here.

The driver runs in sim time (publish_clock, realtime_factor 0 = as fast as it computes) and lockstep,
so no period is lost to discovery and the run is reproducible: this script answers every `state` with
one tagged pressure_command of the identification staircase (`synthetic.identification_profile`:
pressure and lateral tip-force levels, `--hold` s each) and publishes external_wrench when the force
level changes. The recorder writes every topic (zstd). When the staircase is done the recorder, then
the driver, are stopped with SIGINT (both finalise).

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=<yours>
    .venv/bin/python bags/record_pressure_staircase.py bags/pressure_staircase
    .venv/bin/flop_analyze bags/pressure_staircase --out /tmp/staircase_analysis
    .venv/bin/flop_identify bags/pressure_staircase --params E,pressure_area
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.bags.synthetic import identification_profile
from msg_bridges.pressure import pressure_msg
from msg_bridges.timing import stamp_ns
from msg_bridges.wrench import wrench_msg

BIN = Path(sys.executable).parent
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
START_TIMEOUT = 120.0  # [s wall] for the processes to come up and match (the driver loads its numba kernels)
RUN_TIMEOUT = 300.0  # [s wall] for the whole staircase


def _start(exe: str, params: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    argv = [str(BIN / exe), '--ros-args', *[a for k, v in params.items() for a in ('-p', f'{k}:={v}')]]
    return subprocess.Popen(argv, stdout=log.open('wb'), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen[bytes], name: str) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        code = proc.wait(timeout=10.0)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        code = proc.wait()
    if code != 0:
        print(f'{name} exited with {code}', file=sys.stderr)


class Staircase(Node):
    """Answers every driver state with the staircase's pressures for that sim time."""

    def __init__(self, hold: float) -> None:
        super().__init__('staircase_source')
        self.pressure, self.force, self.duration = identification_profile(hold=hold)
        self.commands = self.create_publisher(Float64MultiArray, 'pressure_command', RELIABLE)
        self.wrenches = self.create_publisher(WrenchStamped, 'external_wrench', RELIABLE)
        self.create_subscription(JointState, 'state', self.state_callback, RELIABLE)
        self.last_force: np.ndarray | None = None
        self.sim_time = 0.0
        self.started = False

    def state_callback(self, msg: JointState) -> None:
        """Answer the state stamped t with the staircase's pressures at t (and its load, when it changes)."""
        if not self.started:
            return
        t_ns = stamp_ns(msg.header.stamp)
        self.sim_time = t_ns * 1e-9
        force = np.asarray(self.force(self.sim_time), dtype=float)
        if self.last_force is None or not np.array_equal(force, self.last_force):
            self.wrenches.publish(wrench_msg(force, np.zeros(3), Header(stamp=msg.header.stamp)))
            self.last_force = force
        self.commands.publish(pressure_msg(np.asarray(self.pressure(self.sim_time), dtype=float), lockstep_ns=t_ns))


def main() -> int:
    """Record the staircase into the bag directory given on the command line; 0 when it was recorded."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('out', type=Path, help='bag directory to create')
    parser.add_argument('--hold', type=float, default=1.5, help='seconds per staircase level (sim time)')
    args = parser.parse_args()
    logs = Path(tempfile.mkdtemp(prefix='staircase_logs_'))
    print(f'process logs in {logs}')
    driver = _start('stiff_flop_driver', {'publish_clock': 'true', 'realtime_factor': '0.0', 'lockstep': 'true',
                                          'visual_rate_hz': '5.0', 'noise_std': '2e-5'}, logs / 'driver.log')
    recorder = _start('flop_recorder', {'output': str(args.out), 'compression': 'zstd'},  # log time: wall clock
                      logs / 'recorder.log')
    rclpy.init()
    node = Staircase(args.hold)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while not (node.commands.get_subscription_count() >= 2 and node.wrenches.get_subscription_count() >= 2
                   and node.count_subscribers('tip_pose') >= 1 and node.count_subscribers('/clock') >= 1):
            if time.monotonic() > deadline:
                print('the driver and recorder did not come up in time', file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.1)
        time.sleep(1.0)  # a discovery period of the recorder, so it holds every topic the driver offers
        node.started = True
        deadline = time.monotonic() + RUN_TIMEOUT
        while node.sim_time < node.duration and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        print(f'staircase done: {node.sim_time:.2f} s sim time')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        _stop(recorder, 'flop_recorder')
        _stop(driver, 'stiff_flop_driver')
    return 0


if __name__ == '__main__':
    sys.exit(main())
