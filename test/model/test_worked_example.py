import numpy as np
import pytest

from flop_ros.model import Manipulator, ModuleParams


@pytest.mark.parametrize('method', ['ritz', 'ritz_galerkin', 'cosserat', 'constant_curvature'])
def test_design_worked_example(method):
    """DESIGN.md section 2: 100 kPa on input 1, gravity and softening off."""
    robot = Manipulator([ModuleParams.stiff_flop()], gravity=(0, 0, 0), stretch_softening=False)
    eq = robot.solve_static([1e5, 0.0, 0.0], method=method)
    assert eq.converged
    np.testing.assert_allclose(eq.tip_position * 1e3, [-5.608, 0.0, 44.896], atol=5e-4)
