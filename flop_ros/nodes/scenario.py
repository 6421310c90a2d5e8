"""`flop_scenario`: plays a scenario file (flop_ros/scenarios.py) onto the suite's input topics.

Publishes `tip_setpoint` (PointStamped), `wrench_setpoint` and `external_wrench` (WrenchStamped) and
`pressure_command` (Float64MultiArray), whichever the file has profiles for, sampled on ROS time:
with `use_sim_time: true` it follows `/clock`, so a sim-time or lockstep run plays the same profile
however fast it goes. The scenario starts at the first sample (scenario time 0), or at ROS time
`start_time` when that is >= 0 (0.0 in a sim-time run: scenario time is then the driver's sim time,
whenever this node started), and the process ends with exit code 0 once scenario time reaches the
file's `duration` (so `flop_bringup` can end the run), unless `exit_at_end` is false. If ROS time
jumps back (a driver reset) before a first-sample start, the scenario restarts.

With `lockstep: true` it samples on every `state` message instead (at that state's stamp) and tags
its pressure command as the answer to that state (`lockstep:<t_ns>`), so an open-loop pressure
scenario drives a lockstep driver period by period; the other topics follow at the file's rate.

`lookahead` [s] sends the setpoints (`tip_setpoint`, `wrench_setpoint`) that much ahead, stamped with
the time they are for: flop_controller applies a setpoint from its stamp on, so it holds each one
before its time comes and a lockstep closed loop does not depend on when the setpoint arrived. The
tip load and pressures are applied on arrival and are never sent ahead.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model import ConfigError
from flop_ros.nodes.common import (
    BASE_FRAME,
    Param,
    declare_model_parameters,
    declare_parameters,
    find_config,
    run_node,
)
from flop_ros.scenarios import PRESSURE_PROFILE, Array, Scenario, load_scenario
from msg_bridges import point_msg, pressure_msg, stamp_ns, time_msg, wrench_msg

#: profiles flop_controller applies from their stamps (the others take effect on arrival)
STAMPED_SETPOINTS = frozenset({'tip_setpoint', 'wrench_setpoint'})

NS_PER_S = 1_000_000_000
MESSAGE_TYPES: dict[str, Any] = {'tip_setpoint': PointStamped, 'wrench_setpoint': WrenchStamped,
                                 'external_wrench': WrenchStamped, PRESSURE_PROFILE: Float64MultiArray}


def scenario_path(name: str) -> Path:
    """A scenario file: an existing path, else a shipped one ('circle_load_step' or 'scenarios/x.yaml').

    Raises:
        ConfigError: neither exists.
    """
    path = Path(name).expanduser()
    if path.is_file():
        return path
    shipped = name if name.endswith('.yaml') else f'{name}.yaml'
    shipped = shipped if shipped.startswith('scenarios/') else f'scenarios/{shipped}'
    try:
        return find_config(shipped)
    except FileNotFoundError as err:
        msg = f'`file`: no scenario file {name!r} ({err})'
        raise ConfigError(msg) from None


class ScenarioNode(Node):
    """The `flop_scenario` node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('flop_scenario', **kwargs)
        config = declare_model_parameters(self)
        self.values = declare_parameters(self, [
            BASE_FRAME,
            Param('file', 'circle_load_step', 'scenario file: a path, or the name of a shipped one '
                  '(config/scenarios/<name>.yaml)', read_only=True),
            Param('lockstep', False, 'sample on every `state` and tag pressure commands as its answer', read_only=True),
            Param('exit_at_end', True, 'end the process (exit code 0) when the scenario ends', read_only=True),
            Param('start_time', -1.0, 'ROS time that is scenario time 0; < 0: the first sample', 's', -1.0, 1e10,
                  read_only=True),
            Param('lookahead', 0.0, 'send tip_setpoint and wrench_setpoint this far ahead, stamped with the time '
                  'they are for', 's', 0.0, 10.0, read_only=True),
        ])
        self.scenario: Scenario = load_scenario(scenario_path(self.values['file']))
        if self.scenario.n_modules != config.n_modules:
            msg = (f'{self.scenario.source} is written for n_modules = {self.scenario.n_modules}, '
                   f'the model has {config.n_modules} (set n_modules in the params file)')
            raise ConfigError(msg)
        self.publishers_by_topic = {topic: self.create_publisher(MESSAGE_TYPES[topic], topic, 10)
                                    for topic in self.scenario.profiles}
        start_time = self.values['start_time']
        self.start_ns: int | None = None if start_time < 0.0 else round(start_time * NS_PER_S)
        self.next_sample_ns = 0
        self.period_ns = round(NS_PER_S / self.scenario.rate_hz)
        self.lookahead_ns = round(self.values['lookahead'] * NS_PER_S)
        self.finished = False
        if self.values['lockstep']:
            self.create_subscription(JointState, 'state', self.state_callback, 10)
        else:
            self.create_timer(1.0 / self.scenario.rate_hz, self.timer_callback)
        self.get_logger().info(f'playing {self.scenario.name} ({self.scenario.duration:g} s of ROS time) onto '
                               f'{", ".join(self.scenario.profiles)}')

    def exit_code(self) -> int | None:
        """0 once the scenario has ended (and `exit_at_end`), else None."""
        return 0 if self.finished and self.values['exit_at_end'] else None

    def timer_callback(self) -> None:
        """Sample every profile at the current ROS time."""
        self.play(self.get_clock().now().nanoseconds, lockstep_ns=None)

    def state_callback(self, msg: JointState) -> None:
        """Lockstep: sample at the state's stamp; the pressure command answers that state."""
        self.play(stamp_ns(msg.header.stamp), lockstep_ns=stamp_ns(msg.header.stamp))

    def play(self, now_ns: int, lockstep_ns: int | None) -> None:
        """Publish the profiles at ROS time now_ns (the scenario starts at the first call)."""
        if self.finished:
            return
        if self.values['start_time'] >= 0.0:
            if now_ns < self.start_ns:
                return  # before the start
        elif self.start_ns is None or now_ns < self.start_ns:
            if self.start_ns is not None:
                self.get_logger().info('ROS time jumped back: restarting the scenario')
            self.start_ns, self.next_sample_ns = now_ns, now_ns
        t = (now_ns - self.start_ns) / NS_PER_S
        # the timer ticks at the file's rate; in lockstep the states come faster, so the other topics
        # are published on the file's rate grid of scenario time
        on_rate = lockstep_ns is None or now_ns >= self.next_sample_ns
        if on_rate:
            self.next_sample_ns = self.start_ns + ((now_ns - self.start_ns) // self.period_ns + 1) * self.period_ns
        samples = self.scenario.sample(t)
        if self.lookahead_ns:  # setpoints go out ahead, stamped with the time they are for
            ahead = self.scenario.sample(t + self.lookahead_ns / NS_PER_S)
            samples = {topic: value for topic, value in samples.items() if topic not in STAMPED_SETPOINTS}
            samples.update({topic: value for topic, value in ahead.items() if topic in STAMPED_SETPOINTS})
        for topic, value in samples.items():
            if topic == PRESSURE_PROFILE and lockstep_ns is not None:
                self.publishers_by_topic[topic].publish(pressure_msg(value, lockstep_ns))
            elif on_rate:
                shift = self.lookahead_ns if topic in STAMPED_SETPOINTS else 0
                header = Header(stamp=time_msg(now_ns + shift), frame_id=self.values['base_frame'])
                self.publishers_by_topic[topic].publish(self.message(topic, value, header))
        if self.scenario.finished(t):
            self.finished = True
            self.get_logger().info(f'scenario {self.scenario.name} ended at t = {t:.3f} s')

    @staticmethod
    def message(topic: str, value: Array, header: Header) -> Any:
        """The message of one sample."""
        if topic == 'tip_setpoint':
            return point_msg(value, header)
        if topic == PRESSURE_PROFILE:
            return pressure_msg(value)
        return wrench_msg(value[:3], value[3:], header)


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_scenario`."""
    return run_node(ScenarioNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
