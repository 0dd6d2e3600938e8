r"""The seed paper's equations (4)-(8), and the equilibrium curve they reduce to.

For a gauge pressure p and an imposed length l the five unknowns are the force F, the
fibre tension T, the fibre length lf, the arc radius R and its half-angle phi:

    (4)  2 E R^2 s / ri (sin phi - phi cos phi) + E lf s (r0 - ri) / ri
             + T sin phi * S - p (phi R^2 + 2 R r0 sin phi - R^2/2 sin 2 phi) = 0
    (5)  F + p pi (r0 + R (1 - cos phi))^2 - N T = 0
    (6)  l0 (1 + T / (Ef Af)) - lf = 0
    (7)  R phi - lf / 2 = 0
    (8)  R sin phi - l / 2 = 0

with S = sum of cos(2 pi n / N) over |n| <= N/4. For a fixed length, (8), (7) and (6)
give R = l / (2 sin phi), lf = l phi / sin phi and T = Ef Af (lf / l0 - 1) in phi, and
(4), divided by l, is linear in p:

    M(phi) - p P(phi) = 0,   M = (l k / 4) a + K_r b + S T sin(phi) / l,
                             P = (l / 4) d + r0,

with k = 2 E s / ri, K_r = E s (r0 - ri) / ri and the shape functions
a = (sin phi - phi cos phi) / sin^2 phi, d = (phi - sin phi cos phi) / sin^2 phi,
b = phi / sin phi. So each angle has one pressure, p = M / P, and with (5) one force:
that is the **equilibrium curve** of the length, along which the solver searches
(:func:`curve_point`). The forward solve finds where its pressure is p, the inverse
where its force is F.

The curve starts at phi = 0 at the bulging pressure p* = K_r / r0. Below it the wall
stays straight (:func:`straight_state`): where l > l0 the taut fibres pull through the
straight tube, F = N Ef Af (l / l0 - 1) - p pi r0^2, and the bulged branch continues
that force at p*; where l <= l0 the fibres are slack.

Everything here is plain arithmetic on floats with :mod:`math`, so that
:mod:`sfm_core.solve`'s kernel can be compiled by numba as it is.
"""

from __future__ import annotations

import math
from typing import Final, NamedTuple

import numpy as np

from .params import ModelConstants, MuscleParameters

# Below this angle the shape functions are their Taylor series (to phi^15, exact to
# rounding there): the closed forms lose about 2 log10(1/phi) digits to cancellation.
SMALL_ANGLE: Final = 0.25


def _named(cls, fields):
    """The named tuple ``cls`` of a tuple of its ``fields``, as numba compiles it."""
    return cls(*fields)


# in CPython tuple.__new__, at half the cost of a class call (a fifth of a curve point);
# sfm_core.compiled gives the compiled kernel _named back
_new_named = tuple.__new__


class CurvePoint(NamedTuple):
    """The equilibrium curve of one length at one angle phi, with its slopes."""

    pressure: float           # p = M / P                               [Pa]
    pressure_slope: float     # dp / dphi                               [Pa/rad]
    lever: float              # P = (l / 4) d + r0, what p multiplies   [m]
    lever_slope: float        # dP / dphi                               [m/rad]
    force: float              # F = N T - p pi r_max^2, eq. (5)         [N]
    force_slope: float        # dF / dphi                               [N/rad]
    sin_phi: float            # the angle's sine and cosine, for whoever needs them
    cos_phi: float


def shape_functions(phi: float) -> tuple[float, float, float, float, float, float, float]:
    """The shape functions ``(a, d, b - 1, a', d', sin phi, cos phi)`` at 0 <= phi <= pi / 2.

    b - 1 = (phi - sin phi) / sin phi is returned rather than b because it is what the
    fibre strain needs without cancellation. At phi = 0 they are their limits.
    """
    if phi < SMALL_ANGLE:
        x = phi * phi
        a = phi * (1 / 3 + x * (7 / 90 + x * (31 / 2520 + x * (127 / 75600 + x * (
            73 / 342144 + x * (1414477 / 54486432000 + x * 8191 / 2668723200))))))
        d = phi * (2 / 3 + x * (4 / 45 + x * (4 / 315 + x * (8 / 4725 + x * (
            4 / 18711 + x * (5528 / 212837625 + x * 8 / 2606175))))))
        b_minus_1 = x * (1 / 6 + x * (7 / 360 + x * (31 / 15120 + x * (127 / 604800 + x * (
            73 / 3421440 + x * (1414477 / 653837184000 + x * 8191 / 37362124800))))))
        a_slope = 1 / 3 + x * (7 / 30 + x * (31 / 504 + x * (127 / 10800 + x * (
            73 / 38016 + x * (1414477 / 4953312000 + x * 8191 / 205286400)))))
        d_slope = 2 / 3 + x * (4 / 15 + x * (4 / 63 + x * (8 / 675 + x * (
            4 / 2079 + x * (5528 / 19348875 + x * 8 / 200475)))))
        return a, d, b_minus_1, a_slope, d_slope, math.sin(phi), math.cos(phi)
    sin_phi, cos_phi = math.sin(phi), math.cos(phi)
    inv_sin = 1.0 / sin_phi
    a = (sin_phi - phi * cos_phi) * inv_sin * inv_sin
    d = (phi - sin_phi * cos_phi) * inv_sin * inv_sin
    return (a, d, (phi - sin_phi) * inv_sin, (phi - 2.0 * cos_phi * a) * inv_sin,
            2.0 - 2.0 * cos_phi * d * inv_sin, sin_phi, cos_phi)


