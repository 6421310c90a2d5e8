"""flop_observer in process: a fake arm at rest under a lateral tip load (no driver), trust, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.nodes.observer import ObserverNode, PressurePairing
from flop_ros.testing import wait_for
from msg_bridges import joint_state, pose_from_tip, pressure_msg, stamp_ns, time_msg

PERIOD_NS = 4_000_000
PRESSURES = np.array([50e3, 50e3, 50e3])
LOAD = np.array([0.1, -0.05, 0.0])


@pytest.fixture
def observed(ros):
    observer = ros.add(ObserverNode(context=ros.context, parameter_overrides=[]))
    estimates = ros.collect(WrenchStamped, 'estimated_wrench')
    helper = ros.node('fake_arm')
    poses = helper.create_publisher(PoseStamped, 'tip_pose', 10)
    pressures = helper.create_publisher(Float64MultiArray, 'applied_pressure', 10)
    wait_for(lambda: poses.get_subscription_count() and pressures.get_subscription_count()
             and observer.pub.get_subscription_count(), what='discovery')
    return observer, estimates, poses, pressures


def test_lateral_tip_load_is_estimated_within_ten_percent(ros, observed):
    observer, estimates, poses, pressures = observed
    eq = observer.model.dynamics().equilibrium(PRESSURES, LOAD)
    assert eq.converged
    tip = eq.q[3:6]
    pressures.publish(pressure_msg(PRESSURES))
    wait_for(lambda: observer.pairing.has_pressure, what='the applied pressure')
    for k in range(1, 151):  # 0.6 s of a 250 Hz tip stream, one estimate per pose
        t_ns = k * PERIOD_NS
        poses.publish(pose_from_tip(tip, np.array([0.0, 0.0, 0.0, 1.0]), Header(stamp=time_msg(t_ns),
                                                                                 frame_id='flop_base')))
        estimates.wait_until(lambda m, t=t_ns: stamp_ns(m.header.stamp) == t, what=f'the estimate at {t_ns}')
    last = estimates.latest
    force = np.array([last.wrench.force.x, last.wrench.force.y, last.wrench.force.z])
    assert last.header.frame_id == 'flop_base'
    assert np.linalg.norm(force[:2] - LOAD[:2]) <= 0.1 * np.linalg.norm(LOAD[:2])
    values = observer.diagnostics_values()
    assert 'lateral' in values['trusted_components'] and values['estimates'] == 150
    assert values['model_failures'] == 0 and abs(values['youngs_scale'] - 1.0) < 0.05


def test_bad_measurements_are_rejected_and_counted(ros, observed):
    observer, estimates, poses, pressures = observed
    bad = [(pressures, pressure_msg([50e3, math.nan, 0.0]), 'rejected_pressures'),
           (pressures, pressure_msg([50e3, 50e3]), 'rejected_pressures'),
           (pressures, pressure_msg([-1e3, 0.0, 0.0]), 'rejected_pressures'),  # outside [0, pressure_max]
           (poses, pose_from_tip(np.array([0.0, 0.0, 0.044]), np.array([0.0, 0.0, 0.0, 1.0]),
                                 Header(frame_id='world')), 'rejected_tips'),
           (poses, pose_from_tip(np.array([math.nan, 0.0, 0.044]), np.array([0.0, 0.0, 0.0, 1.0]),
                                 Header(frame_id='flop_base')), 'rejected_tips')]
    for n, (publisher, msg, counter) in enumerate(bad):  # one at a time: the inputs keep only the newest
        publisher.publish(msg)
        wait_for(lambda c=counter, k=n: sum(observer.health.values('rejected_tips', 'rejected_pressures').values())
                 == k + 1, what=f'rejection {n + 1} ({counter})')
    assert observer.health.values('rejected_tips', 'rejected_pressures') == {'rejected_tips': 2,
                                                                             'rejected_pressures': 3}
    poses.publish(pose_from_tip(np.array([0.0, 0.0, 0.044]), np.array([0.0, 0.0, 0.0, 1.0]),
                                Header(frame_id='flop_base')))
    wait_for(lambda: observer.pairing.waiting == 1, what='a pose before any valid pressure waiting')
    pressures.publish(pressure_msg(PRESSURES))
    wait_for(lambda: observer.pairing.has_pressure, what='the applied pressure')
    poses.publish(pose_from_tip(np.array([0.0, 0.0, 0.044]), np.array([0.0, 0.0, 0.0, 1.0]),
                                Header(stamp=time_msg(PERIOD_NS), frame_id='flop_base')))
    estimate = estimates.wait_until(lambda m: True, what='an estimate')
    assert math.isfinite(estimate.wrench.force.x) and estimate.wrench.torque.x == 0.0


def test_the_shipped_params_file_lists_the_defaults_of_declared_parameters():
    from flop_ros.nodes.common import find_config
    from flop_ros.nodes.observer import PARAMS
    shipped = yaml.safe_load(find_config('observer.yaml').read_text())['/**/flop_observer']['ros__parameters']
    defaults = {p.name: p.default for p in PARAMS}
    assert shipped == {name: defaults[name] for name in shipped}
    assert all(type(value) is type(defaults[name]) for name, value in shipped.items())



@settings(max_examples=40, deadline=None)
@given(tip_first=st.permutations([True] * 12 + [False] * 12))
def test_pairing_gives_every_tip_the_pressure_of_its_stamp_whatever_the_arrival_order(tip_first):
    # each topic delivers in its own order (one reliable stream each); how the two interleave is drawn
    pairing = PressurePairing(window=25)
    next_tip = next_pressure = 0
    ready = []
    for tip in tip_first:
        if tip:
            ready += pairing.add_tip(next_tip * PERIOD_NS, np.full(3, float(next_tip)))
            next_tip += 1
        else:
            ready += pairing.add_pressure(next_pressure * PERIOD_NS, np.full(3, 1e3 * next_pressure))
            next_pressure += 1
    assert [(t, tip[0], p[0]) for t, tip, p in ready] == [(k * PERIOD_NS, k, 1e3 * k) for k in range(12)]
    assert pairing.unpaired == 0 and pairing.waiting == 0


def test_pairing_of_a_lost_pressure_a_reset_and_an_untagged_reading():
    pairing = PressurePairing(window=3)
    p = {k: np.full(3, 1e3 * k) for k in range(10)}
    tip = np.zeros(3)
    assert pairing.add_tip(0, tip) == [] and pairing.waiting == 1  # before any pressure: it waits
    assert [t for t, _, _ in pairing.add_pressure(0, p[0])] == [0]
    pairing.add_tip(PERIOD_NS, tip)  # its pressure is lost: the next pressure pairs it with the one before
    assert pairing.add_tip(2 * PERIOD_NS, tip) == []
    ready = pairing.add_pressure(2 * PERIOD_NS, p[2])
    assert [(t, q[0]) for t, _, q in ready] == [(PERIOD_NS, 0.0), (2 * PERIOD_NS, 2e3)] and pairing.unpaired == 1
    assert [q[0] for _, _, q in pairing.add_pressure(0, p[5]) + pairing.add_tip(0, tip)] == [5e3]  # a reset
    reading = np.full(3, 7e3)
    pairing.add_tip(PERIOD_NS, tip)
    assert [q[0] for _, _, q in pairing.add_pressure(None, reading)] == [7e3]  # untagged: it holds for what waits
    assert [q[0] for _, _, q in pairing.add_tip(9 * PERIOD_NS, tip)] == [7e3]  # and what comes
    fresh = PressurePairing(window=2)
    for k in range(4):
        fresh.add_tip(k * PERIOD_NS, tip)
    assert fresh.waiting == 2 and fresh.without_pressure == 2  # no pressure at all: the oldest are given up


def test_the_tip_of_the_state_is_estimated_with_the_pressure_of_its_stamp(ros):
    observer = ros.add(ObserverNode(context=ros.context, parameter_overrides=[Parameter('tip_source', value='state')]))
    estimates = ros.collect(WrenchStamped, 'estimated_wrench')
    helper = ros.node('fake_arm')
    states = helper.create_publisher(JointState, 'state', 10)
    pressures = helper.create_publisher(Float64MultiArray, 'applied_pressure', 10)
    wait_for(lambda: states.get_subscription_count() and pressures.get_subscription_count()
             and observer.pub.get_subscription_count(), what='discovery')
    names = observer.model.state_names()
    rest = observer.model.dynamics().equilibrium(PRESSURES).q
    for k in (1, 2):  # the state first, its pressure after (the driver's order)
        states.publish(joint_state(names, rest, np.zeros_like(rest), Header(stamp=time_msg(k * PERIOD_NS))))
        wait_for(lambda: observer.pairing.waiting == 1, what=f'state {k} waiting for its pressure')
        pressures.publish(pressure_msg(PRESSURES, lockstep_ns=k * PERIOD_NS))
        estimates.wait_until(lambda m, t=k * PERIOD_NS: stamp_ns(m.header.stamp) == t, what=f'the estimate {k}')
    values = observer.diagnostics_values()
    assert values['estimates'] == 2 and values['unpaired_tips'] == 0 and values['rejected_tips'] == 0
    assert abs(estimates.latest.wrench.force.x) < 0.05  # at rest under the pressures alone: no lateral load
