"""Solves of the equilibrium: forward, inverse, threshold, equilibrium length, stiffness.

Every entry point accepts floats or numpy arrays (broadcast together) and returns an
:class:`~sfm_core.results.Equilibrium`. Floats take a pure-Python path, because numpy
calls on one element cost about a microsecond each and a solve makes dozens; arrays take
a vectorised path. Both evaluate the same equations from :mod:`sfm_core.equilibrium`,
follow the same steps, and are held by the tests to agree (to 1e-13 in phi: the array
path takes sine and cosine from tan(phi / 2), which numpy vectorises, see
:func:`_trig_array`).

The physical equilibrium is the smallest root phi of the reduced equation G on (0, pi),
the one reached continuously from the straight tube. With g0 = G(0+) = K_r - p r0:

1. g0 >= 0 (p at or below the inflation pressure): G > 0 wherever the fibres are taut,
   so no barrel with taut fibres exists: ``SLACK``.
2. For l < l0 the fibres are slack up to phi0, where phi0 / sin phi0 = l0 / l (T = 0).
   The search starts at a point at or below phi0 (a series guess of it, where T <= 0);
   G >= 0 there puts the first root below phi0, with T < 0: ``SLACK``. A first root
   found between that start and phi0 has T <= 0 and is reported ``SLACK`` too.
3. Otherwise the root lies above the start (above 0 for l >= l0), where G < 0. The
   first step goes to the root of the Taylor cubic of a model of G that keeps the
   fibre term, most of G's curvature, exact (:func:`_taylor_model_step`): within
   ~1e-4 of the root where the fibres hold the barrel. Halley steps (Newton corrected
   by G''/G' of the last two iterates), kept inside a bracket that narrows as they
   go, converge from there: three or four evaluations of G in all over the working
   range. Below p = 2 E s / ri, G(pi-) = +inf and pi closes the bracket. Above it
   the rubber alone cannot contain the barrel and G falls to -inf near pi, which
   makes a second, spurious root with fibres stretched many-fold. Where G is
   negative and falls, a step cannot tell a dip before the hump of G from its far
   side: a step to the root of the model itself is tried first
   (:func:`_fibre_model_step`), then a scan of (lo, pi) for the first cell where G
   turns positive, with a search for the top of a hump narrower than the scan's
   grid. No positive G at all means the fibres cannot hold the pressure:
   ``NO_EQUILIBRIUM``; so does a root within 1e-6 of pi, where rounding decides G.

A scalar forward solve takes the common case -- a first step that lands in the
bracket, then Halley steps while G rises -- through :func:`_common_case_scalar`, the
same steps written out in one function (each call and tuple costs a few per cent of
a solve measured against fsolve), and everything else through the full search.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .equilibrium import (SMALL_ANGLE, Coefficients, coefficients, equilibrium_pressure,
                          geometry, phi_minus_sin_scalar, reduced_equation,
                          small_angle_series, small_angle_terms_array,
                          small_angle_terms_scalar)
from .params import MuscleParameters
from .results import Equilibrium, Status, Stiffness

#: Iterations allowed before a solve reports ``NOT_CONVERGED``.
MAX_ITERATIONS = 100
#: Convergence: the error left after a Newton step, relative to phi.
_TOLERANCE = 4.0 * sys.float_info.epsilon     # a float: numpy scalars are slow in loops
#: A hump of the inverse's pressure curve pinned to this relative width without
#: reaching the target counts as unreachable: bisection gets there in ~30 steps.
_HUMP_WIDTH = 1e-9
#: ... or to this absolute width [rad].
_HUMP_FLOOR = 1e-12
#: The fibre-model step (below) needs only this relative accuracy: it is a start.
_MODEL_STEP = 1e-4
#: Newton steps on the Taylor cubic of the first step, and the relative error left
#: that ends them (the model itself is good to ~1e-4).
_TAYLOR_ITERATIONS = 8
_TAYLOR_ERROR = 1e-5
#: Relative step below which the array path hands a bracketed point to plain Newton.
_POLISH_STEP = 1e-4
_POLISH_ITERATIONS = 12
#: Grid of the fallback scan for the first cell where G turns positive.
_SCAN_POINTS = 128
#: Bisections that locate the top of a hump of G narrower than the scan's grid.
_HUMP_BISECTIONS = 48
#: Stay this far inside (0, pi): sin(phi) must not round to 0.
_PI_MARGIN = 1e-9
_UPPER = math.pi - _PI_MARGIN
#: A root above this angle is reported NO_EQUILIBRIUM. There G's barrel terms are
#: each ~l p / (pi - phi)^2 and, near the membrane pressure, cancel: rounding decides
#: the sign of G. The barrel would be strained ~l / (ri (pi - phi)), millions of times:
#: such a root is the spurious one, never the physical equilibrium.
_RESOLVED = math.pi - 1e-6
#: Default bound of the inverse solve: 10 bar gauge [Pa].
DEFAULT_MAX_PRESSURE = 1.0e6

_NAN = math.nan
_PI = math.pi
_INF = math.inf
_TOLERANCE2 = 2.0 * _TOLERANCE
#: Steps below this (relative) count as local for the curvature-based stop.
_LOCAL_STEP = 1e-6
# Enum members as module constants: the scalar path compares statuses in its loop.
_OK, _SLACK = Status.OK, Status.SLACK


# ====================================================================================
# scalar path
# ====================================================================================

def _taut_angle_guess_squared(stretch):
    """The square of a lower bound of phi0 (sin(phi0) / phi0 = stretch = l / l0 < 1).

    The inverse of sin(phi)/phi = 1 - phi^2/6 + phi^4/120 to second order: its root
    lies below phi0 by 1e-7 (relative) at 1 % contraction, 7e-4 at 10 %, 2 % at 50 %.
    Plain arithmetic, for floats and arrays alike.
    """
    contraction = 1.0 - stretch
    return 6.0 * contraction * (1.0 + 0.3 * contraction)


def _taut_angle_guess(stretch):
    """The guess of phi0 over an array of stretches."""
    return np.minimum(np.sqrt(_taut_angle_guess_squared(stretch)), _UPPER)


def _taut_angle_guess_scalar(stretch: float) -> float:
    """The guess of phi0 for one stretch (math, not numpy: this is the hot path)."""
    return min(math.sqrt(_taut_angle_guess_squared(stretch)), _UPPER)


def _taut_angle_scalar(stretch: float) -> float:
    """phi0 in (0, pi) with sin(phi0) / phi0 = stretch = l / l0 < 1: where T = 0."""
    # h = stretch * phi - sin(phi) is convex on (0, pi), negative, then positive: Newton
    # from the guess (left of the root) overshoots right once, then converges from
    # the right. h'' = sin(phi) is at hand: Halley's correction makes it cubic.
    phi = _taut_angle_guess_scalar(stretch)
    for _ in range(MAX_ITERATIONS):
        sin_phi = math.sin(phi)
        slope = stretch - math.cos(phi)
        step = (stretch * phi - sin_phi) / slope
        factor = 1.0 - 0.5 * step * sin_phi / slope
        if 0.5 < factor < 2.0:
            step /= factor
        phi = min(phi - step, _UPPER)
        if abs(step) <= 1e-5 * phi:    # cubic convergence: error ~1e-15 phi now
            break
    return phi


def _slack_start_scalar(stretch: float) -> float:
    """A start of the search at or below phi0, where the fibres are not yet taut.

    Any such start serves: a root between it and phi0 is the first root, with T <= 0,
    and the record reports it as slack. The guess is one when T <= 0 there.
    """
    phi = math.sqrt(_taut_angle_guess_squared(stretch))
    if phi < _UPPER and stretch * phi - math.sin(phi) <= 0.0:
        return phi
    return _taut_angle_scalar(stretch) * (1.0 - 1e-12)


def _halley(step, bend):
    """The Newton step corrected for curvature: step / (1 - step G'' / (2 G')).

    Halley's method with G''/G' (``bend``) taken from the last two iterates: it cuts
    the overshoot of a Newton step on a strongly convex G (the fibre term) by an order
    of magnitude, one evaluation fewer on most solves. A correction outside a factor 2
    is not trusted: the plain step is taken then.
    """
    factor = 1.0 - 0.5 * step * bend
    return step / factor if 0.5 < factor < 2.0 else step


def _converged(step, x, curvature):
    """True when the Newton step ``step`` from ``x`` leaves an error below the tolerance.

    After a step of size |step| the error is about curvature/2 * step^2 (quadratic
    convergence, curvature = |f''/f'| estimated from the last two iterates). The
    estimate is trusted only for steps already below 1e-6 x, where it is local.
    """
    size = abs(step)
    return size <= _TOLERANCE * x or (size <= _LOCAL_STEP * x
                                      and curvature * size * size <= _TOLERANCE2 * x)


def _evaluate_scalar(phi, coeffs):
    """G and G' at one float angle."""
    sin_phi, cos_phi = math.sin(phi), math.cos(phi)
    return reduced_equation(phi, sin_phi, cos_phi,
                            small_angle_terms_scalar(phi, sin_phi, cos_phi), coeffs)


def _lower_end_scalar(coeffs):
    """Steps 1 and 2 of the module doc: ``(status, lo, G(lo), G'(lo))``."""
    g0 = coeffs.cap_stretch - coeffs.cap_push
    if g0 >= 0.0:
        return _SLACK, 0.0, g0, 0.0
    stretch = coeffs.stretch
    if stretch < 1.0:
        lo = _slack_start_scalar(stretch)
        g, slope = _evaluate_scalar(lo, coeffs)
        return (_SLACK if g >= 0.0 else _OK), lo, g, slope
    # G(0+) and G'(0+) from the series a ~ phi/3, d ~ 2 phi/3, l phi/l0 - sin phi ~
    # (l/l0 - 1) phi; at l = l0 the fibre term is cubic and this slope may be small.
    slope = (coeffs.rubber - 2.0 * coeffs.push) / 3.0 + coeffs.fibre * coeffs.elongation
    return _OK, 0.0, g0, slope


def _scan_scalar(coeffs, lo):
    """First grid cell of (lo, pi) where G turns positive: ``(a, b, g, slope)`` or None.

    The fallback for a G that falls where the Newton iteration stands (a dip before
    the hump, or the far side of a hump): a Newton step cannot tell these apart. Where
    no grid point is positive, the top of the highest hump is located (bisection on
    the sign of G') so that a hump narrower than the grid is not missed.
    """
    width = (_UPPER - lo) / _SCAN_POINTS
    best_x, best_g = lo, -math.inf
    for k in range(1, _SCAN_POINTS + 1):
        x = lo + width * k
        g, slope = _evaluate_scalar(x, coeffs)
        if g > 0.0:
            return x - width, x, g, slope
        if g > best_g:
            best_x, best_g = x, g
    a, b = max(lo, best_x - width), min(_UPPER, best_x + width)
    left, right = a, b
    for _ in range(_HUMP_BISECTIONS):
        middle = 0.5 * (left + right)
        if _evaluate_scalar(middle, coeffs)[1] > 0.0:
            left = middle
        else:
            right = middle
    if left <= lo:         # G falls from lo on: no hump at all
        return None
    g, slope = _evaluate_scalar(left, coeffs)
    return (a, left, g, slope) if g > 0.0 else None


def _fibre_model_step(x, g, slope, fibre, hi):
    """A step from a point where G < 0 and falls: the root of G with Q linearised.

    G = Q + K (l phi / l0 - sin phi) with K = ``fibre``: the fibre term is known
    exactly and convex, and it is what turns G up after a dip. The model keeps it and
    replaces the rubber and pressure terms Q by their tangent at x:
    m(phi) = g + C (phi - x) - K (sin phi - sin x), C = G'(x) + K cos x; convex, with
    m(x) = g < 0, so one root lies right of x, found by Newton from the right.
    Returns NaN where the model has no root below ``hi``.
    """
    c = slope + fibre * math.cos(x)
    sin_x = math.sin(x)
    phi = hi
    for _ in range(MAX_ITERATIONS):
        m = g + c * (phi - x) - fibre * (math.sin(phi) - sin_x)
        if m <= 0.0:
            return phi if phi < hi else _NAN
        step = m / (c - fibre * math.cos(phi))
        phi -= step
        if step <= _MODEL_STEP * phi:
            return phi
    return phi


def _taylor_model_step(x, g, slope, fibre, sin_x, cos_x):
    """The first step of every solve: from the lower end x to the fibre model's root.

    The model of :func:`_fibre_model_step` (the fibre term exact, the rest linear),
    by its Taylor polynomial at x: m(x + d) = g + G' d + c2 d^2 + c3 d^3 + O(K d^4),
    c2 = K sin(x) / 2, c3 = K cos(x) / 6, with g = G(x) < 0. Newton on the cubic
    from a start right of its root: the quadratic's root, which the positive cubic
    term puts right of it, or at x = 0 (c2 = 0) a bound from the cubic alone; the
    cubic is convex there, so the iterates fall monotonically to the root. No
    trigonometry beyond x's own. Over the working range it lands within ~1e-4 of the
    root of G at a few per cent of contraction and within ~1e-2 near l0: the rest of
    G's curvature limits it, not the series. NaN, or a point outside the bracket,
    where the cubic has no root there (the caller checks).

    The callers take the step only if it lands below the middle of the bracket
    (lo, pi): a root so far out means the fibres are weak and the model's straight
    line for the rest of G cannot see where G turns down again (above the membrane
    pressure it falls to -inf near pi, past a spurious root with the fibres
    stretched many-fold). The search's own steps start there instead.
    """
    c2 = 0.5 * fibre * sin_x
    c3 = fibre * cos_x / 6.0
    if c2 > 0.0:
        # the quadratic's root, in the form without cancellation (g < 0 < c2)
        d = -2.0 * g / (slope + math.sqrt(slope * slope - 4.0 * g * c2))
    elif c3 > 0.0:
        # g + G' d + c3 d^3 >= 0 at d = cbrt(-g / c3) + sqrt(-G' / c3)
        d = math.cbrt(-g / c3) + math.sqrt(max(-slope, 0.0) / c3)
    else:
        return _NAN
    for _ in range(_TAYLOR_ITERATIONS):
        cubic_slope = slope + d * (2.0 * c2 + 3.0 * d * c3)
        step = (g + d * (slope + d * (c2 + d * c3))) / cubic_slope
        d -= step
        # Newton leaves about (c2 + 3 c3 d) / cubic' * step^2: stop far below the
        # model's own error
        if step * step * (c2 + 3.0 * c3 * d) <= _TAYLOR_ERROR * cubic_slope * d:
            break
    return x + d


def _taylor_model_step_array(x, g, slope, fibre, sin_x, cos_x):
    """:func:`_taylor_model_step` over arrays (until every point has converged)."""
    c2 = 0.5 * fibre * sin_x
    c3 = fibre * cos_x / 6.0
    with np.errstate(divide='ignore', invalid='ignore'):
        d = -2.0 * g / (slope + np.sqrt(slope * slope - 4.0 * g * c2))
        tube = np.flatnonzero(~(c2 > 0.0))
        if tube.size:                     # the straight tube (or no start: NaN)
            t_g, t_slope, t_c3 = g[tube], slope[tube], c3[tube]
            d[tube] = np.where(t_c3 > 0.0, np.cbrt(-t_g / t_c3)
                               + np.sqrt(np.maximum(-t_slope, 0.0) / t_c3), np.nan)
        active = np.arange(d.size)
        for _ in range(_TAYLOR_ITERATIONS):
            da, ga, sa, c2a, c3a = d[active], g[active], slope[active], c2[active], c3[active]
            cubic_slope = sa + da * (2.0 * c2a + 3.0 * da * c3a)
            step = (ga + da * (sa + da * (c2a + da * c3a))) / cubic_slope
            da = da - step
            d[active] = da
            # the scalar's test: a step more would change nothing for the others
            active = active[step * step * (c2a + 3.0 * c3a * da) > _TAYLOR_ERROR
                            * cubic_slope * da]
            if not active.size:
                break
    return x + d


def _straight_tube_step(g0, coeffs, hi):
    """First step from phi = 0 at l >= l0: where the cubic fibre term cancels G(0+)."""
    return min(math.cbrt(-6.0 * g0 / coeffs.fibre), 0.5 * hi)


def _solve_phi_scalar(coeffs, below_membrane: bool):
    """Step 3 of the module doc for one point: ``(phi, status)``."""
    status, lo, g, slope = _lower_end_scalar(coeffs)
    if status is not _OK:
        return _NAN, status
    return _search_scalar(coeffs, below_membrane, lo, g, slope, _taylor_model_step(
        lo, g, slope, coeffs.fibre, math.sin(lo), math.cos(lo)))


def _search_scalar(coeffs, below_membrane, lo, g, slope, pending):
    """The full search of step 3 from the lower end, with brackets, model and scan."""
    # hi: a point where G > 0; below the membrane pressure pi is one (G(pi-) = +inf)
    hi, bracketed = _UPPER, below_membrane
    seen_positive = scanned = False    # a point with G > 0 found; the scan done
    # The first step is to the root of the fibre model's Taylor cubic (``pending``)
    model_tried = False
    x = lo
    curvature = math.inf   # |G''/G'|, estimated from the last two iterates
    bend = 0.0             # G''/G' itself, 0 until there are two iterates
    for _ in range(MAX_ITERATIONS):
        if lo < pending < 0.5 * (lo + hi):      # see _taylor_model_step
            new, pending = pending, _NAN
        elif slope > 0.0:
            step = g / slope
            new = x - step
            # a tiny step ends it, bracketed or not: Newton may close in from one side
            if _converged(step, x, curvature):
                return (new if lo < new < hi else x), _OK
            new = x - _halley(step, bend)
            if not lo < new < hi:
                new = 0.5 * (lo + hi) if x > 0.0 else _straight_tube_step(g, coeffs, hi)
        elif x == 0.0:
            new = _straight_tube_step(g, coeffs, hi)
        elif g < 0.0 and not (seen_positive or model_tried) and lo < (
                model := _fibre_model_step(x, g, slope, coeffs.fibre, hi)) < hi:
            # G falls: step to where the fibre term, exact, turns the model positive
            new, model_tried = model, True
        elif g < 0.0 and not (seen_positive or scanned):
            model_tried = True
            # G < 0 and falling, no positive point yet: a dip before the hump or the far
            # side of it, which a Newton step cannot tell apart. Scan instead.
            scanned = True
            cell = _scan_scalar(coeffs, lo)
            if cell is None:
                return _NAN, Status.NO_EQUILIBRIUM
            lo, hi, g, slope = cell
            x, curvature, bend = hi, math.inf, 0.0
            bracketed = seen_positive = True
            continue
        else:
            new = 0.5 * (lo + hi)
        new_g, new_slope = _evaluate_scalar(new, coeffs)
        if x > 0.0 and new != x and new_slope != 0.0:
            bend = (new_slope - slope) / ((new - x) * new_slope)
            curvature = abs(bend)
        x, g, slope = new, new_g, new_slope
        if g > 0.0:
            hi = x
            bracketed = seen_positive = True
        elif g == 0.0:
            return x, _OK
        elif slope > 0.0 or seen_positive:
            lo = x
        # else G < 0 and falling with no positive point yet: x may lie past the hump,
        # so lo stays and the next pass scans from it
        if bracketed and hi - lo <= _TOLERANCE * x:
            return x, _OK
    return _NAN, Status.NOT_CONVERGED


def _record_scalar(params, pressure, length, phi, status) -> Equilibrium:
    """The result record at an equilibrium angle, with the status it earns."""
    l0 = params.initial_length
    contraction = (l0 - length) / l0
    if status is _OK and phi > _RESOLVED:
        status = Status.NO_EQUILIBRIUM
    if status is _OK:
        sin_phi = math.sin(phi)
        radius, fibre_length, tension, force, max_radius, strain = geometry(
            phi, sin_phi, phi_minus_sin_scalar(phi, sin_phi), pressure, length, params,
            math.tan(0.5 * phi))
        if tension > 0.0:
            if force <= 0.0:
                status = Status.NO_PULL
            elif strain > params.max_strain:
                status = Status.STRAIN_LIMIT
            # tuple.__new__: the named tuple's own __new__ costs a microsecond more
            return tuple.__new__(Equilibrium, (
                force, pressure, length, contraction, phi, radius, fibre_length, tension,
                max_radius, strain, status))
        status = _SLACK
    return tuple.__new__(Equilibrium, (_NAN, pressure, length, contraction, _NAN, _NAN,
                                       _NAN, _NAN, _NAN, _NAN, status))


def _forward_scalar(params: MuscleParameters, pressure: float, length: float):
    # comparisons, not math.isfinite: NaN fails them too, and they cost less than calls
    if not (-_INF < pressure < _INF and 0.0 < length < _INF):
        return _record_scalar(params, pressure, length, _NAN, Status.INVALID_INPUT)
    phi = _common_case_scalar(params, pressure, length)
    if phi == phi:
        return _record_scalar(params, pressure, length, phi, _OK)
    coeffs = coefficients(params, pressure, length)
    phi, status = _solve_phi_scalar(coeffs, pressure < params.membrane_pressure)
    return _record_scalar(params, pressure, length, phi, status)


def _common_case_scalar(params, pressure, length,
                        sin=math.sin, cos=math.cos, sqrt=math.sqrt):
    """The common case in three or four evaluations of G: phi, NaN where the search decides.

    A muscle above its inflation pressure whose fibres hold the barrel: from the lower
    end the fibre model's root lands within ~1e-4 of the root (at a few per cent of
    contraction; ~1e-2 near l0), one or two Halley steps within ~1e-9, and the step
    after that is below the tolerance. These are the search's own steps
    (:func:`_solve_phi_scalar`), written out with no more than they need:
    :func:`coefficients` as locals, G and G' (:func:`reduced_equation`) written out,
    each sine and cosine once, no bookkeeping for the cases the search handles. (Each
    call and tuple costs a few per cent of a solve that fsolve is measured against.)
    (The math functions are bound as defaults: local names, a lookup less each.)
    At the first sign of anything else (the first root slack, G falling past the lower
    end, a step leaving the bracket, no convergence in ``_POLISH_ITERATIONS`` steps) it
    returns NaN and the search starts afresh. The tests hold the two to agree.
    """
    quarter_k, cap_stretch, r0, fibre_sum, l0 = params.equation_constants
    cap_push = pressure * r0
    if not cap_stretch < cap_push:
        return _NAN                          # at or below the inflation pressure
    rubber, push, fibre = quarter_k * length, 0.25 * length * pressure, fibre_sum / length
    stretch, elongation = length / l0, (length - l0) / l0
    # the lower end (_lower_end_scalar)
    if stretch < 1.0:
        # the series guess of phi0, where the fibres are still slack
        x = sqrt(_taut_angle_guess_squared(stretch))
        sin_x = sin(x)
        if not (x < _UPPER and stretch * x - sin_x <= 0.0):
            return _NAN
        evaluate = True                      # G there is the loop's first evaluation
    else:
        # the straight tube: G(0+) and G'(0+) from their series
        x, sin_x, cos_x = 0.0, 0.0, 1.0
        g = cap_stretch - cap_push
        slope = (rubber - 2.0 * push) / 3.0 + fibre * elongation
        evaluate = False
    lo, hi = x, _UPPER
    at_lower_end = True
    previous_x = previous_slope = step = 0.0
    for _ in range(_POLISH_ITERATIONS):
        if evaluate:
            cos_x = cos(x)
            # G and G' at x: reduced_equation with the small-angle terms, written out
            if x >= SMALL_ANGLE:
                sin_minus_phi_cos = sin_x - x * cos_x
                phi_minus_sin_cos = x - sin_x * cos_x
                phi_minus_sin = x - sin_x
            else:
                sin_minus_phi_cos, phi_minus_sin_cos, phi_minus_sin = small_angle_series(
                    x, x * x)
            inv_sin = 1.0 / sin_x
            a = sin_minus_phi_cos * inv_sin * inv_sin
            barrel = rubber * a - push * phi_minus_sin_cos * inv_sin * inv_sin
            g = (barrel + cap_stretch * x * inv_sin - cap_push
                 + fibre * (elongation * x + phi_minus_sin))
            slope = (inv_sin * (rubber * x - 2.0 * cos_x * barrel) - 2.0 * push
                     + cap_stretch * a + fibre * (stretch - cos_x))
        evaluate = True
        if at_lower_end:
            # G < 0 there, or the first root is slack; step to the fibre model's root
            if not g < 0.0:
                return _NAN
            new = _taylor_model_step(x, g, slope, fibre, sin_x, cos_x)
            if not new < 0.5 * (lo + hi):     # as in the search: see _taylor_model_step
                return _NAN
            at_lower_end = False
        else:
            if not slope > 0.0:
                return _NAN
            if g > 0.0:
                hi = x
            else:
                lo = x
            step = g / slope
            if previous_x > 0.0:
                bend = (slope - previous_slope) / ((x - previous_x) * slope)   # G''/G'
                curvature = bend if bend >= 0.0 else -bend
            else:
                bend, curvature = 0.0, _INF      # no bend from the straight tube's series
            size = step if step >= 0.0 else -step
            if size <= _TOLERANCE * x or (size <= _LOCAL_STEP * x
                                          and curvature * size * size <= _TOLERANCE2 * x):
                break                                                       # _converged
            factor = 1.0 - 0.5 * step * bend                                # _halley
            new = x - (step / factor if 0.5 < factor < 2.0 else step)
        if not lo < new < hi:
            return _NAN
        previous_x, previous_slope, x = x, slope, new
        sin_x = sin(x)
    else:
        return _NAN
    phi = x - step
    return phi if lo < phi < hi else x


def _branch_scalar(phi, coeffs, length, params):
    sin_phi, cos_phi = math.sin(phi), math.cos(phi)
    return equilibrium_pressure(phi, sin_phi, cos_phi,
                                small_angle_terms_scalar(phi, sin_phi, cos_phi),
                                math.tan(0.5 * phi), coeffs, length, params)


def _inverse_scalar(params, target, length, max_pressure):
    """Pressure for a target force: Newton along the equilibrium curve of this length."""
    if not (math.isfinite(target) and target >= 0.0 and math.isfinite(length)
            and length > 0.0 and max_pressure > 0.0):
        return _record_scalar(params, _NAN, length, _NAN, Status.INVALID_INPUT)
    stretch = length / params.initial_length
    curve = coefficients(params, 0.0, length)     # G's terms without the pressure
    if stretch < 1.0:
        # The forward solve's slack start (at or below phi0, T <= 0 and F < 0 there, so
        # no target F >= 0 lies before phi0). G is linear in p, so its test G(lo) < 0
        # at the pressure found is that pressure exceeding this start's.
        lo = _slack_start_scalar(stretch)
        pressure, pressure_slope, force, force_slope = _branch_scalar(lo, curve, length,
                                                                      params)
    else:
        # the curve's start at the straight tube: p = inflation pressure, T = Ef Af (l/l0-1)
        lo = 0.0
        pressure = params.inflation_pressure
        force = (params.fibre_count * params.fibre_stiffness * (stretch - 1.0)
                 - pressure * math.pi * params.end_cap_radius ** 2)
        pressure_slope, force_slope = 0.0, 0.0
    if force >= target:
        # the target is met before the fibres tighten or a barrel opens
        return _record_scalar(params, _NAN, length, _NAN, Status.UNREACHABLE)
    slack_pressure = max(pressure, params.inflation_pressure)   # at or below it: SLACK
    x, hi, cap, bracketed = lo, _UPPER, _UPPER, False
    h, slope = force - target, force_slope
    curvature = math.inf       # |H''/H'|, estimated from the last two iterates
    bend = 0.0                 # H''/H' itself, 0 until there are two iterates
    for _ in range(MAX_ITERATIONS):
        step = h / slope if slope > 0.0 else _NAN
        # a tiny step ends it, bracketed or not: Newton may close in from one side
        if _converged(step, x, curvature):
            if lo < x - step < hi:
                # p at the last Newton step, to first order: the step is below 1e-7 x
                x, pressure = x - step, pressure - pressure_slope * step
            break
        upper = hi if bracketed else cap
        newton = x - _halley(step, bend)
        if lo < newton < upper and (bracketed or cap == _UPPER):
            new = newton
        elif x == 0.0:
            new = min(1e-3, 0.5 * upper)
        else:
            new = 0.5 * (lo + upper)
        pressure, pressure_slope, force, new_slope = _branch_scalar(new, curve, length,
                                                                    params)
        if x > 0.0 and new != x and new_slope != 0.0:
            bend = (new_slope - slope) / ((new - x) * new_slope)
            curvature = abs(bend)
        x, h, slope = new, force - target, new_slope
        if pressure_slope <= 0.0:
            cap = x            # past the peak pressure: off the physical branch
        elif h > 0.0:
            hi, bracketed = x, True
        elif h == 0.0:
            break
        elif pressure > max_pressure:
            return _record_scalar(params, _NAN, length, _NAN, Status.UNREACHABLE)
        else:
            lo = x
        if bracketed and hi - lo <= _TOLERANCE * x:
            break
        if not bracketed and cap - lo <= _HUMP_WIDTH * cap + _HUMP_FLOOR:
            return _record_scalar(params, _NAN, length, _NAN, Status.UNREACHABLE)
    else:
        return _record_scalar(params, _NAN, length, _NAN, Status.NOT_CONVERGED)
    if pressure > max_pressure:
        return _record_scalar(params, _NAN, length, _NAN, Status.UNREACHABLE)
    # the forward solve's own test that this root is the first one at that pressure
    return _record_scalar(params, pressure, length, x,
                          _OK if pressure > slack_pressure else _SLACK)


# ====================================================================================
# array path: the same steps as above, over numpy arrays with masks
# ====================================================================================

def _taut_angle_array(stretch):
    """:func:`_taut_angle_scalar` over an array of stretches l / l0 < 1."""
    phi = _taut_angle_guess(stretch)
    active = np.arange(phi.size)
    for _ in range(MAX_ITERATIONS):
        x, lam = phi[active], stretch[active]
        step = (lam * x - np.sin(x)) / (lam - np.cos(x))
        x = np.minimum(x - step, _UPPER)
        phi[active] = x
        active = active[np.abs(step) > 1e-7 * x]
        if not active.size:
            break
    return phi


def _slack_start_array(stretch):
    """:func:`_slack_start_scalar` over an array of stretches l / l0 < 1."""
    phi = _taut_angle_guess(stretch)
    taut = np.flatnonzero(stretch * phi - np.sin(phi) > 0.0)
    if taut.size:
        phi[taut] = _taut_angle_array(stretch[taut]) * (1.0 - 1e-12)
    return phi


def _fibre_model_step_array(x, g, slope, fibre, hi):
    """:func:`_fibre_model_step` over arrays."""
    c = slope + fibre * np.cos(x)
    sin_x = np.sin(x)
    phi = hi.copy()
    result = np.full(x.size, np.nan)
    active = np.arange(x.size)
    for _ in range(MAX_ITERATIONS):
        p, xa, f = phi[active], x[active], fibre[active]
        m = g[active] + c[active] * (p - xa) - f * (np.sin(p) - sin_x[active])
        low = m <= 0.0
        result[active[low]] = np.where(p[low] < hi[active[low]], p[low], np.nan)
        step = m / (c[active] - f * np.cos(p))
        p = p - step
        phi[active] = p
        finished = ~low & (step <= _MODEL_STEP * p)
        result[active[finished]] = p[finished]
        active = active[~(low | finished)]
        if not active.size:
            break
    return result


def _trig_array(phi):
    """sin, cos and tan of half of an array of angles, from one call to np.tan.

    numpy's float64 tan is vectorised and its sin and cos are not (here: 2.3 ns against
    13 and 22 ns an element); sin = 2t / (1 + t^2) and cos = (1 - t^2) / (1 + t^2) with
    t = tan(phi / 2) are good to a few ulps, absolute, on (0, pi), which is all the
    equations need (their cancellations are taken care of by the small-angle terms).
    """
    tan_half = np.tan(0.5 * phi)
    square = tan_half * tan_half
    inverse = 1.0 / (1.0 + square)
    return 2.0 * tan_half * inverse, (1.0 - square) * inverse, tan_half


def _evaluate_array(phi, coeffs):
    sin_phi, cos_phi, _ = _trig_array(phi)
    return reduced_equation(phi, sin_phi, cos_phi,
                            small_angle_terms_array(phi, sin_phi, cos_phi), coeffs)


def _take(record, index):
    """The same named tuple with every array field indexed (constants kept as they are).

    A boolean mask is turned into integer indices first: gathering by integers is
    several times faster than masking, once per field.
    """
    index = _indices(index)
    return type(record)(*(value[index] if np.ndim(value) else value for value in record))


def _indices(index):
    """Integer indices of a boolean mask (integer indices pass through)."""
    index = np.asarray(index)
    return np.flatnonzero(index) if index.dtype == bool else index


def _scan_array(coeffs, lo):
    """:func:`_scan_scalar` over arrays: ``(found, a, b, g, slope)``."""
    width = (_UPPER - lo) / _SCAN_POINTS
    grid = lo[:, None] + width[:, None] * np.arange(1, _SCAN_POINTS + 1)[None, :]
    wide = Coefficients(*(v[:, None] if np.ndim(v) else v for v in coeffs))
    g, slope = _evaluate_array(grid, wide)
    positive = g > 0.0
    found = positive.any(axis=1)
    rows = np.arange(lo.size)
    first = np.argmax(positive, axis=1)
    a, b = grid[rows, first] - width, grid[rows, first]
    g_b, slope_b = g[rows, first], slope[rows, first]
    missed = np.flatnonzero(~found)
    if missed.size:
        # the top of the highest hump, by bisection on the sign of G'
        best = grid[missed, np.argmax(g[missed], axis=1)]
        left = np.maximum(lo[missed], best - width[missed])
        right = np.minimum(_UPPER, best + width[missed])
        a[missed] = left
        sub = _take(coeffs, missed)
        for _ in range(_HUMP_BISECTIONS):
            middle = 0.5 * (left + right)
            rising = _evaluate_array(middle, sub)[1] > 0.0
            left, right = np.where(rising, middle, left), np.where(rising, right, middle)
        hump = left > lo[missed]       # else G falls from lo on: no hump at all
        top = np.where(hump, left, right)
        g_top, slope_top = _evaluate_array(top, sub)
        b[missed], g_b[missed], slope_b[missed] = top, g_top, slope_top
        found[missed] = hump & (g_top > 0.0)
    return found, a, b, g_b, slope_b


def _halley_array(step, bend):
    """:func:`_halley` over arrays."""
    factor = 1.0 - 0.5 * step * bend
    return np.where((factor > 0.5) & (factor < 2.0), step / factor, step)


def _polish_array(x, coeffs, previous_slope, previous_x):
    """Halley-Newton steps from ``x`` (one step from ``previous_x``) to convergence.

    For points bracketed and within ``_POLISH_STEP`` of the root, where every further
    step is inside the bracket and converges fast: the same iterates as the full loop
    (and the scalar path), without their bookkeeping. Returns ``(phi, status)``.
    """
    phi = np.full(x.size, np.nan)
    status = np.full(x.size, Status.NOT_CONVERGED, dtype=np.int8)
    active = np.arange(x.size)
    for _ in range(_POLISH_ITERATIONS):
        g, slope = _evaluate_array(x, coeffs)
        with np.errstate(divide='ignore', invalid='ignore'):
            bend = (slope - previous_slope) / ((x - previous_x) * slope)
            curvature = np.abs(bend)
            step = g / slope
            size = np.abs(step)
            done = (slope > 0.0) & ((size <= _TOLERANCE * x) | (g == 0.0) | (
                (size <= _LOCAL_STEP * x) & (curvature * size * size <= _TOLERANCE2 * x)))
        phi[active[done]] = (x - np.where(g == 0.0, 0.0, step))[done]
        status[active[done]] = Status.OK
        keep = _indices(~done & (slope > 0.0))
        if not keep.size:
            break
        active, coeffs = active[keep], _take(coeffs, keep)
        previous_slope, previous_x = slope[keep], x[keep]
        with np.errstate(invalid='ignore'):
            x = x[keep] - _halley_array(step[keep], bend[keep])
    return phi, status


def _common_case_array(coeffs, lo, lo_slope, x):
    """:func:`_common_case_scalar`'s Halley steps over arrays: phi, NaN where they stop.

    From the model's roots ``x`` (one step from the lower ends ``lo``, where G' is
    ``lo_slope``): the search's steps as long as G rises and each step stays in the
    bracket, with no more bookkeeping than they need. NaN marks a point that the
    search must take from its start.
    """
    phi = np.full(x.size, np.nan)
    index = np.arange(x.size)
    lo, hi = lo.copy(), np.full(x.size, _UPPER)
    previous_x, previous_slope = lo.copy(), lo_slope
    for _ in range(_POLISH_ITERATIONS):
        g, slope = _evaluate_array(x, coeffs)
        positive = g > 0.0
        hi = np.where(positive, x, hi)
        lo = np.where(positive, lo, x)
        with np.errstate(divide='ignore', invalid='ignore'):
            step = g / slope
            from_tube = previous_x > 0.0       # no bend from the straight tube's series
            bend = np.where(from_tube, (slope - previous_slope)
                            / ((x - previous_x) * slope), 0.0)
            curvature = np.where(from_tube, np.abs(bend), np.inf)
            size = np.abs(step)
            rising = slope > 0.0
            done = rising & ((size <= _TOLERANCE * x) | (
                (size <= _LOCAL_STEP * x) & (curvature * size * size <= _TOLERANCE2 * x)))
            last = x - step
            phi[index[done]] = np.where((lo < last) & (last < hi), last, x)[done]
            new = x - _halley_array(step, bend)
        going = np.flatnonzero(rising & ~done & (lo < new) & (new < hi))
        if not going.size:
            break
        index, coeffs = index[going], _take(coeffs, going)
        previous_x, previous_slope, x = x[going], slope[going], new[going]
        lo, hi = lo[going], hi[going]
    return np.where(phi > _RESOLVED, np.nan, phi)


def _solve_phi_array(coeffs, below_membrane):
    """:func:`_solve_phi_scalar` over 1-d arrays of coefficients, step for step."""
    n = coeffs.stretch.size
    phi = np.full(n, np.nan)
    status = np.full(n, Status.NOT_CONVERGED, dtype=np.int8)
    g0 = np.broadcast_to(coeffs.cap_stretch - coeffs.cap_push, (n,)).copy()
    status[g0 >= 0.0] = Status.SLACK
    # lower end: a start below phi0 where the fibres are slack, or the straight tube
    lo = np.zeros(n)
    g = g0
    slope = (coeffs.rubber - 2.0 * coeffs.push) / 3.0 + coeffs.fibre * coeffs.elongation
    slope = np.broadcast_to(slope, (n,)).copy()
    contracted = np.flatnonzero((coeffs.stretch < 1.0) & (g0 < 0.0))
    if contracted.size:
        lo[contracted] = _slack_start_array(coeffs.stretch[contracted])
        g[contracted], slope[contracted] = _evaluate_array(lo[contracted],
                                                           _take(coeffs, contracted))
        status[contracted[g[contracted] >= 0.0]] = Status.SLACK
    active = np.flatnonzero(status == Status.NOT_CONVERGED)
    c = _take(coeffs, active)
    fibre = np.broadcast_to(c.fibre, (active.size,))
    lo, g, slope = lo[active], g[active], slope[active]
    # the first step: to the root of the fibre model's Taylor cubic, as in the scalar
    # search, where it lands below the middle of the bracket (see _taylor_model_step)
    sin_lo, cos_lo, _ = _trig_array(lo)
    pending = _taylor_model_step_array(lo, g, slope, fibre, sin_lo, cos_lo)
    model_first = (lo < pending) & (pending < 0.5 * (lo + _UPPER))
    # the common case (_common_case_array) first; the search below takes the rest
    common = np.flatnonzero(model_first)
    if common.size:
        found = _common_case_array(_take(c, common), lo[common], slope[common],
                                   pending[common])
        solved = ~np.isnan(found)
        phi[active[common[solved]]] = found[solved]
        status[active[common[solved]]] = Status.OK
        rest = np.ones(active.size, dtype=bool)
        rest[common[solved]] = False
        rest = np.flatnonzero(rest)
        active, c, fibre = active[rest], _take(c, rest), fibre[rest]
        lo, g, slope = lo[rest], g[rest], slope[rest]
        pending, model_first = pending[rest], model_first[rest]
    x = lo.copy()
    bracketed = below_membrane[active].copy()
    hi = np.full(active.size, _UPPER)
    seen = np.zeros(active.size, dtype=bool)          # a point with G > 0 found
    scanned = np.zeros(active.size, dtype=bool)       # the scan done
    model_tried = np.zeros(active.size, dtype=bool)
    curvature = np.full(active.size, np.inf)
    bend = np.zeros(active.size)
    for _ in range(MAX_ITERATIONS):
        if not active.size:
            break
        rising = slope > 0.0
        with np.errstate(divide='ignore', invalid='ignore'):
            step = np.where(rising, g / slope, np.nan)
            newton = x - step
            size = np.abs(step)
            done = rising & ~model_first & ((size <= _TOLERANCE * x) | (
                (size <= _LOCAL_STEP * x) & (curvature * size * size <= _TOLERANCE2 * x)))
        inside = (lo < newton) & (newton < hi)
        result = np.where(inside, newton, x)
        with np.errstate(invalid='ignore'):
            proposal = x - _halley_array(step, bend)
        inside = (lo < proposal) & (proposal < hi)
        # bracketed and in Newton's quadratic regime: the rest is plain (Halley) steps,
        # which the lean loop of _polish_array takes at a third of the cost
        # (a small step alone is not enough: near the pole of G at pi a Newton step
        # is small but shrinks only by half each time; curvature * step tells)
        with np.errstate(invalid='ignore'):
            handoff = np.flatnonzero(~done & rising & inside & bracketed & ~model_first
                                     & (size <= _POLISH_STEP * x)
                                     & (curvature * size <= _POLISH_STEP))
        if handoff.size:
            phi[active[handoff]], status[active[handoff]] = _polish_array(
                proposal[handoff], _take(c, handoff), slope[handoff], x[handoff])
            done[handoff] = True
            result[handoff] = phi[active[handoff]]
        new = np.where(rising & inside, proposal, 0.5 * (lo + hi))
        at_zero = (x == 0.0) & ~(rising & inside)
        if at_zero.any():
            new[at_zero] = np.minimum(np.cbrt(-6.0 * g[at_zero] / fibre[at_zero]),
                                      0.5 * hi[at_zero])
        falling = ~rising & (x > 0.0) & (g < 0.0) & ~seen & ~model_first
        skip = np.zeros(active.size, dtype=bool)
        try_model = np.flatnonzero(falling & ~model_tried)
        if try_model.size:
            model = _fibre_model_step_array(x[try_model], g[try_model], slope[try_model],
                                            fibre[try_model], hi[try_model])
            valid = (lo[try_model] < model) & (model < hi[try_model])
            new[try_model[valid]] = model[valid]
            model_tried[try_model] = True
            skip[try_model[valid]] = True      # not a scan candidate this pass
        scan = np.flatnonzero(falling & ~skip & ~scanned)
        if scan.size:
            found, a, b, g_b, slope_b = _scan_array(_take(c, scan), lo[scan])
            scanned[scan] = True
            hit = scan[found]
            lo[hit], hi[hit], x[hit], g[hit], slope[hit] = (a[found], b[found], b[found],
                                                            g_b[found], slope_b[found])
            bracketed[hit], seen[hit], curvature[hit], bend[hit] = True, True, np.inf, 0.0
            status[active[scan[~found]]] = Status.NO_EQUILIBRIUM
        if model_first is not np.False_:
            new = np.where(model_first, pending, new)
            model_first = np.False_           # (a scalar: it broadcasts as the arrays shrink)
        moving = np.ones(active.size, dtype=bool)
        moving[scan] = False                   # scanned points start afresh next pass
        moving &= ~done
        index = np.flatnonzero(moving)
        # indexing every coefficient costs as much as an evaluation: skip it when all move
        if index.size == active.size:
            new_g, new_slope = _evaluate_array(new, c)
        else:
            new_g, new_slope = _evaluate_array(new[index], _take(c, index))
        x_old, slope_old = x[index], slope[index]
        dx = new[index] - x_old
        with np.errstate(divide='ignore', invalid='ignore'):
            estimate = (new_slope - slope_old) / (dx * new_slope)
        update = (x_old > 0.0) & (dx != 0.0) & (new_slope != 0.0)
        bend[index[update]] = estimate[update]
        curvature[index[update]] = np.abs(estimate[update])
        x[index], g[index], slope[index] = new[index], new_g, new_slope
        positive = moving.copy()
        positive[index] = new_g > 0.0
        zero = np.zeros(active.size, dtype=bool)
        zero[index] = new_g == 0.0
        hi = np.where(positive, x, hi)
        bracketed |= positive
        seen |= positive
        # G < 0 and falling with no positive point yet: x may lie past the hump, so lo
        # stays and the next pass scans from it
        raise_lo = moving & ~positive & ~zero & ((slope > 0.0) | seen)
        lo = np.where(raise_lo, x, lo)
        converged = moving & (zero | (bracketed & (hi - lo <= _TOLERANCE * x)))
        finished = done.copy()
        finished[handoff] = False              # _polish_array set these already
        phi[active[finished]] = result[finished]
        phi[active[converged]] = x[converged]
        status[active[finished | converged]] = Status.OK
        keep = ~(done | converged) & (status[active] == Status.NOT_CONVERGED)
        if keep.all():
            continue
        keep = _indices(keep)
        active, c, fibre = active[keep], _take(c, keep), fibre[keep]
        x, lo, hi, g, slope, bracketed, curvature, bend, scanned, seen, model_tried = (
            v[keep] for v in (x, lo, hi, g, slope, bracketed, curvature, bend, scanned, seen,
                              model_tried))
    return phi, status


def _record_array(params, pressure, length, phi, status) -> Equilibrium:
    contraction = (params.initial_length - length) / params.initial_length
    status = np.where((status == Status.OK) & (phi > _RESOLVED), Status.NO_EQUILIBRIUM,
                      status).astype(np.int8)
    solved = status == Status.OK
    values = [np.full(phi.shape, np.nan) for _ in range(6)]
    if solved.any():
        x, l_s, p_s = phi[solved], length[solved], pressure[solved]
        sin_phi, cos_phi, tan_half = _trig_array(x)
        for out, value in zip(values, geometry(
                x, sin_phi, small_angle_terms_array(x, sin_phi, cos_phi)[2], p_s, l_s,
                params, tan_half)):
            out[solved] = value
    radius, fibre_length, tension, force, max_radius, strain = values
    status = status.copy()
    with np.errstate(invalid='ignore'):
        status[solved & (strain > params.max_strain)] = Status.STRAIN_LIMIT
        status[solved & (force <= 0.0)] = Status.NO_PULL
        status[solved & (tension <= 0.0)] = Status.SLACK
    for value in values:
        value[status == Status.SLACK] = np.nan
    phi = np.where((status == Status.SLACK) | (status == Status.NO_EQUILIBRIUM), np.nan, phi)
    return Equilibrium(force, pressure, length, contraction, phi, radius, fibre_length,
                       tension, max_radius, strain, status)


#: Points per block of the array path: small enough to stay in the CPU caches.
_BLOCK = 16384


def _forward_array(params, pressure, length):
    if pressure.size > _BLOCK:
        blocks = [_forward_array(params, pressure[i:i + _BLOCK], length[i:i + _BLOCK])
                  for i in range(0, pressure.size, _BLOCK)]
        return Equilibrium(*(np.concatenate(field) for field in zip(*blocks)))
    valid = np.isfinite(pressure) & np.isfinite(length) & (length > 0.0)
    phi = np.full(pressure.shape, np.nan)
    status = np.full(pressure.shape, Status.INVALID_INPUT, dtype=np.int8)
    index = np.flatnonzero(valid)
    if index.size:
        p = pressure[index]
        phi[index], status[index] = _solve_phi_array(
            coefficients(params, p, length[index]), p < params.membrane_pressure)
    return _record_array(params, pressure, length, phi, status)


def _branch_array(phi, coeffs, length, params):
    sin_phi, cos_phi, tan_half = _trig_array(phi)
    return equilibrium_pressure(phi, sin_phi, cos_phi,
                                small_angle_terms_array(phi, sin_phi, cos_phi),
                                tan_half, coeffs, length, params)


def _inverse_array(params, target, length, max_pressure):
    """:func:`_inverse_scalar` over 1-d arrays."""
    n = target.size
    phi = np.full(n, np.nan)
    status = np.full(n, Status.NOT_CONVERGED, dtype=np.int8)
    valid = (np.isfinite(target) & (target >= 0.0) & np.isfinite(length) & (length > 0.0)
             & (max_pressure > 0.0))
    status[~valid] = Status.INVALID_INPUT
    stretch = length / params.initial_length
    curve = coefficients(params, np.zeros(n), length)   # G's terms without the pressure
    lo = np.zeros(n)
    force = (params.fibre_count * params.fibre_stiffness * (stretch - 1.0)
             - params.inflation_pressure * math.pi * params.end_cap_radius ** 2)
    force_slope = np.zeros(n)
    start_pressure = np.full(n, params.inflation_pressure)
    start_pressure_slope = np.zeros(n)
    contracted = np.flatnonzero(valid & (stretch < 1.0))
    if contracted.size:
        lo[contracted] = _slack_start_array(stretch[contracted])
        (start_pressure[contracted], start_pressure_slope[contracted], force[contracted],
         force_slope[contracted]) = _branch_array(lo[contracted], _take(curve, contracted),
                                                  length[contracted], params)
    with np.errstate(invalid='ignore'):
        status[valid & (force >= target)] = Status.UNREACHABLE
    slack_pressure = np.maximum(start_pressure, params.inflation_pressure)
    active = np.flatnonzero(status == Status.NOT_CONVERGED)
    tgt, l_a, p_max = target[active], length[active], max_pressure[active]
    curve_a = _take(curve, active)
    x, lo, h, slope = lo[active], lo[active], force[active] - tgt, force_slope[active]
    hi = np.full(active.size, _UPPER)
    cap = hi.copy()
    bracketed = np.zeros(active.size, dtype=bool)
    curvature = np.full(active.size, np.inf)
    bend = np.zeros(active.size)
    pressure, pressure_slope = start_pressure[active], start_pressure_slope[active]
    found = np.full(n, np.nan)                       # the pressure of each solved point
    for _ in range(MAX_ITERATIONS):
        if not active.size:
            break
        with np.errstate(divide='ignore', invalid='ignore'):
            step = np.where(slope > 0.0, h / slope, np.nan)
            size = np.abs(step)
            # a tiny step ends it, bracketed or not: Newton may close in from one side
            done = (size <= _TOLERANCE * x) | ((size <= _LOCAL_STEP * x)
                                               & (curvature * size * size <= _TOLERANCE2 * x))
        newton = x - step
        take = done & (lo < newton) & (newton < hi)
        # p at the last Newton step, to first order: the step is below 1e-6 x
        phi[active[done]] = np.where(take, newton, x)[done]
        found[active[done]] = np.where(take, pressure - pressure_slope * step,
                                       pressure)[done]
        status[active[done]] = Status.OK
        upper = np.where(bracketed, hi, cap)
        with np.errstate(invalid='ignore'):
            proposal = x - _halley_array(step, bend)
        use_newton = (lo < proposal) & (proposal < upper) & (bracketed | (cap == _UPPER))
        new = np.where(use_newton, proposal,
                       np.where(x == 0.0, np.minimum(1e-3, 0.5 * upper), 0.5 * (lo + upper)))
        pressure, pressure_slope, force, new_slope = _branch_array(new, curve_a, l_a, params)
        with np.errstate(divide='ignore', invalid='ignore'):
            estimate = (new_slope - slope) / ((new - x) * new_slope)
        update = (x > 0.0) & (new != x) & (new_slope != 0.0)
        bend = np.where(update, estimate, bend)
        curvature = np.where(update, np.abs(estimate), curvature)
        x, h, slope = new, force - tgt, new_slope
        past_peak = pressure_slope <= 0.0
        positive = ~past_peak & (h > 0.0)
        zero = ~past_peak & (h == 0.0)
        too_high = ~past_peak & (h < 0.0) & (pressure > p_max)
        cap = np.where(past_peak, x, cap)
        hi = np.where(positive, x, hi)
        bracketed = bracketed | positive
        lo = np.where(~past_peak & (h < 0.0) & ~too_high, x, lo)
        converged = ~done & (zero | (bracketed & (hi - lo <= _TOLERANCE * x)))
        no_root = ~done & ~bracketed & (cap - lo <= _HUMP_WIDTH * cap + _HUMP_FLOOR)
        phi[active[converged]] = x[converged]
        found[active[converged]] = pressure[converged]
        status[active[converged]] = Status.OK
        status[active[(too_high & ~done & ~converged) | no_root]] = Status.UNREACHABLE
        keep = _indices(~(done | converged | too_high | no_root))
        active, curve_a = active[keep], _take(curve_a, keep)
        tgt, l_a, p_max, x, lo, hi, cap, h, slope, bracketed, curvature, bend, pressure, \
            pressure_slope = (v[keep] for v in (tgt, l_a, p_max, x, lo, hi, cap, h, slope,
                                                bracketed, curvature, bend, pressure,
                                                pressure_slope))
    solved = np.flatnonzero(status == Status.OK)
    if solved.size:
        p = found[solved]
        lower_status = np.where(p > slack_pressure[solved], Status.OK, Status.SLACK)
        lower_status[p > max_pressure[solved]] = Status.UNREACHABLE
        status[solved] = lower_status
    pressure = np.where(status == Status.OK, found, np.nan)
    phi[status != Status.OK] = np.nan
    return _record_array(params, pressure, length, phi, status)


# ====================================================================================
# public entry points
# ====================================================================================

#: What each input of a solve must be: (unit, rule in words, test).
_INPUT_RULES = {
    'pressure': ('Pa', 'must be finite', math.isfinite),
    'length': ('m', 'must be finite and > 0 m', lambda v: math.isfinite(v) and v > 0.0),
    'force': ('N', 'must be finite and >= 0 N (a muscle only pulls)',
              lambda v: math.isfinite(v) and v >= 0.0),
    'max_pressure': ('Pa', 'must be finite and > 0 Pa',
                     lambda v: math.isfinite(v) and v > 0.0),
}


def input_error(name: str, value: float) -> str | None:
    """Why ``value`` cannot be the solve input ``name``, or None if it can.

    The rules the solves apply before they give INVALID_INPUT, in words, for faces
    that must say what is wrong: ``input_error('length', -1.0)`` is
    ``'length = -1.0 m: must be finite and > 0 m'``.

    Raises
    ------
    KeyError
        For a name that is not one of pressure, length, force, max_pressure.
    """
    unit, rule, valid = _INPUT_RULES[name]
    return None if valid(value) else f'{name} = {value!r} {unit}: {rule}'


def _is_scalar(*values) -> bool:
    # type checks first: np.ndim costs about a microsecond a call
    for value in values:
        if type(value) is not float and type(value) is not int and np.ndim(value) != 0:
            return False
    return True


def _as_arrays(*values):
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values))
    return arrays[0].shape, [a.ravel() for a in arrays]


def _reshape(record: Equilibrium, shape) -> Equilibrium:
    return Equilibrium(*(np.reshape(v, shape) for v in record))


def solve_force(params: MuscleParameters, pressure, length) -> Equilibrium:
    """Forward solve: the equilibrium at a gauge pressure and an imposed length.

    Parameters
    ----------
    params : MuscleParameters
    pressure : numeric [Pa]
        Gauge supply pressure p.
    length : numeric [m]
        Imposed length l between the end caps, > 0.

    Returns
    -------
    Equilibrium
        ``force`` is the pull F [N]. Where ``status`` is not OK, NO_PULL or
        STRAIN_LIMIT, the equilibrium values are NaN. Non-finite inputs and
        ``length <= 0`` give INVALID_INPUT (no exception), so one bad point of an array
        does not spoil the others.
    """
    if type(pressure) is float and type(length) is float:     # the hot path: one check
        return _forward_scalar(params, pressure, length)
    if _is_scalar(pressure, length):
        return _forward_scalar(params, float(pressure), float(length))
    shape, (p, lengths) = _as_arrays(pressure, length)
    return _reshape(_forward_array(params, p, lengths), shape)


def solve_pressure(params: MuscleParameters, force, length,
                   max_pressure=DEFAULT_MAX_PRESSURE) -> Equilibrium:
    """Inverse solve: the gauge pressure that makes the muscle pull ``force`` at ``length``.

    Parameters
    ----------
    params : MuscleParameters
    force : numeric [N]
        Target pull F, >= 0 (a muscle does not push).
    length : numeric [m]
        Length l, > 0.
    max_pressure : numeric [Pa], default 1e6
        The largest gauge pressure the supply can give.

    Returns
    -------
    Equilibrium
        The forward solution at the pressure found (``pressure`` [Pa]), so ``force``
        equals the target to rounding. UNREACHABLE (with NaN values, the pressure
        included) where no pressure up to ``max_pressure`` on the physical branch
        gives the target; INVALID_INPUT for a non-finite or negative target or a bad
        length.
    """
    if _is_scalar(force, length, max_pressure):
        return _inverse_scalar(params, float(force), float(length), float(max_pressure))
    shape, (f, lengths, p_max) = _as_arrays(force, length, max_pressure)
    return _reshape(_inverse_array(params, f, lengths, p_max), shape)


def threshold_pressure(params: MuscleParameters, length, max_pressure=DEFAULT_MAX_PRESSURE):
    """The gauge pressure p_min(l) below which the muscle cannot pull at ``length`` [Pa].

    It is the inverse solve for F = 0; the record it returns has status NO_PULL (F is 0
    to rounding, not positive). NaN where no such pressure exists up to
    ``max_pressure``.

    Returns
    -------
    numeric [Pa]
    """
    record = solve_pressure(params, 0.0 * np.asarray(length) if not _is_scalar(length)
                            else 0.0, length, max_pressure)
    return record.pressure


def solve_length(params: MuscleParameters, pressure, force) -> Equilibrium:
    """The equilibrium length at a gauge pressure under a load ``force``.

    With ``force = 0`` this is the free contraction: ``contraction`` is the stroke.

    Parameters
    ----------
    params : MuscleParameters
    pressure : numeric [Pa]
        Gauge pressure p.
    force : numeric [N]
        Load the muscle holds, >= 0.

    Returns
    -------
    Equilibrium
        The forward solution at the length found (``length`` [m]). UNREACHABLE where
        no length in (0, 2 l0] carries the load at this pressure.
    """
    if _is_scalar(pressure, force):
        record = _solve_length_array(params, np.array([float(pressure)]),
                                     np.array([float(force)]))
        return _first(record)
    shape, (p, f) = _as_arrays(pressure, force)
    return _reshape(_solve_length_array(params, p, f), shape)


def _first(record: Equilibrium) -> Equilibrium:
    values = [float(v[0]) for v in record[:-1]]
    return Equilibrium(*values, Status(int(record.status[0])))


def _solve_length_array(params, pressure, target):
    """Safeguarded Newton in l over forward solves, F(l) rising with l (paper Fig. 4)."""
    n = pressure.size
    l0 = params.initial_length
    length = np.full(n, np.nan)
    status = np.full(n, Status.NOT_CONVERGED, dtype=np.int8)
    valid = np.isfinite(pressure) & np.isfinite(target) & (target >= 0.0)
    status[~valid] = Status.INVALID_INPUT
    lo = np.zeros(n)                   # F(lo) < target (or no pull at lo)
    hi = np.full(n, np.nan)            # F(hi) >= target
    x = np.full(n, l0)
    # upper end: l0, then beyond it only as far as the fibres must stretch
    for extension in (0.0, 0.01, 0.1, 1.0):
        probe = np.flatnonzero(valid & np.isnan(hi))
        if not probe.size:
            break
        trial = l0 * (1.0 + extension)
        record = _forward_array(params, pressure[probe], np.full(probe.size, trial))
        meets = (np.isin(record.status, (Status.OK, Status.NO_PULL, Status.STRAIN_LIMIT))
                 & (record.force >= target[probe]))
        hi[probe[meets]] = trial
        lo[probe[~meets]] = trial
    missing = valid & np.isnan(hi)
    status[missing] = Status.UNREACHABLE
    active = np.flatnonzero(valid & ~missing)
    lo, hi, p, f_t = lo[active], hi[active], pressure[active], target[active]
    x = hi.copy()
    # Newton from the upper end, with dF/dl from the implicit function theorem
    for _ in range(MAX_ITERATIONS):
        if not active.size:
            break
        record = _forward_array(params, p, x)
        usable = np.isin(record.status, (Status.OK, Status.NO_PULL, Status.STRAIN_LIMIT))
        above = usable & (record.force >= f_t)
        hi = np.where(above, x, hi)
        lo = np.where(above, lo, x)
        slope = np.full(x.size, np.nan)
        if usable.any():
            slope[usable] = stiffness(params, _take(record, usable)).force_per_length
        with np.errstate(invalid='ignore', divide='ignore'):
            newton = np.where(usable & (slope > 0.0), x - (record.force - f_t) / slope,
                              np.nan)
        done = usable & (np.abs(newton - x) <= 1e-15 * x)
        converged = done | (hi - lo <= _TOLERANCE * hi)
        length[active[converged]] = np.where(done, x, hi)[converged]
        status[active[converged]] = Status.OK
        x = np.where((lo < newton) & (newton < hi), newton, 0.5 * (lo + hi))
        keep = ~converged
        active = active[keep]
        x, lo, hi, p, f_t = (v[keep] for v in (x, lo, hi, p, f_t))
    solved = status == Status.OK
    # the answer is the forward solve at the length found, so it is checked like one
    record = _forward_array(params, pressure, np.where(solved, length, np.nan))
    final = np.where(solved, record.status, status).astype(np.int8)
    return record._replace(status=final)


def stiffness(params: MuscleParameters, equilibrium: Equilibrium) -> Stiffness:
    """dF/dl and dF/dp at an equilibrium, by the implicit function theorem.

    G(phi; p, length) = 0 fixes phi, so dphi/dx = -(dG/dx) / (dG/dphi) for x = p, length, and the
    chain rule through F = N T(phi, length) - p pi r_max(phi, length)^2 gives the rest.

    Parameters
    ----------
    params : MuscleParameters
    equilibrium : Equilibrium
        A solve's result (scalar or arrays); NaN where it holds no equilibrium.

    Returns
    -------
    Stiffness
        ``force_per_length`` [N/m] and ``force_per_pressure`` [N/Pa = m^2].
    """
    phi = np.asarray(equilibrium.phi, dtype=float)
    p = np.asarray(equilibrium.pressure, dtype=float)
    length = np.asarray(equilibrium.length, dtype=float)
    sin_phi, cos_phi, tan_half = np.sin(phi), np.cos(phi), np.tan(0.5 * phi)
    terms = small_angle_terms_array(phi, sin_phi, cos_phi)
    _, dg_dphi = reduced_equation(phi, sin_phi, cos_phi, terms,
                                  coefficients(params, p, length))
    a = terms[0] / sin_phi ** 2
    d = terms[1] / sin_phi ** 2
    fibre_sum = params.fibre_projection_sum * params.fibre_stiffness
    dg_dl = (0.25 * params.membrane_pressure * a - 0.25 * p * d
             + fibre_sum * sin_phi / length ** 2)
    dg_dp = -(0.25 * length * d + params.end_cap_radius)
    dphi_dl = -dg_dl / dg_dphi
    dphi_dp = -dg_dp / dg_dphi
    l0, ef_af = params.initial_length, params.fibre_stiffness
    dt_dphi = ef_af * length / l0 * a
    dt_dl = ef_af * phi / (l0 * sin_phi)
    r = params.end_cap_radius + 0.5 * length * tan_half
    dr_dphi = 0.25 * length * (1.0 + tan_half ** 2)
    dr_dl = 0.5 * tan_half
    n = params.fibre_count
    df_dl = (n * (dt_dl + dt_dphi * dphi_dl)
             - 2.0 * np.pi * p * r * (dr_dl + dr_dphi * dphi_dl))
    df_dp = (-np.pi * r ** 2 + n * dt_dphi * dphi_dp
             - 2.0 * np.pi * p * r * dr_dphi * dphi_dp)
    if np.ndim(df_dl) == 0:
        return Stiffness(float(df_dl), float(df_dp))
    return Stiffness(df_dl, df_dp)
