"""package.xml resolves with rosdep on a stock Jazzy machine, and declares what the code imports.

The valid keys are a snapshot of rosdistro (test/data/rosdep_keys_jazzy.txt, its commit in the header;
refresh with `.ci/rosdep_snapshot GIT_DIR`), so no test needs the network. IMPORT_KEYS maps every
third-party top-level import of flop_ros/ and msg_bridges/ to the key that provides it.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SNAPSHOT = ROOT / 'test' / 'data' / 'rosdep_keys_jazzy.txt'
PACKAGES = ('flop_ros', 'msg_bridges')
DEPEND_TAGS = ('depend', 'exec_depend', 'build_depend', 'build_export_depend', 'test_depend', 'buildtool_depend')

#: import name -> the rosdep key that installs it; None: rosdistro has no key for it (pip only; it must stay
#: an optional extra of setup.py, and package.xml cannot declare it)
IMPORT_KEYS: dict[str, str | None] = {
    'rclpy': 'rclpy',
    'builtin_interfaces': 'builtin_interfaces',
    'rcl_interfaces': 'rcl_interfaces',
    'lifecycle_msgs': 'lifecycle_msgs',
    'std_msgs': 'std_msgs',
    'geometry_msgs': 'geometry_msgs',
    'sensor_msgs': 'sensor_msgs',
    'nav_msgs': 'nav_msgs',
    'std_srvs': 'std_srvs',
    'visualization_msgs': 'visualization_msgs',
    'diagnostic_msgs': 'diagnostic_msgs',
    'rosgraph_msgs': 'rosgraph_msgs',
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'numba': 'python3-numba',
    'matplotlib': 'python3-matplotlib',
    'yaml': 'python3-yaml',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'mcap-ros2-support',  # the pip package mcap-ros2-support requires mcap
    'lz4': 'mcap-ros2-support',  # mcap requires lz4 and zstandard (its chunk compressions)
    'zstandard': 'mcap-ros2-support',
    'pytest': 'python3-pytest',  # flop_ros.testing is a pytest plugin shipped in the package
    # no key in rosdistro (checked at the snapshot's commit): pip-only extras
    'dask': None,
    'distributed': None,
    'pyarrow': None,
    'viser': None,
    'foxglove': None,  # the foxglove-sdk pip package
}


def valid_keys() -> set[str]:
    return {line.strip() for line in SNAPSHOT.read_text().splitlines() if line.strip() and not line.startswith('#')}


def declared(tags: tuple[str, ...] = DEPEND_TAGS) -> dict[str, str]:
    """{key: tag} of package.xml's dependencies."""
    root = ET.parse(ROOT / 'package.xml').getroot()
    return {element.text.strip(): element.tag for tag in tags for element in root.iter(tag) if element.text}


def third_party_imports() -> dict[str, str]:
    """{top-level module: a file importing it} for every import of the shipped packages outside the stdlib."""
    found: dict[str, str] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob('*.py')):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split('.')[0]
                    if top not in sys.stdlib_module_names and top not in PACKAGES:
                        found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_the_snapshot_names_its_rosdistro_commit_and_holds_known_keys():
    header = SNAPSHOT.read_text().splitlines()[0]
    assert header.startswith('# rosdep keys valid for ROS 2 Jazzy: github.com/ros/rosdistro at ')
    assert len(header.split(' at ')[1]) == 40
    assert {'rclpy', 'python3-numpy', 'python3-rosbags-pip', 'mcap-ros2-support'} <= valid_keys()
    assert 'python3-mcap' not in valid_keys() and 'python3-lz4' not in valid_keys()


@pytest.mark.parametrize('key', sorted(declared()))
def test_every_package_xml_key_is_valid_for_jazzy(key):
    assert key in valid_keys(), f'package.xml: rosdep key {key!r} is not in rosdistro for Jazzy ({SNAPSHOT.name})'


def test_the_mapping_table_uses_valid_keys():
    bad = {name: key for name, key in IMPORT_KEYS.items() if key is not None and key not in valid_keys()}
    assert not bad, f'IMPORT_KEYS maps to keys rosdistro does not know: {bad}'


def test_every_third_party_import_is_declared():
    imports = third_party_imports()
    unmapped = {name: path for name, path in imports.items() if name not in IMPORT_KEYS}
    assert not unmapped, f'add these imports to IMPORT_KEYS (and their key to package.xml): {unmapped}'
    runtime = declared(('depend', 'exec_depend'))
    missing = {name: IMPORT_KEYS[name] for name in imports if IMPORT_KEYS[name] not in (None, *runtime)}
    assert not missing, f'package.xml lacks <exec_depend> for imports {missing}'


def test_every_runtime_dependency_is_imported():
    used = {IMPORT_KEYS[name] for name in third_party_imports()}
    unused = sorted(set(declared(('depend', 'exec_depend'))) - used)
    assert not unused, f'package.xml declares {unused} but nothing in {PACKAGES} imports them'


def test_the_scan_finds_top_level_and_lazy_imports():
    imports = third_party_imports()
    assert {'rclpy', 'numpy', 'numba', 'rosbags', 'mcap', 'std_msgs'} <= set(imports)
    assert imports['pytest'] == 'flop_ros/testing/plugin.py'  # imported at its top; rclpy there only inside fixtures
