"""The shipped sample bags (bags/, recorded by the suite itself) analyse and identify as the run was made.

bags/pressure_staircase: stiff_flop_driver (Table I parameters, sim time, lockstep, 20 um tip noise)
driven through the identification staircase by bags/record_pressure_staircase.py, recorded by
flop_recorder (zstd).
"""

import json
from pathlib import Path

import pytest

from flop_ros.bags import identify
from flop_ros.bags.analyze import analyze, load_run

STAIRCASE = Path(__file__).resolve().parents[2] / 'bags' / 'pressure_staircase'


def test_the_staircase_sample_is_a_complete_lockstep_run_within_the_pressure_bounds():
    metrics = analyze(load_run(STAIRCASE))
    assert metrics['complete'] and not metrics['warnings']
    assert metrics['topics']['/tip_pose']['rate_sim_hz'] == pytest.approx(250.0, rel=1e-3)
    assert metrics['timing']['missed_periods'] == 0 and metrics['timing']['rejected_commands'] == 0
    applied = metrics['pressure']['applied_pressure']
    assert applied['max_pa'] == pytest.approx([60e3, 42e3, 48e3], rel=1e-6)  # the staircase's highest levels
    assert applied['min_pa'] == [0.0, 0.0, 0.0] and applied['out_of_bounds'] == 0


def test_identification_on_the_staircase_sample_finds_the_drivers_parameters(tmp_path):
    out = tmp_path / 'fit.json'
    assert identify.main([str(STAIRCASE), '--params', 'E,pressure_area', '--json', str(out)]) == 0
    fit = json.loads(out.read_text())
    assert fit['n_static'] == 10
    for name in ('E', 'pressure_area'):  # the driver ran the nominal (Table I) values
        assert fit['value'][name] == pytest.approx(fit['nominal'][name], rel=0.02), name
