"""pip install of sfm's Python side: the core library, its `sfm` CLI and the ROS adapter.

The ROS 2 package itself (interfaces, node executable, launch file) is built by CMake /
colcon from CMakeLists.txt and package.xml; this file serves `pip install .` without ROS.
"""

from setuptools import setup

setup(
    name='sfm',
    version='0.1.0',
    description='Static model of the straight-fibres pneumatic muscle, served to ROS 2',
    packages=['sfm_core', 'sfm_ros'],
    python_requires='>=3.10',
    install_requires=['numpy>=1.24', 'scipy>=1.10', 'PyYAML>=6', 'numba>=0.60'],
    extras_require={'plot': ['matplotlib>=3.7']},
    data_files=[('share/sfm_muscle/config', ['config/prototype.yaml', 'config/joint.yaml'])],
    entry_points={'console_scripts': ['sfm = sfm_core.cli:main',
                                      'sfm-ros = sfm_ros.client:main']},
)
