"""Study files: the schema, its validation and the design (which runs a study is made of).

A study is a YAML mapping::

    name: robustness                  # optional, default: the file's stem
    description: what it shows        # optional
    run:                              # how each run goes (all optional)
      backend: model                  # model (the suite's period on the model: fast) | nodes (the real nodes)
      timing: lockstep                # the only timing a study runs: deterministic, as fast as it computes
      duration: 6.0                   # [s] of sim time (default: the scenario's duration)
      scenario: circle_load_step      # scenario file: a path (relative to the study) or a shipped name
      settle: 1.0                     # [s] left out of the settled tracking error after each setpoint jump
      timeout: 120.0                  # [s] of wall time after which a run is stopped and recorded as such
      observer: true                  # run flop_observer's estimate (the force-estimate metrics)
      tip_load_start: 0.0             # [s] when a `tip_load` factor's constant load comes on
      pressure_trajectory: null       # open loop: {kind: random, levels: [0, 100000], hold: [0.2, 0.6]}
      dataset: false                  # keep pressures, tip pose and backbone of every control period
      backbone_points: 11             # points of a dataset row's backbone
    base:                             # fixed values of every run (any factor name, see below)
      controller.kp: 4800.0
    factors:                          # what varies: name -> values, or a range
      youngs_modulus: {values: [0.8, 1.0, 1.2], relative: true}
      damping_linear: {range: [0.5, 2.0], levels: 4, relative: true, log: true}
      tip_load: {values: [0.0, 0.2, 0.4]}
    design:
      kind: grid                      # grid (full factorial) | random | lhs (Latin hypercube)
      samples: 20                     # random / lhs: number of points
      seed: 1                         # random / lhs: seed of the design
      replicates: 1                   # runs per point (the `seed` column 0 .. replicates - 1)
    outputs:
      mcap: false                     # an MCAP bag per run (flop_analyze reads it)
      plots: [{metric: tracking_rms_m, x: youngs_modulus}, {metric: tracking_rms_m, x: tip_load, y: damping_linear}]

Factor names (`base` takes the same): a model parameter of config/stiff_flop.yaml (`youngs_modulus`,
`damping_linear`, `n_modules`, `shear`, ...), `controller.<name>` (flop_controller's law parameters:
`kp`, `kd`, `ki`, `common_mode`, `axial_damping`, `model_youngs_scale`, `mode`, ...), `observer.<name>`
(`cutoff_hz`, `axial`, `axial_prior`, `axial_limit`, `force_filter`, `max_step`), `driver.<name>`
(`actuator_time_constant`, `noise_std`, `initial_pressure`, `pressure_max`), `scenario` (a scenario
file), `tip_load` (a constant tip force [N]: a number is +x, or [fx, fy, fz]; added to the
scenario's external_wrench) and `seed` (a replicate label: every run's random numbers come from the
hash of its inputs, so two seeds are two noise draws). `relative: true` multiplies the values or
the range by the base value (config/stiff_flop.yaml, controller.yaml, observer.yaml, then `base`);
`also: [names]` gives more parameters the same value or multiplier (`damping_linear: {values: [0.5, 2.0],
relative: true, also: [damping_angular]}` scales both dampings; the column is the factor's name).

A bad file raises `StudyError` with one line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flop_ros.config_files import ConfigFileError, MappingReader, read_yaml
from flop_ros.nodes.common import model_params
from flop_ros.nodes.control_loop import ControlSettings
from flop_ros.sweep.metrics import METRICS

#: bump when a run's result for the same inputs changes meaning (finished runs keyed by the old one rerun)
SWEEP_VERSION = 1
BACKENDS = ('model', 'nodes')
TIMINGS = ('lockstep',)
DESIGNS = ('grid', 'random', 'lhs')
TOP_KEYS = frozenset({'name', 'description', 'run', 'base', 'factors', 'design', 'outputs'})
RUN_KEYS = frozenset({'backend', 'timing', 'duration', 'scenario', 'settle', 'timeout', 'observer', 'tip_load_start',
                      'pressure_trajectory', 'dataset', 'backbone_points'})
DESIGN_KEYS = frozenset({'kind', 'samples', 'seed', 'replicates'})
OUTPUT_KEYS = frozenset({'mcap', 'plots'})
FACTOR_KEYS = frozenset({'values', 'range', 'levels', 'relative', 'log', 'also'})
PLOT_KEYS = frozenset({'metric', 'x', 'y'})
TRAJECTORY_KEYS = frozenset({'kind', 'levels', 'hold'})
DEFAULT_SCENARIO = 'circle_load_step'

#: the model parameters of config/stiff_flop.yaml, as every node declares them (a new one is a factor at once)
MODEL_FACTORS = tuple(p.name for p in model_params())
CONTROLLER_FACTORS = tuple(f.name for f in dataclasses.fields(ControlSettings))
#: flop_observer's parameters -> the `ObserverParams` field each sets
OBSERVER_FACTORS = {'cutoff_hz': 'cutoff', 'axial': 'axial', 'axial_prior': 'axial_prior',
                    'axial_limit': 'axial_limit', 'force_filter': 'force_filter', 'max_step': 'max_step'}
DRIVER_FACTORS = ('actuator_time_constant', 'noise_std', 'initial_pressure', 'pressure_max')
SPECIAL_FACTORS = ('scenario', 'tip_load', 'seed')


class StudyError(ConfigFileError):
    """A study file is malformed; the message names the file and the key."""


def factor_names() -> list[str]:
    """Every name a factor (or a `base` entry) may have."""
    return [*MODEL_FACTORS, *(f'controller.{n}' for n in CONTROLLER_FACTORS),
            *(f'observer.{n}' for n in OBSERVER_FACTORS), *(f'driver.{n}' for n in DRIVER_FACTORS), *SPECIAL_FACTORS]


def check_factor_name(reader: MappingReader, name: str) -> None:
    """Refuse an unknown factor name, listing the known ones of its group."""
    if name in factor_names():
        return
    group, _, _ = name.partition('.')
    known = [n for n in factor_names() if n.startswith(group + '.')] if '.' in name else \
        [*MODEL_FACTORS, *SPECIAL_FACTORS, 'controller.*', 'observer.*', 'driver.*']
    reader.fail(f'is not a factor; known: {", ".join(known)}', name)


@dataclass(frozen=True)
class Factor:
    """One factor: explicit values, or a range [low, high] (with `levels` for a grid).

    Attributes:
        name: the factor name (`factor_names`).
        values: the explicit values (None with a range).
        low, high: the range (with values None).
        levels: points of the range in a grid design (0: not given).
        relative: values and range multiply the base value.
        log: the range is sampled (and gridded) on a log scale.
        also: more factor names that take the same value (relative: the same multiplier of their own base).
    """

    name: str
    values: tuple[Any, ...] | None = None
    low: float = 0.0
    high: float = 0.0
    levels: int = 0
    relative: bool = False
    log: bool = False
    also: tuple[str, ...] = ()

    def grid(self) -> list[Any]:
        """The values of a grid design."""
        if self.values is not None:
            return list(self.values)
        if self.log:
            return [float(v) for v in np.geomspace(self.low, self.high, self.levels)]
        return [float(v) for v in np.linspace(self.low, self.high, self.levels)]

    def at(self, u: float) -> Any:
        """The value at unit coordinate u in [0, 1) (random and Latin-hypercube designs)."""
        if self.values is not None:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


@dataclass(frozen=True)
class PressureTrajectory:
    """Open-loop random pressure trajectories (the controller is off): each input ramps between random levels.

    Attributes:
        levels: [low, high] of the random levels [Pa].
        hold: [shortest, longest] time from one level to the next [s] (a smooth ramp over that time).
    """

    levels: tuple[float, float] = (0.0, 100e3)
    hold: tuple[float, float] = (0.2, 0.6)


@dataclass(frozen=True)
class RunOptions:
    """How each run of a study goes (the `run:` mapping; see the module docstring)."""

    backend: str = 'model'
    timing: str = 'lockstep'
    duration: float | None = None
    scenario: str = DEFAULT_SCENARIO
    settle: float = 1.0
    timeout: float = 120.0
    observer: bool = True
    tip_load_start: float = 0.0
    pressure_trajectory: PressureTrajectory | None = None
    dataset: bool = False
    backbone_points: int = 11


@dataclass(frozen=True)
class PlotSpec:
    """A plot of `metric` against factor x (curves), or against x and y (a heat map)."""

    metric: str
    x: str
    y: str | None = None


@dataclass(frozen=True)
class Study:
    """A parsed study file.

    Attributes:
        name, description: what it is.
        source: the file (errors and relative scenario paths refer to it).
        run: the run options.
        base: fixed values by factor name.
        factors: the factors, in file order.
        design: 'grid', 'random' or 'lhs'; samples, seed, replicates as in the file.
        mcap: write an MCAP bag per run.
        plots: the requested plots (the report adds histograms of every metric).
    """

    name: str
    description: str
    source: str
    run: RunOptions
    base: dict[str, Any]
    factors: tuple[Factor, ...]
    design: str = 'grid'
    samples: int = 0
    seed: int = 0
    replicates: int = 1
    mcap: bool = False
    plots: tuple[PlotSpec, ...] = ()
    directory: Path = field(default=Path('.'), compare=False)

    def runs(self) -> list[RunSpec]:
        """The design's runs, in a fixed order (the table's order)."""
        points = design_points(self)
        out: list[RunSpec] = []
        for i, point in enumerate(points):
            for r in range(self.replicates):
                values = dict(point)
                if self.replicates > 1:
                    values['seed'] = r
                out.append(RunSpec(index=len(out), factors=values, point=i))
        return out


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: its place in the design and its factor values as the study gives them.

    A relative factor's value is its multiplier here (and in the results table); `inputs.resolve`
    multiplies it by the base value.
    """

    index: int
    factors: dict[str, Any]
    point: int = 0


