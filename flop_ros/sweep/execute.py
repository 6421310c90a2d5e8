"""Running a study: serially, on a Dask LocalCluster, or on an existing cluster; resumable.

The output directory holds one file per finished run, `runs/<key>.json` (factors, status, error,
metrics, wall time, worker), written atomically by the client as each result streams back
(`distributed.as_completed`), so a killed study loses at most the runs in flight: rerun it and the
runs whose key (the hash of their inputs) has a file are not run again. `events.log` says what each
invocation submitted and got back (JSON lines), `dataset/<key>.parquet` and `mcap/<key>/` hold a
run's samples and bag when the study asks for them, and `results.parquet` (one row per design run,
in design order) is rewritten at the end of every invocation.

Runs are tasks (`client.submit(execute, inputs)`, one per distinct key); a worker process has one
thread, so a run has a core to itself. A run's numbers depend only on its inputs (its seed comes
from its key, every object is built fresh in the task), so the table is the same on one worker,
on several and serially (`workers=0`), but for the wall-clock columns (`WALL_COLUMNS`).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flop_ros.sweep.inputs import RunInputs, as_dict, resolve
from flop_ros.sweep.runs import RunResult, execute, record_dict
from flop_ros.sweep.study import RunSpec, Study

RUNS_DIR = 'runs'
DATASET_DIR = 'dataset'
MCAP_DIR = 'mcap'
EVENTS = 'events.log'
STUDY_COPY = 'study.yaml'


@dataclass(frozen=True)
class Planned:
    """One run of the design with its resolved inputs."""

    spec: RunSpec
    inputs: RunInputs


def plan(study: Study) -> list[Planned]:
    """Every run of the design, resolved (a bad value stops the study here, before anything runs)."""
    return [Planned(spec, resolve(study, spec)) for spec in study.runs()]


class Store:
    """The output directory of a study (module docstring)."""

    def __init__(self, out: Path) -> None:
        self.out = out
        (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)

    def finished(self) -> dict[str, dict[str, Any]]:
        """The run records on disk by key (an unreadable file, e.g. cut by a kill, does not count)."""
        records = {}
        for path in sorted((self.out / RUNS_DIR).glob('*.json')):
            try:
                record = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                continue
            records[str(record['key'])] = record
        return records

    def _atomic(self, path: Path, write: Callable[[Path], None]) -> None:
        tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
        write(tmp)
        os.replace(tmp, path)

    def save(self, planned: Planned, result: RunResult, mcap: bool) -> None:
        """Write a run's files (its samples and bag first, its record last: the record marks it finished)."""
        if result.dataset is not None:
            from flop_ros.sweep.results import write_dataset_part
            (self.out / DATASET_DIR).mkdir(exist_ok=True)
            self._atomic(self.out / DATASET_DIR / f'{result.key}.parquet',
                         lambda p: write_dataset_part(p, result.dataset or {}))
        if mcap and result.recording is not None:
            from flop_ros.bags.synthetic import write_suite_bag
            bag = self.out / MCAP_DIR / result.key
            shutil.rmtree(bag, ignore_errors=True)
            bag.parent.mkdir(exist_ok=True)
            write_suite_bag(bag, result.recording, start_ns=0)
        record = {**record_dict(result), 'factors': planned.spec.factors, 'inputs': as_dict(planned.inputs)}
        self._atomic(self.out / RUNS_DIR / f'{result.key}.json',
                     lambda p: _write_text(p, json.dumps(record, indent=1, default=_plain) + '\n'))

    def event(self, **values: Any) -> None:
        """Append one line to events.log."""
        with (self.out / EVENTS).open('a') as log:
            log.write(json.dumps({'time': round(time.time(), 3), **values}, default=_plain) + '\n')


def _write_text(path: Path, text: str) -> None:
    path.write_text(text)


def _plain(value: object) -> object:
    import numpy as np
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (tuple, np.ndarray)):
        return list(value)
    return str(value)


class Progress:
    """A progress line on stderr: runs done of all, failed, elapsed and ETA (a tty redraws it in place)."""

    def __init__(self, total: int, already: int, enabled: bool = True) -> None:
        self.total, self.done, self.failed, self.already = total, already, 0, already
        self.start = time.monotonic()
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self._last_line = 0.0

    def update(self, result: RunResult) -> None:
        """Count a finished run and redraw."""
        self.done += 1
        self.failed += result.status != 'ok'
        self.draw()

    def draw(self, final: bool = False) -> None:
        """The line; off a tty at most one line per 5 s (and the final one)."""
        if not self.enabled:
            return
        elapsed = time.monotonic() - self.start
        ran = self.done - self.already
        left = self.total - self.done
        eta = elapsed / ran * left if ran else float('nan')
        frac = self.done / self.total if self.total else 1.0
        bar = '#' * int(24 * frac)
        line = (f'[{bar:<24}] {self.done}/{self.total} runs, {self.failed} failed, {_clock(elapsed)} elapsed, '
                f'ETA {_clock(eta)}')
        if self.tty:
            sys.stderr.write('\r' + line + ('\n' if final else ''))
        elif final or time.monotonic() - self._last_line >= 5.0:
            sys.stderr.write(line + '\n')
            self._last_line = time.monotonic()
        sys.stderr.flush()


