"""Repair the CMake exports of the ROS 2 wheels in this environment (idempotent).

Several ``share/*/cmake/*Export.cmake`` files of the PyPI wheels name the Python and
numpy include directories of the machine that built the wheels (a manylinux image's
``/opt/python/cp3XY-cp3XY/...``), and CMake refuses imported targets whose paths do
not exist. This rewrites every such path to this interpreter's own include directory
or numpy's, touching nothing outside the environment; see docs/ros_on_pip.md.

Exits 1 with a message when a stale path is for another Python version than this one
(the wheels then do not fit the interpreter), or is of a kind it does not know.
"""

import logging
import re
import sys
import sysconfig
from pathlib import Path

import numpy

# a builder's interpreter prefix, and what follows it up to the end of the path
STALE = re.compile(r'/opt/python/cp(\d)(\d+)-cp\d+[^;"\s)]*')
NUMPY_INCLUDE = re.compile(r'/lib/python\d+\.\d+/site-packages/numpy/(?:_?core)/include$')
PYTHON_INCLUDE = re.compile(r'/include/python\d+\.\d+$')


def replacement(path: str) -> str:
    """This environment's directory for a stale builder's ``path``.

    Raises
    ------
    ValueError
        For another Python version's path, or a path of an unknown kind.
    """
    match = STALE.match(path)
    version = f'{match.group(1)}.{match.group(2)}'
    here = f'{sys.version_info.major}.{sys.version_info.minor}'
    if version != here:
        raise ValueError(f'{path} is for Python {version}, this environment runs {here}: '
                         'install the wheels built for this Python')
    if NUMPY_INCLUDE.search(path):
        return numpy.get_include()
    if PYTHON_INCLUDE.search(path):
        return sysconfig.get_paths()['include']
    raise ValueError(f'{path}: not a Python or numpy include directory; '
                     'docs/ros_on_pip.md says what this script repairs')


def main(prefix: str = sys.prefix) -> int:
    """Rewrite every export file under ``<prefix>/share`` that names a builder's path."""
    logging.basicConfig(level=logging.INFO, format='fix_ros_wheels: %(message)s')
    changed = 0
    for path in Path(prefix, 'share').glob('*/cmake/*.cmake'):
        text = path.read_text()
        try:
            fixed = STALE.sub(lambda m: replacement(m.group(0)), text)
        except ValueError as error:
            logging.error('%s: %s', path, error)
            return 1
        if fixed != text:
            path.write_text(fixed)
            changed += 1
    logging.info('%d CMake export file(s) rewritten', changed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
