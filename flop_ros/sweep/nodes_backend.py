"""The `nodes` backend: the real nodes in lockstep in this process, on a private context and domain.

stiff_flop_driver (lockstep, publish_clock, as fast as it computes), flop_controller (lockstep,
sim time) and flop_observer (sim time) are built as `flop_ros.nodes.compose` builds them, on one
rclpy Context of their own (`rclpy.init(context=..., domain_id=...)`) and one executor spun here;
a helper node plays the run's schedule onto the topics and records what the suite publishes, as a
user's test or bringup would. Every message goes through the middleware (loopback only).

Determinism: once every publisher has matched its subscribers, the helper sends every setpoint
(the one of period 0 stamped 0: at once; the controller queues the others until their stamps) and
the first tip-load changes, and waits until the controller and the driver hold them; then it
activates the driver, so period 0 is answered the first time it is published. On the state of
period k it sends the tip-load changes stamped up to WRENCH_AHEAD after it (the driver applies a
stamped wrench from its period on; at most WRENCH_QUEUE wait; one that arrived late would make the
run fail, not drift) and in open loop the command of period k tagged as its answer. So the run is
the same period by period as the `model` backend's.

Domains: each process claims one ROS domain id for its runs (a lock file per id, the one the
integration tests use, so concurrent studies, workers and test runs on one machine never share a
domain), from FLOP_SWEEP_DOMAINS ('60-99' by default); with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
(set when unset) nothing leaves the machine.
"""

from __future__ import annotations

import gc
import os
import time
from typing import Any

import numpy as np

from flop_ros.sweep.inputs import DT, NS_PER_S, RATE_HZ, RunInputs, Schedule, schedule
from flop_ros.sweep.metrics import Samples
from flop_ros.sweep.model_backend import RunFailedError, RunTimeoutError

DOMAINS_ENV = 'FLOP_SWEEP_DOMAINS'
DEFAULT_DOMAINS = '60-99'
#: setpoints sent at once before the run starts (flop_controller's tip_setpoint queue is 1000 deep); the
#: controller holds each until its stamp
SETPOINT_BATCH = 500
#: [ns] tip-load changes are sent this far ahead of their stamp
WRENCH_AHEAD = 200_000_000
#: [s, wall] the driver's lockstep_timeout: long enough that a loaded machine never advances a period unanswered
LOCKSTEP_TIMEOUT = 5.0
#: [s, wall] the longest wait for the nodes to discover each other
DISCOVERY_TIMEOUT = 30.0


_domain: list[int] = []  # this worker process's domain, once claimed


def claim_domain() -> int:
    """The ROS domain id of this process's runs: the first of FLOP_SWEEP_DOMAINS no other process holds.

    Claimed once per worker process, then the same for all its runs.

    Raises:
        RunFailedError: a malformed range, or every domain of it is taken.
    """
    from flop_ros.testing.ros import claim_domain as claim

    if _domain:
        return _domain[0]

    text = os.environ.get(DOMAINS_ENV, DEFAULT_DOMAINS)
    try:
        low, high = (int(part) for part in text.split('-'))
    except ValueError:
        msg = f'{DOMAINS_ENV} must be LOW-HIGH (e.g. 60-99), got {text!r}'
        raise RunFailedError(msg) from None
    try:
        _domain.append(claim(range(low, high + 1)))
    except RuntimeError as err:
        raise RunFailedError(str(err)) from None
    return _domain[0]


def _overrides(values: dict[str, Any]) -> list[Any]:
    from rclpy.parameter import Parameter
    return [Parameter(name, value=value) for name, value in values.items()]  # type: ignore[no-untyped-call]