def fibre_strain(c: ModelConstants, length: float, b_minus_1: float) -> float:
    """The fibre strain lf / l0 - 1 = T / (Ef Af) [1], eq. (6) with lf = l b from (7), (8)."""
    return (length - c.initial_length) / c.initial_length * (1.0 + b_minus_1) + b_minus_1


def curve_terms(c: ModelConstants, length: float, phi: float
                ) -> tuple[float, float, float, float, float, float, float, float]:
    """The equilibrium curve of ``length`` [m] at ``phi`` [rad], as plain floats.

    ``(p, dp/dphi, P, dP/dphi, fibre strain, a, sin phi, cos phi)``: the pressure at
    which phi is an equilibrium (eq. 4 solved for p), its slope along the curve, the
    lever P it multiplies and that one's slope, the fibre strain T / (Ef Af) and the
    shape function a there. A plain tuple, which compiled code passes unboxed: a
    warm-started search needs only the first two, at the cost of a few multiplications.
    """
    a, d, b_minus_1, a_slope, d_slope, sin_phi, cos_phi = shape_functions(phi)
    # the record unpacked once: a field lookup costs as much as a multiplication here
    quarter_k, cap_stretch, r0, _, l0, _, fibre_sum, _, _, _, _ = c
    quarter_length, per_length = 0.25 * length, 1.0 / length
    strain = fibre_strain(c, length, b_minus_1)
    resisting = (length * quarter_k * a + cap_stretch * (1.0 + b_minus_1)
                 + fibre_sum * strain * sin_phi * per_length)                    # M
    resisting_slope = (length * quarter_k * a_slope + cap_stretch * a
                       + fibre_sum * (1.0 / l0 - cos_phi * per_length))          # M'
    pushed, pushed_slope = quarter_length * d + r0, quarter_length * d_slope      # P, P'
    per_pushed = 1.0 / pushed          # one division: the search waits on each
    pressure = resisting * per_pushed
    pressure_slope = (resisting_slope - pressure * pushed_slope) * per_pushed
    return pressure, pressure_slope, pushed, pushed_slope, strain, a, sin_phi, cos_phi


def curve_point(c: ModelConstants, length: float, phi: float,
                with_force: bool = True) -> CurvePoint:
    """The equilibrium curve of ``length`` [m] at the angle ``phi`` [rad], 0 <= phi <= pi/2.

    The pressure p at which phi is an equilibrium (eq. 4 solved for p), the force F
    there (eq. 5), and their derivatives along the curve; the force NaN unless
    ``with_force`` (a search by pressure needs none).
    """
    (pressure, pressure_slope, pushed, pushed_slope, strain, a, sin_phi,
     cos_phi) = curve_terms(c, length, phi)
    if not with_force:
        return _new_named(CurvePoint, (pressure, pressure_slope, pushed, pushed_slope,
                                       math.nan, math.nan, sin_phi, cos_phi))
    _, _, r0, _, l0, ef_af, _, count, _, _, _ = c
    quarter_length = 0.25 * length
    tan_half = sin_phi / (1.0 + cos_phi)
    max_radius = r0 + 0.5 * length * tan_half
    area = math.pi * max_radius * max_radius
    force = count * ef_af * strain - pressure * area
    # dT/dphi = Ef Af (l / l0) a; d r_max / dphi = (l / 4) (1 + tan^2(phi / 2))
    force_slope = (count * ef_af * length / l0 * a - pressure_slope * area
                   - 2.0 * math.pi * pressure * max_radius * quarter_length
                   * (1.0 + tan_half * tan_half))
    return _new_named(CurvePoint, (pressure, pressure_slope, pushed, pushed_slope, force,
                                   force_slope, sin_phi, cos_phi))


