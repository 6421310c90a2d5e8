"""One run, start to record: the backend, its failure or timeout caught, the metrics, the record.

`execute(inputs)` is the task a Dask worker runs (and the serial path calls): it never raises for a
run's own failure; the record says what happened (`status` 'ok', 'failed' or 'timeout', `error` one
line). The record is plain data (JSON-able but for the optional recording and dataset arrays, which
travel back to the client that writes the files: workers need not share its disk).
"""

from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flop_ros.bags.synthetic import SuiteRecording
from flop_ros.sweep.inputs import RunInputs
from flop_ros.sweep.metrics import METRICS, Samples, metrics
from flop_ros.sweep.model_backend import RunFailedError, RunTimeoutError, run_model

STATUSES = ('ok', 'failed', 'timeout')
#: what a failing run's error carries at most [characters]
ERROR_CHARS = 300


@dataclass
class RunResult:
    """What a run gives back.

    Attributes:
        key: the run's key (its inputs' hash).
        status: 'ok', 'failed' or 'timeout'.
        error: why it failed or timed out ('' when ok).
        metrics: `metrics.METRICS` (NaN where there is no data; a failed run's are those of the samples so far).
        run_time_s: wall time of the run [s].
        worker: host:pid of the process that ran it.
        recording: the run's topics (kept when the study writes MCAP).
        dataset: per control period: t, applied pressure, command, tip position and orientation, backbone.
    """

    key: str
    status: str
    error: str
    metrics: dict[str, float]
    run_time_s: float
    worker: str
    recording: SuiteRecording | None = None
    dataset: dict[str, np.ndarray] | None = field(default=None)


def dataset_rows(rec: SuiteRecording, n_inputs: int) -> dict[str, np.ndarray]:
    """The dataset rows of a run, one per control period (the tip_pose stamps).

    t [s], applied pressure and command [Pa], tip [m], quaternion, backbone [m] (flattened (n_points, 3));
    the last state, which no command answers, repeats the last command.
    """
    assert rec.tip_pose is not None and rec.applied_pressure is not None and rec.backbone is not None
    t = rec.tip_pose.t
    command = np.full((len(t), n_inputs), np.nan)
    if rec.pressure_command is not None and len(rec.pressure_command.t):
        idx = np.clip(np.searchsorted(rec.pressure_command.t, t, side='right') - 1, 0, None)
        command = rec.pressure_command.values[idx]
    return {'t': t, 'pressure': rec.applied_pressure.values, 'command': command,
            'tip_position': rec.tip_pose.values[:, :3], 'tip_orientation': rec.tip_pose.values[:, 3:7],
            'backbone': rec.backbone.values}


def execute(inputs: RunInputs, keep_recording: bool = False) -> RunResult:
    """Run one study run on its backend; failures and timeouts are recorded, never raised."""
    start = time.monotonic()
    samples = Samples()
    status, error, missed = 'ok', '', 0
    config = inputs.model_config()
    try:
        if inputs.backend == 'nodes':
            from flop_ros.sweep.nodes_backend import run_nodes
            missed = run_nodes(inputs, samples, start + inputs.timeout)
        else:
            missed = run_model(inputs, samples, start + inputs.timeout)
    except RunTimeoutError as err:
        status, error = 'timeout', str(err)
    except RunFailedError as err:
        status, error = 'failed', str(err)
    except Exception as err:  # a run that raises is recorded with its reason; the study goes on
        status, error = 'failed', f'{type(err).__name__}: {err}'
    rec = samples.recording(config.state_names())
    try:
        values = metrics(rec, inputs.settle, float(inputs.driver['pressure_max']), missed)
    except Exception as err:  # too few samples for a metric (a run that failed at once)
        values = dict.fromkeys(METRICS, math.nan)
        if status == 'ok':
            status, error = 'failed', f'metrics: {type(err).__name__}: {err}'
    dataset = None
    if inputs.dataset and rec.tip_pose is not None and rec.backbone is not None:
        dataset = dataset_rows(rec, config.n_inputs)
    return RunResult(key=inputs.key, status=status, error=error[:ERROR_CHARS], metrics=values,
                     run_time_s=time.monotonic() - start, worker=f'{socket.gethostname()}:{os.getpid()}',
                     recording=rec if keep_recording else None, dataset=dataset)


def record_dict(result: RunResult) -> dict[str, Any]:
    """The JSON part of a result (the run file's content besides the factors)."""
    return {'key': result.key, 'status': result.status, 'error': result.error, 'metrics': result.metrics,
            'run_time_s': result.run_time_s, 'worker': result.worker}
