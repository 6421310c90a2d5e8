"""flop_analyze on synthetic bags with known answers, missing topics, truncated and corrupt files."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flop_ros.bags import analyze
from flop_ros.bags.columns import BagScan, TopicData, decode_numeric
from flop_ros.bags.synthetic import Series, write_suite_bag
from test.bags.known_run import (
    FORCE_OFFSET,
    MISSED_PERIODS,
    PRESSURE_MAX,
    REALTIME_FACTOR,
    SETPOINT_RATE,
    SIM_RATE,
    TIP_OFFSET,
    known_recording,
)


@pytest.fixture(scope='module')
def known_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_suite_bag(tmp_path_factory.mktemp('bags') / 'known', known_recording(), namespace='/arm1')


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = analyze.main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_metrics_of_a_known_run(known_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli([str(known_bag), '--out', str(tmp_path), '--pressure-max', str(PRESSURE_MAX),
                              '--no-plots'], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] and m['warnings'] == []
    tr = m['tracking']
    assert tr['xy_m']['rms'] == pytest.approx(TIP_OFFSET[0], rel=1e-9)
    assert tr['xy_m']['max'] == pytest.approx(TIP_OFFSET[0], rel=1e-9)
    assert tr['xyz_m']['rms'] == pytest.approx(np.linalg.norm(TIP_OFFSET), rel=1e-9)
    assert tr['bias_m'] == pytest.approx(TIP_OFFSET.tolist(), abs=1e-12)
    we = m['wrench_estimation']
    assert we['force_n']['rms'] == pytest.approx(FORCE_OFFSET[0], rel=1e-9)
    assert we['force_lateral_rms_n'] == pytest.approx(FORCE_OFFSET[0], rel=1e-9)
    assert we['force_axial_rms_n'] == pytest.approx(0.0, abs=1e-12)
    app = m['pressure']['applied_pressure']
    assert app['fraction_at_max'] == pytest.approx(0.5)
    assert app['fraction_at_zero'] == [0.0, 0.0, 0.0]
    assert app['max_pa'] == pytest.approx([10e3, 20e3, PRESSURE_MAX])
    assert m['pressure']['command_minus_applied_rms_pa'] == pytest.approx(0.0, abs=1e-9)
    tm = m['timing']
    assert tm['realtime_factor'] == pytest.approx(REALTIME_FACTOR, rel=1e-3)
    assert tm['realtime_factor_source'] == '/clock'
    assert tm['missed_periods'] == MISSED_PERIODS
    tip = m['topics']['/arm1/tip_pose']
    assert tip['rate_sim_hz'] == pytest.approx(SIM_RATE, rel=1e-6)
    assert tip['rate_hz'] == pytest.approx(SIM_RATE * REALTIME_FACTOR, rel=1e-6)
    assert m['topics']['/arm1/tip_setpoint']['rate_sim_hz'] == pytest.approx(SETPOINT_RATE, rel=1e-6)
    assert 'tracking x-y rms / p95 / max [mm]' in out and '1 / 1 / 1' in out


def test_plots_are_written(known_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli([str(known_bag), '--out', str(tmp_path)], capsys)
    assert code == 0, err
    names = {'tracking_time.png', 'task_space.png', 'tracking_error.png', 'pressures.png', 'wrench.png', 'timing.png'}
    assert names <= {p.name for p in tmp_path.iterdir()}
    assert all((tmp_path / n).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for n in names)


def test_missing_topics_give_na(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = replace(known_recording(2.0), tip_setpoint=None, estimated_wrench=None, clock=False)
    bag = write_suite_bag(tmp_path / 'partial', rec)
    code, out, err = run_cli([str(bag), '--out', str(tmp_path / 'out')], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert m['tracking'] is None and m['wrench_estimation'] is None
    assert m['timing']['realtime_factor_source'] == '/tip_pose'  # no /clock: stamps against log time
    assert {'tip_setpoint', 'estimated_wrench', 'clock'} <= set(m['topics_missing'])
    assert 'tracking 3D rms [mm]' in out and 'n/a' in out
    assert not (tmp_path / 'out' / 'tracking_error.png').exists()


@pytest.fixture(scope='module')
def big_bag_original(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag of several 1 MiB chunks (rosbags' chunk size)."""
    t = np.arange(30000) / 1000.0
    rec = replace(known_recording(1.0), tip_pose=Series(t, np.tile([0.0, 0.0, 0.044, 0.0, 0.0, 0.0, 1.0], (len(t), 1))),
                  applied_wrench=Series(t, np.zeros((len(t), 6))), estimated_wrench=Series(t, np.zeros((len(t), 6))))
    return write_suite_bag(tmp_path_factory.mktemp('bags') / 'big', rec)


@pytest.fixture
def big_bag(big_bag_original: Path, tmp_path: Path) -> Path:
    """A copy of the multi-chunk bag that a test may damage."""
    return Path(shutil.copytree(big_bag_original, tmp_path / 'big'))