def design_points(study: Study) -> list[dict[str, Any]]:
    """The factor values of every design point (before replicates)."""
    factors = study.factors
    if not factors:
        return [{}]
    if study.design == 'grid':
        grids = [f.grid() for f in factors]
        return [{f.name: v for f, v in zip(factors, combo, strict=True)} for combo in itertools.product(*grids)]
    if study.design == 'random':
        u = np.random.default_rng(study.seed).random((study.samples, len(factors)))
    else:
        from scipy.stats import qmc
        u = qmc.LatinHypercube(d=len(factors), seed=np.random.default_rng(study.seed)).random(study.samples)
    return [{f.name: f.at(float(u[i, j])) for j, f in enumerate(factors)} for i in range(study.samples)]


# --- parsing -------------------------------------------------------------------------------------------

def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _factor(reader: MappingReader, name: str, design: str) -> Factor:
    check_factor_name(reader, name)
    spec = reader.child(name, reader.data[name])
    spec.check_keys(FACTOR_KEYS)
    relative, log = spec.flag('relative', False), spec.flag('log', False)
    also = tuple(spec.strings('also'))
    for other in also:
        check_factor_name(spec, other)
    if ('values' in spec.data) == ('range' in spec.data):
        spec.fail('needs exactly one of `values` (a list) or `range` ([low, high])')
    if 'values' in spec.data:
        values = spec.data['values']
        if not isinstance(values, list) or not values:
            spec.fail(f'must be a non-empty list, got {values!r}', 'values')
        if (relative or log) and not all(_is_number(v) for v in values):
            spec.fail('must be numbers with `relative` or `log`', 'values')
        if 'levels' in spec.data:
            spec.fail('is only for a `range`', 'levels')
        return Factor(name=name, values=tuple(values), relative=relative, log=log, also=also)
    low_high = spec.data['range']
    if not (isinstance(low_high, list) and len(low_high) == 2 and all(_is_number(v) for v in low_high)
            and low_high[0] < low_high[1]):
        spec.fail(f'must be [low, high] with low < high, got {low_high!r}', 'range')
    if log and low_high[0] <= 0.0:
        spec.fail(f'must be positive with `log: true`, got {low_high!r}', 'range')
    levels = spec.data.get('levels', 0)
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 0 or levels == 1:
        spec.fail(f'must be an integer >= 2, got {levels!r}', 'levels')
    if design == 'grid' and levels == 0:
        spec.fail('a range in a grid design needs `levels` (the number of points)')
    return Factor(name=name, low=float(low_high[0]), high=float(low_high[1]), levels=levels, relative=relative,
                  log=log, also=also)


