"""flop_recorder as a process: what it writes equals what an independent subscriber received; a SIGKILL
leaves a prefix that `flop_bag repair` turns into a normal bag."""

import os
import signal
import threading

import pytest
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from flop_ros.bags import BagError, open_bag, repair_bag
from flop_ros.testing import wait_for

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RawCollector:
    """The serialized bytes an independent subscriber receives on one topic."""

    def __init__(self, node, msg_type, topic, qos=RELIABLE):
        self._lock = threading.Lock()
        self.data: list[bytes] = []
        self.subscription = node.create_subscription(msg_type, topic, self._callback, qos, raw=True)

    def _callback(self, data):
        with self._lock:
            self.data.append(data)

    def __len__(self):
        with self._lock:
            return len(self.data)

    def snapshot(self):
        with self._lock:
            return list(self.data)


def pose_msg(x):
    msg = PoseStamped()
    msg.pose.position.x = x
    return msg


def bag_bytes(bag):
    """{topic: [serialized message, ...]} read with rosbags."""
    with Reader(bag) as reader:
        found = {c.topic: [] for c in reader.connections}
        for connection, _, raw in reader.messages():
            found[connection.topic].append(bytes(raw))
    return found


def test_recording_equals_what_an_independent_subscriber_received(ros, launcher, tmp_path):
    node = ros.node('recorder_test_source')
    latched = node.create_publisher(PoseStamped, '/rt/flop_static_solver/equilibrium/tip_pose', LATCHED)
    equilibrium = pose_msg(0.0)
    equilibrium.pose.position.z = 0.045
    latched.publish(equilibrium)  # before the recorder exists: it must still get it (transient local)
    pose = node.create_publisher(PoseStamped, '/rt/tip_pose', RELIABLE)
    pressure = node.create_publisher(Float64MultiArray, '/rt/pressure_command', RELIABLE)
    clock = node.create_publisher(Clock, '/clock', RELIABLE)
    elsewhere = node.create_publisher(PoseStamped, '/other/tip_pose', RELIABLE)
    listener = ros.node('recorder_test_listener')
    received = {'/rt/tip_pose': RawCollector(listener, PoseStamped, '/rt/tip_pose'),
                '/rt/pressure_command': RawCollector(listener, Float64MultiArray, '/rt/pressure_command'),
                '/clock': RawCollector(listener, Clock, '/clock')}
    bag = tmp_path / 'run'
    recorder = launcher.start('flop_recorder', {'output': str(bag), 'compression': 'zstd'}, namespace='/rt')
    publishers = (pose, pressure, clock, latched)
    wait_for(lambda: all(p.get_subscription_count() >= (1 if p is latched else 2) for p in publishers), 20.0,
             'the recorder to subscribe to every topic of its namespace and /clock')

    n = 300
    for i in range(n):
        pose.publish(pose_msg(i * 1e-3))
        pressure.publish(Float64MultiArray(data=[1e3 * i, 0.0, 5e4]))
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(i * 1_000_000, 10**9)
        clock.publish(msg)
        elsewhere.publish(PoseStamped())
    wait_for(lambda: all(len(c) == n for c in received.values()), 20.0, 'the independent subscriber')
    for publisher in (pose, pressure, clock):
        assert publisher.wait_for_all_acked(Duration(seconds=10))
    recorder.popen.send_signal(signal.SIGTERM)  # SIGTERM finalises like SIGINT
    assert recorder.popen.wait(timeout=15) == 0, recorder.output()

    recorded = bag_bytes(bag)
    assert set(recorded) == {*received, '/rt/flop_static_solver/equilibrium/tip_pose'}  # not /other/...
    for topic, collector in received.items():
        assert recorded[topic] == collector.snapshot(), topic
    assert len(recorded['/rt/flop_static_solver/equilibrium/tip_pose']) == 1

    with next(bag.glob('*.mcap')).open('rb') as stream:
        decoded = {}
        for _, channel, _, msg in make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
    assert {t: len(m) for t, m in decoded.items()} == {t: len(m) for t, m in recorded.items()}
    assert [m.pose.position.x for m in decoded['/rt/tip_pose']] == pytest.approx([i * 1e-3 for i in range(n)])
    assert [m.data[0] for m in decoded['/rt/pressure_command']] == [1e3 * i for i in range(n)]
    assert decoded['/rt/flop_static_solver/equilibrium/tip_pose'][0].pose.position.z == 0.045
    meta = {t.name: t for t in open_bag(bag).topics}
    latched_qos = meta['/rt/flop_static_solver/equilibrium/tip_pose'].offered_qos_profiles
    assert latched_qos[0]['durability'] == 'transient_local'
    assert meta['/rt/tip_pose'].type_hash.startswith('RIHS01_')


def test_sigkill_leaves_a_prefix_that_repair_turns_into_a_normal_bag(ros, launcher, tmp_path):
    bag = tmp_path / 'killed'
    rate_hz = 200.0
    recorder = launcher.start('flop_recorder', {'output': str(bag), 'topics': ['tip_pose']}, namespace='/rk')
    wait_for(lambda: bag.is_dir(), 20.0, 'the recorder to create its bag')
    node = ros.node('recorder_kill_source')  # the topics appear after the recorder started
    pose = node.create_publisher(PoseStamped, '/rk/tip_pose', RELIABLE)
    ignored = node.create_publisher(PoseStamped, '/rk/not_listed', RELIABLE)
    received = RawCollector(ros.node('recorder_kill_listener'), PoseStamped, '/rk/tip_pose')
    wait_for(lambda: pose.get_subscription_count() >= 2, 20.0, 'the recorder to pick up /rk/tip_pose')
    count = [0]

    def publish():
        msg = pose_msg(float(count[0]))
        pose.publish(msg)
        ignored.publish(msg)
        count[0] += 1
    node.create_timer(1.0 / rate_hz, publish)
    wait_for(lambda: len(received) >= 2.0 * rate_hz, 20.0, '2 s of messages')

    before_kill = len(received)
    os.killpg(recorder.popen.pid, signal.SIGKILL)
    recorder.popen.wait(timeout=10)
    at_kill = received.snapshot()
    with pytest.raises(BagError, match='flop_bag repair'):
        open_bag(bag)

    report = repair_bag(bag)
    assert report.repaired and set(report.recovered) == {'/rk/tip_pose'}
    recovered = bag_bytes(bag)['/rk/tip_pose']  # rosbags reads the repaired bag
    assert recovered == at_kill[:len(recovered)]  # a prefix, byte for byte
    lost_s = (before_kill - len(recovered)) / rate_hz
    assert lost_s <= 0.5, f'{lost_s:.2f} s of data lost (target <= 0.5 s)'
