"""package.xml as rosdep and colcon read it: every key resolves on Jazzy, Ubuntu noble.

``rosdep install --from-paths src -y --ignore-src`` installs test dependencies too and
stops at the first key it cannot resolve, before installing anything: one unknown key
and ``colcon build`` never starts. The rosdep data (ros/rosdistro's rosdep/base.yaml,
rosdep/python.yaml and jazzy/distribution.yaml) lie in the workplace's
shared/rosdistro/ (beside the clone, or in $SFM_SHARED); where that folder is absent
the test skips, saying so.
"""

import os
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
#: the workplace's shared/ folder: beside the clone, or where SFM_SHARED says
SHARED = Path(os.environ.get('SFM_SHARED', ROOT.parent / 'shared'))
ROSDISTRO = SHARED / 'rosdistro'
DEPENDS = ('depend', 'build_depend', 'buildtool_depend', 'build_export_depend',
           'exec_depend', 'test_depend', 'doc_depend')


def package_keys():
    """Every dependency key of package.xml, with the tag that names it."""
    tree = ElementTree.parse(ROOT / 'package.xml')
    return [(element.tag, element.text.strip()) for tag in DEPENDS
            for element in tree.getroot().iter(tag)]


@pytest.fixture(scope='module')
def rosdistro():
    if not ROSDISTRO.is_dir():
        pytest.skip(f'no rosdep data at {ROSDISTRO} (the workplace\'s shared/rosdistro)')
    rules = {}
    for name in ('base.yaml', 'python.yaml'):
        rules.update(yaml.safe_load((ROSDISTRO / 'rosdep' / name).read_text()))
    distribution = yaml.safe_load((ROSDISTRO / 'jazzy' / 'distribution.yaml').read_text())
    packages = set()
    for name, repository in distribution['repositories'].items():
        release = repository.get('release')
        if release is not None:
            packages.update(release.get('packages', [name]))
    return rules, packages, distribution['release_platforms']


def noble_rule(rule) -> bool:
    """True where a rosdep rule installs something on Ubuntu noble."""
    ubuntu = rule.get('ubuntu') if isinstance(rule, dict) else None
    if isinstance(ubuntu, list):
        return bool(ubuntu)
    if not isinstance(ubuntu, dict):
        return False
    if 'noble' in ubuntu or '*' in ubuntu:
        return ubuntu.get('noble', ubuntu.get('*')) is not None
    return bool(set(ubuntu) & {'apt', 'pip', 'source'})    # an installer for every version


def test_jazzy_targets_ubuntu_noble(rosdistro):
    _, _, platforms = rosdistro
    assert 'noble' in platforms['ubuntu']


def test_every_dependency_key_resolves_on_jazzy_for_ubuntu_noble(rosdistro):
    rules, packages, _ = rosdistro
    unresolved = [f'<{tag}>{key}' for tag, key in package_keys()
                  if key not in packages and not noble_rule(rules.get(key))]
    assert not unresolved, ('rosdep cannot resolve these keys for --rosdistro jazzy '
                            f'--os ubuntu:noble: {", ".join(unresolved)}')


def test_what_the_code_imports_is_declared():
    # the imports a ROS user's workspace must get from rosdep (pip users get them from
    # requirements.txt): each beside the key that brings it
    keys = {key for _, key in package_keys()}
    for module, key in (('numpy', 'python3-numpy'), ('scipy', 'python3-scipy'),
                        ('yaml', 'python3-yaml'), ('numba', 'python3-numba'),
                        ('matplotlib', 'python3-matplotlib'), ('rclpy', 'rclpy'),
                        ('pytest', 'python3-pytest'), ('hypothesis', 'python3-hypothesis'),
                        ('flake8_docstrings', 'python3-flake8-docstrings')):
        assert key in keys, f'{module} is imported, but package.xml does not declare {key}'


def test_the_rule_reader_tells_a_key_without_a_noble_rule():
    assert noble_rule({'ubuntu': ['python3-x']})
    assert noble_rule({'ubuntu': {'noble': ['python3-x'], 'focal': None}})
    assert not noble_rule({'ubuntu': {'noble': None, '*': ['python3-x']}})
    assert not noble_rule({'debian': ['python3-x']})
    assert not noble_rule(None)


def test_the_oldest_versions_tested_are_the_ones_declared():
    # requirements-oldest.txt (what scripts/test-oldest runs the suite on), setup.py's
    # install_requires and package.xml's version_gte say the same versions
    pinned = dict(line.split('==') for line in (ROOT / 'requirements-oldest.txt')
                  .read_text().splitlines() if '==' in line and not line.startswith('#'))
    setup = (ROOT / 'setup.py').read_text()
    tree = ElementTree.parse(ROOT / 'package.xml')
    gte = {element.text.strip(): element.get('version_gte')
           for element in tree.getroot().iter('exec_depend')}
    for name, key in (('numpy', 'python3-numpy'), ('scipy', 'python3-scipy'),
                      ('PyYAML', 'python3-yaml'), ('numba', 'python3-numba'),
                      ('matplotlib', 'python3-matplotlib')):
        assert f"'{name}>={gte[key]}'" in setup, (name, gte[key])
        assert pinned[name].startswith(gte[key]), (name, pinned[name], gte[key])


def test_a_failing_mypyc_leaves_the_kernel_plain_python(monkeypatch):
    # an older mypyc (no group_name keyword) stopped pip install with a TypeError
    import ast
    import sys
    import types
    import warnings
    source = (ROOT / 'setup.py').read_text()
    # the function and the module list it compiles, without running setup()
    nodes = [node for node in ast.parse(source).body
             if isinstance(node, ast.FunctionDef) and node.name == 'native_kernel'
             or isinstance(node, ast.Assign) and node.targets[0].id == 'KERNEL_MODULES']
    namespace = {'os': os, 'warnings': warnings}
    exec(compile(ast.Module(nodes, []), 'setup.py', 'exec'), namespace)

    def old_mypycify(paths, opt_level='3'):
        return []
    build = types.ModuleType('mypyc.build')
    build.mypycify = old_mypycify
    monkeypatch.setitem(sys.modules, 'mypyc', types.ModuleType('mypyc'))
    monkeypatch.setitem(sys.modules, 'mypyc.build', build)
    monkeypatch.delenv('SFM_PURE_PYTHON', raising=False)
    with pytest.warns(UserWarning, match='runs as plain Python'):
        assert namespace['native_kernel']() == []
