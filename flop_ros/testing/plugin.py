"""The pytest plugin `flop_ros` (entry point `pytest11`): fixtures for testing nodes against the emulated arm.

Installed with flop_ros, so `pytest --fixtures` lists them in any project:

- `ros_environment` (session): loopback discovery, a ROS domain of the run's own (`claim_domain`;
  FLOP_TEST_ROS_DOMAIN_ID forces one), the shipped fast-discovery Fast DDS profile.
- `warm_model` (session): the driver's model compiled (or loaded from the numba cache) once, before a
  test's bounded waits start.
- `ros`: a RosSession, a private rclpy context with a spinning executor (nodes, collectors, service
  calls, parameters); closed after the test.
- `launcher`: a Launcher of the suite's console scripts as processes, stopped at teardown.
- `flop_nodes`: builds any set of the suite's nodes in the test's process (lockstep, sim or real time,
  parameters as keyword arguments).
- `lockstep_driver`: a lockstep driver in process that a lockstep-unaware controller of the user's
  drives through a LockstepRelay, deterministically.

Nothing here imports rclpy until a fixture is used, so the plugin costs nothing in other test runs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from rclpy.node import Node

    from flop_ros.testing.processes import Launcher
    from flop_ros.testing.ros import RosSession
    from flop_ros.testing.suite import LockstepRelay


@pytest.fixture(scope='session')
def ros_environment() -> Iterator[None]:
    """Loopback discovery, an isolated ROS domain, the fast-discovery profile; stale shared memory cleaned once."""
    from flop_ros.nodes.common import find_config
    from flop_ros.testing.processes import BIN
    from flop_ros.testing.ros import claim_domain

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    forced = os.environ.get('FLOP_TEST_ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = forced if forced else str(claim_domain())
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(find_config('fastdds_localhost.xml')))
    fastdds = shutil.which('fastdds', path=str(BIN))
    if fastdds is not None:  # killed processes leave /dev/shm segments; `clean` removes only unused ones
        subprocess.run([fastdds, 'shm', 'clean'], capture_output=True, timeout=30, check=False)
    yield


@pytest.fixture(scope='session')
def warm_model() -> None:
    """Compile (or load from the numba cache) what a driver runs: the default form's rest state, steps, tip frame."""
    import numpy as np

    from flop_ros.nodes.common import ModelConfig

    config = ModelConfig.from_mapping({})
    dyn = config.dynamics()
    dyn.reset(dyn.equilibrium(np.zeros(config.n_inputs)).q)
    dyn.step(1e-3, np.zeros(config.n_inputs))
    dyn.step(1e-3, np.zeros(config.n_inputs), np.array([0.1, 0.0, 0.0]), np.zeros(3))
    if dyn.status != 'running' or dyn.tip_orientation.shape != (4,):
        msg = f'the model does not step: {dyn.status} {dyn.message}'
        raise RuntimeError(msg)


@pytest.fixture
def ros(ros_environment: None) -> Iterator[RosSession]:
    """A fresh rclpy context with a spinning SingleThreadedExecutor; closed (nodes destroyed) after the test."""
    from flop_ros.testing.ros import RosSession

    session = RosSession()
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def launcher(ros_environment: None, tmp_path: Path) -> Iterator[Launcher]:
    """Starts console scripts; anything still running at the end is stopped (SIGINT, SIGKILL after 5 s)."""
    from flop_ros.testing.processes import Launcher

    launch = Launcher(tmp_path)
    try:
        yield launch
    finally:
        launch.stop_all()


@pytest.fixture
def flop_nodes(ros: RosSession, warm_model: None) -> Callable[..., dict[str, Node]]:
    """Build the suite's nodes in this process on the `ros` session: {name: node} (flop_ros.testing.build_nodes).

    `flop_nodes('stiff_flop_driver', 'flop_controller', time='lockstep', rate_hz=100.0)`
    """
    from flop_ros.testing.suite import build_nodes

    def build(*names: str, **kwargs: Any) -> dict[str, Node]:
        return build_nodes(ros, names, **kwargs)
    return build


@pytest.fixture
def lockstep_driver(ros: RosSession, warm_model: None) -> Callable[..., LockstepRelay]:
    """Start a lockstep driver in process that your controller drives: a LockstepRelay.

    `lockstep_driver(rate_hz=100.0)`: the relay answers each period with the first `pressure_command` after
    its `state` (`.driver`, `.answered`, `.wait_periods(n)`).
    """
    from flop_ros.testing.suite import LockstepRelay

    def start(**params: Any) -> LockstepRelay:
        return LockstepRelay.start(ros, **params)
    return start