def _clock(seconds: float) -> str:
    if seconds != seconds:  # nan
        return '?'
    s = int(round(seconds))
    return f'{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}'


@dataclass
class Summary:
    """What one invocation did: runs in the design, already finished, run now, failed now, wall time."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    table: Path


def _todo(planned: Sequence[Planned], done: dict[str, dict[str, Any]], retry_failed: bool) -> list[Planned]:
    """The runs to do: one per key that has no record (or a failed one, with retry_failed)."""
    out, seen = [], set()
    for p in planned:
        key = p.inputs.key
        record = done.get(key)
        if key in seen or (record is not None and not (retry_failed and record['status'] != 'ok')):
            continue
        seen.add(key)
        out.append(p)
    return out


def _serial(todo: Iterable[Planned], keep: bool) -> Iterable[tuple[Planned, RunResult]]:
    for p in todo:
        yield p, execute(p.inputs, keep)


def warm_worker() -> str:
    """Load the compiled kernels a run uses (the numba cache) in a worker, by one short run of the suite's defaults.

    For a benchmark's clock: a study does not need it (a worker's first run just takes longer).
    """
    from flop_ros.sweep.study import parse_study
    study = parse_study({'run': {'duration': 0.02}}, '<warm-up>')
    execute(resolve(study, study.runs()[0]))
    return f'{os.getpid()}'


def _on_dask(todo: Sequence[Planned], keep: bool, client: Any) -> Iterable[tuple[Planned, RunResult]]:
    from distributed import as_completed
    by_key = {p.inputs.key: p for p in todo}
    futures = [client.submit(execute, p.inputs, keep, key=f'flop-run-{p.inputs.key}', pure=False) for p in todo]
    for future in as_completed(futures):  # type: ignore[no-untyped-call]
        key = future.key.removeprefix('flop-run-')
        planned = by_key[key]
        try:
            result = future.result()
        except Exception as err:  # the worker died under the run (KilledWorker) or could not unpickle it
            result = RunResult(key=key, status='failed', error=f'{type(err).__name__}: {err}'[:300],
                               metrics={}, run_time_s=float('nan'), worker='')
        future.release()
        yield planned, result


def make_client(workers: int, scheduler: str | None) -> tuple[Any, Any]:
    """A Dask client and the cluster it made (None on an existing scheduler).

    On the scheduler at `scheduler`, else on a new LocalCluster of `workers` processes with one thread
    each and no dashboard.
    """
    from distributed import Client, LocalCluster
    if scheduler is not None:
        return Client(scheduler, timeout=30), None  # type: ignore[no-untyped-call]
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,  # type: ignore[no-untyped-call]
                           dashboard_address=None, silence_logs=logging.CRITICAL)
    return Client(cluster), cluster  # type: ignore[no-untyped-call]


def run_study(study: Study, out: Path, *, workers: int = 2, scheduler: str | None = None, client: Any = None,
              retry_failed: bool = False, progress: bool = True, plots: bool = True) -> Summary:
    """Run the study's unfinished runs and write the table (module docstring).

    Args:
        study: the study.
        out: its output directory (created; an earlier invocation's records there are kept and reused).
        workers: LocalCluster worker processes; 0 runs serially in this process.
        scheduler: address of an existing Dask scheduler (tcp://HOST:PORT) instead of a LocalCluster.
        client: an existing distributed.Client (overrides workers and scheduler).
        retry_failed: run again the runs recorded as failed or timed out.
        progress: draw the progress line on stderr.
        plots: draw the plots after the table.
    """
    from flop_ros.sweep.results import write_plots, write_table
    start = time.monotonic()
    planned = plan(study)
    store = Store(out)
    if Path(study.source).is_file():
        shutil.copyfile(study.source, out / STUDY_COPY)
    done = store.finished()
    todo = _todo(planned, done, retry_failed)
    keys = {p.inputs.key for p in planned}
    bar = Progress(len(keys), len(keys) - len(todo), progress)
    store.event(event='start', runs=len(keys), finished=len(keys & set(done)), todo=len(todo),
                backend=study.run.backend, workers=workers, scheduler=scheduler)
    for p in todo:
        store.event(event='submitted', key=p.inputs.key, index=p.spec.index)
    owned: tuple[Any, Any] = (None, None)
    failed = 0
    try:
        if client is None and (workers > 0 or scheduler is not None):
            owned = make_client(workers, scheduler)
            client = owned[0]
        stream = _serial(todo, study.mcap) if client is None else _on_dask(todo, study.mcap, client)
        for p, result in stream:
            store.save(p, result, study.mcap)
            store.event(event='finished', key=result.key, status=result.status, run_time_s=result.run_time_s,
                        worker=result.worker)
            failed += result.status != 'ok'
            bar.update(result)
    finally:
        if owned[0] is not None:
            owned[0].close()
        if owned[1] is not None:
            owned[1].close()
        bar.draw(final=True)
    table = write_table(study, planned, store)
    if plots:
        write_plots(out)
    return Summary(total=len(planned), skipped=len(planned) - len(todo), ran=len(todo), failed=failed,
                   wall_s=time.monotonic() - start, table=table)
