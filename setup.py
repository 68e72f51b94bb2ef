# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0

from glob import glob

from setuptools import find_packages, setup

package_name = 'yaw_predictor'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
    ],
    # ROS dependencies (rclpy, message packages) live in package.xml and, for a
    # virtual environment, in requirements.txt: forcing pip-only ROS wheels here
    # would break a colcon build on a real ROS 2 install. numba is declared here and
    # in package.xml (python3-numba): the engines run without it, but as plain Python,
    # far slower. The lower bound is the series requirements.txt pins and tests.
    install_requires=['setuptools', 'numba>=0.68'],
    zip_safe=True,
    maintainer='yaw_predictor maintainers',
    maintainer_email='yaw-predictor@example.com',
    description='Real-time prediction of the yaw motion of a spinning rocket ascending '
                'through the atmosphere (Stone linear theory).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'yaw-predictor = yaw_predictor.apps.cli:main',
            'yaw_predictor_node = yaw_predictor.ros.predictor_node:main',
            'flight_simulator_node = yaw_predictor.ros.simulator_node:main',
        ],
    },
)
