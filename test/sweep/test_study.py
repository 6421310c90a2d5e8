"""Study files: schema errors name the file and the key; designs (grid, random, Latin hypercube); run keys and seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from flop_ros.sweep.inputs import resolve, schedule
from flop_ros.sweep.study import StudyError, load_study, parse_study


def study(**top: object) -> dict[str, object]:
    return {'name': 's', 'run': {'duration': 0.1}, **top}


@pytest.mark.parametrize(('data', 'match'), [
    ({'nme': 'x'}, r"`<top level>` has unknown key\(s\) \['nme'\]"),
    (study(factors={'youngs_modulu': {'values': [1.0]}}), r'`factors.youngs_modulu` is not a factor; known: length'),
    (study(factors={'controller.kpp': {'values': [1.0]}}), r'`factors.controller.kpp` is not a factor; known: '
                                                           r'controller.mode'),
    (study(factors={'tip_load': {'range': [0.4, 0.0], 'levels': 3}}), r'`factors.tip_load.range` must be \[low'),
    (study(factors={'tip_load': {'range': [0.0, 0.4]}}), r'`factors.tip_load` a range in a grid design needs `levels`'),
    (study(factors={'tip_load': {'values': [0.1], 'range': [0, 1]}}), 'needs exactly one of `values`'),
    (study(factors={'damping_linear': {'range': [0.0, 2.0], 'log': True, 'levels': 2}}), 'must be positive with `log'),
    (study(design={'kind': 'lhs'}), r'`design.samples` a lhs design needs `samples` >= 1'),
    (study(design={'kind': 'sobol', 'samples': 4}), r"`design.kind` must be one of \['grid', 'random', 'lhs'\]"),
    (study(design={'samples': 4}), '`design.samples` is for random and lhs designs'),
    ({'run': {'timing': 'realtime'}}, r"`run.timing` must be one of \['lockstep'\]"),
    ({'run': {'backend': 'gazebo'}}, r"`run.backend` must be one of \['model', 'nodes'\]"),
    ({'run': {'backend': 'nodes', 'dataset': True}}, '`run.dataset` needs `backend: model`'),
    ({'run': {'duration': -1.0}}, '`run.duration` must be positive'),
    ({'run': {'pressure_trajectory': {'levels': [2e5, 1e5]}}}, '`run.pressure_trajectory.levels` must be'),
    (study(factors={'tip_load': {'values': [0.1]}}, outputs={'plots': [{'metric': 'rms', 'x': 'tip_load'}]}),
     r'`outputs.plots\[0\].metric` must be one of'),
    (study(factors={'tip_load': {'values': [0.1]}}, outputs={'plots': [{'metric': 'tracking_rms_m', 'x': 'kp'}]}),
     r'`outputs.plots\[0\].x` must name a factor of the study'),
])
def test_malformed_studies_are_refused_naming_the_key(data, match):
    with pytest.raises(StudyError, match=match):
        parse_study(data, 'bad.yaml')


def test_value_errors_surface_when_the_runs_are_resolved():
    bad_type = parse_study(study(factors={'stepper': {'values': [3]}}), 'bad.yaml')
    with pytest.raises(StudyError, match=r"bad.yaml: `stepper` must be like 'rosenbrock2', got 3"):
        resolve(bad_type, bad_type.runs()[0])
    not_numeric = parse_study(study(factors={'controller.mode': {'values': [2.0], 'relative': True}}), 'bad.yaml')
    with pytest.raises(StudyError, match='`factors.controller.mode` is relative but the base value'):
        resolve(not_numeric, not_numeric.runs()[0])
    modules = parse_study(study(factors={'n_modules': {'values': [2]}}), 'bad.yaml')
    with pytest.raises(StudyError, match='is written for n_modules = 1, the run has n_modules = 2'):
        resolve(modules, modules.runs()[0])
    force = parse_study(study(base={'controller.mode': 'force'}), 'bad.yaml')
    with pytest.raises(StudyError, match="`controller.mode` 'force' is not supported by studies"):
        resolve(force, force.runs()[0])
    open_loop = parse_study(study(base={'n_modules': 2, 'scenario': 'two_modules'}), 'bad.yaml')
    with pytest.raises(StudyError, match=r"scenario two_modules.yaml commands the pressures \(open loop\)"):
        resolve(open_loop, open_loop.runs()[0])
    off = parse_study(yaml.safe_load("{run: {duration: 0.1}, base: {n_modules: 2, scenario: two_modules, "
                                     "controller.mode: off}}"), 'ok.yaml')
    assert schedule(resolve(off, off.runs()[0])).pressures is not None  # `off` (YAML false) is the mode 'off'
    refused = parse_study(study(factors={'controller.kp': {'values': [-1.0]}}), 'bad.yaml')
    with pytest.raises(StudyError, match='kp'):
        resolve(refused, refused.runs()[0])


def test_unreadable_and_non_yaml_files_give_one_line(tmp_path: Path):
    with pytest.raises(StudyError, match='cannot read the study file'):
        load_study(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('run: [1, 2\n')
    with pytest.raises(StudyError, match='not valid YAML'):
        load_study(bad)


def test_grid_is_the_full_factorial_in_file_order_with_relative_values_multiplied():
    s = parse_study(study(factors={'youngs_modulus': {'values': [0.8, 1.2], 'relative': True},
                                   'damping_linear': {'range': [0.5, 2.0], 'levels': 3, 'log': True,
                                                      'relative': True, 'also': ['damping_angular']}}), 's.yaml')
    runs = s.runs()
    assert [r.factors['youngs_modulus'] for r in runs] == [0.8] * 3 + [1.2] * 3
    assert np.allclose([r.factors['damping_linear'] for r in runs[:3]], [0.5, 1.0, 2.0])
    inputs = resolve(s, runs[5])
    assert inputs.model['youngs_modulus'] == pytest.approx(1.2 * 205000.0)
    assert inputs.model['damping_linear'] == pytest.approx(2.0 * 0.001)  # both dampings doubled
    assert inputs.model['damping_angular'] == pytest.approx(2.0 * 0.00004)


def test_random_and_latin_hypercube_designs_are_seeded_and_inside_their_ranges():
    factors = {'tip_load': {'range': [0.0, 0.4]}, 'controller.kp': {'range': [1000.0, 8000.0], 'log': True},
               'scenario': {'values': ['circle_load_step', 'planar_s_shape']}}
    for kind in ('random', 'lhs'):
        s = parse_study(study(factors=factors, design={'kind': kind, 'samples': 10, 'seed': 3}), 's.yaml')
        points = [r.factors for r in s.runs()]
        assert points == [r.factors for r in s.runs()]  # the seed fixes the design
        other = parse_study(study(factors=factors, design={'kind': kind, 'samples': 10, 'seed': 4}), 's.yaml')
        assert points != [r.factors for r in other.runs()]
        loads = np.array([p['tip_load'] for p in points])
        assert np.all((loads >= 0.0) & (loads < 0.4))
        assert all(1000.0 <= p['controller.kp'] < 8000.0 for p in points)
        assert {p['scenario'] for p in points} == {'circle_load_step', 'planar_s_shape'}
    lhs = parse_study(study(factors=factors, design={'kind': 'lhs', 'samples': 10, 'seed': 3}), 's.yaml')
    strata = sorted(int(r.factors['tip_load'] / 0.04) for r in lhs.runs())
    assert strata == list(range(10))  # a Latin hypercube: one sample in each tenth of every range


def test_replicates_add_a_seed_column_and_draw_different_noise():
    s = parse_study(study(factors={'driver.noise_std': {'values': [1e-5]}}, design={'replicates': 3}), 's.yaml')
    runs = s.runs()
    assert [r.factors['seed'] for r in runs] == [0, 1, 2]
    seeds = {resolve(s, r).seed for r in runs}
    assert len(seeds) == 3


def test_a_run_key_changes_with_any_input_and_the_seed_not_with_the_backend():
    base = study(factors={'tip_load': {'values': [0.1, 0.2]}})
    s = parse_study(base, 's.yaml')
    first, second = (resolve(s, r) for r in s.runs())
    assert first.key != second.key and first.key == resolve(s, s.runs()[0]).key
    nodes = parse_study({**base, 'run': {'duration': 0.1, 'backend': 'nodes'}}, 's.yaml')
    on_nodes = resolve(nodes, nodes.runs()[0])
    assert on_nodes.key != first.key and on_nodes.seed == first.seed
    longer = parse_study({**base, 'run': {'duration': 0.2}}, 's.yaml')
    assert resolve(longer, longer.runs()[0]).key != first.key


def test_the_schedule_holds_the_scenario_setpoints_and_the_tip_load_changes(tmp_path: Path):
    path = tmp_path / 'steps.yaml'
    path.write_text(yaml.safe_dump({
        'duration': 1.0, 'rate_hz': 50.0,
        'profiles': {'tip_setpoint': [{'type': 'step', 'start': 0.1, 'value': [0.001, 0.0, 0.044]}],
                     'external_wrench': [{'type': 'step', 'start': 0.5, 'value': [0.0, 0.1, 0.0, 0.0, 0.0, 0.0]}]}}))
    s = parse_study({'run': {'scenario': str(path), 'tip_load_start': 0.2},
                     'factors': {'tip_load': {'values': [0.3]}}}, 's.yaml')
    sched = schedule(resolve(s, s.runs()[0]))
    assert sched.n_periods == 250 and sched.period_ns == 4_000_000
    assert sched.setpoints[24] is None and np.allclose(sched.setpoints[25], [0.001, 0.0, 0.044])
    assert [(t, w[:2].tolist()) for t, w in sched.wrench_changes] == [(200_000_000, [0.3, 0.0]),
                                                                      (500_000_000, [0.3, 0.1])]
    assert sched.wrench_period(200_000_000) == 50 and sched.wrench_period(200_000_001) == 51
    assert sched.pressures is None