def _trajectory(reader: MappingReader) -> PressureTrajectory | None:
    data = reader.data.get('pressure_trajectory')
    if data is None:
        return None
    spec = reader.child('pressure_trajectory', data)
    spec.check_keys(TRAJECTORY_KEYS)
    if spec.text('kind', 'random') != 'random':
        spec.fail(f"must be 'random', got {spec.data['kind']!r}", 'kind')
    pairs = []
    for key, default in (('levels', (0.0, 100e3)), ('hold', (0.2, 0.6))):
        value = spec.data.get(key, list(default))
        if not (isinstance(value, list) and len(value) == 2 and all(_is_number(v) and v >= 0 for v in value)
                and value[0] <= value[1]):
            spec.fail(f'must be [low, high] with 0 <= low <= high, got {value!r}', key)
        pairs.append((float(value[0]), float(value[1])))
    if pairs[1][0] <= 0.0:
        spec.fail('must be positive times', 'hold')
    return PressureTrajectory(levels=pairs[0], hold=pairs[1])


def _run_options(top: MappingReader) -> RunOptions:
    reader = top.child('run', top.mapping('run'))
    reader.check_keys(RUN_KEYS)
    backend = reader.text('backend', 'model')
    if backend not in BACKENDS:
        reader.fail(f'must be one of {list(BACKENDS)}, got {backend!r}', 'backend')
    timing = reader.text('timing', 'lockstep')
    if timing not in TIMINGS:
        reader.fail(f'must be one of {list(TIMINGS)} (a study run is deterministic: the driver advances a period '
                    f'per answer), got {timing!r}', 'timing')
    duration = reader.number('duration', positive=True) if 'duration' in reader.data else None
    points = reader.data.get('backbone_points', 11)
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 200:
        reader.fail(f'must be an integer in [2, 200], got {points!r}', 'backbone_points')
    options = RunOptions(backend=backend, timing=timing, duration=duration,
                         scenario=reader.text('scenario', DEFAULT_SCENARIO), settle=reader.number('settle', 1.0),
                         timeout=reader.number('timeout', 120.0, positive=True),
                         observer=reader.flag('observer', True), tip_load_start=reader.number('tip_load_start', 0.0),
                         pressure_trajectory=_trajectory(reader), dataset=reader.flag('dataset', False),
                         backbone_points=points)
    if options.settle < 0.0 or options.tip_load_start < 0.0:
        reader.fail('`settle` and `tip_load_start` must be >= 0')
    if options.dataset and backend != 'model':
        reader.fail('needs `backend: model` (the driver publishes the backbone at visual_rate_hz, not every '
                    'control period)', 'dataset')
    return options


