r"""The seed paper's equations (4)-(8), and the one scalar equation they reduce to.

For a gauge pressure p and an imposed length l the five unknowns are the force F, the
fibre tension T, the fibre length lf, the arc radius R and its half-angle phi:

    (4)  2 E R^2 s / ri (sin phi - phi cos phi) + E lf s (r0 - ri) / ri
             + T sin phi * S - p (phi R^2 + 2 R r0 sin phi - R^2/2 sin 2 phi) = 0
    (5)  F + p pi (r0 + R (1 - cos phi))^2 - N T = 0
    (6)  l0 (1 + T / (Ef Af)) - lf = 0
    (7)  R phi - lf / 2 = 0
    (8)  R sin phi - l / 2 = 0

with S = sum of cos(2 pi n / N) over |n| <= N/4. Equations (8), (7), (6) give R, lf and T
explicitly in phi, (5) gives F; what remains is (4) in phi alone. Divided by l (so that
it keeps its scale as l changes) it reads

    G(phi) = (l k / 4) a(phi) - (l p / 4) d(phi) + K_r b(phi) - p r0
             + (S Ef Af / l) (l phi / l0 - sin phi)                         [N/m]

with k = 2 E s / ri, K_r = E s (r0 - ri) / ri and the shape functions

    a = (sin phi - phi cos phi) / sin^2 phi,   d = (phi - sin phi cos phi) / sin^2 phi,
    b = phi / sin phi.

The last term is S T sin phi / l, so its sign is the sign of the fibre tension.

Everything here is plain arithmetic over the values handed in, so one definition serves
Python floats (with :mod:`math`) and numpy arrays alike; the callers in :mod:`solve`
supply sin and cos and the three differences that lose digits at small phi
(:func:`small_angle_terms_scalar` / :func:`small_angle_terms_array`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .params import MuscleParameters

# Below this angle the differences sin - phi cos, phi - sin cos and phi - sin are taken
# from their Taylor series: the closed forms lose about 2 log10(1/phi) digits there, the
# series (to phi^11) are exact to rounding for phi < 0.1.
SMALL_ANGLE = 0.1
_PI = math.pi


def small_angle_series(phi, phi2):
    """Taylor series of (sin - phi cos, phi - sin cos, phi - sin) at small phi (phi2 = phi^2).

    Exact to rounding for phi < ``SMALL_ANGLE``.
    """
    phi3 = phi * phi2
    sin_minus_phi_cos = phi3 * (1 / 3 - phi2 * (1 / 30 - phi2 * (1 / 840 - phi2 * (
        1 / 45360 - phi2 / 3991680))))
    phi_minus_sin_cos = phi3 * (2 / 3 - phi2 * (2 / 15 - phi2 * (4 / 315 - phi2 * (
        2 / 2835 - phi2 * 4 / 155925))))
    phi_minus_sin = phi3 * (1 / 6 - phi2 * (1 / 120 - phi2 * (1 / 5040 - phi2 * (
        1 / 362880 - phi2 / 39916800))))
    return sin_minus_phi_cos, phi_minus_sin_cos, phi_minus_sin


def small_angle_terms_scalar(phi: float, sin_phi: float, cos_phi: float):
    """``(sin - phi cos, phi - sin cos, phi - sin)`` of a float, accurate at any phi."""
    if phi < SMALL_ANGLE:
        return small_angle_series(phi, phi * phi)
    return sin_phi - phi * cos_phi, phi - sin_phi * cos_phi, phi - sin_phi


def phi_minus_sin_scalar(phi: float, sin_phi: float) -> float:
    """``phi - sin phi`` of a float, accurate at any phi (the last of the three terms)."""
    return phi - sin_phi if phi >= SMALL_ANGLE else small_angle_series(phi, phi * phi)[2]


def small_angle_terms_array(phi: np.ndarray, sin_phi: np.ndarray, cos_phi: np.ndarray):
    """The same as :func:`small_angle_terms_scalar`, elementwise over arrays."""
    closed = (sin_phi - phi * cos_phi, phi - sin_phi * cos_phi, phi - sin_phi)
    small = phi < SMALL_ANGLE
    if not small.any():
        return closed
    series = small_angle_series(phi, phi * phi)
    return tuple(np.where(small, s, c) for s, c in zip(series, closed))


class Coefficients(NamedTuple):
    """The constants of G(phi) for one (pressure, length) pair, or arrays of them.

    Built once per solve (:func:`coefficients`) so that each evaluation of G is a
    handful of multiplications.
    """

    rubber: Any        # l k / 4                  [N/m]
    push: Any          # l p / 4                  [N/m]
    cap_stretch: Any   # K_r = E s (r0 - ri) / ri [N/m]
    cap_push: Any      # p r0                     [N/m]
    fibre: Any         # S Ef Af / l              [N/m]
    stretch: Any       # l / l0                   [1]
    elongation: Any    # (l - l0) / l0            [1]


def coefficients(params: MuscleParameters, pressure, length) -> Coefficients:
    """The :class:`Coefficients` of G at gauge pressure [Pa] and length [m]."""
    quarter_k, cap_stretch, r0, fibre_sum, l0 = params.equation_constants
    # tuple.__new__: a NamedTuple's own __new__ costs twice as much, once per solve
    return tuple.__new__(Coefficients, (quarter_k * length, 0.25 * length * pressure,
                                        cap_stretch, pressure * r0, fibre_sum / length,
                                        length / l0, (length - l0) / l0))


def reduced_equation(phi, sin_phi, cos_phi, terms, coeffs: Coefficients):
    """G(phi) and dG/dphi, equation (4) with (6)-(8) substituted, divided by l [N/m].

    Parameters
    ----------
    phi, sin_phi, cos_phi : numeric [rad], [1], [1]
        The half-angle and its sine and cosine; 0 < phi < pi.
    terms : tuple
        ``small_angle_terms_*(phi, sin_phi, cos_phi)``.
    coeffs : Coefficients

    Returns
    -------
    (G, dG/dphi) : numeric [N/m], [N/m/rad]
    """
    rubber, push, cap_stretch, cap_push, fibre, stretch, elongation = coeffs
    sin_minus_phi_cos, phi_minus_sin_cos, phi_minus_sin = terms
    inv_sin = 1.0 / sin_phi
    a = sin_minus_phi_cos * inv_sin * inv_sin
    # the rubber's and the pressure's barrel terms, (l k / 4) a - (l p / 4) d
    barrel = rubber * a - push * phi_minus_sin_cos * inv_sin * inv_sin
    # l phi / l0 - sin phi, split so that l ~ l0 and small phi lose no digits
    fibre_stretch = elongation * phi + phi_minus_sin
    value = barrel + cap_stretch * phi * inv_sin - cap_push + fibre * fibre_stretch
    # with a' = (phi - 2 cos a) / sin, d' = 2 - 2 cos d / sin and b' = a
    slope = (inv_sin * (rubber * phi - 2.0 * cos_phi * barrel) - 2.0 * push
             + cap_stretch * a + fibre * (stretch - cos_phi))
    return value, slope


def geometry(phi, sin_phi, phi_minus_sin, pressure, length, params: MuscleParameters,
             tan_half):
    """The other four unknowns at an equilibrium angle, from equations (8), (7), (6), (5).

    ``phi_minus_sin`` (the last of the small-angle terms) and ``tan_half``,
    tan(phi / 2), are passed in like sin so that floats and arrays share this
    definition.

    Returns
    -------
    (curvature_radius [m], fibre_length [m], fibre_tension [N], force [N],
     max_radius [m], max_strain [1])
    """
    l0, fibre_stiffness, r0, fibre_count, ri = params.geometry_constants
    curvature_radius = 0.5 * length / sin_phi                            # (8)
    fibre_length = 2.0 * curvature_radius * phi                           # (7)
    # (6): T = Ef Af (lf / l0 - 1) = Ef Af (l phi / l0 - sin phi) / sin phi
    fibre_tension = fibre_stiffness * ((length - l0) / l0 * phi + phi_minus_sin) / sin_phi
    # r0 + R (1 - cos phi) = r0 + (l / 2) tan(phi / 2), without the cancellation
    max_radius = r0 + 0.5 * length * tan_half
    force = fibre_count * fibre_tension - pressure * _PI * max_radius * max_radius  # (5)
    max_strain = (max_radius - ri) / ri
    return curvature_radius, fibre_length, fibre_tension, force, max_radius, max_strain


def equilibrium_pressure(phi, sin_phi, cos_phi, terms, tan_half, coeffs: Coefficients,
                         length, params: MuscleParameters):
    """Equation (4) solved for p at a given angle, with the force it implies.

    G is linear in p, G = M(phi) - p P(phi), so each angle phi on the equilibrium curve
    of a length l has one pressure p = M / P. The inverse solves walk along this curve.
    ``coeffs`` are ``coefficients(params, 0.0, length)``: the terms of G without p.

    Returns
    -------
    (pressure [Pa], dpressure/dphi [Pa/rad], force [N], dforce/dphi [N/rad])
        The force is equation (5) at that pressure; the derivatives are along the curve.
    """
    rubber, _, cap_stretch, _, fibre, stretch, elongation = coeffs
    sin_minus_phi_cos, phi_minus_sin_cos, phi_minus_sin = terms
    inv_sin = 1.0 / sin_phi
    a = sin_minus_phi_cos * inv_sin * inv_sin
    d = phi_minus_sin_cos * inv_sin * inv_sin
    quarter_length = 0.25 * length
    fibre_stretch = elongation * phi + phi_minus_sin
    resisting = rubber * a + cap_stretch * phi * inv_sin + fibre * fibre_stretch   # M
    resisting_slope = (rubber * (phi - 2.0 * cos_phi * a) * inv_sin + cap_stretch * a
                       + fibre * (stretch - cos_phi))
    _, fibre_stiffness, r0, fibre_count, _ = params.geometry_constants
    pushed = quarter_length * d + r0                                              # P
    pushed_slope = quarter_length * (2.0 - 2.0 * cos_phi * d * inv_sin)
    pressure = resisting / pushed
    pressure_slope = (resisting_slope - pressure * pushed_slope) / pushed
    # (6) and (5) along the curve: N T = N Ef Af (l phi / l0 - sin phi) / sin phi
    fibres = fibre_count * fibre_stiffness
    max_radius = r0 + 0.5 * length * tan_half
    area = _PI * max_radius * max_radius
    force = fibres * fibre_stretch * inv_sin - pressure * area
    force_slope = (fibres * stretch * a - pressure_slope * area
                   - pressure * 0.5 * _PI * length * max_radius
                   * (1.0 + tan_half * tan_half))
    return pressure, pressure_slope, force, force_slope


def paper_terms(params: MuscleParameters, pressure, length, force, fibre_tension,
                fibre_length, curvature_radius, phi, sin=np.sin, cos=np.cos, pi=math.pi,
                number=float, fibre_sum=None):
    """The terms of equations (4)-(8), written straight from the paper.

    Each equation is the sum of its terms. ``sin``, ``cos``, ``pi`` and ``number`` (to
    convert the parameters) choose the arithmetic: numpy by default; the tests pass
    mpmath's to check solutions in 40 digits, the benchmark math's for its naive fsolve
    (with ``fibre_sum``, S, computed once). This is the paper's form, independent of
    the reduced equation the solver uses.

    Returns
    -------
    tuple of 5 tuples
        The terms of (4), (5), (6), (7), (8): [N], [N], [m], [m], [m].
    """
    E, s, ri, r0 = (number(params.rubber_youngs_modulus), number(params.wall_thickness),
                    number(params.chamber_radius), number(params.end_cap_radius))
    l0 = number(params.initial_length)
    ef_af = number(params.fibre_youngs_modulus) * number(params.fibre_area)
    N = params.fibre_count
    S = fibre_sum if fibre_sum is not None else sum(
        cos(2 * pi * n / N) for n in range(-(N // 4), N // 4 + 1))
    p, R, T, lf = pressure, curvature_radius, fibre_tension, fibre_length
    return (
        (2 * E * R**2 * s / ri * (sin(phi) - phi * cos(phi)), E * lf * s * (r0 - ri) / ri,
         T * sin(phi) * S, -p * (phi * R**2 + 2 * R * r0 * sin(phi) - R**2 / 2 * sin(2 * phi))),
        (force, p * pi * (r0 + R * (1 - cos(phi)))**2, -N * T),
        (l0, l0 * T / ef_af, -lf),
        (R * phi, -lf / 2),
        (R * sin(phi), -length / 2),
    )


def residuals(params: MuscleParameters, pressure, length, force, fibre_tension,
              fibre_length, curvature_radius, phi):
    """Relative residuals of equations (4)-(8), from :func:`paper_terms`.

    Each residual is divided by the largest magnitude among its equation's terms, so 0
    is exact and 1e-16 is rounding (double precision: at small phi the paper's form
    itself loses digits; the tests use 40-digit arithmetic there).

    Returns
    -------
    ndarray, shape (5, ...) [1]
        Residuals of (4), (5), (6), (7), (8), in that order.
    """
    def relative(terms):
        scale = np.max([np.abs(t) for t in terms], axis=0)
        return np.abs(sum(terms)) / scale

    return np.array([relative(terms) for terms in paper_terms(
        params, pressure, length, force, fibre_tension, fibre_length, curvature_radius, phi)])
