"""Running studies: the same table serially and on 1 or 2 Dask workers, failures recorded, resume after a kill,
the model and node backends agreeing, the dataset table, `flop_sweep report`.

The Dask tests share one LocalCluster (`cluster`): it starts with one worker, and the tests that need two
scale it up (the first test, in file order, uses it at one worker first).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from flop_ros.sweep.cli import main
from flop_ros.sweep.execute import RUNS_DIR, make_client, run_study, warm_worker
from flop_ros.sweep.results import comparable, read_table
from flop_ros.sweep.study import load_study, parse_study

pytestmark = pytest.mark.timeout(120)

TINY = {'name': 'tiny', 'run': {'duration': 0.2, 'settle': 0.05},
        'factors': {'youngs_modulus': {'values': [0.9, 1.1], 'relative': True},
                    'tip_load': {'values': [0.0, 0.2]}, 'driver.noise_std': {'values': [2e-5]}}}


def write(tmp_path: Path, data: dict, name: str = 'study.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope='module')
def cluster():
    """(client, LocalCluster) with one worker; node runs in its workers claim domains from FLOP_SWEEP_DOMAINS."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('FLOP_SWEEP_DOMAINS', os.environ.get('FLOP_TEST_SWEEP_DOMAINS', '60-99'))  # the workers inherit it
        client, local = make_client(1, None)
        try:
            yield client, local
        finally:
            client.close()
            local.close()


def two_workers(cluster) -> object:
    client, local = cluster
    local.scale(2)  # (scaling down races in distributed 2026.8: a retired worker's removal can raise)
    client.wait_for_workers(2, timeout=60)
    return client


def events(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / 'events.log').read_text().splitlines()]


def test_the_table_is_the_same_serially_and_on_one_or_two_workers(tmp_path: Path, cluster):
    study = load_study(write(tmp_path, TINY))
    serial = run_study(study, tmp_path / 'serial', workers=0, progress=False, plots=False)
    assert serial.ran == 4 and serial.failed == 0
    reference = comparable(read_table(tmp_path / 'serial'))
    assert reference['status'] == ['ok'] * 4 and all(v > 0 for v in reference['tracking_rms_all_m'][1::2])
    workers_seen = {}
    client = cluster[0]
    assert len(client.scheduler_info()['workers']) == 1, 'this test runs first, on the cluster of one worker'
    for workers in (1, 2):
        if workers == 2:
            two_workers(cluster)
        run_study(study, tmp_path / f'w{workers}', client=client, progress=False, plots=False)
        table = read_table(tmp_path / f'w{workers}')
        assert comparable(table) == reference  # bit-identical: every factor and metric
        workers_seen[workers] = set(table.column('worker').to_pylist())
    assert len(workers_seen[1]) == 1 and len(workers_seen[2]) == 2  # one worker ran them all, then two shared them


def test_a_failing_and_a_timed_out_run_are_recorded_and_the_study_goes_on(tmp_path: Path, cluster):
    # a module at 1 % of E would rest at a stretch past 2 under the common mode: no rest state, the run fails
    data = {'name': 'failing', 'run': {'duration': 0.1},
            'factors': {'youngs_modulus': {'values': [1.0, 0.01, 0.9], 'relative': True}}}
    summary = run_study(load_study(write(tmp_path, data)), tmp_path / 'out', client=two_workers(cluster),
                        progress=False, plots=False)
    table = read_table(tmp_path / 'out')
    assert summary.ran == 3 and summary.failed == 1
    assert table.column('status').to_pylist() == ['ok', 'failed', 'ok']
    assert 'no rest state of the model' in table.column('error').to_pylist()[1]
    warm_worker()  # the kernels loaded here first: the timeout counts from the run's start
    slow = {'name': 'slow', 'run': {'duration': 60.0, 'timeout': 2.0, 'observer': False}}  # ~15 s of work alone
    run_study(load_study(write(tmp_path, slow, 'slow.yaml')), tmp_path / 'slow', workers=0, progress=False, plots=False)
    row = read_table(tmp_path / 'slow').to_pylist()[0]
    assert row['status'] == 'timeout' and row['error'].startswith('timed out at t = ')
    assert 0.0 < row['sim_duration_s'] < 60.0  # the metrics of what ran


def test_a_killed_study_resumes_without_running_a_run_twice(tmp_path: Path):
    data = {'name': 'resume', 'run': {'duration': 0.3}, 'factors': {'tip_load': {'values': [0.0, 0.05, 0.1, 0.15,
                                                                                              0.2, 0.25]}}}
    path = write(tmp_path, data)
    out = tmp_path / 'out'
    command = [sys.executable, '-m', 'flop_ros.sweep.cli', str(path), '--out', str(out), '--workers', '0',
               '--no-plots', '--quiet']
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 60.0
    while len(list((out / RUNS_DIR).glob('*.json'))) < 2 if (out / RUNS_DIR).is_dir() else True:
        assert proc.poll() is None and time.monotonic() < deadline, 'the study ended before it was killed'
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    first = {e['key'] for e in events(out) if e['event'] == 'finished'}
    assert 2 <= len(first) < 6
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    log = events(out)
    second_start = max(i for i, e in enumerate(log) if e['event'] == 'start')
    resubmitted = {e['key'] for e in log[second_start:] if e['event'] == 'submitted'}
    assert not resubmitted & first  # nothing finished was run again
    finished = [e['key'] for e in log if e['event'] == 'finished']
    assert len(finished) == len(set(finished)) == 6  # every run finished exactly once over the two invocations
    fresh = run_study(load_study(path), tmp_path / 'fresh', workers=0, progress=False, plots=False)
    assert fresh.ran == 6
    assert comparable(read_table(out)) == comparable(read_table(tmp_path / 'fresh'))


