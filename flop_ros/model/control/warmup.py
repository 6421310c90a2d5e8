"""Compile the control kernels (`_kernels`) for the default configurations into numba's cache.

`compile_control_kernels()` builds a `TipController` and a `ForceObserver` for each default
configuration (one module and two modules positions-only with 3 points, one module sheared with 5
points) and runs one tick of each, which compiles (or loads from the cache) that kind's
`tip_tick_*` and `observer_tick_*` and everything they call; `bounded_task_solve` and `bounded_lsq` are ticked once too.
"""

from __future__ import annotations

import time

import numpy as np

from flop_ros.model.control.bounded import bounded_lsq, bounded_task_solve
from flop_ros.model.control.observer import ForceObserver
from flop_ros.model.control.tip import TipController
from flop_ros.model.manipulator import Manipulator
from flop_ros.model.params import ModuleParams

#: (modules, points per module, shear) of the configurations the nodes use by default
DEFAULT_CONFIGURATIONS: tuple[tuple[int, int, bool], ...] = ((1, 3, False), (2, 3, False), (1, 5, True))


def compile_control_kernels(configurations: tuple[tuple[int, int, bool], ...] = DEFAULT_CONFIGURATIONS) -> float:
    """Tick a controller and an observer of each configuration once; returns the wall time it took [s]."""
    start = time.perf_counter()
    for n_modules, points, shear in configurations:
        robot = Manipulator([ModuleParams.stiff_flop()] * n_modules)
        ctl = TipController(robot, points_per_module=points, shear=shear)
        q = ctl.system.straight_q()
        ctl.update(0.0, q, np.zeros_like(q), q[ctl.system.tip_slice])
        obs = ForceObserver(robot, points_per_module=points, shear=shear)
        obs.update(0.0, obs.q_hat[obs.tip], np.zeros(3 * n_modules))
    eye = np.eye(3)
    bounded_lsq(eye, np.ones(3), np.zeros(3), np.full(3, 0.5))
    bounded_task_solve(eye, np.zeros(3), eye, eye, np.ones(3), np.zeros(3), np.ones(3))
    return time.perf_counter() - start
