import threading
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from flop_ros.model import ConfigError, ModuleParams
from flop_ros.nodes.common import (
    ModelConfig,
    Param,
    ParameterGuard,
    RealTimeLoop,
    SerializedMessage,
    declare_model_parameters,
    declare_parameters,
    find_config,
    make_executor,
)
from msg_bridges import (
    backbone_markers,
    fill_backbone_markers,
    fill_joint_state,
    fill_path,
    fill_pose,
    fill_pressure_msg,
    fill_wrench,
    joint_state,
    path_from_points,
    pose_from_tip,
    pressure_msg,
    set_stamp,
    wrench_msg,
)

RATE = Param('rate_hz', 250.0, 'publish rate', 'Hz', 1.0, 2000.0)
MODE = Param('mode', 'off', 'mode', choices=('off', 'position'))
GAINS = Param('gains', [1.0, 2.0, 3.0], 'gains', low=0.0, length=3)


def test_model_config_defaults_are_table_one_in_the_suite_form():
    config = ModelConfig.from_mapping({})
    assert config.module == ModuleParams.stiff_flop()
    assert (config.n_modules, config.n_inputs, config.gravity) == (1, 3, (0.0, 0.0, 9.81))
    assert config.shear and config.points_per_module == 3
    assert config.manipulator() is config.manipulator()


@pytest.mark.parametrize(('values', 'match'), [
    ({'points_per_module': 6}, 'points_per_module'),
    ({'stepper': 'euler'}, 'stepper'),
    ({'youngs_modulus': -1.0}, 'youngs_modulus'),
    ({'gravity': [0.0, 9.81]}, 'gravity'),
])
def test_model_config_refuses_bad_values_by_name(values, match):
    with pytest.raises(ConfigError, match=match):
        ModelConfig.from_mapping(values)


def test_param_problems_name_the_parameter_and_the_rule():
    assert RATE.problem(250.0) is None
    assert 'rate_hz' in RATE.problem(0.5) and '[1, 2000] Hz' in RATE.problem(0.5)
    assert 'one of' in MODE.problem('fast')
    assert '3 entries' in GAINS.problem([1.0])
    assert 'finite' in GAINS.problem([1.0, float('nan'), 1.0])


def test_shipped_config_files_are_found():
    assert find_config('stiff_flop.yaml').name == 'stiff_flop.yaml'
    with pytest.raises(FileNotFoundError, match='no_such.yaml'):
        find_config('no_such.yaml')


def test_parameters_are_declared_with_descriptors_and_bad_sets_refused(ros):
    node = ros.add(Node('guarded', context=ros.context,
                        parameter_overrides=[Parameter('youngs_modulus', value=190e3)]))
    config = declare_model_parameters(node)
    assert config.module.youngs_modulus == 190e3
    applied = []
    declare_parameters(node, [RATE, MODE, GAINS])
    ParameterGuard(node, [RATE, MODE, GAINS], check=lambda v: 'mode off needs rate 250' if (
        v['mode'] == 'off' and v['rate_hz'] != 250.0) else None, apply=applied.append)
    descriptor = node.describe_parameter('youngs_modulus')
    assert descriptor.read_only and '[Pa]' in descriptor.description
    assert not node.set_parameters([Parameter('youngs_modulus', value=1e5)])[0].successful
    assert not node.set_parameters([Parameter('mode', value='fast')])[0].successful
    refused = node.set_parameters([Parameter('rate_hz', value=300.0)])[0]
    assert not refused.successful and 'needs rate 250' in refused.reason
    assert node.set_parameters([Parameter('mode', value='position')])[0].successful
    assert node.set_parameters([Parameter('rate_hz', value=300)])[0].successful  # an int for a double is coerced
    assert node.get_parameter('rate_hz').value == 300.0
    assert applied == [{'mode': 'position'}, {'rate_hz': 300.0}]


def test_an_int_for_a_double_at_start_is_a_clear_error(ros):
    node = ros.add(Node('typed', context=ros.context, parameter_overrides=[Parameter('rate_hz', value=250)]))
    with pytest.raises(ConfigError, match='decimal point'):
        declare_parameters(node, [RATE])


RNG = np.random.default_rng(3)
NAMES = ['m0_mid_x', 'm0_mid_y', 'm0_mid_z', 'm0_tip_x', 'm0_tip_y', 'm0_tip_z', 'm0_twist_1']
# (what, message builder (header -> msg), fill, shapes of its values): every output of the driver
SERIALIZED = [
    ('state', lambda h: joint_state(NAMES, np.zeros(7), np.zeros(7), h), fill_joint_state, [(7,), (7,)]),
    ('tip_pose', lambda h: pose_from_tip(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), h), fill_pose, [(3,), (4,)]),
    ('pressure', lambda h: pressure_msg(np.zeros(3)), fill_pressure_msg, [(3,)]),
    ('wrench', lambda h: wrench_msg(np.zeros(3), np.zeros(3), h), fill_wrench, [(3,), (3,)]),
    ('backbone', lambda h: path_from_points(np.zeros((21, 3)), h), fill_path, [(21, 3)]),
    ('markers', lambda h: backbone_markers(np.zeros((21, 3)), h), fill_backbone_markers, [(21, 3)]),
]


