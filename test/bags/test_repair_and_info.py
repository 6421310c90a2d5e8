import shutil
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from flop_ros.bags import BagError, BagWriter, iter_messages, open_bag, repair_bag
from flop_ros.bags.cli import main as flop_bag
from flop_ros.bags.info import bag_info
from test.bags.bag_samples import POSE, T0_NS, corrupt_a_chunk, pose_bytes, write_sample_bag

PUBLISH_LEAD_NS = 700  # publish times differ from the receive (log) times, as in any real recording


def killed_recording(tmp_path, closed_chunks=3, per_chunk=20, open_messages=7):
    """The directory a SIGKILL leaves: the MCAP file as written so far (closed chunks), no metadata.yaml."""
    writer = BagWriter(tmp_path / 'live', chunk_interval=1e9)
    topic = writer.add_topic('/tip_pose', POSE)
    i = 0
    for _ in range(closed_chunks):
        for _ in range(per_chunk):
            writer.write(topic, T0_NS + i * 1000, pose_bytes(i), publish_time_ns=T0_NS + i * 1000 - PUBLISH_LEAD_NS)
            i += 1
        writer.flush()
    for _ in range(open_messages):
        writer.write(topic, T0_NS + i * 1000, pose_bytes(i))
        i += 1
    killed = tmp_path / 'killed'
    killed.mkdir()
    shutil.copy(tmp_path / 'live' / 'live_0.mcap', killed / 'killed_0.mcap')
    writer.close()
    return killed, closed_chunks * per_chunk


def test_repair_turns_a_killed_recording_into_a_normal_bag(tmp_path, capsys):
    bag, kept = killed_recording(tmp_path)
    with pytest.raises(BagError, match='flop_bag repair'):
        open_bag(bag)

    assert flop_bag(['repair', str(bag)]) == 0
    assert f'recovered {kept} messages on 1 topics (/tip_pose {kept})' in capsys.readouterr().out
    with Reader(bag) as reader:
        data = [bytes(raw) for _, _, raw in reader.messages()]
    assert data == [pose_bytes(i) for i in range(kept)]
    with next(bag.glob('*.mcap')).open('rb') as stream:
        times = [(m.log_time, m.publish_time) for _, _, m in make_reader(stream).iter_messages()]
    assert times == [(T0_NS + i * 1000, T0_NS + i * 1000 - PUBLISH_LEAD_NS) for i in range(kept)]
    assert open_bag(bag).message_count == kept
    assert repair_bag(bag).repaired is False  # an intact bag is left alone


def test_a_recording_killed_within_its_first_chunk_has_nothing_to_recover(tmp_path):
    bag, _ = killed_recording(tmp_path, closed_chunks=0)
    with pytest.raises(BagError, match='no complete chunk'):
        repair_bag(bag)


def test_a_cut_file_keeps_its_complete_chunks(tmp_path):
    bag = tmp_path / 'run'
    write_sample_bag(bag, n=200, chunk_size=2048)
    mcap_file = bag / 'run_0.mcap'
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])
    with pytest.raises(BagError, match='truncated or corrupt|no index'):
        bag_info(bag)
    report = repair_bag(bag)
    assert report.repaired and 100 < report.message_count < 200
    got = [m.data for m in iter_messages(bag) if m.topic == '/tip_pose']
    assert got == [pose_bytes(i) for i in range(len(got))]


@pytest.mark.parametrize('damage', ['garbage', 'empty', 'no_metadata', 'bad_yaml'])
def test_damaged_bags_give_one_error_line_and_exit_1(tmp_path, damage):
    bag = tmp_path / 'run'
    write_sample_bag(bag, n=100, chunk_size=2048)
    mcap_file = bag / 'run_0.mcap'
    if damage == 'garbage':
        mcap_file.write_bytes(b'not an mcap file at all' * 10)
    elif damage == 'empty':
        mcap_file.write_bytes(b'')
    elif damage == 'no_metadata':
        (bag / 'metadata.yaml').unlink()
    else:
        (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed')
    for command in ('info', 'repair') if damage in ('garbage', 'empty') else ('info',):
        result = subprocess.run([sys.executable, '-m', 'flop_ros.bags.cli', command, str(bag)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 1 and result.stdout == ''
        assert result.stderr.count('\n') == 1 and str(bag) in result.stderr and 'Traceback' not in result.stderr


def test_damage_inside_a_chunk_is_found_by_its_crc_when_read(tmp_path):
    bag = tmp_path / 'run'
    write_sample_bag(bag, n=100, chunk_size=2048)
    corrupt_a_chunk(bag)
    open_bag(bag)  # the index at the end is intact
    with pytest.raises(BagError, match='truncated or corrupt'):
        list(iter_messages(bag))


def test_info_prints_what_ros2_bag_info_prints(tmp_path):
    bag = tmp_path / 'run'
    write_sample_bag(bag, n=100, period_ns=10_000_000)
    lines = bag_info(bag).splitlines()
    assert lines[0] == 'Files:             run_0.mcap'
    assert 'Storage id:        mcap' in lines and 'Messages:          200' in lines
    assert 'Duration:          0.990000000s' in lines
    assert any(line.startswith('Start:') and '(1700000000.000000000)' in line for line in lines)
    topic_lines = [line.strip() for line in lines if 'Topic: ' in line]
    assert topic_lines[0].startswith('Topic information: Topic: /tip_pose ')
    assert topic_lines[1].endswith('Type: std_msgs/msg/Float64MultiArray | Count: 100 | Serialization Format: cdr')
