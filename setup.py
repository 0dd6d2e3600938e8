"""pip install of sfm's Python side: the core library, its `sfm` CLI and the ROS adapter.

The ROS 2 package itself (interfaces, node executable, launch file) is built by CMake /
colcon from CMakeLists.txt and package.xml; this file serves `pip install .` without ROS,
and compiles the solver kernel with mypyc (pyproject.toml brings it to the build).
"""

import os
import warnings

from setuptools import setup

#: The modules mypyc compiles: the solver kernel, and the plant's rates on it.
KERNEL_MODULES = ['sfm_core/equilibrium.py', 'sfm_core/kernel.py', 'sfm_core/joint_kernel.py',
                  'sfm_core/plant/kernel.py']


def native_kernel():
    """The solver kernel and the plant's rates compiled by mypyc (the same source), or none.

    They run the scalar solves about 3x faster than CPython does, the plant's steps 4x.
    Without mypyc, with SFM_PURE_PYTHON=1 (a machine without a C compiler), or where
    mypyc fails in any way (an older mypyc without ``group_name``, a C compiler that
    refuses its output), they run as plain Python, after a warning: the same answers,
    slower.
    """
    if os.environ.get('SFM_PURE_PYTHON') == '1':
        return []
    try:
        from mypyc.build import mypycify
        # mypy checks the modules it compiles, and reads the others only for types
        extensions = mypycify(['--ignore-missing-imports', '--follow-imports=silent',
                               *KERNEL_MODULES],
                              opt_level='3', group_name='sfm_core_native')
    except ImportError:
        return []
    except Exception as error:        # any failure of mypyc's: the kernel stays Python
        warnings.warn(f'mypyc could not compile the solver kernel ({type(error).__name__}: '
                      f'{error}): it runs as plain Python, the scalar solves ~3x slower')
        return []
    for extension in extensions:
        # CPython's float arithmetic, rounding for rounding: no fused multiply-adds
        extension.extra_compile_args.append('-ffp-contract=off')
        # a compiler error is a warning, the module then plain Python
        extension.optional = True
    return extensions


setup(
    name='sfm',
    version='0.1.0',
    description='Static model of the straight-fibres pneumatic muscle, served to ROS 2',
    packages=['sfm_core', 'sfm_core.cli', 'sfm_core.control', 'sfm_core.design', 'sfm_core.plant',
              'sfm_ros'],
    python_requires='>=3.10',
    # the oldest: Ubuntu noble's, which a ROS workspace gets (scripts/test-oldest)
    install_requires=['numpy>=1.26', 'scipy>=1.11', 'PyYAML>=6.0.1', 'numba>=0.59',
                      'mcap>=1.6', 'mcap-ros2-support>=0.6'],
    extras_require={'plot': ['matplotlib>=3.6']},
    ext_modules=native_kernel(),
    data_files=[('share/sfm_muscle/config', ['config/prototype.yaml', 'config/joint.yaml',
                                             'config/plant.yaml', 'config/arm.yaml',
                                             'config/arm.ros2_control.xacro'])],
    entry_points={'console_scripts': ['sfm = sfm_core.cli:main',
                                      'sfm-ros = sfm_ros.client:command']},
)