def test_truncated_bag_gives_the_metrics_of_its_readable_prefix(big_bag: Path, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    bag = big_bag
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(0.7 * len(data))])  # as a killed recorder leaves it: no summary, no footer
    (bag / 'metadata.yaml').unlink()
    code, _, err = run_cli([str(bag), '--out', str(tmp_path / 'out'), '--no-plots'], capsys)
    assert code == 0
    assert err.count('\n') == 1 and 'flop_analyze: warning:' in err and 'truncated' in err
    m = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert not m['complete']
    assert 10000 < m['topics']['/tip_pose']['count'] < 30000


@pytest.mark.parametrize(('damage', 'expected'), [
    ('cut_in_first_chunk', 'nothing readable'),
    ('not_mcap', 'not an MCAP file'),
    ('missing', 'no such bag'),
])
def test_unreadable_bag_gives_one_error_line(tmp_path: Path, damage: str, expected: str) -> None:
    bag = write_suite_bag(tmp_path / 'bag', known_recording(1.0))
    mcap = next(bag.glob('*.mcap'))
    if damage == 'cut_in_first_chunk':
        mcap.write_bytes(mcap.read_bytes()[:2000])
    elif damage == 'not_mcap':
        mcap.write_bytes(b'this is not a bag\n' * 100)
    else:
        bag = tmp_path / 'nowhere'
    proc = subprocess.run([sys.executable, '-m', 'flop_ros.bags.analyze', str(bag), '--no-plots'],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 1
    assert proc.stderr.startswith('flop_analyze: error:') and expected in proc.stderr
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr


def test_corrupt_chunk_is_reported_and_the_rest_still_analysed(big_bag: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    bag = big_bag
    mcap = next(bag.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = b'\xff' * 64
    mcap.write_bytes(bytes(data))
    code, _, err = run_cli([str(bag), '--out', str(tmp_path / 'out'), '--no-plots'], capsys)
    assert code == 0 and 'flop_analyze: warning:' in err and 'corrupt' in err
    assert 'Traceback' not in err


def test_namespaces_are_resolved_and_ambiguity_is_an_error() -> None:
    pose = 'geometry_msgs/msg/PoseStamped'
    scan = BagScan(topics={name: TopicData(name, pose) for name in
                           ('/arm1/tip_pose', '/arm2/tip_pose', '/arm1/flop_static_solver/equilibrium/tip_pose')},
                   path=Path('bag'), files=[], warnings=[], bytes_total=0)
    with pytest.raises(analyze.AnalysisError, match='--namespace'):
        analyze.resolve_topics(scan, None)
    assert analyze.resolve_topics(scan, '/arm2')['tip_pose'].topic == '/arm2/tip_pose'
    del scan.topics['/arm2/tip_pose']
    assert analyze.resolve_topics(scan, None)['tip_pose'].topic == '/arm1/tip_pose'  # not the solver's


def test_decoder_reads_messages_of_varying_layout() -> None:
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    topic = TopicData('/pressure_command', 'std_msgs/msg/Float64MultiArray')
    expected = []
    for i, label in enumerate(['', 'lockstep:999999999', 'lockstep:1000000000', 'x' * 5]):
        dims = [types['std_msgs/msg/MultiArrayDimension'](label=label, size=3, stride=3)] if label else []
        data = np.array([i, 2.0 * i, 3.0 * i])
        msg = types['std_msgs/msg/Float64MultiArray'](layout=types['std_msgs/msg/MultiArrayLayout'](dim=dims,
                                                                                                 data_offset=0),
                                                      data=data)
        topic.append(i * 10**9, bytes(store.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray')))
        expected.append(data)
    topic.append(9 * 10**9, b'\x00\x01\x00\x00garbage')
    num = decode_numeric(topic, store)
    assert num.dropped == 1
    np.testing.assert_array_equal(num.values, np.array(expected))
    np.testing.assert_array_equal(num.log_time, [0.0, 1.0, 2.0, 3.0])


def test_indexed_and_record_by_record_scans_agree(big_bag_original: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from flop_ros.bags import columns
    indexed = columns.scan_bag(big_bag_original)
    monkeypatch.setattr(columns, '_message_index', lambda buf, pos, end: None)
    walked = columns.scan_bag(big_bag_original)
    assert indexed.topics.keys() == walked.topics.keys() and indexed.message_count == walked.message_count
    for name, topic in indexed.topics.items():
        other = walked.topics[name]
        assert (topic.log_ns, topic.sizes, topic.data) == (other.log_ns, other.sizes, other.data), name


def test_a_bag_logged_in_sim_time_has_no_real_time_factor(tmp_path: Path) -> None:
    bag = write_suite_bag(tmp_path / 'sim_logged', known_recording(1.0), start_ns=0)
    timing = analyze.analyze(analyze.load_run(bag))['timing']
    assert timing['realtime_factor'] is None and 'use_sim_time' in timing['realtime_factor_source']


def test_driver_timing_takes_each_key_from_the_latest_status_that_has_it():
    from types import SimpleNamespace

    from flop_ros.bags.analyze import _driver_timing
    run = SimpleNamespace(driver=[(1, {'rejected_commands': '3', 'step_time_us_p50': '40', 'missed_periods': '0'}),
                                  (2, {'missed_periods': '2'})])  # a last status with fewer keys (at shutdown)
    out = _driver_timing(run, {})
    assert out['missed_periods'] == 2.0 and out['rejected_commands'] == 3.0 and out['step_time_us_p50'] == 40.0
