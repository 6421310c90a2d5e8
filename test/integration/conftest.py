"""The project's integration tests use the flop_ros pytest plugin (flop_ros.testing.plugin): `ros`,
`launcher`, `flop_nodes`, `lockstep_driver`. Only what is particular to this test tree is here.

Every test of this directory runs on the session's own ROS domain (`ros_environment`, also for tests
that start processes without the fixtures), with the model compiled before the first test
(`warm_model`: on a cold numba cache, a clean clone, ~2 min that would otherwise land inside a
test's bounded wait).
"""

from __future__ import annotations

from pathlib import Path

import pytest

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(autouse=True)
def suite_session(ros_environment: None, warm_model: None) -> None:
    """The isolated domain and the warm model, for every test here."""
