"""flop_warmup: compile the numba kernels of the default configurations into the cache, ahead of a first start.

A fresh install (or an edit of the model sources) leaves numba's cache empty, and the first process
to use a kernel compiles it (tens of seconds). `make venv` runs this once, so that `make test`,
`make demo` and the nodes start warm; run it yourself after installing by other means (colcon, pip).
The cache is the one flop_ros chooses (`flop_ros.model._cache`: NUMBA_CACHE_DIR if set, else a
directory under the user cache dir keyed by the model sources).

Each entry of WARMUPS builds one default configuration and exercises it once, which compiles (or
loads) every kernel it uses; a new compiled component is warmed by adding one entry there. The
entries run in parallel processes (numba's cache is safe for that), --jobs of them at a time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from flop_ros.model import STATIC_METHODS, Manipulator, ModuleParams, RitzDynamics, _cache
from flop_ros.model.control import compile_control_kernels


def _robot() -> Manipulator:
    return Manipulator([ModuleParams.stiff_flop()])


def _dynamics(shear: bool) -> None:
    """The driver's stepper (ROS2), its start (equilibrium) and the controllers' input matrices, one kind."""
    dyn = RitzDynamics(_robot(), shear=shear)
    dyn.reset(dyn.equilibrium(np.zeros(3)).q)
    dyn.step(1e-3, np.zeros(3))
    dyn.system.force_and_inputs(dyn.q, dyn.v)


def positions_only_dynamics() -> None:
    """RitzDynamics(robot) (the paper's positions-only form)."""
    _dynamics(shear=False)


def sheared_dynamics() -> None:
    """RitzDynamics(robot, shear=True)."""
    _dynamics(shear=True)


def statics() -> None:
    """Manipulator.solve_static with every method (the demo's)."""
    robot = _robot()
    for method in STATIC_METHODS:
        robot.solve_static([30e3, 0.0, 0.0], method=method)  # type: ignore[arg-type]


def control() -> None:
    """TipController and ForceObserver ticks on both forms (the controller and observer nodes)."""
    compile_control_kernels(((1, 3, False), (1, 3, True)))


#: (name, what it compiles); add an entry for every new compiled component
WARMUPS: dict[str, Callable[[], None]] = {
    'positions_only_dynamics': positions_only_dynamics,
    'sheared_dynamics': sheared_dynamics,
    'statics': statics,
    'control': control,
}


def _run(name: str) -> tuple[str, float]:
    t0 = time.perf_counter()
    WARMUPS[name]()
    return name, time.perf_counter() - t0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of `flop_warmup`; returns the exit status."""
    parser = argparse.ArgumentParser(prog='flop_warmup', description=__doc__.split('\n\n')[0])
    parser.add_argument('names', nargs='*', choices=[[], *WARMUPS], metavar='NAME',
                        help=f'what to warm (default: all of {", ".join(WARMUPS)})')
    parser.add_argument('--jobs', type=int, default=min(len(WARMUPS), os.cpu_count() or 1),
                        help='parallel processes (default: one per core, at most one per entry)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    names = args.names or list(WARMUPS)
    print(f'flop_warmup: compiling {", ".join(names)} into {_cache.CACHE_DIR}', flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, seconds in pool.map(_run, names):
            print(f'  {name}: {seconds:.1f} s', flush=True)
    print(f'flop_warmup: done in {time.perf_counter() - t0:.1f} s', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
