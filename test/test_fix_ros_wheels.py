"""The repair of the ROS wheels' CMake exports (scripts/fix_ros_wheels.py)."""

import importlib.util
import sys
import sysconfig
from pathlib import Path

import numpy

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'fix_ros_wheels.py'
spec = importlib.util.spec_from_file_location('fix_ros_wheels', SCRIPT)
fix_ros_wheels = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fix_ros_wheels)

HERE = f'{sys.version_info.major}{sys.version_info.minor}'
DOTTED = f'{sys.version_info.major}.{sys.version_info.minor}'


def export_file(prefix, text):
    path = prefix / 'share' / 'some_pkg' / 'cmake' / 'some_pkgExport.cmake'
    path.parent.mkdir(parents=True)
    path.write_text(text)
    return path


def test_the_builders_paths_become_this_interpreters(tmp_path):
    builder = f'/opt/python/cp{HERE}-cp{HERE}'
    path = export_file(tmp_path, (
        f'INTERFACE_INCLUDE_DIRECTORIES "${{_IMPORT_PREFIX}}/include;{builder}/include/'
        f'python{DOTTED};{builder}/lib/python{DOTTED}/site-packages/numpy/_core/include"\n'))
    assert fix_ros_wheels.main(str(tmp_path)) == 0
    text = path.read_text()
    assert '/opt/python' not in text
    assert sysconfig.get_paths()['include'] in text and numpy.get_include() in text
    assert '${_IMPORT_PREFIX}/include;' in text
    assert fix_ros_wheels.main(str(tmp_path)) == 0 and path.read_text() == text


def test_another_pythons_wheels_are_refused(tmp_path):
    path = export_file(tmp_path, '"/opt/python/cp27-cp27mu/include/python2.7"\n')
    assert fix_ros_wheels.main(str(tmp_path)) == 1
    assert '/opt/python/cp27' in path.read_text()
