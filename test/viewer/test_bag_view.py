"""flop_view: a bag read into the cockpit without ROS, shown at a time, played, refused when unreadable."""

from pathlib import Path

import numpy as np
import pytest

from flop_ros.viewer.bag_view import BagPlayer, BagView, load_recording, main
from flop_ros.viewer.state import Telemetry

BAGS = Path(__file__).resolve().parents[2] / 'bags'


@pytest.fixture(scope='module')
def demo():
    return load_recording(BAGS / 'demo_circle')


def test_the_demo_bag_shows_each_topic_as_last_stamped_at_or_before_the_time(demo):
    assert set(demo.series) == {'tip', 'setpoint', 'pressures', 'applied_force', 'estimated_force'}
    assert demo.n_modules == 1 and demo.end - demo.start > 10.0 and demo.equilibrium is not None
    telemetry = Telemetry(window=2.0)
    t = demo.start + 7.3
    BagPlayer(demo, telemetry).show(t)
    snap = telemetry.snapshot()
    tip = demo.series['tip']
    i = int(np.searchsorted(tip.t, t, side='right')) - 1
    np.testing.assert_array_equal(snap.tip, tip.values[i])
    assert tip.t[i] <= t < tip.t[i + 1]
    times, _ = telemetry.plot_arrays('tip', 3)
    assert times[-1] == tip.t[i] and times[0] >= t - 2.0
    assert any(name.startswith('stiff_flop_driver') for name in snap.diagnostics)


def test_without_a_recorded_backbone_the_arm_is_the_equilibrium_of_the_applied_inputs(demo):
    telemetry = Telemetry()
    BagPlayer(demo, telemetry).show(demo.start + 12.0)
    snap = telemetry.snapshot()
    assert 'equilibrium' in snap.backbone_source and snap.backbone.shape == (21, 3)
    # the recorded arm moves slowly: its tip stays within 0.1 mm of the equilibrium of its inputs
    assert np.linalg.norm(snap.backbone[-1] - snap.tip) < 1e-4


def test_a_recorded_backbone_is_shown_as_recorded():
    recording = load_recording(BAGS / 'pressure_staircase')
    assert recording.backbones is not None
    telemetry = Telemetry()
    t = recording.start + 0.5 * (recording.end - recording.start)
    BagPlayer(recording, telemetry).show(t)
    snap = telemetry.snapshot()
    np.testing.assert_array_equal(snap.backbone.reshape(-1), recording.backbones.at(t))
    assert snap.backbone_source == 'backbone (recorded)'


def test_playing_advances_the_time_slider_by_the_speed_and_renders(demo):
    view = BagView(demo, port=0, speed=2.0)
    try:
        view.step(0.25)
        view.step(0.25)
        assert view.time.value == pytest.approx(1.0)
        assert view.cockpit.frames == 2 and len(view.cockpit._tube_handles) == 1
        view.playing.value = False
        view.step(0.25)
        assert view.time.value == pytest.approx(1.0)
    finally:
        view.stop()


def test_an_unreadable_bag_is_one_line_and_exit_code_2(tmp_path, capsys):
    assert main([str(tmp_path / 'missing')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('flop_view: ') and 'no such bag' in err and '\n' not in err
