"""Fixtures for tests against real nodes (see ros_helpers.py).

The session runs on a ROS domain of its own (`claim_domain`: the first of 60-99 whose lock file no other
test run on this machine holds, so concurrent runs never share one; FLOP_TEST_ROS_DOMAIN_ID forces one)
with discovery on loopback and the shipped Fast DDS profile. The suite's
model is compiled once before the first test (`warm_model`): on a cold numba cache (a clean clone,
~2 min) that work would otherwise land inside a test's bounded wait.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from flop_ros.nodes.common import ModelConfig
from test.integration.ros_helpers import BIN, Launcher, RosSession, claim_domain

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(scope='session', autouse=True)
def ros_environment() -> Iterator[None]:
    """Loopback discovery, an isolated domain, the fast-discovery profile; stale shared memory cleaned once."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    forced = os.environ.get('FLOP_TEST_ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = forced if forced else str(claim_domain())
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(CONFIG / 'fastdds_localhost.xml'))
    fastdds = shutil.which('fastdds', path=str(BIN))
    if fastdds is not None:  # killed processes leave /dev/shm segments; `clean` removes only unused ones
        subprocess.run([fastdds, 'shm', 'clean'], capture_output=True, timeout=30, check=False)
    yield


@pytest.fixture(scope='session', autouse=True)
def warm_model() -> None:
    """Compile (or load from the numba cache) what a driver runs: the default form's rest state, steps, tip frame."""
    config = ModelConfig.from_mapping({})
    dyn = config.dynamics()
    rest = dyn.equilibrium(np.zeros(config.n_inputs))
    dyn.reset(rest.q)
    dyn.step(1e-3, np.zeros(config.n_inputs))
    dyn.step(1e-3, np.zeros(config.n_inputs), np.array([0.1, 0.0, 0.0]), np.zeros(3))
    assert dyn.status == 'running' and dyn.tip_orientation.shape == (4,)


@pytest.fixture
def ros() -> Iterator[RosSession]:
    """A fresh rclpy context with a spinning SingleThreadedExecutor; closed (nodes destroyed) after the test."""
    session = RosSession()
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def launcher(tmp_path: Path) -> Iterator[Launcher]:
    """Starts console scripts; anything still running at the end is stopped (SIGINT, SIGKILL after 5 s)."""
    launch = Launcher(tmp_path)
    try:
        yield launch
    finally:
        launch.stop_all()