def _design(top: MappingReader) -> tuple[str, int, int, int]:
    reader = top.child('design', top.mapping('design'))
    reader.check_keys(DESIGN_KEYS)
    kind = reader.text('kind', 'grid')
    if kind not in DESIGNS:
        reader.fail(f'must be one of {list(DESIGNS)}, got {kind!r}', 'kind')
    numbers = []
    for key, default, low in (('samples', 0, 0), ('seed', 0, 0), ('replicates', 1, 1)):
        value = reader.data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            reader.fail(f'must be an integer >= {low}, got {value!r}', key)
        numbers.append(value)
    if kind != 'grid' and numbers[0] < 1:
        reader.fail(f'a {kind} design needs `samples` >= 1', 'samples')
    if kind == 'grid' and 'samples' in reader.data:
        reader.fail('is for random and lhs designs (a grid runs every combination)', 'samples')
    return kind, numbers[0], numbers[1], numbers[2]


def _plots(top: MappingReader, factor_set: set[str]) -> tuple[PlotSpec, ...]:
    reader = top.child('outputs', top.mapping('outputs'))
    plots = reader.data.get('plots', [])
    if not isinstance(plots, list):
        reader.fail(f'must be a list, got {plots!r}', 'plots')
    out = []
    for i, entry in enumerate(plots):
        spec = reader.child(f'plots[{i}]', entry)
        spec.check_keys(PLOT_KEYS)
        metric, x = spec.text('metric', ''), spec.text('x', '')
        y = spec.data.get('y')
        if not metric or not x:
            spec.fail('needs `metric` and `x`')
        if metric not in METRICS:
            spec.fail(f'must be one of {list(METRICS)}, got {metric!r}', 'metric')
        for key, name in (('x', x), ('y', y)):
            if name is not None and name not in factor_set:
                spec.fail(f'must name a factor of the study ({sorted(factor_set)}), got {name!r}', key)
        out.append(PlotSpec(metric=metric, x=x, y=None if y is None else str(y)))
    return tuple(out)


