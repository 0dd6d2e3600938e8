"""Shared fixtures: the prototype, and an independent high-precision reference solver."""

import mpmath
import pytest

from sfm_core import MuscleParameters, load_parameters


@pytest.fixture(scope='session')
def prototype() -> MuscleParameters:
    """The prototype of config/prototype.yaml."""
    return load_parameters()


def reference_solve(params: MuscleParameters, pressure: float, length: float,
                    phi_guess: float, digits: int = 40):
    """Solve the paper's five equations (4)-(8) with mpmath at ``digits`` digits.

    Independent of sfm_core's reduced form: the unknowns F, T, lf, R, phi are found
    together by mpmath.findroot from the guess phi (the others follow from it).
    Returns a dict of floats.
    """
    with mpmath.workdps(digits):
        E, s, ri, r0 = (mpmath.mpf(params.rubber_youngs_modulus),
                        mpmath.mpf(params.wall_thickness),
                        mpmath.mpf(params.chamber_radius), mpmath.mpf(params.end_cap_radius))
        N, l0 = params.fibre_count, mpmath.mpf(params.initial_length)
        ef_af = mpmath.mpf(params.fibre_youngs_modulus) * mpmath.mpf(params.fibre_area)
        S = mpmath.fsum(mpmath.cos(2 * mpmath.pi * n / N)
                        for n in range(-(N // 4), N // 4 + 1))
        p, length = mpmath.mpf(pressure), mpmath.mpf(length)

        def equations(F, T, lf, R, phi):
            return [
                2 * E * R**2 * s / ri * (mpmath.sin(phi) - phi * mpmath.cos(phi))
                + E * lf * s * (r0 - ri) / ri + T * mpmath.sin(phi) * S
                - p * (phi * R**2 + 2 * R * r0 * mpmath.sin(phi)
                       - R**2 / 2 * mpmath.sin(2 * phi)),
                F + p * mpmath.pi * (r0 + R * (1 - mpmath.cos(phi)))**2 - N * T,
                l0 * (1 + T / ef_af) - lf,
                R * phi - lf / 2,
                R * mpmath.sin(phi) - length / 2,
            ]

        phi = mpmath.mpf(phi_guess)
        R = length / (2 * mpmath.sin(phi))
        lf = 2 * R * phi
        T = ef_af * (lf / l0 - 1)
        F = N * T - p * mpmath.pi * (r0 + R * (1 - mpmath.cos(phi)))**2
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
        m = mpmath.mpf
        E, s, ri, r0 = (m(params.rubber_youngs_modulus), m(params.wall_thickness),
                        m(params.chamber_radius), m(params.end_cap_radius))
        N, l0 = params.fibre_count, m(params.initial_length)
        ef_af = m(params.fibre_youngs_modulus) * m(params.fibre_area)
        S = mpmath.fsum(mpmath.cos(2 * mpmath.pi * n / N)
                        for n in range(-(N // 4), N // 4 + 1))
        p, length = m(record.pressure), m(record.length)
        F, T, lf, R, phi = (m(record.force), m(record.fibre_tension),
                            m(record.fibre_length), m(record.curvature_radius),
                            m(record.phi))
        sin, cos = mpmath.sin(phi), mpmath.cos(phi)
        equations = [
            [2 * E * R**2 * s / ri * (sin - phi * cos), E * lf * s * (r0 - ri) / ri,
             T * sin * S, -p * (phi * R**2 + 2 * R * r0 * sin - R**2 / 2 * mpmath.sin(2 * phi))],
            [F, p * mpmath.pi * (r0 + R * (1 - cos))**2, -N * T],
            [l0, l0 * T / ef_af, -lf],
            [R * phi, -lf / 2],
            [R * sin, -length / 2],
        ]
        return [float(abs(mpmath.fsum(terms)) / max(abs(t) for t in terms))
                for terms in equations]


@pytest.fixture(scope='session')
def exact_residual():
    """The 40-digit residuals of (4)-(8), as a fixture."""
    return exact_residuals
