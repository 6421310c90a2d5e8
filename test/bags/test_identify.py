"""flop_identify recovers known parameters from a synthetic bag made by the model."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from flop_ros.bags import identify
from flop_ros.bags.analyze import load_run
from flop_ros.bags.synthetic import (
    KELVIN_VOIGT_PLANT_FACTORS,
    PLANT_FACTORS,
    identification_plant_bag,
    write_suite_bag,
)
from flop_ros.model import ModuleParams
from test.bags.known_run import known_recording

NOMINAL = ModuleParams.stiff_flop()
TRUE_FACTORS = PLANT_FACTORS
TOLERANCE = 0.05  # the target: each parameter within 5 %


@pytest.fixture(scope='module')
def plant_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The model with E +10 %, A_p -5 %, damping +30 % on the identification staircase, 20 um tip noise."""
    return identification_plant_bag(tmp_path_factory.mktemp('bags') / 'plant')


@pytest.fixture(scope='module')
def kelvin_voigt_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same plant with the suite's Kelvin-Voigt damping, its retardation time +30 %."""
    return identification_plant_bag(tmp_path_factory.mktemp('bags') / 'kv', KELVIN_VOIGT_PLANT_FACTORS)


def fit(bag: Path, names: list[str], damping: str = 'lumped') -> identify.Fit:
    run = load_run(bag)
    form = dataclasses.replace(identify.infer_form(run, 3), damping=damping)
    return identify.identify(identify.extract(run), names, NOMINAL, form)


def assert_recovered(result: identify.Fit, factors: dict[str, float] = TRUE_FACTORS) -> None:
    for name in result.names:
        truth = result.nominal[name] * factors[name]
        assert result.value[name] == pytest.approx(truth, rel=TOLERANCE), name


def test_dynamic_segments_recover_the_retardation_time(kelvin_voigt_bag: Path) -> None:
    result = fit(kelvin_voigt_bag, ['E', 'pressure_area', 'retardation_time'], damping='kelvin_voigt')
    assert result.n_segments > 5
    assert_recovered(result, KELVIN_VOIGT_PLANT_FACTORS)


def test_a_damping_parameter_of_another_law_is_refused(kelvin_voigt_bag: Path) -> None:
    with pytest.raises(identify.IdentificationError, match='--damping lumped'):
        fit(kelvin_voigt_bag, ['damping'], damping='kelvin_voigt')


def test_static_points_recover_youngs_modulus_and_pressure_area(plant_bag: Path) -> None:
    result = fit(plant_bag, ['E', 'pressure_area'])
    assert result.n_static == 10 and result.n_segments == 0
    assert_recovered(result)
    assert result.static_rms < 5e-5  # noise level: 20 um per axis, averaged over each rest window


def test_dynamic_segments_recover_damping_with_the_stiffness(plant_bag: Path) -> None:
    result = fit(plant_bag, ['E', 'pressure_area', 'damping'])
    assert result.n_segments > 5
    assert_recovered(result)
    assert all(ci > 0 and np.isfinite(ci) for ci in result.ci95.values())


def test_cli_reports_the_fit_and_writes_json(plant_bag: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'fit.json'
    code = identify.main([str(plant_bag), '--params', 'youngs_modulus,A_p', '--json', str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert 'E ' in text and 'pressure_area' in text and 'correlation' in text
    saved = json.loads(out.read_text())
    assert saved['value']['E'] == pytest.approx(NOMINAL.youngs_modulus * TRUE_FACTORS['E'], rel=TOLERANCE)


def test_a_run_without_rest_has_no_static_point(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = known_recording(2.0)  # the tip circles at 4 mm/s while the pressures hold: never at rest
    bag = write_suite_bag(tmp_path / 'moving', rec)
    code = identify.main([str(bag), '--params', 'E'])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith('flop_identify: error: no static point')


def test_unknown_parameter_is_a_usage_error(plant_bag: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        identify.main([str(plant_bag), '--params', 'E,stiffness'])
    assert exc.value.code == 2
