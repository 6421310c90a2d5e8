"""Studies on Dask (flop_sweep): throughput on 1 and 2 workers, the overhead per task, two kinds of cluster.

- The study: RUNS model-backend runs of the 4 mm circle (config/scenarios/circle_short.yaml, DURATION s
  of sim time each), a grid over the arm's Young's modulus and a lateral tip load.
- Serial (in this process, warm): the run itself, its mean wall time.
- LocalCluster of 1 and of 2 worker processes (one thread each), workers warmed (the model's kernels
  loaded) before the clock starts: runs per minute, the speed-up (target >= 1.8x on 2 cores), and the
  overhead per task: worker time not spent in runs, (workers x wall - sum of run times) / runs, beside
  the Dask round trip of an empty task (NOOP_TASKS submitted at once).
- The same study on `dask scheduler` + two `dask worker` processes started here on 127.0.0.1 (one
  thread each, stopped at the end): its table must equal the LocalCluster's, factor by factor and
  metric by metric (the wall-clock columns aside).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from flop_ros.sweep.execute import make_client, plan, run_study, warm_worker
from flop_ros.sweep.results import comparable, read_table
from flop_ros.sweep.runs import execute
from flop_ros.sweep.study import load_study

DURATION = 2.0
STUDY = {'name': 'bench', 'description': 'flop_sweep throughput benchmark',
         'run': {'backend': 'model', 'scenario': 'circle_short', 'duration': DURATION, 'settle': 0.5},
         'factors': {'youngs_modulus': {'values': [0.85, 0.95, 1.05, 1.15], 'relative': True},
                     'tip_load': {'values': [0.0, 0.1, 0.2, 0.3]}}}
RUNS = 16
SERIAL_RUNS = 4
NOOP_TASKS = 200
SPEEDUP_TARGET = 1.8
CLUSTER_TIMEOUT = 60.0  # [s] for the dask scheduler and workers to come up


def _noop(i: int) -> int:
    return i


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _on_client(study_path: Path, out: Path, client: Any) -> tuple[float, float]:
    """(wall time [s], sum of the runs' own times [s]) of the whole study on a warmed client."""
    client.run(warm_worker)
    start = time.monotonic()
    run_study(load_study(study_path), out, client=client, progress=False, plots=False)
    wall = time.monotonic() - start
    runs = read_table(out).column('run_time_s').to_pylist()
    return wall, float(sum(runs))


def _noop_round_trip(client: Any) -> float:
    from distributed import wait
    start = time.monotonic()
    futures = client.map(_noop, range(NOOP_TASKS), pure=False)
    wait(futures)
    return (time.monotonic() - start) / NOOP_TASKS


def _dask_cli_cluster(study_path: Path, out: Path, log_dir: Path) -> tuple[float, float]:
    """The study on `dask scheduler` + two `dask worker` processes on loopback; stopped before returning."""
    from distributed import Client
    dask = str(Path(sys.executable).parent / 'dask')
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs: list[subprocess.Popen[bytes]] = []
    logs = []
    try:
        log = (log_dir / 'scheduler.log').open('wb')
        logs.append(log)
        procs.append(subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                                       '--no-dashboard', '--idle-timeout', '300'], stdout=log, stderr=log))
        for i in range(2):
            log = (log_dir / f'worker{i}.log').open('wb')
            logs.append(log)
            procs.append(subprocess.Popen([dask, 'worker', address, '--nthreads', '1', '--nworkers', '1',
                                           '--host', '127.0.0.1', '--no-dashboard', '--death-timeout', '60'],
                                          stdout=log, stderr=log))
        client = Client(address, timeout=CLUSTER_TIMEOUT)
        try:
            client.wait_for_workers(2, timeout=CLUSTER_TIMEOUT)
            return _on_client(study_path, out, client)
        finally:
            client.close()
    finally:
        for proc in procs[::-1]:
            proc.terminate()
        for proc in procs[::-1]:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        for log in logs:
            log.close()


def run() -> None:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    work = Path(tempfile.mkdtemp(prefix='flop_bench_sweep_'))
    try:
        study_path = work / 'bench.yaml'
        study_path.write_text(yaml.safe_dump(STUDY))
        study = load_study(study_path)
        planned = plan(study)
        assert len(planned) == RUNS
        warm_worker()  # loads a run's kernels in this process
        serial = [execute(p.inputs).run_time_s for p in planned[:SERIAL_RUNS]]
        run_s = sum(serial) / len(serial)
        print(f'study: {RUNS} model-backend runs of {DURATION:g} s of sim time (circle_short, E x tip load grid); '
              f'one run alone (serial, warm): {run_s:.3f} s ({DURATION / run_s:.1f}x real time)')
        walls: dict[int, float] = {}
        per_run: dict[int, float] = {}
        for workers in (1, 2):
            client, cluster = make_client(workers, None)
            try:
                wall, busy = _on_client(study_path, work / f'local{workers}', client)
                noop = _noop_round_trip(client)
            finally:
                client.close()
                cluster.close()
            walls[workers] = wall
            per_run[workers] = busy / RUNS
            overhead = (workers * wall - busy) / RUNS
            print(f'LocalCluster, {workers} worker(s) x 1 thread: {RUNS} runs in {wall:.2f} s = '
                  f'{60.0 * RUNS / wall:.1f} runs/min; overhead per task {1e3 * overhead:.0f} ms against '
                  f'{1e3 * busy / RUNS:.0f} ms of run ({100 * overhead / (busy / RUNS):.1f} %); empty task round trip '
                  f'{1e3 * noop:.2f} ms')
        speedup = walls[1] / walls[2]
        print(f'speed-up 2 workers / 1 worker: {speedup:.2f}x  '
              f'[{"PASS" if speedup >= SPEEDUP_TARGET else "MISS"}: >= {SPEEDUP_TARGET:g}x on this 2-core machine; '
              f'CPU shared with whatever else runs]')
        bound = 2.0 * per_run[1] / per_run[2]
        print(f'  a run took {per_run[1]:.2f} s on 1 worker and {per_run[2]:.2f} s on 2 (the cores\' contention), '
              f'which bounds the speed-up at 2 x {per_run[1]:.2f} / {per_run[2]:.2f} = {bound:.2f}x; measured / bound '
              f'= {100 * speedup / bound:.0f} % (the rest is Dask and the last run\'s tail)')
        load = os.getloadavg()[0]
        print(f'  load average during the bench: {load:.1f} on {os.cpu_count()} cores')
        local = comparable(read_table(work / 'local2'))
        same_workers = local == comparable(read_table(work / 'local1'))
        wall, _ = _dask_cli_cluster(study_path, work / 'cli', work)
        same_cli = local == comparable(read_table(work / 'cli'))
        print(f'dask scheduler + 2 dask worker processes on 127.0.0.1: {RUNS} runs in {wall:.2f} s = '
              f'{60.0 * RUNS / wall:.1f} runs/min')
        print(f'tables identical (every factor and metric column; run_time_s and worker aside): 1 vs 2 LocalCluster '
              f'workers {"yes" if same_workers else "NO"}, LocalCluster vs dask scheduler/workers '
              f'{"yes" if same_cli else "NO"}  [{"PASS" if same_workers and same_cli else "MISS"}]')
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    run()
