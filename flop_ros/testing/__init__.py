"""flop_ros.testing: test your own nodes against the emulated STIFF-FLOP arm (also a pytest plugin).

Installing flop_ros registers the plugin (flop_ros.testing.plugin, entry point `pytest11`), whose
fixtures `ros`, `launcher`, `flop_nodes` and `lockstep_driver` wrap the classes here:

    def test_my_controller_holds_the_tip(ros, lockstep_driver):
        relay = lockstep_driver(rate_hz=100.0)
        ros.add(MyController(context=ros.context, parameter_overrides=[...]))
        poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
        relay.wait_periods(200)

Importing this package imports rclpy (the `ros` extra of flop_ros).
"""

from flop_ros.testing.processes import BIN, Launcher, NodeProcess, ros_arg
from flop_ros.testing.ros import DEFAULT_TIMEOUT, Collector, RosSession, claim_domain, wait_for
from flop_ros.testing.suite import LOCKSTEP_COMMANDS, TIME_PARAMS, LockstepRelay, build_nodes

__all__ = ['BIN', 'DEFAULT_TIMEOUT', 'LOCKSTEP_COMMANDS', 'TIME_PARAMS', 'Collector', 'Launcher', 'LockstepRelay',
           'NodeProcess', 'RosSession', 'build_nodes', 'claim_domain', 'ros_arg', 'wait_for']
