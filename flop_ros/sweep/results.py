"""A study's results: the Parquet table, the dataset table and the plots (`flop_sweep report DIR`).

`results.parquet` has one row per design run, in design order: `index`, `point`, `key`, one column
per factor (as the study gives it: a relative factor's multiplier), `status`, `error`, the metrics
(`metrics.METRICS`, SI units) and the wall-clock columns `run_time_s` and `worker`. `dataset.parquet`
(studies with `run.dataset`) has one row per control period of every run: `index`, `key`, `t`
[s], `pressure` and `command` [Pa] (3 per module), `tip_position` [m], `tip_orientation` (x, y, z, w)
and `backbone` [m] (flattened (backbone_points, 3)). Plots (PNG, matplotlib, in `plots/`): every
metric's distribution (histogram of the runs that finished), the study's requested plots (a metric
against one factor as curves, the median over the other factors with the min-max band; against two
factors as a heat map of the mean; failed runs counted in both), without requests one curve per
headline metric and numeric factor, and for a dataset study the tip paths and the pressure distribution.
A factor with more than MAX_LEVELS distinct numbers (random and LHS designs) is binned for the plots.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flop_ros.sweep.metrics import METRICS
from flop_ros.sweep.study import StudyError, load_study

if TYPE_CHECKING:
    from flop_ros.sweep.execute import Planned, Store

TABLE = 'results.parquet'
DATASET = 'dataset.parquet'
PLOTS_DIR = 'plots'
WALL_COLUMNS = ('run_time_s', 'worker')
#: a numeric factor with more distinct values than this is binned into BINS for the plots
MAX_LEVELS = 12
BINS = 8
#: metrics plotted by default (the others only as histograms)
HEADLINE = ('tracking_rms_m', 'tracking_max_m', 'force_error_rms_n', 'command_at_max_fraction')


def _column(values: list[Any]) -> Any:
    import pyarrow as pa
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.array([float(v) for v in values], type=pa.float64())
    if all(isinstance(v, (list, tuple)) for v in values):
        return pa.array([[float(x) for x in v] for v in values], type=pa.list_(pa.float64()))
    return pa.array([v if isinstance(v, (str, bool)) or v is None else str(v) for v in values])


def write_table(study: Any, planned: Sequence[Planned], store: Store) -> Path:
    """results.parquet from the run records (runs without one yet: status 'pending', metrics NaN)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    records = store.finished()
    names = [f.name for f in study.factors] + (['seed'] if study.replicates > 1 else [])
    cols: dict[str, list[Any]] = {'index': [], 'point': [], 'key': []}
    for name in names:
        cols[name] = []
    cols.update({'status': [], 'error': []})
    for metric in METRICS:
        cols[metric] = []
    cols.update({'run_time_s': [], 'worker': []})
    for p in planned:
        rec = records.get(p.inputs.key)
        cols['index'].append(p.spec.index)
        cols['point'].append(p.spec.point)
        cols['key'].append(p.inputs.key)
        for name in names:
            cols[name].append(p.spec.factors.get(name))
        cols['status'].append('pending' if rec is None else rec['status'])
        cols['error'].append('' if rec is None else rec['error'])
        for metric in METRICS:
            value = None if rec is None else rec['metrics'].get(metric)
            cols[metric].append(math.nan if value is None else float(value))
        cols['run_time_s'].append(math.nan if rec is None else float(rec['run_time_s']))
        cols['worker'].append('' if rec is None else rec['worker'])
    arrays = {k: (pa.array(v, type=pa.int64()) if k in ('index', 'point') else _column(v)) for k, v in cols.items()}
    table = pa.table(arrays)
    path = store.out / TABLE
    pq.write_table(table, path)
    if study.run.dataset:
        write_dataset(store.out, [p.inputs.key for p in planned])
    return path


def read_table(out: Path) -> Any:
    """results.parquet of a study directory as a pyarrow Table."""
    import pyarrow.parquet as pq
    return pq.read_table(out / TABLE)


def comparable(table: Any) -> dict[str, list[Any]]:
    """The table without the wall-clock columns, as Python lists (NaN as None) for equality checks."""
    out = {}
    for name in table.column_names:
        if name in WALL_COLUMNS:
            continue
        out[name] = [None if isinstance(v, float) and math.isnan(v) else v for v in table.column(name).to_pylist()]
    return out


