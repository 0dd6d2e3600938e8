"""The ROS package configures, builds and installs from a clean tree with CMake.

The colcon route is the README's, run as written by test_readme.py.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sfm_core import Status
from sfm_muscle.msg import MuscleState

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)


def clean_tree(destination: Path) -> Path:
    """The committed and the new, not ignored, files of the repository (no build output)."""
    listed = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                            cwd=ROOT, capture_output=True, text=True, check=True).stdout
    for name in listed.splitlines():
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    return destination


def run(command, cwd):
    # the underlay as `source /opt/ros/jazzy/setup.bash` makes it, the environment's own
    # prefixes kept after it (a sourced workspace's)
    prefixes = [str(VENV), *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)]
    environment = dict(os.environ, PATH=f'{VENV / "bin"}:{os.environ["PATH"]}',
                       AMENT_PREFIX_PATH=os.pathsep.join(dict.fromkeys(p for p in prefixes
                                                                       if p)))
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, env=environment)
    assert result.returncode == 0, f'{command} failed:\n{result.stdout}\n{result.stderr}'
    return result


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


def test_cmake_configures_builds_and_installs(tmp_path):
    source = clean_tree(tmp_path / 'src')
    prefix = tmp_path / 'install'
    run(['cmake', '-S', str(source), '-B', str(tmp_path / 'build'), '-Wno-dev',
         f'-DCMAKE_PREFIX_PATH={VENV}', f'-DCMAKE_INSTALL_PREFIX={prefix}',
         f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF'], tmp_path)
    run(['cmake', '--build', str(tmp_path / 'build'), '-j2'], tmp_path)
    run(['cmake', '--install', str(tmp_path / 'build')], tmp_path)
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
    # the node runs with the interpreter it was built for, whatever comes first on PATH
    for name in ('executable', 'joint executable'):
        executable = installed_files(prefix)[name]
        # the interpreter it was built for, started with the stop signals blocked
        assert executable.read_text().splitlines()[0] == (
            f'#!/usr/bin/env -S --block-signal=INT,TERM {sys.executable}')


def test_message_status_codes_are_the_cores():
    for status in Status:
        assert getattr(MuscleState, status.name) == int(status)
