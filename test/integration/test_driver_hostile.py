"""The driver under hostile in-range input sequences (issue 15), hypothesis-driven, in lockstep in process.

Each example starts a driver in a namespace of its own, then answers every state with the example's
next command (any pressures inside [0, pressure_max], switched after 1-25 periods, actuator lag 0 or
10 ms) under a tip load within force_max / torque_max: every state arrives, finite, and the model
never needs a recovery.
"""

import itertools

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.nodes.driver import PARAMS, StiffFlopDriver
from flop_ros.testing import wait_for
from msg_bridges import find_status, pressure_msg, stamp_ns, status_values, wrench_msg

DEFAULTS = {p.name: p.default for p in PARAMS}
PRESSURE_MAX = DEFAULTS['pressure_max']
FORCE_MAX, TORQUE_MAX = DEFAULTS['force_max'], DEFAULTS['torque_max']
RATE_HZ = 500.0
PERIOD_NS = round(1e9 / RATE_HZ)
_names = itertools.count()


@st.composite
def hostile(draw):
    """(lag [s], commands per period, force [N], torque [N m]): any in-range pressures, held 1-25 periods."""
    lag = draw(st.sampled_from([0.0, 0.01]))
    level = st.one_of(st.sampled_from([0.0, PRESSURE_MAX]), st.floats(0.0, PRESSURE_MAX))
    commands = []
    for _ in range(draw(st.integers(3, 8))):
        command = draw(st.lists(level, min_size=3, max_size=3))
        commands += [command] * draw(st.integers(1, 25))
    load = []
    for limit in (FORCE_MAX, TORQUE_MAX):
        direction = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)))
        norm = float(np.linalg.norm(direction))
        load.append((direction / norm * draw(st.floats(0.0, limit)) if norm > 1e-6 else np.zeros(3)).tolist())
    return lag, commands, load[0], load[1]


@settings(max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=hostile())
def test_any_in_range_sequence_leaves_a_running_arm(ros, case):
    lag, commands, force, torque = case
    ns = f'/hostile{next(_names)}'
    states = ros.collect(JointState, f'{ns}/state', depth=1000)
    diagnostics = ros.collect(DiagnosticArray, f'{ns}/diagnostics')
    overrides = {'publish_clock': True, 'lockstep': True, 'lockstep_timeout': 5.0, 'rate_hz': RATE_HZ,
                 'actuator_time_constant': lag, 'initial_pressure': 0.5 * PRESSURE_MAX}
    driver = ros.add(StiffFlopDriver(context=ros.context, namespace=ns,
                                     parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]))
    node = ros.node(f'hostile_controller{ns[1:]}')
    publisher = node.create_publisher(Float64MultiArray, f'{ns}/pressure_command', 100)
    loads = node.create_publisher(WrenchStamped, f'{ns}/external_wrench', 10)
    states.wait_count(1)
    wait_for(lambda: publisher.get_subscription_count() > 0 and loads.get_subscription_count() > 0)
    loads.publish(wrench_msg(force, torque, Header(frame_id='flop_base')))  # stamp 0: at once
    wait_for(lambda: np.allclose(driver.force, force) and np.allclose(driver.torque, torque), what='the load')
    for period, command in enumerate(commands):
        publisher.publish(pressure_msg(command, lockstep_ns=period * PERIOD_NS))
        states.wait_until(lambda m, p=period: stamp_ns(m.header.stamp) >= (p + 1) * PERIOD_NS, timeout=10.0)
    assert all(np.isfinite(m.position).all() and np.isfinite(m.velocity).all() for m in states.messages)
    driver.diagnostics_callback()
    values = status_values(find_status(diagnostics.wait_count(1)[-1], f'{ns[1:]}/stiff_flop_driver'))
    assert values['status'] == 'running' and int(values['model_recoveries']) == 0
    assert int(values['missed_periods']) == 0