def test_the_model_and_node_backends_give_the_same_metrics(tmp_path: Path, cluster):
    """The node runs go two at a time on two workers (each claims a domain of its own: no cross-talk)."""
    data = {'name': 'backends', 'run': {'duration': 0.4, 'settle': 0.1},
            'factors': {'tip_load': {'values': [0.1, 0.3]}, 'driver.noise_std': {'values': [2e-5]}}}
    tables = {}
    for backend, client in (('model', None), ('nodes', two_workers(cluster))):
        spec = {**data, 'run': {**data['run'], 'backend': backend}}
        run_study(parse_study(spec, f'{backend}.yaml'), tmp_path / backend, workers=0, client=client,
                  progress=False, plots=False)
        table = read_table(tmp_path / backend)
        tables[backend] = comparable(table)
        assert tables[backend]['status'] == ['ok'] * 2, tables[backend]['error']
        del tables[backend]['key']  # the key includes the backend
    assert len(set(table.column('worker').to_pylist())) == 2
    assert tables['nodes']['missed_periods'] == [0.0] * 2
    assert tables['model'] == tables['nodes']  # the same arithmetic in the same order: bit-identical
    assert tables['model']['force_error_rms_n'][1] > tables['model']['force_error_rms_n'][0] > 0.0


def test_a_runs_bag_gives_flop_analyze_the_metrics_of_the_table(tmp_path: Path):
    data = {'name': 'bags', 'run': {'duration': 0.5, 'settle': 0.1}, 'factors': {'tip_load': {'values': [0.2]}},
            'outputs': {'mcap': True}}
    run_study(parse_study(data, 'bags.yaml'), tmp_path, workers=0, progress=False, plots=False)
    row = read_table(tmp_path).to_pylist()[0]
    from flop_ros.bags.analyze import analyze, load_run
    metrics = analyze(load_run(tmp_path / 'mcap' / row['key']), settle=0.1)
    assert metrics['tracking']['xy_settled_m']['rms'] == pytest.approx(row['tracking_rms_m'], rel=1e-9)
    assert metrics['tracking']['xy_m']['max'] >= row['tracking_max_m'] > 0.0
    assert metrics['wrench_estimation']['force_n']['rms'] == pytest.approx(row['force_error_rms_n'], rel=1e-9)


def test_a_dataset_study_writes_one_row_per_control_period_and_report_redraws(tmp_path: Path, capsys):
    data = {'name': 'data', 'run': {'duration': 0.2, 'observer': False, 'dataset': True, 'backbone_points': 5,
                                    'pressure_trajectory': {'levels': [0.0, 90000.0], 'hold': [0.05, 0.1]}},
            'design': {'replicates': 2}}
    path = write(tmp_path, data)
    run_study(load_study(path), tmp_path / 'out', workers=0, progress=False, plots=False)
    import pyarrow.parquet as pq
    rows = pq.read_table(tmp_path / 'out' / 'dataset.parquet').to_pylist()
    assert len(rows) == 2 * 51 and [r['index'] for r in rows[::51]] == [0, 1]
    assert len(rows[0]['pressure']) == 3 and len(rows[0]['backbone']) == 15 and len(rows[0]['tip_orientation']) == 4
    assert rows[10]['pressure'] != rows[61]['pressure']  # two replicates, two random trajectories
    assert max(max(r['command']) for r in rows) <= 90000.0
    assert main(['report', str(tmp_path / 'out')]) == 0
    plots = tmp_path / 'out' / 'plots'
    assert (plots / 'dataset.png').is_file() and (plots / 'hist_pressure_at_max_fraction.png').is_file()
    assert not (plots / 'hist_tracking_rms_all_m.png').exists()  # open loop: no setpoint, no tracking metric
    capsys.readouterr()
    assert main(['report', str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'not a study directory' in err


def test_the_command_refuses_a_bad_study_with_one_line(tmp_path: Path, capsys, monkeypatch):
    bad = write(tmp_path, {'run': {'duration': 0.1}, 'factors': {'youngs_modulu': {'values': [1.0]}}}, 'bad.yaml')
    monkeypatch.chdir(tmp_path)
    assert main([str(bad), '--workers', '0']) == 1
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '`factors.youngs_modulu` is not a factor; known: length' in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml']  # nothing ran, nothing was written
