"""The independent 40-digit solver of the paper's five equations, and exact residuals.

Needs mpmath (pip installs it into .venv/; rosdep has no key for it): the fixtures of
conftest.py skip where it is absent. scripts/make_references.py stores the prototype's
solves, which the suite reads without it.
"""

import mpmath

from sfm_core import MuscleParameters
from sfm_core.equilibrium import paper_terms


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
