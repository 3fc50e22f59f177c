"""ament_python package `umis`: colcon-buildable for full ROS installs, pip-installable too."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'umis'

setup(
    name=PACKAGE,
    version='0.1.0',
    description='Software-in-the-loop emulator of the UMIS arm controller stack (ROS 2 Jazzy)',
    license='Apache-2.0',
    python_requires='>=3.10',
    packages=find_packages(include=['umis_control', 'umis_control.*', 'umis_sim', 'umis_sim.*',
                                    'umis_msgs_py', 'umis_msgs_py.*']),
    package_data={'umis_msgs_py': ['data/*.xml']},     # the Fast DDS liveness profile
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/sweeps', glob('sweeps/*.yaml')),     # the example studies
    ],
    # Plain PyPI dependencies. The ROS 2 wheels are the `ros` extra: users of a full ROS
    # install (colcon) have rclpy and the messages from their distribution instead.
    install_requires=[
        'numpy>=1.26,<3',
        'pyyaml>=6',
        'numba>=0.60',
        'pybullet==3.2.7',
        'mcap>=1.6,<2',          # recordings; brings zstandard and lz4 for the chunks
        'matplotlib>=3.8',       # umis analyze --plots: the seed's figures as PNG
        'dask[distributed]>=2024.8',   # umis sweep: runs spread over cores or a cluster
        'foxglove-sdk>=0.30,<0.31',    # umis bridge: the graph live in Foxglove (WebSocket)
        'nicegui>=3.0,<4',       # umis console: the web page; its browser side ships in the wheel
    ],
    extras_require={
        'ros': [
            'ros-jazzy-rclpy==7.1.6',
            'ros-jazzy-common-interfaces==5.3.6',
            'ros-jazzy-rmw-fastrtps-cpp==8.4.3',
        ],
        'test': [
            'pytest>=8',
            # the two independent MCAP readers the recordings are checked against
            'mcap-ros2-support==0.6.0',
            'rosbags==0.11.9',
            # the colcon test: builds the package in a temporary workspace (colcon from PyPI)
            'colcon-common-extensions>=0.3',
            'websockets>=13',      # the Foxglove WebSocket protocol client of the bridge's tests
            # the console's browser tests drive the system's Chromium (never its own download)
            'playwright>=1.50',
        ],
    },
    entry_points={
        'console_scripts': [
            'umis = umis_control.cli:main',
            'plant = umis_sim.plant_node:main',
            'plant_with_boards = umis_sim.plant_node:main_with_boards',
            'joint_board = umis_sim.joint_board_node:main',
            'joint_boards = umis_sim.joint_board_node:main_all',
            'controller = umis_control.controller_node:main',
            'trajectory = umis_control.trajectory_node:main',
            'recorder = umis_sim.recorder_node:main',
            'replay = umis_sim.replay_node:main',
        ],
    },
)