class Player:
    """The helper node: plays the schedule, answers states in open loop, records the suite's topics."""

    def __init__(self, context: Any, inputs: RunInputs, sched: Schedule, samples: Samples) -> None:
        from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from msg_bridges import StateReader
        self.node = Node('flop_sweep_player', context=context)
        self.sched, self.samples = sched, samples
        self.n_inputs = 3 * int(inputs.model['n_modules'])
        self.reader = StateReader(inputs.model_config().state_names())
        self.setpoints = self.node.create_publisher(PointStamped, 'tip_setpoint', 1000)
        self.wrenches = self.node.create_publisher(WrenchStamped, 'external_wrench', 100)
        self.commands = self.node.create_publisher(Float64MultiArray, 'pressure_command', 10) \
            if sched.pressures is not None else None
        self.next_setpoint = 0
        self.next_wrench = 0
        self.end_ns = sched.n_periods * sched.period_ns
        self.seen: dict[str, set[int]] = {}
        depth = 10000
        self.node.create_subscription(JointState, 'state', self._on_state, depth)
        self.node.create_subscription(PoseStamped, 'tip_pose', self._on_pose, depth)
        self.node.create_subscription(Float64MultiArray, 'applied_pressure', self._on_applied, depth)
        self.node.create_subscription(WrenchStamped, 'applied_wrench', self._on_applied_wrench, depth)
        self.node.create_subscription(WrenchStamped, 'estimated_wrench', self._on_estimate, depth)
        if self.commands is None:
            self.node.create_subscription(Float64MultiArray, 'pressure_command', self._on_command, depth)

    def _first(self, role: str, t_ns: int) -> bool:
        """True the first time a stamp of a role is seen within the run (period 0 may be published twice)."""
        seen = self.seen.setdefault(role, set())
        if t_ns in seen or t_ns > self.end_ns:
            return False
        seen.add(t_ns)
        return True

    def count(self, role: str) -> int:
        """Distinct stamps of a role recorded."""
        return len(self.seen.get(role, ()))

    # --- playing -----------------------------------------------------------------------------------
    def send_setpoints(self, upto: int) -> int:
        """Send the setpoints of periods up to `upto` not sent yet (period 0's stamped 0); how many went out."""
        from std_msgs.msg import Header

        from msg_bridges import point_msg, time_msg
        sent = 0
        while self.next_setpoint <= min(upto, self.sched.n_periods):
            k = self.next_setpoint
            self.next_setpoint += 1
            point = self.sched.setpoints[k]
            if point is None:
                continue
            t_ns = k * self.sched.period_ns
            self.setpoints.publish(point_msg(point, Header(stamp=time_msg(t_ns), frame_id='flop_base')))
            self.samples.add('tip_setpoint', t_ns / NS_PER_S, point)
            sent += 1
        return sent

    def send_wrenches(self, upto_ns: int) -> int:
        """Send the tip-load changes stamped up to upto_ns not sent yet; how many went out."""
        from std_msgs.msg import Header

        from msg_bridges import time_msg, wrench_msg
        sent = 0
        changes = self.sched.wrench_changes
        while self.next_wrench < len(changes) and changes[self.next_wrench][0] <= upto_ns:
            t_ns, wrench = changes[self.next_wrench]
            self.next_wrench += 1
            header = Header(stamp=time_msg(t_ns), frame_id='flop_base')
            self.wrenches.publish(wrench_msg(wrench[:3], wrench[3:], header))
            sent += 1
        return sent

    # --- recording ---------------------------------------------------------------------------------
    def _on_state(self, msg: Any) -> None:
        from msg_bridges import pressure_msg, stamp_ns
        t_ns = stamp_ns(msg.header.stamp)
        if not self._first('state', t_ns):
            return
        q, v = self.reader.read(msg)
        self.samples.add('state', t_ns / NS_PER_S, np.concatenate([q, v]))
        k = t_ns // self.sched.period_ns
        self.send_wrenches(t_ns + WRENCH_AHEAD)
        if self.commands is not None and self.sched.pressures is not None and k < self.sched.n_periods:
            command = self.sched.pressures[k]
            self.samples.add('pressure_command', t_ns / NS_PER_S, command)
            self.commands.publish(pressure_msg(command, t_ns))

    def _on_pose(self, msg: Any) -> None:
        from msg_bridges import stamp_ns
        t_ns = stamp_ns(msg.header.stamp)
        if self._first('tip_pose', t_ns):  # as published (tip_from_pose would renormalise the quaternion)
            p, o = msg.pose.position, msg.pose.orientation
            self.samples.add('tip_pose', t_ns / NS_PER_S, [p.x, p.y, p.z, o.x, o.y, o.z, o.w])

    def _on_applied(self, msg: Any) -> None:
        from msg_bridges import applied_pressure_stamp
        t_ns = applied_pressure_stamp(msg)
        if self._first('applied_pressure', t_ns):
            self.samples.add('applied_pressure', t_ns / NS_PER_S, np.asarray(msg.data, dtype=float))

    def _on_command(self, msg: Any) -> None:
        from msg_bridges import lockstep_stamp
        t_ns = lockstep_stamp(msg)
        if t_ns is not None and t_ns < self.end_ns and self._first('pressure_command', t_ns):
            self.samples.add('pressure_command', t_ns / NS_PER_S, np.asarray(msg.data, dtype=float))

    def _wrench(self, role: str, msg: Any) -> None:
        from msg_bridges import stamp_ns, wrench_from_msg
        t_ns = stamp_ns(msg.header.stamp)
        if self._first(role, t_ns):
            force, torque = wrench_from_msg(msg, 'flop_base')
            self.samples.add(role, t_ns / NS_PER_S, np.concatenate([force, torque]))

    def _on_applied_wrench(self, msg: Any) -> None:
        self._wrench('applied_wrench', msg)

    def _on_estimate(self, msg: Any) -> None:
        self._wrench('estimated_wrench', msg)


