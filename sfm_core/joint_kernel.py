"""The joint inverse's Newton on its two muscles' wall angles, on floats.

Typed Python over :mod:`math`, compiled by mypyc beside the solver kernel (setup.py's
``KERNEL_MODULES``) or run as it is: the same answers. It is the inner loop of
:func:`sfm_core.joint.joint_inverse`, which the joint node runs once a target: written
here, on floats, so that its dozen curve points a solve cost no Python frames (the
joint node's target callback took 2.8x the muscle node's with it in Python).

Along its equilibrium curve each muscle's pull F_i and stiffness k_i = dF_i/dl depend
on its wall angle phi_i alone (eq. 4 gives the pressure), so the joint's equations

    F1(phi1) - F2(phi2) = tau / r,    k1(phi1) + k2(phi2) = K / r^2

are two in (phi1, phi2), with no inner solve.
"""

from __future__ import annotations

import math
from typing import Final, NamedTuple, Optional

from .equilibrium import CurvePoint, curve_point, force_sensitivities
from .kernel import slack_angle
from .params import ModelConstants

#: Newton steps allowed before the sampled search decides.
NEWTON_ITERATIONS: Final = 30
_HALF_PI: Final = 0.5 * math.pi


class NewtonPoint(NamedTuple):
    """Both muscles where the Newton settled (flexor first)."""

    flexor_angle: float          # phi1                        [rad]
    extensor_angle: float        # phi2                        [rad]
    flexor_point: CurvePoint     # the flexor's curve there
    extensor_point: CurvePoint
    flexor_stiffness: float      # k1 = dF1/dl                 [N/m]
    extensor_stiffness: float    # k2 = dF2/dl                 [N/m]


def series_strain_angle(c: ModelConstants, length: float, strain: float) -> float:
    """The root of the strain's series (l / l0) (1 + phi^2 / 6) - 1 = ``strain``, <= pi / 2."""
    return min(math.sqrt(6.0 * max((1.0 + strain) * c.initial_length / length - 1.0, 0.0)),
               _HALF_PI)


def newton_start(c: ModelConstants, length: float) -> tuple[float, float]:
    """``(lowest, first)`` wall angle [rad] of the Newton search of one muscle.

    The lowest is where its fibres tighten, the solves' own start (below the exact
    angle by at most 7e-4 at 10 % contraction); the first is 0.3 of the way from there
    to about where the fibres reach their limit, from the strain's series.
    """
    lowest = slack_angle(c, length)
    limit = series_strain_angle(c, length, c.max_fibre_strain)
    return lowest, lowest + 0.3 * max(limit - lowest, 0.0)


def branch_point(c: ModelConstants, length: float, phi: float,
                 with_force: bool = True) -> tuple[CurvePoint, float]:
    """``(curve point, k)``: the equilibrium curve at ``phi`` and dF/dl [N/m] there."""
    point = curve_point(c, length, phi, with_force)
    return point, force_sensitivities(c, point.pressure, length, phi, point)[0]


def wall_angle_newton(flexor: ModelConstants, flexor_length: float,
                      extensor: ModelConstants, extensor_length: float,
                      torque_pull: float, stiffness_sum: float) -> Optional[NewtonPoint]:
    """Both wall angles where F1 - F2 = ``torque_pull`` [N] and k1 + k2 = ``stiffness_sum``.

    ``torque_pull`` is tau / r, ``stiffness_sum`` K / r^2 [N/m]. dk_i/dphi_i comes from a
    forward difference first, then from the last two iterates (secant); each angle
    starts and stays where its fibres are taut (:func:`newton_start`). None where a
    muscle's fibres are at their limit straight, where a step is undefined, or where it
    does not settle within :data:`NEWTON_ITERATIONS`; whether the point found pulls on
    the physical branches within the pressure bound is the caller's to check.
    """
    c1, c2, l1, l2 = flexor, extensor, flexor_length, extensor_length
    lo1, x1 = newton_start(c1, l1)
    lo2, x2 = newton_start(c2, l2)
    if not (x1 > 0.0 and x2 > 0.0):
        return None                    # a muscle whose fibres are at their limit straight
    q1, k1 = branch_point(c1, l1, x1)
    q2, k2 = branch_point(c2, l2, x2)
    # the first slopes of k by a forward difference
    h1, h2 = 1e-7 * x1, 1e-7 * x2
    slope1 = (branch_point(c1, l1, x1 + h1, False)[1] - k1) / h1
    slope2 = (branch_point(c2, l2, x2 + h2, False)[1] - k2) / h2
    for _ in range(NEWTON_ITERATIONS):
        g1 = q1.force - q2.force - torque_pull
        g2 = k1 + k2 - stiffness_sum
        a, b = q1.force_slope, -q2.force_slope
        determinant = a * slope2 - b * slope1
        if not (determinant != 0.0 and math.isfinite(determinant)):
            return None
        step1 = (slope2 * g1 - b * g2) / determinant
        step2 = (a * g2 - slope1 * g1) / determinant
        # kept where the fibres are taut (below, the curve is not the muscle's)
        new1 = min(max(x1 - step1, lo1), _HALF_PI)
        new2 = min(max(x2 - step2, lo2), _HALF_PI)
        p1, new_k1 = branch_point(c1, l1, new1)
        p2, new_k2 = branch_point(c2, l2, new2)
        if new1 != x1:
            slope1 = (new_k1 - k1) / (new1 - x1)
        if new2 != x2:
            slope2 = (new_k2 - k2) / (new2 - x2)
        x1, x2, q1, q2, k1, k2 = new1, new2, p1, p2, new_k1, new_k2
        # a step this small leaves an error far below rounding (the last was ~1e-3 of it)
        if abs(step1) <= 1e-9 * x1 and abs(step2) <= 1e-9 * x2:
            return NewtonPoint(x1, x2, q1, q2, k1, k2)
    return None
