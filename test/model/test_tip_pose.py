"""The compiled tip pose (frame and quaternion from the module tips) against the frame of the EOM kernels."""

import numpy as np
import pytest

from flop_ros.model import Manipulator, ModuleParams, RitzDynamics, _packed
from flop_ros.model import _shear_kernels as _s
from flop_ros.model.kinematics import orthonormalize, quaternion_from_matrix
from test.model.oracles import near_state


def reference_frame(system, q):
    """The tip frame as computed before the tip kernels: the whole sheared EOM, or shortest arcs in numpy."""
    if system.shear:
        n = system.n_q
        out = np.empty(11)
        arrays = _packed.sheared_arrays(system.model, system.n_modules, system.weights.shape[1], n)
        status = _s.eom(q, np.zeros(n), np.zeros(6 + 3 * system.n_modules), *arrays, system.softening, system.law,
                        True, np.empty((n, n)), np.empty(n), np.empty((n, n)), np.empty((0, 0, 6)), out)
        assert status == 0
        return out[2:].reshape(3, 3)
    rot = np.eye(3)
    for k in range(system.n_modules):
        a = system.tip_d1[k] @ q
        w = rot.T @ (a / np.linalg.norm(a))
        opc = 1.0 + w[2]
        rot = rot @ np.array([[1.0 - w[0] ** 2 / opc, -w[0] * w[1] / opc, w[0]],
                              [-w[0] * w[1] / opc, 1.0 - w[1] ** 2 / opc, w[1]], [-w[0], -w[1], w[2]]])
    return rot


@pytest.mark.parametrize(('n_modules', 'points', 'shear'), [(1, 3, False), (2, 5, False), (1, 3, True),
                                                            (2, 5, True)])
def test_tip_pose_matches_the_eom_frame_and_the_svd_quaternion(n_modules, points, shear):
    robot = Manipulator([ModuleParams.stiff_flop()] * n_modules, stretch_softening=False)
    dyn = RitzDynamics(robot, points, shear=shear)
    rng = np.random.default_rng(n_modules + points)  # no softening: the EOM (the reference) defined everywhere
    for scale in (3e-4, 3e-3, 1e-2):  # up to strongly bent (and, sheared, twisted) states
        q = near_state(dyn.system, rng, scale=scale, extra_scale=0.2 if shear else None)
        frame = reference_frame(dyn.system, q)
        np.testing.assert_allclose(dyn.system.tip_frame(q), frame, rtol=0.0, atol=1e-12)
        dyn.reset(q)
        np.testing.assert_allclose(dyn.tip_orientation, quaternion_from_matrix(orthonormalize(frame)), rtol=0.0,
                                   atol=1e-12)


def test_quaternion_of_a_non_orthonormal_matrix_is_that_of_its_nearest_rotation():
    np.testing.assert_allclose(quaternion_from_matrix(np.eye(3)), [0.0, 0.0, 0.0, 1.0])
    skewed = np.array([[1.0, 0.05, 0.0], [0.0, 1.1, 0.0], [0.02, 0.0, 0.9]])
    np.testing.assert_allclose(quaternion_from_matrix(skewed),
                               quaternion_from_matrix(orthonormalize(skewed)), atol=1e-15)