def parse_study(data: object, source: str, directory: Path = Path('.')) -> Study:
    """A study from its parsed YAML (`source` names it in errors).

    Raises:
        StudyError: a malformed study (one line naming the file and the key).
    """
    top = MappingReader(source, '', data, StudyError)
    top.check_keys(TOP_KEYS)
    run = _run_options(top)
    kind, samples, seed, replicates = _design(top)
    base_reader = top.child('base', top.mapping('base'))
    for name in base_reader.data:
        check_factor_name(base_reader, name)
    factors_reader = top.child('factors', top.mapping('factors'))
    factors = tuple(_factor(factors_reader, name, kind) for name in factors_reader.data)
    if replicates > 1 and any(f.name == 'seed' for f in factors):
        top.fail('gives both a `seed` factor and design.replicates > 1; use one', 'design')
    names = {f.name for f in factors} | ({'seed'} if replicates > 1 else set())
    outputs = top.child('outputs', top.mapping('outputs'))
    outputs.check_keys(OUTPUT_KEYS)
    stem = Path(source).stem
    return Study(name=top.text('name', stem), description=top.text('description', ''), source=source, run=run,
                 base=dict(base_reader.data), factors=factors, design=kind, samples=samples, seed=seed,
                 replicates=replicates, mcap=outputs.flag('mcap', False), plots=_plots(top, names),
                 directory=directory)


def load_study(path: str | Path) -> Study:
    """Read and check a study file.

    Raises:
        StudyError: the file cannot be read, is not YAML, or is malformed (named).
    """
    file = Path(path)
    return parse_study(read_yaml(file, 'study file', StudyError), str(file), file.resolve().parent)


def input_hash(inputs: Mapping[str, Any]) -> str:
    """The key of a run: sha256 of its canonical JSON inputs (and SWEEP_VERSION), 16 hex digits."""
    text = json.dumps({'version': SWEEP_VERSION, 'inputs': inputs}, sort_keys=True, separators=(',', ':'),
                      default=_jsonable)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _jsonable(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    msg = f'cannot key a run on {value!r}'
    raise TypeError(msg)


def run_seed(key: str) -> int:
    """A run's seed from its key (the driver's noise, the pressure trajectory): no global random state."""
    return int(key[:8], 16) % (2**31 - 1)