class State(NamedTuple):
    """The other unknowns at an equilibrium angle, from equations (8), (7), (6), (5)."""

    curvature_radius: float   # R = l / (2 sin phi)          [m]
    fibre_length: float       # lf = 2 R phi                 [m]
    fibre_tension: float      # T = Ef Af (lf / l0 - 1)      [N]
    force: float              # F = N T - p pi r_max^2       [N]
    max_radius: float         # r_max = r0 + R (1 - cos phi) [m]
    max_strain: float         # (r_max - ri) / ri            [1]
    fibre_strain: float       # T / (Ef Af)                  [1]
    volume: float             # the chamber's volume         [m^3]


def state_terms(c: ModelConstants, pressure: float, length: float, phi: float
                ) -> tuple[float, float, float, float, float, float, float, float]:
    """:func:`state`'s fields as a plain tuple, which compiled code passes unboxed."""
    # by index: an unpacked, unused float is boxed in compiled code
    shape = shape_functions(phi)
    d, b_minus_1, d_slope, sin_phi, cos_phi = shape[1], shape[2], shape[4], shape[5], shape[6]
    _, _, r0, ri, _, ef_af, _, count, _, _, _ = c
    strain = fibre_strain(c, length, b_minus_1)
    tension = ef_af * strain
    # r0 + R (1 - cos phi) = r0 + (l / 2) tan(phi / 2), without the cancellation
    max_radius = r0 + 0.5 * length * sin_phi / (1.0 + cos_phi)
    force = count * tension - pressure * math.pi * max_radius * max_radius
    h = volume_shape(phi, d_slope)
    volume = math.pi * length * (r0 * r0 + length * (0.5 * r0 * d + 0.25 * length * h))
    return (0.5 * length / sin_phi, length * (1.0 + b_minus_1), tension, force, max_radius,
            (max_radius - ri) / ri, strain, volume)


def volume_shape(phi: float, d_slope: float) -> float:
    """The volume's shape function h = (d' - 2/3) / 2 (see :func:`state`)."""
    if phi < SMALL_ANGLE:         # d' - 2/3 cancels at small phi: h's own series
        x = phi * phi
        return x * (2 / 15 + x * (2 / 63 + x * (4 / 675 + x * (2 / 2079 + x * (
            2764 / 19348875 + x * 4 / 200475)))))
    return 0.5 * d_slope - 1.0 / 3.0


def _d_curvature(phi: float, d: float, d_slope: float, sin_phi: float,
                 cos_phi: float) -> float:
    """The curvature d'' = 2 (d - sin phi cos phi d') / sin^2 phi (a series at small phi)."""
    if phi < SMALL_ANGLE:
        x = phi * phi
        # the derivative of d' = 2/3 + 4/15 x + 4/63 x^2 + ... term by term
        return phi * (8 / 15 + x * (16 / 63 + x * (48 / 675 + x * (32 / 2079 + x * (
            55280 / 19348875 + x * 96 / 200475)))))
    return 2.0 * (d - sin_phi * cos_phi * d_slope) / (sin_phi * sin_phi)


def state(c: ModelConstants, pressure: float, length: float, phi: float) -> State:
    """The :class:`State` at an equilibrium angle 0 < phi <= pi / 2.

    The volume is the solid of revolution of the wall's arc between the caps:
    V = pi (r0^2 l + r0 l^2 d / 2 + l^3 h / 4), the integral of pi r(z)^2 over the
    length with r = r0 + R (cos psi - cos phi), z = R sin psi, and
    h = (sin phi - phi cos phi - sin^3 phi / 3) / sin^3 phi = (d' - 2/3) / 2.
    """
    return _new_named(State, state_terms(c, pressure, length, phi))


def straight_state(c: ModelConstants, pressure: float, length: float) -> State:
    """The :class:`State` of the straight tube (phi = 0): a stretched muscle below p*.

    As phi -> 0, eq. (4) divided by l tends to K_r - p r0: below the bulging pressure
    p* = K_r / r0 = E s (r0 - ri) / (ri r0) the wall's hoop pre-stress on the caps holds
    it straight, whatever its fibres carry. (8), (7) and (6) at phi = 0 give lf = l and
    T = Ef Af (l / l0 - 1); (5) gives F = N T - p pi r0^2. The arc's radius R is
    infinite, the widest section is the caps' r0 and the volume a cylinder's.
    """
    r0 = c.end_cap_radius
    cap_area = math.pi * r0 * r0
    strain = (length - c.initial_length) / c.initial_length
    tension = c.fibre_stiffness * strain
    return _new_named(State, (math.inf, length, tension,
                              c.fibre_count * tension - pressure * cap_area, r0,
                              (r0 - c.chamber_radius) / c.chamber_radius, strain,
                              cap_area * length))


