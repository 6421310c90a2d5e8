"""Plots of sampled designs: continuous factor values are binned so runs group into points and cells."""

from __future__ import annotations

from flop_ros.sweep.results import BINS, binned


def test_sampled_values_are_binned_and_grid_levels_are_kept():
    sampled = [0.4 * i / 99 for i in range(100)]
    centres = binned(sampled)
    assert len(set(centres)) == BINS and min(centres) > 0.0 and max(centres) < 0.4
    assert all(abs(c - v) <= 0.4 / BINS / 2 + 1e-12 for c, v in zip(centres, sampled, strict=True))
    assert binned([0.8, 1.0, 1.2, 1.0]) == [0.8, 1.0, 1.2, 1.0]
    assert binned(['circle_short', 'planar_s_shape']) == ['circle_short', 'planar_s_shape']