def _spin_until(executor: Any, predicate: Any, deadline: float, what: str) -> None:
    """Spin until predicate() holds; RunTimeoutError naming `what` at the deadline."""
    while not predicate():
        if time.monotonic() > deadline:
            msg = f'timed out waiting for {what}'
            raise RunTimeoutError(msg)
        executor.spin_once(timeout_sec=0.01)


def run_nodes(inputs: RunInputs, samples: Samples, deadline: float) -> int:
    """Run the suite's nodes in lockstep on a private context, filling `samples`; returns the missed periods.

    Raises:
        RunFailedError: a node refused its parameters or the driver's model failed.
        RunTimeoutError: the run passed `deadline` (time.monotonic()).
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.lifecycle import TransitionCallbackReturn

    from flop_ros.nodes.common import make_executor, use_fast_discovery
    from flop_ros.nodes.compose import build
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    use_fast_discovery()
    sched = schedule(inputs)
    context = Context()
    quiet = ['--ros-args', '--log-level', 'warn']  # the nodes' start-up banners, once per run, are noise here
    rclpy.init(args=quiet, context=context, domain_id=claim_domain())
    executor = make_executor(None, context)
    nodes: list[Any] = []
    try:
        model = dict(inputs.model)
        driver_values = {**model, **inputs.driver, 'lockstep': True, 'publish_clock': True, 'realtime_factor': 0.0,
                         'lockstep_timeout': LOCKSTEP_TIMEOUT, 'rate_hz': RATE_HZ, 'dt': DT, 'autostart': False,
                         'visual_rate_hz': 0.0, 'seed': inputs.seed}
        controller_values = {**model, **inputs.controller, 'lockstep': True, 'use_sim_time': True,
                             'tip_source': 'state'}
        try:
            controller: Any = build(['flop_controller'], context=context,
                                    parameter_overrides=_overrides(controller_values))[0]
            nodes.append(controller)
            observer: Any = None
            if inputs.observer is not None:
                observer_values = {**model, **inputs.observer, 'use_sim_time': True,
                                   'pressure_max': inputs.driver['pressure_max']}
                observer = build(['flop_observer'], context=context, parameter_overrides=_overrides(observer_values))[0]
                nodes.append(observer)
            driver: Any = build(['stiff_flop_driver'], context=context,
                                parameter_overrides=_overrides(driver_values))[0]
            nodes.append(driver)
        except ValueError as err:  # ConfigError: a node refused a parameter
            msg = f'a node refused its parameters: {err}'
            raise RunFailedError(msg) from None
        player = Player(context, inputs, sched, samples)
        nodes.append(player.node)
        for node in nodes:
            executor.add_node(node)
        if driver.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            msg = 'the driver could not configure its model'
            raise RunFailedError(msg)
        readers = 1 + (observer is not None)  # of tip_pose and applied_pressure: the player and the observer

        def matched() -> bool:
            return (driver.pub_state.get_subscription_count() >= 2
                    and driver.pub_pose.get_subscription_count() >= readers
                    and driver.pub_pressure.get_subscription_count() >= readers
                    and driver.pub_wrench.get_subscription_count() >= 1
                    and player.setpoints.get_subscription_count() >= 1 and player.wrenches.get_subscription_count() >= 1
                    and controller.pub.get_subscription_count() >= 1 + (player.commands is None)
                    and (player.commands is None or player.commands.get_subscription_count() >= 1)
                    and (observer is None or observer.pub.get_subscription_count() >= 1))
        _spin_until(executor, matched, min(deadline, time.monotonic() + DISCOVERY_TIMEOUT), 'the nodes to discover '
                    'each other')
        stamped = 0
        while player.next_setpoint <= sched.n_periods:  # every setpoint, in batches the subscription's depth holds
            stamped += player.send_setpoints(player.next_setpoint + SETPOINT_BATCH - 1)
            expected = stamped - (sched.setpoints[0] is not None)
            _spin_until(executor, lambda: len(controller.schedule) >= expected, deadline, 'the setpoints')  # noqa: B023
        stamped -= sched.setpoints[0] is not None
        at_once = [w for t, w in sched.wrench_changes if t == 0]  # applied on arrival: before period 0 is published
        queued = player.send_wrenches(WRENCH_AHEAD) - len(at_once)

        def delivered() -> bool:
            load = np.concatenate([driver.force, driver.torque])
            return (len(controller.schedule) >= stamped and len(driver._wrench_queue) >= queued
                    and (sched.setpoints[0] is None or controller.loop.setpoint is not None)
                    and (not at_once or np.array_equal(load, at_once[-1])))
        _spin_until(executor, delivered, deadline, 'the first setpoints and tip loads')
        driver.trigger_activate()
        n = sched.n_periods + 1

        def recovered() -> bool:
            return bool(driver.health.counts.get('model_recoveries', 0))

        _spin_until(executor, lambda: recovered() or (player.count('state') >= n and player.count('tip_pose') >= n
                                                        and player.count('applied_pressure') >= n
                                                        and player.count('applied_wrench') >= n),
                    deadline, f'the {inputs.duration:g} s of sim time')
        missed = int(driver.missed_periods)
        driver.trigger_deactivate()  # the loop would go on past the run while the observer catches up
        late = driver.health.counts.get('late_wrenches', 0) + driver.health.counts.get('rejected_wrenches', 0)
        if late:
            msg = f'{late} tip-load change(s) reached the driver after their period or were refused: not deterministic'
            raise RunFailedError(msg)
        if recovered():  # the driver went on from a recovered state: not the model's run (the model backend fails)
            msg = f'the driver\'s model failed at t = {driver.sim_time_ns / NS_PER_S:.3f} s: {driver.last_recovery}'
            raise RunFailedError(msg)
        if sched.pressures is None:
            _spin_until(executor, lambda: player.count('pressure_command') >= n - 1, deadline, 'the commands')
        if observer is not None:
            _spin_until(executor, lambda: player.count('estimated_wrench') >= n, deadline, 'the observer\'s estimates')
        return missed
    finally:
        for node in nodes[::-1]:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        context.try_shutdown()
        gc.collect()  # the nodes' reference cycles hold their middleware threads and shared memory until collected
