"""Repair the CMake exports of the ROS 2 wheels in this environment (idempotent).

Several ``share/*/cmake/*Export.cmake`` files of the PyPI wheels name the wheel
builder's Python and numpy include directories (/opt/python/cp311-cp311/...), and CMake
refuses imported targets with non-existent paths. This rewrites them to this
interpreter's own, touching nothing outside the environment. See shared/ROS_ON_PIP.md.
"""

import logging
import sys
import sysconfig
from pathlib import Path

import numpy

BUILDER = '/opt/python/cp311-cp311'
REWRITES = {
    f'{BUILDER}/lib/python3.11/site-packages/numpy/_core/include': numpy.get_include(),
    f'{BUILDER}/include/python3.11': sysconfig.get_paths()['include'],
}


def main() -> int:
    """Rewrite every export file under ``<prefix>/share`` that names the builder's paths."""
    logging.basicConfig(level=logging.INFO, format='fix_ros_wheels: %(message)s')
    changed = 0
    for path in Path(sys.prefix, 'share').glob('*/cmake/*.cmake'):
        text = path.read_text()
        if BUILDER not in text:
            continue
        fixed = text
        for old, new in REWRITES.items():
            fixed = fixed.replace(old, new)
        if fixed != text:
            path.write_text(fixed)
            changed += 1
    logging.info('%d CMake export file(s) rewritten', changed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
