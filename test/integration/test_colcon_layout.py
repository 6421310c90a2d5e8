"""The ament_python layout: `colcon build` (colcon from PyPI, pinned in requirements-colcon.txt) gives what
`ros2 run` needs, and an installed executable starts and publishes (package.xml's keys and declared imports:
test/test_package_xml.py)."""

import configparser
import hashlib
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import PointStamped

REPO = Path(__file__).resolve().parents[2]
PACKAGE_PATHS = ('setup.py', 'setup.cfg', 'package.xml', 'resource', 'flop_ros', 'msg_bridges', 'config')
COLCON_VENV = REPO / '.venv' / 'colcon'


def colcon() -> Path:
    """colcon in a venv of its own (colcon-core needs setuptools < 80), made once per requirements file."""
    requirements = REPO / 'requirements-colcon.txt'
    digest = hashlib.sha1(requirements.read_bytes()).hexdigest()
    stamp = COLCON_VENV / '.installed'
    if not stamp.is_file() or stamp.read_text() != digest:
        shutil.rmtree(COLCON_VENV, ignore_errors=True)
        subprocess.run([sys.executable, '-m', 'venv', str(COLCON_VENV)], check=True, timeout=120)
        subprocess.run([str(COLCON_VENV / 'bin' / 'python'), '-m', 'pip', 'install', '-q', '-r', str(requirements)],
                       check=True, timeout=600, capture_output=True)
        stamp.write_text(digest)
    return COLCON_VENV / 'bin' / 'colcon'


@pytest.fixture(scope='module')
def install(tmp_path_factory) -> Path:
    workspace = tmp_path_factory.mktemp('colcon_ws')
    source = workspace / 'src' / 'flop_ros'
    for name in PACKAGE_PATHS:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns('__pycache__', '*.egg-info'))
        else:
            source.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
    done = subprocess.run([str(colcon()), 'build', '--base-paths', 'src', '--build-base', 'build',
                           '--install-base', 'install'], cwd=workspace, capture_output=True, text=True, timeout=600,
                          check=False)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return workspace / 'install' / 'flop_ros'


def site_packages(install: Path) -> Path:
    return next((install / 'lib').glob('python3*/site-packages'))


def test_colcon_installs_every_executable_the_index_marker_and_the_share_files(install):
    entry_points = configparser.ConfigParser()
    entry_points.read(next(site_packages(install).glob('flop_ros*info/entry_points.txt')))
    scripts = list(entry_points['console_scripts'])  # not the pytest11 plugin, which is no executable
    assert 'flop_static_solver' in scripts and 'flop_bringup' in scripts
    assert entry_points['pytest11']['flop_ros'] == 'flop_ros.testing.plugin'
    for exe in scripts:
        path = install / 'lib' / 'flop_ros' / exe
        assert path.is_file() and os.access(path, os.X_OK), f'lib/flop_ros/{exe} missing'
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'flop_ros').is_file()
    assert (install / 'share' / 'flop_ros' / 'package.xml').is_file()
    shipped = {p.relative_to(REPO) for p in (REPO / 'config').rglob('*') if p.is_file()}
    installed = {p.relative_to(install / 'share' / 'flop_ros') for p in (install / 'share' / 'flop_ros' / 'config')
                 .rglob('*') if p.is_file()}
    assert shipped <= installed, sorted(shipped - installed)


def test_an_installed_executable_starts_and_publishes(install, ros, tmp_path):
    env = {**os.environ, 'PYTHONPATH': str(site_packages(install)), 'AMENT_PREFIX_PATH': str(install)}
    # run outside the checkout (python -c puts the working directory first on sys.path)
    where = subprocess.run([sys.executable, '-c', 'import flop_ros.nodes.common as c; '
                            "print(c.__file__, c.find_config('stiff_flop.yaml'))"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60, check=True).stdout.split()
    assert all(path.startswith(str(install)) for path in where), where  # the installed copy, its share/ files
    # the scenario player: it needs no compiled model (the installed copy's numba cache would start cold)
    setpoints = ros.collect(PointStamped, '/colcon_check/tip_setpoint')
    log = (tmp_path / 'scenario.log').open('wb')
    proc = subprocess.Popen([sys.executable, str(install / 'lib' / 'flop_ros' / 'flop_scenario'), '--ros-args',
                             '-r', '__ns:=/colcon_check', '-p', 'file:=circle_load_step'], cwd=tmp_path, env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        point = setpoints.wait_count(1, timeout=30.0)[0]
        assert point.header.frame_id == 'flop_base' and point.point.z == 0.0441
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            code = proc.wait(timeout=10)
    assert code == 0, (tmp_path / 'scenario.log').read_text()
