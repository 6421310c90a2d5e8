"""ament_python package for flop_ros: a STIFF-FLOP emulator on the Ritz reduced-order model."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'flop_ros'
ROS_WHEELS = [
    'ros-jazzy-rclpy[fastrtps]==7.1.6',
    'ros-jazzy-std-msgs==5.3.6',
    'ros-jazzy-geometry-msgs==5.3.6',
    'ros-jazzy-sensor-msgs==5.3.6',
    'ros-jazzy-nav-msgs==5.3.6',
    'ros-jazzy-std-srvs==5.3.6',
    'ros-jazzy-visualization-msgs==5.3.6',
    'ros-jazzy-diagnostic-msgs==5.3.6',
    'ros-jazzy-rosgraph-msgs==2.0.3',
]


def config_data_files() -> list[tuple[str, list[str]]]:
    """config/ and its sub-directories (scenarios/, bringup/) under share/flop_ros/; data_files takes files only."""
    directories = sorted({path.parent for path in Path('config').rglob('*') if path.is_file()})
    return [(f'share/{PACKAGE}/{directory.as_posix()}', sorted(str(p) for p in directory.iterdir() if p.is_file()))
            for directory in directories]


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={PACKAGE: ['py.typed'], 'msg_bridges': ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        *config_data_files(),
    ],
    python_requires='>=3.10',
    install_requires=['numpy>=1.26,<2.5', 'scipy>=1.11,<1.18', 'numba>=0.60,<0.69', 'matplotlib>=3.8',
                      'rosbags>=0.11,<0.12', 'mcap>=1.6,<2', 'zstandard>=0.22', 'lz4>=4',
                      'PyYAML>=6', 'viser>=1.1,<1.2', 'foxglove-sdk>=0.30,<0.31'],
    extras_require={
        'ros': ROS_WHEELS,
        'test': ['pytest>=8', 'pytest-timeout>=2.3', 'hypothesis>=6.100', 'ruff>=0.6', 'mypy>=1.10',
                 'websockets>=13.1,<17', 'selenium>=4.30,<5'],
        'bench': ['pyelastica==1.0.0'],
        'sweep': ['dask>=2026.8,<2027', 'distributed>=2026.8,<2027', 'pyarrow>=26,<27'],
    },
    zip_safe=True,
    maintainer='flop_ros developers',
    maintainer_email='flop_ros@example.org',
    description='STIFF-FLOP soft continuum manipulator emulator (Ritz / Ritz-Galerkin reduced-order model).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'flop_demo = flop_ros.demo:main',
            'flop_static_solver = flop_ros.nodes.static_solver:main',
            'flop_scenario = flop_ros.nodes.scenario:main',
            'flop_bringup = flop_ros.bringup:main',
            'flop = flop_ros.cli:main',
            'flop_suite_demo = flop_ros.suite_demo:main',
            'stiff_flop_driver = flop_ros.nodes.driver:main',
            'flop_controller = flop_ros.nodes.controller:main',
            'flop_observer = flop_ros.nodes.observer:main',
            'flop_recorder = flop_ros.nodes.recorder:main',
            'flop_player = flop_ros.nodes.player:main',
            'flop_bag = flop_ros.bags.cli:main',
            'flop_analyze = flop_ros.bags.analyze:main',
            'flop_identify = flop_ros.bags.identify:main',
            'flop_warmup = flop_ros.warmup:main',
            'flop_viewer = flop_ros.nodes.viewer:main',
            'flop_view = flop_ros.viewer.bag_view:main',
            'flop_foxglove = flop_ros.nodes.foxglove_bridge:main',
            'flop_sweep = flop_ros.sweep.cli:main',
        ],
        'pytest11': [
            'flop_ros = flop_ros.testing.plugin',
        ],
    },
)
