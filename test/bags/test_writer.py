from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from flop_ros.bags import BagError, BagWriter, iter_messages, open_bag
from flop_ros.bags.definitions import DELIMITER, message_definition
from test.bags.bag_samples import POSE, T0_NS, TYPESTORE, pose_bytes, write_sample_bag


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_round_trip_reads_the_same_messages_with_rosbags_mcap_and_our_reader(tmp_path, compression):
    bag = tmp_path / 'run'
    written = write_sample_bag(bag, n=50, compression=compression)

    with Reader(bag) as reader:  # rosbags: metadata.yaml + index
        by_rosbags: dict[str, list[bytes]] = {}
        for connection, _, raw in reader.messages():
            by_rosbags.setdefault(connection.topic, []).append(bytes(raw))
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/tip_pose': POSE, '/pressure_command': 'std_msgs/msg/Float64MultiArray'}
        last = TYPESTORE.deserialize_cdr(by_rosbags['/tip_pose'][-1], POSE)
    assert by_rosbags == written
    assert (last.pose.position.x, last.header.frame_id) == (49.0, 'flop_base')

    with (bag / 'run_0.mcap').open('rb') as stream:  # mcap + its ROS 2 decoder, from the stored schemas
        decoded = [(channel.topic, msg) for _, channel, _, msg in
                   make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    poses = [m for topic, m in decoded if topic == '/tip_pose']
    assert len(decoded) == 100 and [p.pose.position.x for p in poses] == [float(i) for i in range(50)]
    assert [m.data[0] for t, m in decoded if t == '/pressure_command'] == [1e3 * i for i in range(50)]

    ours = list(iter_messages(bag))
    assert [m.log_time_ns for m in ours] == sorted(m.log_time_ns for m in ours)
    assert [m.data for m in ours if m.topic == '/tip_pose'] == written['/tip_pose']
    summary = open_bag(bag)
    assert (summary.message_count, summary.start_ns, summary.end_ns) == (100, T0_NS, T0_NS + 49 * 10_000_000)


def test_definitions_are_rosbag2s_concatenated_msg_files():
    text = message_definition(POSE)
    sections = text.split('\n' + DELIMITER)
    assert sections[0].rstrip().endswith('std_msgs/Header header\nPose pose')  # the .msg file, comments kept
    names = [s.splitlines()[0] for s in sections[1:]]
    assert sorted(names) == ['MSG: builtin_interfaces/Time', 'MSG: geometry_msgs/Point', 'MSG: geometry_msgs/Pose',
                             'MSG: geometry_msgs/Quaternion', 'MSG: std_msgs/Header']
    assert message_definition('geometry_msgs/PoseStamped') == text
    with pytest.raises(BagError, match='no_pkg/msg/Nothing'):
        message_definition('no_pkg/msg/Nothing')


def test_a_chunk_is_closed_after_chunk_interval_so_a_kill_loses_only_the_open_chunk(tmp_path, monkeypatch):
    clock = [100.0]
    monkeypatch.setattr('flop_ros.bags.writer.time.monotonic', lambda: clock[0])
    writer = BagWriter(tmp_path / 'run', chunk_interval=0.25)
    topic = writer.add_topic('/tip_pose', POSE)
    mcap_file = tmp_path / 'run' / 'run_0.mcap'
    for i in range(10):  # 10 messages within 0.2 s: one open chunk, nothing on disk yet
        writer.write(topic, T0_NS + i, pose_bytes(i))
        clock[0] += 0.02
    size_open = mcap_file.stat().st_size
    clock[0] += 0.1
    writer.flush_if_due()  # the timer's call, 0.3 s after the chunk opened
    assert mcap_file.stat().st_size > size_open + 10 * len(pose_bytes(0))
    writer.close()


def test_writer_refuses_an_existing_directory_and_unknown_compression(tmp_path):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path)
    with pytest.raises(BagError, match='compression'):
        BagWriter(tmp_path / 'new', compression='lz5')
    assert not Path(tmp_path / 'new').exists()