@pytest.mark.parametrize(('what', 'build', 'fill', 'shapes'), SERIALIZED, ids=[s[0] for s in SERIALIZED])
def test_a_serialized_message_refilled_in_place_is_the_message_rclpy_would_send(what, build, fill, shapes):
    header = Header(frame_id='flop_base')
    msg = build(header)
    stamped = what != 'pressure'
    raw = SerializedMessage(msg, fill, [np.zeros(s) for s in shapes], header.stamp if stamped else None)
    for t_ns in (1_700_000_000_123_456_789, 4_000_000):
        values = [RNG.normal(size=s) for s in shapes]
        raw.fill(*values)
        fill(msg, *values)
        if stamped:
            raw.set_stamp(t_ns)
            set_stamp(header.stamp, t_ns)
        assert deserialize_message(raw.data, type(msg)) == deserialize_message(serialize_message(msg), type(msg))
    typename = '/'.join(type(msg).__module__.split('.')[:2]) + '/' + type(msg).__name__  # e.g. nav_msgs/msg/Path
    get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw.data, typename)  # readable in a bag


def test_a_serialized_clock_carries_its_stamp():
    msg = Clock()
    raw = SerializedMessage(msg, stamp=msg.clock)
    raw.set_stamp(12_000_000_001)
    clock = deserialize_message(raw.data, Clock).clock
    assert (clock.sec, clock.nanosec) == (12, 1)


def test_a_serialized_message_refuses_what_it_cannot_place():
    header = Header(frame_id='flop_base')
    msg = pose_from_tip(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), header)
    with pytest.raises(ValueError, match='not in the serialized bytes'):
        SerializedMessage(msg, lambda m, v: None, [np.zeros(3)])
    raw = SerializedMessage(msg, fill_pose, [np.zeros(3), np.zeros(4)], header.stamp)
    with pytest.raises(ValueError, match='2 entries for a slot of 3'):
        raw.fill(np.zeros(2), np.zeros(4))


def test_the_executor_is_chosen_by_keyword_or_environment(ros, monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    def kind_of(**kwargs):
        executor = make_executor(context=ros.context, **kwargs)
        executor.shutdown(timeout_sec=1.0)
        return 'single' if isinstance(executor, SingleThreadedExecutor) else type(executor).__name__

    monkeypatch.delenv('FLOP_EXECUTOR', raising=False)
    assert kind_of() == 'EventsExecutor', 'the default'
    monkeypatch.setenv('FLOP_EXECUTOR', 'single')
    assert kind_of() == 'single'
    assert kind_of(kind='events') == 'EventsExecutor', 'the keyword wins'
    monkeypatch.setenv('FLOP_EXECUTOR', 'multi')
    with pytest.raises(ConfigError, match="FLOP_EXECUTOR.*events, single, got 'multi'"):
        make_executor(context=ros.context)


def test_the_real_time_loop_ticks_every_period_of_its_grid_and_catches_up_after_a_late_tick():
    period = 2_000_000
    ticks: list[tuple[int, int]] = []  # (due, ran at)
    lock = threading.Lock()
    done = threading.Event()

    def tick(due_ns: int) -> None:
        ticks.append((due_ns, time.monotonic_ns()))
        if len(ticks) == 5:
            time.sleep(0.009)  # a tick that overruns four and a half periods
        if len(ticks) == 40:
            done.set()

    loop = RealTimeLoop('test loop', period, tick, lock, max_lag_ns=100_000_000, priority=0)
    anchor = time.monotonic_ns()
    loop.start(anchor)
    assert loop.scheduling == 'normal'
    assert done.wait(5.0), 'forty ticks within 5 s'
    loop.stop()
    count = len(ticks)
    due = np.array([d for d, _ in ticks])
    ran = np.array([r for _, r in ticks])
    assert np.array_equal(due, anchor + period * np.arange(1, count + 1)), 'every period of the grid, in order'
    assert np.all(ran >= due), 'never before its deadline'
    assert np.all(ran[5:9] - ran[4] >= 9_000_000) and np.all(np.diff(ran[5:9]) < period), \
        'the periods the late tick overran follow it at once'
    time.sleep(0.01)
    assert len(ticks) == count, 'stop() joined the thread: no tick after it'
    with lock:  # the tick runs under the lock: a held lock holds the loop
        loop.start(time.monotonic_ns())
        time.sleep(0.01)
        assert len(ticks) == count
    loop.stop()


def test_the_real_time_loop_moves_to_the_next_deadline_beyond_its_lag_limit():
    period = 1_000_000
    due_times: list[int] = []

    def tick(due_ns: int) -> None:
        due_times.append(due_ns)
        if len(due_times) == 2:
            time.sleep(0.02)  # 20 periods late, above the 5-period limit

    loop = RealTimeLoop('test loop', period, tick, threading.Lock(), max_lag_ns=5 * period)
    anchor = time.monotonic_ns()
    loop.start(anchor)
    deadline = time.monotonic() + 5.0
    while len(due_times) < 6 and time.monotonic() < deadline:
        time.sleep(0.005)
    loop.stop()
    steps = np.diff(due_times[:6]) // period
    assert steps[0] == 1 and steps[1] >= 20 and np.all(steps[2:] == 1), f'periods between ticks {steps}'