def write_dataset_part(path: Path, rows: dict[str, np.ndarray]) -> None:
    """One run's dataset rows (runs.dataset_rows) as a Parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrays = {}
    for name, values in rows.items():
        if values.ndim == 1:
            arrays[name] = pa.array(values, type=pa.float64())
        else:
            arrays[name] = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel(), type=pa.float64()),
                                                             values.shape[1])
    pq.write_table(pa.table(arrays), path)


def write_dataset(out: Path, keys: Sequence[str]) -> Path | None:
    """dataset.parquet: every finished run's rows, in design order, with its `index` and `key` (None: no rows)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from flop_ros.sweep.execute import DATASET_DIR
    parts, seen = [], set()
    for index, key in enumerate(keys):
        part = out / DATASET_DIR / f'{key}.parquet'
        if key in seen or not part.is_file():
            continue
        seen.add(key)
        table = pq.read_table(part)
        n = table.num_rows
        table = table.add_column(0, 'key', pa.array([key] * n))
        parts.append(table.add_column(0, 'index', pa.array([index] * n, type=pa.int64())))
    if not parts:
        return None
    path = out / DATASET
    pq.write_table(pa.concat_tables(parts), path)
    return path


# --- plots -----------------------------------------------------------------------------------------------

def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _levels(values: list[Any]) -> list[Any]:
    seen: list[Any] = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return sorted(seen) if _numeric(seen) else seen


def _label(name: str) -> str:
    for suffix, unit in (('_m', 'mm'), ('_n', 'N'), ('_fraction', '%'), ('_s', 's')):
        if name.endswith(suffix):
            return f'{name.removesuffix(suffix)} [{unit}]'
    return name


def _scale(name: str) -> float:
    return 1e3 if name.endswith('_m') else 100.0 if name.endswith('_fraction') else 1.0


def _rows(cols: dict[str, list[Any]], metric: str) -> list[int]:
    return [i for i, s in enumerate(cols['status']) if s == 'ok' and not math.isnan(cols[metric][i])]


def _wide(values: list[float]) -> bool:
    """Positive values spanning more than a factor of 20: drawn on a log scale."""
    positive = [v for v in values if v > 0.0]
    return len(positive) == len(values) and bool(positive) and max(positive) > 20.0 * min(positive)


