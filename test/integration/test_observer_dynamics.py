"""flop_observer through the arm's dynamics (issue 16 item 4): the load step of `observer_runs` through the node.

A simulated arm (the suite's form, held at 75 kPa) publishes its stamped tip or state and the applied
pressure tagged with the same stamp, one period at a time, waiting for each estimate: deterministic,
the node's estimates match the Python API's run of the same case, and the step reads within 10 % in
<= 0.1 s with <= 20 % overshoot while the arm rings.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from flop_ros.model.control.observer_runs import HELD_PRESSURE, POINTS, load_step_figures, run_load_step
from flop_ros.model.control.plants import off_nominal_robot
from flop_ros.model.dynamics import RitzDynamics
from flop_ros.nodes.observer import ObserverNode
from flop_ros.testing import wait_for
from msg_bridges import joint_state, pose_from_tip, pressure_msg, stamp_ns, time_msg

PERIOD_NS = 4_000_000
N_PERIODS = 250  # 1 s
T_STEP = 0.4
LOAD = 0.15

pytestmark = pytest.mark.timeout(120)


@pytest.mark.parametrize('source', ['tip_pose', 'state'])
def test_load_step_through_the_node_reads_through_the_ring(ros, source):
    observer = ros.add(ObserverNode(context=ros.context, parameter_overrides=[Parameter('tip_source', value=source)]))
    estimates = ros.collect(WrenchStamped, 'estimated_wrench', depth=N_PERIODS + 10)
    helper = ros.node('arm')
    topic, msg_type = ('state', JointState) if source == 'state' else ('tip_pose', PoseStamped)
    measurements = helper.create_publisher(msg_type, topic, N_PERIODS)
    pressures = helper.create_publisher(Float64MultiArray, 'applied_pressure', N_PERIODS)
    wait_for(lambda: measurements.get_subscription_count() and pressures.get_subscription_count()
             and observer.pub.get_subscription_count(), what='discovery')
    p = np.full(3, HELD_PRESSURE)
    plant = RitzDynamics(off_nominal_robot(), POINTS, damping='kelvin_voigt', shear=True)
    plant.reset(plant.equilibrium(p).q)
    names, tip = observer.model.state_names(), plant.system.tip_slice
    step = np.array([LOAD, 0.0, 0.0])
    t, force, tips = np.zeros(N_PERIODS), np.zeros((N_PERIODS, 3)), np.zeros((N_PERIODS, 3))
    for k in range(N_PERIODS):
        t_ns = k * PERIOD_NS
        header = Header(stamp=time_msg(t_ns), frame_id='flop_base')
        if source == 'state':
            measurements.publish(joint_state(names, plant.q, plant.v, header))
        else:
            measurements.publish(pose_from_tip(plant.q[tip], np.array([0.0, 0.0, 0.0, 1.0]), header))
        pressures.publish(pressure_msg(p, lockstep_ns=t_ns))
        msg = estimates.wait_until(lambda m, s=t_ns: stamp_ns(m.header.stamp) == s, what=f'the estimate at {t_ns}')
        t[k], tips[k] = t_ns * 1e-9, plant.q[tip]
        force[k] = msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z
        for _ in range(4):
            plant.step(1e-3, p, step if t[k] >= T_STEP - 1e-12 else np.zeros(3))
    run = load_step_figures(t, force, tips, step, T_STEP, 0.3, 0)
    assert run.tip_swing > 1e-3  # the arm rings
    assert run.overshoot_pct <= 20.0 and run.settle_s is not None and run.settle_s <= 0.1
    values = observer.diagnostics_values()
    assert values['estimates'] == N_PERIODS and values['held_ticks'] == 0 and values['unpaired_tips'] == 0
    api = run_load_step(load=LOAD, from_state=source == 'state', t_step=T_STEP, duration=N_PERIODS * PERIOD_NS * 1e-9)
    np.testing.assert_allclose(force, api.force, atol=1e-6)  # the node computes what the Python API does
