"""flop_player as a process: recorded bytes republished unchanged, recorded timing scaled by `rate`,
remap and /clock; a damaged bag is one clear error and a non-zero exit."""

import threading

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from flop_ros.model import ConfigError
from flop_ros.nodes.player import parse_remaps
from flop_ros.testing import wait_for
from test.bags.bag_samples import T0_NS, corrupt_a_chunk, write_sample_bag

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TIMING_TOLERANCE = 0.05


class TimedRawCollector:
    """Serialized messages of one topic with their publish times [s] (DDS source timestamps: the player's
    timing, not this process's executor delays)."""

    def __init__(self, node, msg_type, topic):
        self._lock = threading.Lock()
        self.items: list[tuple[float, bytes]] = []
        self.subscription = node.create_subscription(msg_type, topic, self._callback, RELIABLE, raw=True)

    def _callback(self, data, info):
        with self._lock:
            self.items.append((info['source_timestamp'] * 1e-9, data))

    def __len__(self):
        with self._lock:
            return len(self.items)


def test_player_republishes_the_recorded_bytes_with_timing_scaled_by_rate(ros, launcher, tmp_path):
    bag = tmp_path / 'sample'
    n, period_ns, rate = 100, 10_000_000, 2.0
    written = write_sample_bag(bag, n=n, period_ns=period_ns)
    node = ros.node('player_test_listener')
    poses = TimedRawCollector(node, PoseStamped, '/tip_pose')
    pressures = TimedRawCollector(node, Float64MultiArray, '/replayed/pressure')
    clock = TimedRawCollector(node, Clock, '/clock')
    player = launcher.start('flop_player', {'bag': str(bag), 'rate': rate, 'publish_clock': True,
                                            'remap': "['/pressure_command:=/replayed/pressure']"})
    wait_for(lambda: len(poses) == n and len(pressures) == n, 30.0, 'the replayed messages')
    wait_for(lambda: not player.running(), 10.0, 'the player to finish')
    assert player.stop() == 0, player.log_path.read_text()

    assert [d for _, d in poses.items] == written['/tip_pose']  # byte for byte
    assert [d for _, d in pressures.items] == written['/pressure_command']
    expected_span = (n - 1) * period_ns / 1e9 / rate
    span = poses.items[-1][0] - poses.items[0][0]
    assert abs(span - expected_span) <= TIMING_TOLERANCE * expected_span, (span, expected_span)

    stamps = [deserialize_message(d, Clock).clock for _, d in clock.items]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert len(ns) >= n and ns == sorted(ns)
    assert T0_NS <= ns[0] and ns[-1] == T0_NS + (n - 1) * period_ns


@pytest.mark.parametrize('damage', ['missing', 'flipped_bytes'])
def test_player_reports_a_damaged_bag_in_one_line_and_exits_non_zero(launcher, tmp_path, damage):
    bag = tmp_path / 'sample'
    if damage == 'flipped_bytes':
        write_sample_bag(bag, n=200, chunk_size=2048)
        corrupt_a_chunk(bag)
    player = launcher.start('flop_player', {'bag': str(bag), 'wait_for_subscribers': 0.0})
    wait_for(lambda: not player.running(), 30.0, 'the player to give up')
    code = player.stop()
    output = player.log_path.read_text()
    assert code != 0 and 'Traceback' not in output, output
    errors = [line for line in output.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and str(bag) in errors[0], output


def test_remap_entries_are_from_to_pairs_and_malformed_ones_are_refused():
    assert parse_remaps(['/pressure_command:=/replayed/pressure', 'state:=other_state']) == {
        '/pressure_command': '/replayed/pressure', '/state': 'other_state'}
    with pytest.raises(ConfigError, match='from:=to'):
        parse_remaps(['/pressure_command=/replayed'])


def test_player_loops_over_the_chosen_topics_only(ros, launcher, tmp_path):
    bag = tmp_path / 'sample'
    n = 20
    written = write_sample_bag(bag, n=n, period_ns=5_000_000)
    node = ros.node('player_loop_listener')
    poses = TimedRawCollector(node, PoseStamped, '/tip_pose')
    player = launcher.start('flop_player', {'bag': str(bag), 'loop': True, 'topics': ['/tip_pose']})
    wait_for(lambda: len(poses) >= 3 * n, 30.0, 'three passes over the bag')
    assert player.running()  # looping: it does not finish by itself
    assert node.get_publishers_info_by_topic('/pressure_command') == []  # filtered out: not even advertised
    assert player.stop() == 0, player.log_path.read_text()
    assert [d for _, d in poses.items[:3 * n]] == 3 * written['/tip_pose']


def test_player_refuses_topics_the_bag_does_not_hold(launcher, tmp_path):
    bag = tmp_path / 'sample'
    write_sample_bag(bag, n=10)
    player = launcher.start('flop_player', {'bag': str(bag), 'topics': ['/tip_pose', '/no_such_topic']})
    wait_for(lambda: not player.running(), 30.0, 'the player to refuse')
    code, output = player.stop(), player.log_path.read_text()
    errors = [line for line in output.splitlines() if '[ERROR]' in line]
    assert code != 0 and 'Traceback' not in output, output
    assert len(errors) == 1 and '/no_such_topic' in errors[0] and '/tip_pose' not in errors[0], output