def plot_curve(cols: dict[str, list[Any]], metric: str, x: str, path: Path, title: str) -> None:
    """A metric against factor x: the median over the other factors, the min-max band, failed runs counted."""
    import matplotlib.pyplot as plt
    ok = _rows(cols, metric)
    levels = _levels([cols[x][i] for i in ok])
    scale = _scale(metric)
    groups = [[cols[metric][i] * scale for i in ok if cols[x][i] == level] for level in levels]
    failed = [sum(1 for i, s in enumerate(cols['status']) if s != 'ok' and cols[x][i] == level) for level in levels]
    fig, ax = plt.subplots(figsize=(6, 4))
    pos = levels if _numeric(levels) else list(range(len(levels)))
    ax.plot(pos, [np.median(g) for g in groups], 'o-', label='median over the other factors')
    ax.fill_between(pos, [min(g) for g in groups], [max(g) for g in groups], alpha=0.25, label='min - max')
    for p, n, g in zip(pos, failed, groups, strict=True):
        if n:
            ax.annotate(f'{n} failed', (p, max(g)), textcoords='offset points', xytext=(0, 4), ha='center',
                        fontsize=8, color='C3')
    if _wide([v for g in groups for v in g]):
        ax.set_yscale('log')
    if not _numeric(levels):
        ax.set_xticks(pos, [str(v) for v in levels])
    ax.set_xlabel(x)
    ax.set_ylabel(_label(metric))
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_heatmap(cols: dict[str, list[Any]], metric: str, x: str, y: str, path: Path, title: str) -> None:
    """A metric against factors x and y: the mean over the other factors in each cell, failed runs counted."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    every = range(len(cols['status']))
    ok = _rows(cols, metric)
    xs, ys = _levels([cols[x][i] for i in every]), _levels([cols[y][i] for i in every])
    grid = np.full((len(ys), len(xs)), np.nan)
    failed = np.zeros((len(ys), len(xs)), dtype=int)
    for iy, vy in enumerate(ys):
        for ix, vx in enumerate(xs):
            cell = [cols[metric][i] for i in ok if cols[x][i] == vx and cols[y][i] == vy]
            failed[iy, ix] = sum(1 for i in every if cols['status'][i] != 'ok' and cols[x][i] == vx
                                 and cols[y][i] == vy)
            if cell:
                grid[iy, ix] = np.mean(cell) * _scale(metric)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    finite = [float(v) for v in grid[np.isfinite(grid)]]
    image = ax.imshow(grid, origin='lower', aspect='auto', cmap='viridis', norm=LogNorm() if _wide(finite) else None)
    ax.set_xticks(range(len(xs)), [f'{v:.3g}' if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f'{v:.3g}' if isinstance(v, float) else str(v) for v in ys])
    for iy in range(len(ys)):
        for ix in range(len(xs)):
            text = '' if math.isnan(grid[iy, ix]) else f'{grid[iy, ix]:.3g}'
            if failed[iy, ix]:
                text += f'\n{failed[iy, ix]} failed'
            ax.text(ix, iy, text.strip(), ha='center', va='center', color='C3' if text.startswith('\n') else 'w',
                    fontsize=8)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title)
    fig.colorbar(image, ax=ax, label=_label(metric))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_histogram(cols: dict[str, list[Any]], metric: str, path: Path, title: str) -> None:
    """The distribution of a metric over the runs that finished."""
    import matplotlib.pyplot as plt
    values = [cols[metric][i] * _scale(metric) for i in _rows(cols, metric)]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.hist(values, bins=min(30, max(5, len(values) // 2)))
    ax.set_xlabel(_label(metric))
    ax.set_ylabel('runs')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_dataset(out: Path, path: Path, title: str, runs: int = 16) -> None:
    """A dataset's coverage: the tip's x-y path of (at most `runs`) runs and the distribution of every pressure."""
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq
    table = pq.read_table(out / DATASET, columns=['index', 'tip_position', 'pressure'])
    index = np.asarray(table.column('index').to_pylist())
    tip = np.asarray(table.column('tip_position').to_pylist()) * 1e3
    pressure = np.asarray(table.column('pressure').to_pylist()) * 1e-3
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for i in sorted(set(index.tolist()))[:runs]:
        left.plot(tip[index == i, 0], tip[index == i, 1], lw=0.8)
    left.set_aspect('equal')
    left.set_xlabel('tip x [mm]')
    left.set_ylabel('tip y [mm]')
    left.set_title(f'tip paths ({min(runs, len(set(index.tolist())))} runs)')
    right.hist(pressure, bins=30, label=[f'input {k + 1}' for k in range(pressure.shape[1])], histtype='step')
    right.set_xlabel('applied pressure [kPa]')
    right.set_ylabel('control periods')
    right.legend()
    right.set_title(f'{len(index)} rows')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def binned(values: list[Any], bins: int = BINS) -> list[Any]:
    """Values as the plots group them: numbers with more than MAX_LEVELS distinct values binned.

    Random and LHS designs give every run its own value; those become the centres of `bins` equal bins
    over their range, so runs group into curve points and heat-map cells. Other values stay as they are.
    """
    if not _numeric(values) or len(set(values)) <= MAX_LEVELS:
        return list(values)
    low, high = min(values), max(values)
    width = (high - low) / bins
    return [float(low + (min(int((v - low) / width), bins - 1) + 0.5) * width) for v in values]


def write_plots(out: Path) -> list[Path]:
    """Draw a study directory's plots from results.parquet and its study.yaml copy (`flop_sweep report`).

    Raises:
        StudyError: no results table or study copy in `out`.
    """
    import matplotlib
    matplotlib.use('Agg')
    from flop_ros.sweep.execute import STUDY_COPY
    if not (out / TABLE).is_file() or not (out / STUDY_COPY).is_file():
        msg = f'{out}: not a study directory (no {TABLE} and {STUDY_COPY}); run `flop_sweep STUDY.yaml --out {out}`'
        raise StudyError(msg)
    study = load_study(out / STUDY_COPY)
    table = read_table(out)
    cols = {name: table.column(name).to_pylist() for name in table.column_names}
    plots = out / PLOTS_DIR
    plots.mkdir(exist_ok=True)
    written = []
    n_ok = sum(1 for s in cols['status'] if s == 'ok')
    for metric in METRICS:
        if _rows(cols, metric) and metric != 'sim_duration_s':
            path = plots / f'hist_{metric}.png'
            plot_histogram(cols, metric, path, f'{study.name}: {n_ok} runs')
            written.append(path)
    if (out / DATASET).is_file():
        plot_dataset(out, plots / 'dataset.png', study.name)
        written.append(plots / 'dataset.png')
    requests = list(study.plots)
    if not requests:
        from flop_ros.sweep.study import PlotSpec
        numeric = [n for n in cols if n in {f.name for f in study.factors} and _numeric(cols[n])
                   and len(_levels(cols[n])) > 1]
        requests = [PlotSpec(metric=m, x=x) for m in HEADLINE for x in numeric if _rows(cols, m)]
    factor_names = {f.name for f in study.factors} | {'seed'}
    cols = {name: (binned(values) if name in factor_names else values) for name, values in cols.items()}
    for spec in requests:
        if spec.metric not in cols or not _rows(cols, spec.metric):
            continue
        if spec.y is None:
            path = plots / f'{spec.metric}_vs_{spec.x}.png'
            plot_curve(cols, spec.metric, spec.x, path, f'{study.name} ({n_ok} runs ok of {len(cols["status"])})')
        else:
            path = plots / f'{spec.metric}_vs_{spec.x}_{spec.y}.png'
            plot_heatmap(cols, spec.metric, spec.x, spec.y, path,
                         f'{study.name}: mean over the other factors ({n_ok} runs ok of {len(cols["status"])})')
        written.append(path)
    return written
