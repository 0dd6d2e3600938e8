"""Linters as tests: flake8 (max line 99) with pep257 docstrings on the library code."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


SOURCES = ['sfm_core', 'sfm_ros', 'test', 'bench', 'setup.py',
           *sorted(str(p.relative_to(ROOT)) for p in (ROOT / 'scripts').glob('*.py')),
           'launch/muscle.launch.py', 'launch/joint.launch.py',
           'nodes/muscle_node.in', 'nodes/joint_node.in']


def test_flake8_and_pep257():
    result = subprocess.run([sys.executable, '-m', 'flake8', *SOURCES],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_docstring_convention_is_checked(tmp_path):
    # .flake8 asks for pep257 docstrings; without the flake8-docstrings plug-in flake8
    # would pass them unchecked
    sample = tmp_path / 'sample.py'
    sample.write_text('"""A module."""\n\n\ndef undocumented():\n    return 1\n')
    result = subprocess.run([sys.executable, '-m', 'flake8', '--config',
                             str(ROOT / '.flake8'), str(sample)],
                            cwd=tmp_path, capture_output=True, text=True)
    assert 'D103' in result.stdout, result.stdout + result.stderr
