"""What the ROS package's build installs, and its messages' codes.

The build itself is the README's colcon route, run as written by test_readme.py (one
build, checked by :func:`check_installed`): colcon drives this package's CMake.
"""

import json
import os
import subprocess
from pathlib import Path

import pytest

from sfm_core import Status
from sfm_muscle.msg import MuscleState


def installed_files(prefix: Path):
    return {
        'executable': prefix / 'lib' / 'sfm_muscle' / 'muscle_node',
        'joint executable': prefix / 'lib' / 'sfm_muscle' / 'joint_node',
        'config': prefix / 'share' / 'sfm_muscle' / 'config' / 'prototype.yaml',
        'joint config': prefix / 'share' / 'sfm_muscle' / 'config' / 'joint.yaml',
        'launch': prefix / 'share' / 'sfm_muscle' / 'launch' / 'muscle.launch.py',
        'joint launch': prefix / 'share' / 'sfm_muscle' / 'launch' / 'joint.launch.py',
        'joint interface': prefix / 'share' / 'sfm_muscle' / 'srv' / 'JointPressures.srv',
        'package.xml': prefix / 'share' / 'sfm_muscle' / 'package.xml',
        'sfm command': prefix / 'bin' / 'sfm',
        'sfm-ros command': prefix / 'bin' / 'sfm-ros',
        'ament index': prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
        / 'sfm_muscle',
        'interface': prefix / 'share' / 'sfm_muscle' / 'srv' / 'InversePressure.srv',
    }


def check_installed(prefix: Path, interpreter: str):
    """What a build must install into ``prefix``, and its command line runs from there."""
    for what, path in installed_files(prefix).items():
        assert path.exists(), f'{what} not installed at {path}'
    site = next(prefix.glob('lib/python3*/site-packages'))
    for package in ('sfm_core', 'sfm_ros', 'sfm_muscle'):
        assert (site / package / '__init__.py').exists(), package
    # the installed command line, run from the prefix as a sourced workspace runs it
    result = subprocess.run(
        [str(prefix / 'bin' / 'sfm'), 'force', '--pressure', '0', '--length', '0.101',
         '--json'], capture_output=True, text=True,
        env=dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix)))
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)['force'] == pytest.approx(1680.0, rel=1e-12)
    # the nodes run with the interpreter they were built for, whatever comes first on
    # PATH, started with the stop signals blocked
    for name in ('executable', 'joint executable'):
        executable = installed_files(prefix)[name]
        assert executable.read_text().splitlines()[0] == (
            f'#!/usr/bin/env -S --block-signal=INT,TERM {interpreter}')


def test_message_status_codes_are_the_cores():
    for status in Status:
        assert getattr(MuscleState, status.name) == int(status)
