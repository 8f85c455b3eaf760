"""ament_python package; also installs with plain pip (see README)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'stickslip_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE + '.ros': ['fastdds_discovery.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    python_requires='>=3.10',
    # ROS itself (rclpy, messages) comes from the ROS install or from requirements.txt.
    install_requires=[
        'setuptools',
        'numpy>=1.24',
        'scipy>=1.10',
        'PyYAML>=6',
        'pyserial>=3.4',
        'matplotlib>=3.5',
        'rosbags>=0.11',
        'numba>=0.59',
    ],
    # the nidaqmx backend: pip install nidaqmx (and NI's NI-DAQmx driver)
    extras_require={
        'test': ['pytest>=7', 'pytest-xdist>=3', 'flake8>=6', 'pydocstyle>=6'],
        'nidaqmx': ['nidaqmx>=0.9'],
        'cluster': ['dask>=2024.1', 'distributed>=2024.1'],
    },
    zip_safe=True,
    maintainer='stickslip_ros developers',
    maintainer_email='stickslip@example.org',
    description=(
        'Stick-slip autovibrations of a friction drive: simulation, identification, '
        'control (ROS 2).'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rig_node = stickslip_ros.ros.rig_node:main',
            'controller_node = stickslip_ros.ros.controller_node:main',
            'identification_node = stickslip_ros.ros.identification_node:main',
            'bag_recorder = stickslip_ros.ros.bag_recorder:main',
            'stickslip_bringup = stickslip_ros.ros.bringup:main',
            'stickslip-identify = stickslip_ros.tools.identify:main',
            'stickslip-monitor = stickslip_ros.tools.monitor:main',
            'stickslip-demo = stickslip_ros.tools.demo:main',
            'stickslip-board-emulator = stickslip_ros.backends.serial.emulator:main',
        ]
    },
)
