"""pip install of sfm's Python side: the core library, its `sfm` CLI and the ROS adapter.

The ROS 2 package itself (interfaces, node executable, launch file) is built by CMake /
colcon from CMakeLists.txt and package.xml; this file serves `pip install .` without ROS,
and compiles the solver kernel with mypyc (pyproject.toml brings it to the build).
"""

import os

from setuptools import setup


def native_kernel():
    """The solver kernel compiled by mypyc (the same source, typed), or none.

    It runs the scalar solves about 3x faster than CPython does. Without mypyc, or with
    SFM_PURE_PYTHON=1 (a machine without a C compiler), the kernel runs as plain Python.
    """
    if os.environ.get('SFM_PURE_PYTHON') == '1':
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:
        return []
    # mypy checks the two modules it compiles, and reads the others only for their types
    extensions = mypycify(['--ignore-missing-imports', '--follow-imports=silent',
                           'sfm_core/equilibrium.py', 'sfm_core/kernel.py'],
                          opt_level='3', group_name='sfm_core_native')
    for extension in extensions:
        # CPython's float arithmetic, rounding for rounding: no fused multiply-adds
        extension.extra_compile_args.append('-ffp-contract=off')
    return extensions


setup(
    name='sfm',
    version='0.1.0',
    description='Static model of the straight-fibres pneumatic muscle, served to ROS 2',
    packages=['sfm_core', 'sfm_ros'],
    python_requires='>=3.10',
    install_requires=['numpy>=1.24', 'scipy>=1.10', 'PyYAML>=6', 'numba>=0.60'],
    extras_require={'plot': ['matplotlib>=3.7']},
    ext_modules=native_kernel(),
    data_files=[('share/sfm_muscle/config', ['config/prototype.yaml', 'config/joint.yaml'])],
    entry_points={'console_scripts': ['sfm = sfm_core.cli:main',
                                      'sfm-ros = sfm_ros.client:main']},
)
