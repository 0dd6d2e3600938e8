"""Shared fixtures: the prototype, its stored 40-digit references, and the live solver.

The references of the prototype are stored digits (test/data/prototype_40_digits.json,
written by scripts/make_references.py): the suite needs no mpmath for them. The live
40-digit solver and residuals (test/reference.py) need mpmath, which pip installs into
.venv/ and rosdep has no key for: where it is absent, the tests that use them skip,
saying so.
"""

import json
import signal
from pathlib import Path

import pytest

from sfm_core import MuscleParameters, equilibrium, joint_kernel, kernel, load_parameters
from sfm_core.plant import kernel as plant_kernel

STORED = Path(__file__).with_name('data') / 'prototype_40_digits.json'


def pytest_configure(config):
    """A SIGINT ignored by the suite's process is Ctrl-C's default again, as a terminal's.

    A shell starts a background job without job control with SIGINT ignored, every
    process it starts inherits that, and the tests that stop a command or a node with
    Ctrl-C would see it run on. (Each pytest-xdist worker runs this hook too.)
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_sessionstart(session):
    """Refuse to test mypyc's build of the kernel where it is older than its source.

    Python imports a compiled module before the source beside it, so an edit of the
    kernel would go untested until scripts/setup compiles it again.
    """
    for module in (equilibrium, kernel, joint_kernel, plant_kernel):
        built = Path(module.__file__)
        source = built.with_name(module.__name__.rsplit('.', 1)[-1] + '.py')
        if built != source and built.stat().st_mtime < source.stat().st_mtime:
            pytest.exit(f'{built.name} is older than {source.name}: run scripts/setup to '
                        'compile the kernel again', returncode=1)


@pytest.fixture(scope='session')
def prototype() -> MuscleParameters:
    """The prototype of config/prototype.yaml."""
    return load_parameters()


@pytest.fixture(scope='session')
def stored_reference(prototype):
    """The prototype's stored 40-digit solves: ``(pressure, length) -> dict of floats``."""
    document = json.loads(STORED.read_text())
    assert document['parameters'] == prototype.as_dict(), (
        f'{STORED} is of other parameters than config/prototype.yaml: '
        'run scripts/make_references.py')
    solves = {(row['pressure'], row['length']): row for row in document['solves']}

    def lookup(pressure, length):
        return solves[(pressure, length)]
    return lookup


def _mpmath_solver():
    pytest.importorskip('mpmath', reason='the live 40-digit solver needs mpmath (pip; '
                        'rosdep has no key for it): pip install mpmath')
    import reference
    return reference


@pytest.fixture(scope='session')
def reference():
    """The live 40-digit solver of the five equations (needs mpmath)."""
    return _mpmath_solver().reference_solve


@pytest.fixture(scope='session')
def exact_residual():
    """The 40-digit residuals of (4)-(8) at a record (needs mpmath)."""
    return _mpmath_solver().exact_residuals