def straight_sensitivities(c: ModelConstants) -> tuple[float, float]:
    """``(dF/dl [N/m], dF/dp [N/Pa])`` of the straight tube: N Ef Af / l0 and -pi r0^2."""
    return (c.fibre_count * c.fibre_stiffness / c.initial_length,
            -math.pi * c.end_cap_radius * c.end_cap_radius)


def force_sensitivities(c: ModelConstants, pressure: float, length: float, phi: float,
                        point=None):
    """``(dF/dl [N/m], dF/dp [N/Pa])`` at an equilibrium, by the implicit function theorem.

    On the curve p = M / P fixes phi, so dphi/dp = 1 / (dp/dphi) and dphi/dl =
    -(dp/dl) / (dp/dphi); the chain rule through F = N T(phi, l) - p pi r_max(phi, l)^2
    gives the rest. ``point``: the curve point there, if the caller has it.
    """
    a, d, b_minus_1, _, _, sin_phi, cos_phi = shape_functions(phi)
    point = curve_point(c, length, phi, False) if point is None else point
    quarter_length = 0.25 * length
    pressure_per_length = _pressure_per_length(c, point.pressure, length, a, d, sin_phi)
    phi_per_pressure = 1.0 / point.pressure_slope
    phi_per_length = -pressure_per_length * phi_per_pressure
    tan_half = sin_phi / (1.0 + cos_phi)
    max_radius = c.end_cap_radius + 0.5 * length * tan_half
    radius_per_phi = quarter_length * (1.0 + tan_half * tan_half)
    tension_per_phi = c.fibre_stiffness * length / c.initial_length * a
    tension_per_length = c.fibre_stiffness * (1.0 + b_minus_1) / c.initial_length
    push = 2.0 * math.pi * pressure * max_radius
    force_per_length = (c.fibre_count * (tension_per_length + tension_per_phi * phi_per_length)
                        - push * (0.5 * tan_half + radius_per_phi * phi_per_length))
    force_per_pressure = (c.fibre_count * tension_per_phi * phi_per_pressure
                          - math.pi * max_radius * max_radius
                          - push * radius_per_phi * phi_per_pressure)
    return force_per_length, force_per_pressure


def _pressure_per_length(c: ModelConstants, pressure: float, length: float, a: float,
                         d: float, sin_phi: float) -> float:
    """dp/dl [Pa/m] along the curve at constant phi: (dM/dl - p dP/dl) / P.

    From M = (l k / 4) a + K_r b + S Ef Af (phi / l0 - sin phi / l) and P = (l / 4) d + r0.
    """
    pushed = 0.25 * length * d + c.end_cap_radius
    return (c.quarter_membrane * a + c.fibre_sum * sin_phi / (length * length)
            - pressure * 0.25 * d) / pushed


def volume_sensitivities(c: ModelConstants, pressure: float, length: float,
                         phi: float) -> tuple[float, float]:
    """``(dV/dp [m^3/Pa], dV/dl [m^2])`` at an equilibrium angle 0 < phi <= pi / 2.

    The volume of :func:`state` in phi and l, and the curve fixing phi (the implicit
    function theorem, as :func:`force_sensitivities`): dV/dp = V_phi / (dp/dphi),
    dV/dl = V_l - V_phi (dp/dl) / (dp/dphi).
    """
    a, d, _, _, d_slope, sin_phi, cos_phi = shape_functions(phi)
    r0 = c.end_cap_radius
    h = volume_shape(phi, d_slope)
    h_slope = 0.5 * _d_curvature(phi, d, d_slope, sin_phi, cos_phi)
    volume_per_length = math.pi * (r0 * r0 + length * r0 * d + 0.75 * length * length * h)
    volume_per_phi = math.pi * length * length * (0.5 * r0 * d_slope + 0.25 * length * h_slope)
    phi_per_pressure = 1.0 / curve_terms(c, length, phi)[1]
    return (volume_per_phi * phi_per_pressure,
            volume_per_length - volume_per_phi * phi_per_pressure
            * _pressure_per_length(c, pressure, length, a, d, sin_phi))


def paper_terms(params: MuscleParameters, pressure, length, force, fibre_tension,
                fibre_length, curvature_radius, phi, sin=np.sin, cos=np.cos, pi=math.pi,
                number=float, fibre_sum=None):
    """The terms of equations (4)-(8) [N, N, m, m, m] as printed in the paper, to check with.

    Each equation is the sum of its terms. ``sin``, ``cos``, ``pi`` and ``number`` (to
    convert the parameters) choose the arithmetic: numpy's by default, mpmath's for the
    tests' 40-digit check, math's (with ``fibre_sum``, S, given) for the naive fsolve.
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
