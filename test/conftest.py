"""Shared fixtures: the prototype, and an independent high-precision reference solver."""

from pathlib import Path

import mpmath
import pytest

from sfm_core import MuscleParameters, equilibrium, kernel, load_parameters
from sfm_core.equilibrium import paper_terms


def pytest_sessionstart(session):
    """Refuse to test mypyc's build of the kernel where it is older than its source.

    Python imports a compiled module before the source beside it, so an edit of the
    kernel would go untested until scripts/setup compiles it again.
    """
    for module in (equilibrium, kernel):
        built = Path(module.__file__)
        source = built.with_name(module.__name__.rsplit('.', 1)[-1] + '.py')
        if built != source and built.stat().st_mtime < source.stat().st_mtime:
            pytest.exit(f'{built.name} is older than {source.name}: run scripts/setup to '
                        'compile the kernel again', returncode=1)


@pytest.fixture(scope='session')
def prototype() -> MuscleParameters:
    """The prototype of config/prototype.yaml."""
    return load_parameters()


def _paper_terms_mp(params, pressure, length, force, tension, fibre_length, radius, phi):
    return paper_terms(params, pressure, length, force, tension, fibre_length, radius, phi,
                       sin=mpmath.sin, cos=mpmath.cos, pi=mpmath.pi, number=mpmath.mpf)


def reference_solve(params: MuscleParameters, pressure: float, length: float,
                    phi_guess: float, digits: int = 40):
    """Solve the paper's five equations (4)-(8) with mpmath at ``digits`` digits.

    Independent of sfm_core's reduced form: the unknowns F, T, lf, R, phi are found
    together by mpmath.findroot from the guess phi (the others follow from it).
    Returns a dict of floats.
    """
    with mpmath.workdps(digits):
        p, length = mpmath.mpf(pressure), mpmath.mpf(length)
        l0 = mpmath.mpf(params.initial_length)
        ef_af = mpmath.mpf(params.fibre_youngs_modulus) * mpmath.mpf(params.fibre_area)

        def equations(F, T, lf, R, phi):
            return [mpmath.fsum(terms) for terms in _paper_terms_mp(
                params, p, length, F, T, lf, R, phi)]

        phi = mpmath.mpf(phi_guess)
        R = length / (2 * mpmath.sin(phi))
        lf = 2 * R * phi
        T = ef_af * (lf / l0 - 1)
        F = params.fibre_count * T - p * mpmath.pi * (
            mpmath.mpf(params.end_cap_radius) + R * (1 - mpmath.cos(phi)))**2
        F, T, lf, R, phi = mpmath.findroot(equations, (F, T, lf, R, phi))
        return {'force': float(F), 'fibre_tension': float(T), 'fibre_length': float(lf),
                'curvature_radius': float(R), 'phi': float(phi)}


@pytest.fixture(scope='session')
def reference():
    """The 40-digit solver of the five equations, as a fixture."""
    return reference_solve


def exact_residuals(params: MuscleParameters, record) -> list:
    """Relative residuals of (4)-(8) at a scalar record, evaluated with 40 digits.

    Each residual is divided by the largest of its equation's terms. Evaluating in high
    precision keeps the check itself exact where double precision is not (small phi).
    """
    with mpmath.workdps(40):
        values = [mpmath.mpf(v) for v in (record.pressure, record.length, record.force,
                                          record.fibre_tension, record.fibre_length,
                                          record.curvature_radius, record.phi)]
        return [float(abs(mpmath.fsum(terms)) / max(abs(t) for t in terms))
                for terms in _paper_terms_mp(params, *values)]


@pytest.fixture(scope='session')
def exact_residual():
    """The 40-digit residuals of (4)-(8), as a fixture."""
    return exact_residuals
