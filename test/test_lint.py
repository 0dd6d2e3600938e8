"""Linters as tests: flake8 (max line 99) with pep257 docstrings on the library code."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


SOURCES = ['sfm_core', 'sfm_ros', 'test', 'bench', 'setup.py', 'scripts/fix_ros_wheels.py',
           'launch/muscle.launch.py', 'launch/joint.launch.py',
           'nodes/muscle_node.in', 'nodes/joint_node.in']


def test_flake8_and_pep257():
    result = subprocess.run([sys.executable, '-m', 'flake8', *SOURCES],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
