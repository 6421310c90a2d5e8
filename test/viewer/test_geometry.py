"""The cockpit's scene arrays (no viser, no ROS): frames, tube, chambers, rings, colours, arrows."""

import numpy as np
import pytest

from flop_ros.model import Manipulator, ModuleParams
from flop_ros.viewer import geometry

STRAIGHT = np.stack([np.zeros(11), np.zeros(11), np.linspace(0.0, 0.05, 11)], axis=1)


def bent_backbone(n_modules: int = 2, n: int = 21) -> np.ndarray:
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules, gravity=(0.0, 0.0, 0.0))
    pressures = np.zeros(3 * n_modules)
    pressures[0], pressures[-2] = 100e3, 60e3
    return robot.solve_static(pressures).backbone(n)


def test_frames_of_a_straight_arm_along_z_are_the_identity():
    np.testing.assert_allclose(geometry.section_frames(STRAIGHT), np.broadcast_to(np.eye(3), (11, 3, 3)), atol=1e-12)


def test_frames_are_orthonormal_with_z_along_the_backbone():
    points = bent_backbone()
    frames = geometry.section_frames(points)
    np.testing.assert_allclose(np.einsum('nji,njk->nik', frames, frames), np.broadcast_to(np.eye(3), frames.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
    chords = np.diff(points, axis=0)
    chords /= np.linalg.norm(chords, axis=1, keepdims=True)
    mid_tangents = frames[1:-1, :, 2]
    assert np.min(np.einsum('ij,ij->i', mid_tangents, chords[1:])) > 0.99


def test_every_tube_vertex_lies_at_the_radius_around_its_backbone_point():
    points = bent_backbone()
    vertices, faces = geometry.tube_mesh(points, 0.0125, sides=12)
    assert vertices.shape == (21 * 12, 3) and faces.shape == (2 * 20 * 12, 3)
    assert faces.max() == len(vertices) - 1
    offsets = vertices.reshape(21, 12, 3) - points[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(offsets, axis=2), 0.0125, rtol=1e-12)
    tangents = geometry.section_frames(points)[:, :, 2]
    np.testing.assert_allclose(np.einsum('nsc,nc->ns', offsets, tangents), 0.0, atol=1e-12)


def test_chamber_one_of_an_unbent_module_runs_along_local_x_and_is_input_zero():
    segments, inputs = geometry.chamber_lines(STRAIGHT, 1, 0.0075)
    first = segments[inputs == 0]
    np.testing.assert_allclose(first[:, :, 0], 0.0075)
    np.testing.assert_allclose(first[:, :, 1], 0.0, atol=1e-15)
    assert sorted(set(inputs.tolist())) == [0, 1, 2]
    second = segments[inputs == 1]
    np.testing.assert_allclose(np.arctan2(second[0, 0, 1], second[0, 0, 0]), np.deg2rad(120.0))


def test_two_modules_have_three_rings_centred_at_base_junction_and_tip():
    points = bent_backbone(2, 21)
    loops = geometry.rings(points, 2, 0.013, sides=8)
    assert loops.shape == (3 * 8, 2, 3)
    centres = loops[:, 0, :].reshape(3, 8, 3).mean(axis=1)
    np.testing.assert_allclose(centres, points[[0, 10, 20]], atol=1e-12)


@pytest.mark.parametrize(('pressure', 'colour'), [
    (0.0, geometry.LOW_COLOR), (75e3, 0.5 * (geometry.LOW_COLOR + geometry.HIGH_COLOR)),
    (150e3, geometry.HIGH_COLOR), (400e3, geometry.HIGH_COLOR), (-5.0, geometry.LOW_COLOR)])
def test_pressure_colours_run_from_blue_to_red(pressure, colour):
    np.testing.assert_allclose(geometry.pressure_colors(np.array([pressure]), 150e3)[0], colour)


def test_an_arrow_points_from_the_tip_along_the_force():
    segments = geometry.arrow(np.array([0.0, 0.0, 0.05]), np.array([1.0, 0.0, 0.0]), 0.02)
    np.testing.assert_allclose(segments[0], [[0.0, 0.0, 0.05], [0.02, 0.0, 0.05]])
    assert np.all(segments[1:, 1, 0] < 0.02)  # the barbs go back from the end
    assert np.all(geometry.arrow(np.zeros(3), np.zeros(3), 0.02) == 0.0)


@pytest.mark.parametrize('bad', [np.zeros((1, 3)), np.zeros((4, 2)), np.array([[0.0, 0.0, 0.0], [np.nan, 0, 0]])])
def test_a_bad_backbone_raises_naming_it(bad):
    with pytest.raises(ValueError, match='`backbone`'):
        geometry.tube_mesh(bad, 0.01)
