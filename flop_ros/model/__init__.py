"""The STIFF-FLOP reduced-order model: plain numpy/scipy/numba, no ROS."""

from flop_ros.model import _cache  # noqa: F401  (first: numba's cache directory, before any kernel is decorated)
from flop_ros.model.contact import ContactPlane
from flop_ros.model.dynamics import DynamicsError, RitzDynamics, RitzSystem, Trajectory
from flop_ros.model.errors import ConfigError, FlopError, StaticSolveError
from flop_ros.model.manipulator import STATIC_METHODS, Manipulator
from flop_ros.model.params import ModuleParams
from flop_ros.model.statics import Equilibrium

__all__ = ['STATIC_METHODS', 'ConfigError', 'ContactPlane', 'DynamicsError', 'Equilibrium', 'FlopError', 'Manipulator',
           'ModuleParams', 'RitzDynamics', 'RitzSystem', 'StaticSolveError', 'Trajectory']
