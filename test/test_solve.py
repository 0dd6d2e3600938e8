"""The solves against the paper's equations, an independent solver, and each other."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sfm_core import (Status, solve_force, solve_length, solve_pressure, stiffness,
                      threshold_pressure)
from sfm_core.equilibrium import curve_point, paper_terms

BAR = 1e5
FIELDS = ('force', 'fibre_tension', 'fibre_length', 'curvature_radius', 'phi')


def residuals(params, pressure, length, force, fibre_tension, fibre_length,
              curvature_radius, phi):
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


def residual_of(params, record):
    return residuals(params, record.pressure, record.length, record.force,
                     record.fibre_tension, record.fibre_length, record.curvature_radius,
                     record.phi)


# -- forward ------------------------------------------------------------------------

@pytest.mark.parametrize('pressure', [0.2 * BAR, 1 * BAR, 2 * BAR, 4 * BAR, 8 * BAR])
@pytest.mark.parametrize('contraction', [-0.01, 0.0, 0.025, 0.05, 0.1, 0.3])
def test_forward_matches_a_40_digit_solve_of_the_five_equations(prototype, stored_reference,
                                                                pressure, contraction):
    length = prototype.initial_length * (1 - contraction)
    record = solve_force(prototype, pressure, length)
    if not record.status.has_equilibrium:
        # only at the lowest pressure: 0.2 bar cannot tighten contracted fibres, and the
        # pressure that does at this length is above it
        assert pressure == 0.2 * BAR and contraction > 0 and record.status is Status.SLACK
        assert threshold_pressure(prototype, length) > pressure
        return
    exact = stored_reference(pressure, length)
    for name in FIELDS:
        assert getattr(record, name) == pytest.approx(exact[name], rel=1e-11, abs=1e-9), name
    assert residual_of(prototype, record).max() <= 1e-12


def test_stored_reference_values(prototype):
    # Regression values of the prototype (computed with the 40-digit reference solver).
    record = solve_force(prototype, 3 * BAR, 0.095)
    assert record.status is Status.OK
    assert record.force == pytest.approx(1859.5748548907684, rel=1e-12)
    assert record.phi == pytest.approx(0.6206209980708712, rel=1e-12)
    assert record.max_strain == pytest.approx(2.705303362, rel=1e-9)
    assert record.contraction == pytest.approx(0.05, rel=1e-12)


def test_force_rises_with_pressure_at_fixed_length(prototype):
    # paper Fig. 7
    pressures = np.linspace(0.5, 6, 56) * BAR
    for contraction in (0.0, 0.025, 0.05, 0.075, 0.1):
        record = solve_force(prototype, pressures, 0.1 * (1 - contraction))
        # past the fibres' 2 % the values are still the exact equilibrium
        pulls = np.isin(record.status, (Status.OK, Status.STRAIN_LIMIT, Status.FIBRE_LIMIT))
        pulls &= record.force > 0
        assert pulls.sum() > 40
        assert np.all(np.diff(record.force[pulls]) > 0)


def test_force_falls_with_contraction_at_fixed_pressure(prototype):
    # paper Fig. 4
    lengths = 0.1 * (1 - np.linspace(0, 0.2, 81))
    for pressure in (1 * BAR, 2 * BAR, 3 * BAR, 4 * BAR):
        record = solve_force(prototype, pressure, lengths)
        pulls = np.isin(record.status, (Status.OK, Status.STRAIN_LIMIT, Status.FIBRE_LIMIT))
        pulls &= record.force > 0
        assert pulls[:40].all()
        assert np.all(np.diff(record.force[pulls]) < 0)


def test_low_pressure_force_peaks_near_012_m_of_initial_length(prototype):
    # paper Fig. 8: ri = r0 = 7 mm, 0 % contraction, 0.2 bar: maximum near l0 = 0.12 m
    lengths = np.linspace(0.05, 0.25, 201)
    forces = []
    for l0 in lengths:
        muscle = prototype.replace(initial_length=l0, chamber_radius=0.007,
                                   end_cap_radius=0.007)
        record = solve_force(muscle, 0.2 * BAR, l0)
        assert record.status.pulls
        forces.append(record.force)
    best = lengths[int(np.argmax(forces))]
    assert 0.11 <= best <= 0.12
    # and at higher pressures the force keeps rising with l0 over this range
    high = [solve_force(prototype.replace(initial_length=l0, chamber_radius=0.007,
                                          end_cap_radius=0.007), 2 * BAR, l0).force
            for l0 in (0.08, 0.12, 0.16)]
    assert high[0] < high[1] < high[2]


# -- statuses -----------------------------------------------------------------------

def test_below_the_inflation_pressure_the_fibres_stay_slack(prototype):
    record = solve_force(prototype, 0.9 * prototype.inflation_pressure, 0.1)
    assert record.status is Status.SLACK and math.isnan(record.force)


def test_contracted_beyond_what_the_pressure_can_tighten_is_slack(prototype):
    record = solve_force(prototype, 0.1 * BAR, 0.095)
    assert record.status is Status.SLACK


def test_taut_but_pushing_is_no_pull_and_still_an_exact_equilibrium(
        prototype, stored_reference):
    record = solve_force(prototype, 1 * BAR, 0.07)
    assert record.status is Status.NO_PULL
    assert record.force < 0 and record.fibre_tension > 0
    exact = stored_reference(1 * BAR, 0.07)
    assert record.force == pytest.approx(exact['force'], rel=1e-11)


def test_the_stored_references_are_the_40_digit_solves(prototype, reference):
    # the digits test/data holds are what mpmath gives for them today
    import json
    from pathlib import Path
    stored = Path(__file__).with_name('data') / 'prototype_40_digits.json'
    for row in json.loads(stored.read_text())['solves']:
        exact = reference(prototype, row['pressure'], row['length'], row['phi'])
        for name in FIELDS:
            assert exact[name] == pytest.approx(row[name], rel=1e-15, abs=1e-300), name


def test_strain_above_the_limit_is_computed_but_flagged(prototype):
    record = solve_force(prototype, 2 * BAR, 0.07)
    assert record.status is Status.STRAIN_LIMIT
    assert record.max_strain > prototype.max_strain and record.force > 0
    assert residual_of(prototype, record).max() < 1e-12


@pytest.mark.parametrize('shape', ['scalar', 'array'])
def test_a_root_within_a_hair_of_pi_is_the_spurious_one(prototype, shape):
    # at the membrane pressure exactly, G near pi is rounding noise; the weak fibres
    # here cannot hold the barrel (G < 0 up to its limit at pi)
    weak = prototype.replace(initial_length=0.25, chamber_radius=0.002, end_cap_radius=0.002,
                             wall_thickness=0.001, rubber_youngs_modulus=2e5, fibre_count=2,
                             fibre_youngs_modulus=35344149901.0, fibre_area=1e-9)
    pressure = weak.membrane_pressure
    record = (solve_force(weak, pressure, 0.25) if shape == 'scalar'
              else solve_force(weak, np.array([pressure]), np.array([0.25])))
    assert np.all(record.status == Status.NO_EQUILIBRIUM)
    assert np.all(np.isnan(record.phi)) and np.all(np.isnan(record.force))


def test_weak_fibres_cannot_contain_high_pressure(prototype):
    weak = prototype.replace(fibre_area=1e-12)
    record = solve_force(weak, 5 * BAR, 0.1)
    assert record.status is Status.NO_EQUILIBRIUM and math.isnan(record.force)


@pytest.mark.parametrize('pressure, length', [
    (math.nan, 0.1), (math.inf, 0.1), (2 * BAR, math.nan), (2 * BAR, 0.0), (2 * BAR, -0.1)])
def test_invalid_inputs_give_invalid_input_not_exceptions(prototype, pressure, length):
    assert solve_force(prototype, pressure, length).status is Status.INVALID_INPUT
    batch = solve_force(prototype, [pressure, 2 * BAR], [length, 0.095])
    assert list(batch.status) == [Status.INVALID_INPUT, Status.OK]


# -- inverse, threshold, length -----------------------------------------------------

@pytest.mark.parametrize('pressure', [0.3 * BAR, 1 * BAR, 2.5 * BAR, 4 * BAR])
@pytest.mark.parametrize('contraction', [0.0, 0.05, 0.1, 0.2])
def test_inverse_after_forward_returns_the_pressure(prototype, pressure, contraction):
    prototype = prototype.replace(max_fibre_strain=0.1)   # the numbers, not the limit
    length = 0.1 * (1 - contraction)
    forward = solve_force(prototype, pressure, length)
    if not forward.status.pulls:
        # below this length's threshold pressure: no target force maps back to it
        assert forward.status in (Status.SLACK, Status.NO_PULL)
        assert threshold_pressure(prototype, length) > pressure
        return
    inverse = solve_pressure(prototype, forward.force, length)
    assert inverse.status == forward.status
    assert inverse.pressure == pytest.approx(pressure, rel=1e-12)
    assert inverse.phi == pytest.approx(forward.phi, rel=1e-12)


@pytest.mark.parametrize('target', [1.0, 50.0, 150.0, 1000.0, 3000.0])
def test_forward_after_inverse_returns_the_force(prototype, target):
    prototype = prototype.replace(max_fibre_strain=0.1)   # the numbers, not the limit
    inverse = solve_pressure(prototype, target, 0.095)
    assert inverse.status.pulls
    assert inverse.force == pytest.approx(target, rel=1e-12, abs=1e-9)
    forward = solve_force(prototype, inverse.pressure, 0.095)
    assert forward.force == pytest.approx(target, rel=1e-12, abs=1e-9)
    assert residual_of(prototype, inverse).max() < 1e-12


def test_unreachable_targets_are_reported(prototype):
    record = solve_pressure(prototype, 5000.0, 0.09, max_pressure=4 * BAR)
    assert record.status is Status.UNREACHABLE and math.isnan(record.force)
    assert solve_pressure(prototype, -1.0, 0.09).status is Status.INVALID_INPUT
    assert solve_pressure(prototype, math.nan, 0.09).status is Status.INVALID_INPUT


@pytest.mark.parametrize('pressure, length, status', [
    (1000.0, 0.095, Status.SLACK),                # below the inflation pressure
    (0.9 * 49883.16, 0.095, Status.NO_PULL),      # below the threshold pressure: F < 0
    (5e5, 0.101, Status.FIBRE_LIMIT),             # exact values, but broken fibres
    (3e5, 0.2, Status.FIBRE_LIMIT),               # beyond the fibres' reach: NaN values
    (3e5, -1.0, Status.INVALID_INPUT),
])
def test_the_pull_a_record_says_is_0_where_it_cannot_pull_and_nan_where_unsaid(
        prototype, pressure, length, status):
    record = solve_force(prototype, pressure, length)
    assert record.status is status
    if status in (Status.SLACK, Status.NO_PULL):
        assert status.pull_known and record.pull() == 0.0
    else:
        assert not status.pull_known and math.isnan(record.pull())
    pulling = solve_force(prototype, 3e5, 0.095)
    assert pulling.status.pull_known and pulling.pull() == pulling.force > 0


def test_threshold_pressure_is_where_the_pull_starts(prototype):
    for length in (0.1, 0.095, 0.09):
        p_min = threshold_pressure(prototype, length)
        assert solve_force(prototype, p_min, length).force == pytest.approx(0, abs=1e-8)
        assert solve_force(prototype, p_min * 0.99, length).status.pulls is False
        assert solve_force(prototype, p_min * 1.01, length).status.pulls
    # more contraction needs more pressure before the muscle pulls
    p = threshold_pressure(prototype, np.array([0.1, 0.095, 0.09, 0.08]))
    assert np.all(np.diff(p) > 0)


@pytest.mark.parametrize('pressure', [1 * BAR, 2 * BAR])
@pytest.mark.parametrize('load', [0.0, 100.0, 500.0])
def test_length_after_forward_returns_the_length(prototype, pressure, load):
    record = solve_length(prototype, pressure, load)
    assert record.status.has_equilibrium
    assert record.force == pytest.approx(load, abs=1e-7)
    forward = solve_force(prototype, pressure, record.length)
    assert forward.force == pytest.approx(load, abs=1e-7)


def test_free_contraction_grows_with_pressure(prototype):
    # (from about 3 bar the free barrel reaches the half circle that ends the model)
    stroke = solve_length(prototype, np.array([0.5, 1, 1.5, 2]) * BAR, 0.0).contraction
    assert np.all(np.diff(stroke) > 0) and 0 < stroke[0] < stroke[-1] < 1


# -- stiffness ----------------------------------------------------------------------

@pytest.mark.parametrize('pressure, length', [(1 * BAR, 0.1), (3 * BAR, 0.095),
                                              (4 * BAR, 0.08), (0.5 * BAR, 0.098)])
def test_stiffness_matches_finite_differences(prototype, pressure, length):
    record = solve_force(prototype, pressure, length)
    k = stiffness(prototype, record)
    dl, dp = length * 1e-6, pressure * 1e-6
    fd_length = (solve_force(prototype, pressure, length + dl).force
                 - solve_force(prototype, pressure, length - dl).force) / (2 * dl)
    fd_pressure = (solve_force(prototype, pressure + dp, length).force
                   - solve_force(prototype, pressure - dp, length).force) / (2 * dp)
    assert k.force_per_length == pytest.approx(fd_length, rel=1e-6)
    assert k.force_per_pressure == pytest.approx(fd_pressure, rel=1e-6)
    assert k.force_per_length > 0 and k.force_per_pressure > 0


# -- arrays -------------------------------------------------------------------------

def test_array_and_scalar_calls_agree(prototype):
    rng = np.random.default_rng(7)
    pressures = rng.uniform(-0.2, 8, 400) * BAR
    lengths = rng.uniform(0.02, 0.105, 400)
    batch = solve_force(prototype, pressures, lengths)
    inverse = solve_pressure(prototype, np.abs(np.nan_to_num(batch.force)), lengths)
    for i in range(pressures.size):
        one = solve_force(prototype, pressures[i], lengths[i])
        assert one.status == batch.status[i]
        # the paths take sin and cos differently (math vs tan(phi/2)): a few ulps in
        # phi, which F = N T - p pi r^2 can amplify where its terms nearly cancel
        np.testing.assert_allclose(one.phi, batch.phi[i], rtol=1e-13, atol=0)
        np.testing.assert_allclose(one.max_strain, batch.max_strain[i], rtol=1e-13, atol=0)
        scale = abs(one.force) + abs(one.fibre_tension) * prototype.fibre_count
        np.testing.assert_allclose(one.force, batch.force[i], rtol=0, atol=1e-12 * scale)
        target = abs(np.nan_to_num(batch.force[i]))
        back = solve_pressure(prototype, target, lengths[i])
        if target > 1e-6:        # at F = 0 the sign of rounding decides OK vs NO_PULL
            assert back.status == inverse.status[i]
        np.testing.assert_allclose(back.pressure, inverse.pressure[i], rtol=1e-12)


def test_arrays_broadcast(prototype):
    record = solve_force(prototype, np.array([1, 2, 3])[:, None] * BAR,
                         np.array([0.1, 0.095])[None, :])
    assert record.force.shape == (3, 2) and record.status.shape == (3, 2)
    assert record.force[1, 1] == pytest.approx(solve_force(prototype, 2 * BAR, 0.095).force,
                                               rel=1e-13)


def test_a_first_array_solve_of_a_float_and_one_point_warns_of_nothing():
    # numpy warned of the broadcast view numba was handed, as numba typed the arguments
    # of a process's first call
    code = ('import numpy as np; from sfm_core import load_parameters, solve_force; '
            'print(solve_force(load_parameters(), 2e5, np.array([0.095])).force[0])')
    result = subprocess.run([sys.executable, '-W', 'error', '-c', code], capture_output=True,
                            text=True, check=True)
    assert float(result.stdout) > 0 and result.stderr == ''


# -- the physical branch over a wide box of muscles -----------------------------------

SCAN = np.concatenate([np.geomspace(1e-7, 1e-2, 3000, endpoint=False),
                       np.linspace(1e-2, math.pi / 2, 30000)])


def curve_by_scan(params, length):
    """Pressure p(phi), force F(phi) and tension T(phi) along the curve, from eqs. (4)-(8).

    Straight from the paper's form, in numpy, over the dense grid ``SCAN``: eq. (4) is
    linear in p, so each angle has one pressure.
    """
    phi = SCAN
    sin, cos = np.sin(phi), np.cos(phi)
    R = length / (2 * sin)
    lf = 2 * R * phi
    T = params.fibre_stiffness * (lf / params.initial_length - 1)
    E, s, ri, r0 = (params.rubber_youngs_modulus, params.wall_thickness,
                    params.chamber_radius, params.end_cap_radius)
    held = (2 * E * R**2 * s / ri * (sin - phi * cos) + E * lf * s * (r0 - ri) / ri
            + T * sin * params.fibre_projection_sum)
    p = held / (phi * R**2 + 2 * R * r0 * sin - R**2 / 2 * np.sin(2 * phi))
    F = params.fibre_count * T - p * np.pi * (r0 + R * (1 - cos))**2
    return p, F, T


def straight_pull(params, pressure, length):
    """F = N Ef Af (l / l0 - 1) - p pi r0^2, the stretched straight tube's pull [N].

    The strain as (l - l0) / l0, exact to rounding however small it is.
    """
    strain = (length - params.initial_length) / params.initial_length
    return (params.fibre_count * params.fibre_stiffness * strain
            - pressure * math.pi * params.end_cap_radius**2)


def straight_scale(params, pressure, length):
    """The larger of the straight pull's two terms [N]: what its rounding is relative to."""
    strain = (length - params.initial_length) / params.initial_length
    return max(params.fibre_count * params.fibre_stiffness * abs(strain),
               abs(pressure) * math.pi * params.end_cap_radius**2)


def first_root_by_scan(params, pressure, length):
    """The first grid cell of (0, pi/2] where eq. (4) changes sign (or None)."""
    p, _, _ = curve_by_scan(params, length)
    change = np.flatnonzero(np.sign(p[:-1] - pressure) != np.sign(p[1:] - pressure))
    return (SCAN[change[0]], SCAN[change[0] + 1]) if change.size else None


muscles = st.fixed_dictionaries({
    'initial_length': st.floats(0.02, 0.5),
    'chamber_radius': st.floats(0.002, 0.03),
    'cap_ratio': st.floats(1.0, 1.5),
    'wall_thickness': st.floats(1e-4, 3e-3),
    'rubber_youngs_modulus': st.floats(2e5, 2e7),
    'fibre_count': st.integers(2, 40),
    'fibre_youngs_modulus': st.floats(1e8, 3e11),
    'fibre_area': st.floats(1e-9, 2e-6),
})


def build(prototype, m):
    values = dict(m)
    values['end_cap_radius'] = values['chamber_radius'] * values.pop('cap_ratio')
    return prototype.replace(max_fibre_strain=10.0, **values)


EXAMPLES = int(os.environ.get('SFM_HYPOTHESIS_EXAMPLES', 300))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# Gauge pressures below 100 Pa give phi ~ 1e-16 and R ~ 1e15 m, where the equations'
# own rounding exceeds 1e-9; they are covered (as non-pulling) by the tests above.
@given(m=muscles, pressure=st.one_of(st.floats(-1e5, 0), st.floats(100, 2e6)),
       contraction=st.floats(-0.05, 0.4))
def test_forward_terminates_and_ok_means_the_first_root(prototype, exact_residual, reference,
                                                        m, pressure, contraction):
    params = build(prototype, m)
    length = params.initial_length * (1 - contraction)
    record = solve_force(params, pressure, length)
    assert isinstance(record.status, Status)
    assert record.status is not Status.NOT_CONVERGED
    batch = solve_force(params, np.array([pressure]), np.array([length]))
    assert batch.status[0] == record.status
    np.testing.assert_allclose(batch.phi[0], record.phi, rtol=1e-13)
    scan = first_root_by_scan(params, pressure, length)
    if record.status.has_equilibrium and record.phi == 0:
        # the straight tube: stretched, below the bulging pressure, pulling through its fibres
        assert length > params.initial_length and pressure <= params.inflation_pressure
        assert record.force == pytest.approx(straight_pull(params, pressure, length),
                                             rel=1e-9, abs=1e-9 * straight_scale(
                                                 params, pressure, length))
    elif record.status.has_equilibrium:
        # where the terms of eq. (4) nearly cancel (a few hundred Pa, not pulling), one
        # ulp of phi leaves ~3e-10 of it: there phi must be the 40-digit root to a few ulps
        assert max(exact_residual(params, record)) <= 1e-9 or record.phi == pytest.approx(
            reference(params, pressure, length, record.phi)['phi'], rel=1e-14, abs=0)
        assert record.phi <= math.pi / 2 and record.fibre_tension > 0
        if scan is not None:
            # no root of eq. (4) lies before the one returned (the scan evaluates the
            # paper's form in double precision, which loses 2 log10(1/phi) digits)
            assert record.phi >= scan[0] * (1 - 1e-6) or record.phi < 1e-4
            assert record.phi <= scan[1] * (1 + 1e-6) or record.phi < 1e-2
    else:
        assert math.isnan(record.force)
        if record.status is Status.NO_EQUILIBRIUM:
            assert scan is None, f'solver missed a root near phi = {scan}'


def first_pressure_by_scan(params, target, length, max_pressure):
    """The least pressure on the physical branch whose force crosses ``target``, by scan.

    The physical branch: taut fibres, and each pressure above every one before it (the
    root reached continuously from the straight tube). Returns the scan's pressure
    interval around the first crossing, or None.
    """
    p, F, T = curve_by_scan(params, length)
    record = np.maximum.accumulate(np.concatenate([[params.inflation_pressure], p]))[:-1]
    branch = (T > 0) & (p > record) & (p <= max_pressure)
    if not branch.any():
        return None
    last = np.argmax(~branch[np.argmax(branch):]) + np.argmax(branch)
    if branch[np.argmax(branch):].all():
        last = len(p)
    on = slice(np.argmax(branch), last)
    pb, fb = p[on], F[on] - target
    change = np.flatnonzero(np.sign(fb[:-1]) != np.sign(fb[1:]))
    return (pb[change[0]], pb[change[0] + 1]) if change.size else None


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=muscles, force=st.floats(0, 0.999), contraction=st.floats(-0.02, 0.02),
       at_rest_length=st.booleans())
def test_inverse_is_the_least_pressure_on_the_branch(prototype, m, force, contraction,
                                                     at_rest_length):
    params = build(prototype, m)
    length = params.initial_length * (1 - (0.0 if at_rest_length else contraction))
    # a target within the forces the branch reaches: a share of its largest (at the
    # largest itself, a tangency, rounding decides whether it is reached)
    _, F, _ = curve_by_scan(params, length)
    target = force * max(np.nanmax(F), 0.0)
    max_pressure = 2e6
    record = solve_pressure(params, target, length, max_pressure)
    assert record.status is not Status.NOT_CONVERGED
    scan = first_pressure_by_scan(params, target, length, max_pressure)
    if record.status.has_equilibrium:
        assert record.force == pytest.approx(target, rel=1e-9, abs=1e-6)
        forward = solve_force(params, record.pressure, length)
        assert forward.force == pytest.approx(target, rel=1e-9, abs=1e-6)
        assert forward.phi == pytest.approx(record.phi, rel=1e-9)
        if scan is not None:
            assert record.pressure <= scan[1] * (1 + 1e-9)
    else:
        assert record.status is Status.UNREACHABLE and math.isnan(record.pressure)
        assert scan is None or scan[1] - scan[0] <= 1e-6 * scan[1], \
            f'a reachable target is refused: the scan finds it at {scan} Pa'


@pytest.mark.parametrize('phi', [0.6, 0.65, 0.8, 1.0])
def test_equilibrium_curve_is_the_forward_problem_read_backwards(prototype, phi):
    # the solves walk along p(phi), F(phi) of a length, with these derivatives
    length = 0.095                   # phi0 = 0.552: these angles have taut fibres
    c = prototype.constants
    point = curve_point(c, length, phi)
    h = 1e-6 * phi
    up, down = curve_point(c, length, phi + h), curve_point(c, length, phi - h)
    assert point.pressure_slope == pytest.approx((up.pressure - down.pressure) / (2 * h),
                                                 rel=1e-6)
    assert point.force_slope == pytest.approx((up.force - down.force) / (2 * h), rel=1e-6)
    record = solve_force(prototype, point.pressure, length)
    assert record.phi == pytest.approx(phi, rel=1e-12)
    assert record.force == pytest.approx(point.force, rel=1e-10)


def test_stored_cases_of_the_inverse_that_the_first_search_refused(prototype):
    # a short, wide muscle at its rest length: 1.5 bar pulls 2274 N, and 2000 N needs less
    wide = prototype.replace(initial_length=0.06, chamber_radius=0.02, end_cap_radius=0.0235,
                             wall_thickness=0.0018, rubber_youngs_modulus=7e5, fibre_count=15,
                             fibre_youngs_modulus=80e9, fibre_area=0.2e-6)
    forward = solve_force(wide, 1.5 * BAR, 0.06)
    assert forward.status is Status.OK
    assert solve_pressure(wide, forward.force, 0.06).pressure == pytest.approx(1.5 * BAR,
                                                                               rel=1e-9)
    lower = solve_pressure(wide, 2000.0, 0.06)
    assert lower.status is Status.OK and lower.pressure < 1.5 * BAR
    # stretched 3 %: the force first falls as the barrel opens, and the least pressure
    # that pulls 5037.3 N lies before that dip's bottom, below the 0.25 bar that also does
    stretched = prototype.replace(max_fibre_strain=0.1)
    target = solve_force(stretched, 25000.0, 0.103).force
    record = solve_pressure(stretched, target, 0.103)
    assert record.status is Status.OK and record.pressure < 25000.0
    assert solve_force(stretched, record.pressure, 0.103).force == pytest.approx(target,
                                                                                 rel=1e-12)


def test_lengths_the_fibres_cannot_reach_are_fibre_limit(prototype):
    for length in (0.2, 10.0, 1e300):
        record = solve_force(prototype, 3 * BAR, length)
        assert record.status is Status.FIBRE_LIMIT and math.isnan(record.force)
        assert solve_pressure(prototype, 100.0, length).status is Status.FIBRE_LIMIT
    # an exact equilibrium past 2 % of fibre strain is computed, and flagged
    record = solve_force(prototype, 6 * BAR, 0.095)
    assert record.status is Status.FIBRE_LIMIT and record.fibre_strain > 0.02
    assert record.fibre_tension == pytest.approx(
        prototype.fibre_stiffness * record.fibre_strain, rel=1e-12)
    assert residual_of(prototype, record).max() < 1e-12


def test_past_a_half_circle_there_is_no_equilibrium(prototype):
    # 36 % contraction at 6 bar: the barrel would need phi > pi / 2
    loose = prototype.replace(max_fibre_strain=1.0)
    record = solve_force(loose, 6 * BAR, 0.064)
    assert record.status is Status.NO_EQUILIBRIUM and math.isnan(record.phi)
    inside = solve_force(loose, 2 * BAR, 0.07)
    assert inside.status.has_equilibrium and inside.phi <= math.pi / 2


@pytest.mark.parametrize('pressure, length', [(3 * BAR, 0.095), (1 * BAR, 0.1),
                                              (0.2 * BAR, 0.1), (6 * BAR, 0.07)])
def test_the_volume_is_the_solid_of_revolution_of_the_wall(prototype, pressure, length):
    from scipy.integrate import quad
    record = solve_force(prototype.replace(max_fibre_strain=0.5), pressure, length)
    assert record.status.has_equilibrium
    R, phi, r0 = record.curvature_radius, record.phi, prototype.end_cap_radius

    def area(z):
        return math.pi * (r0 + math.sqrt(R * R - z * z) - R * math.cos(phi)) ** 2

    exact, _ = quad(area, -length / 2, length / 2, epsabs=0, epsrel=1e-13)
    assert record.volume == pytest.approx(exact, rel=1e-10)
    # and a straight tube's, to the limit
    tube = solve_force(prototype, prototype.inflation_pressure * (1 + 1e-9), 0.1)
    assert tube.volume == pytest.approx(math.pi * r0 ** 2 * 0.1, rel=1e-6)


def test_a_stroke_takes_the_air_of_the_larger_barrel(prototype):
    from sfm_core.design import stroke_air
    rest = solve_force(prototype, 1 * BAR, 0.095)
    working = solve_force(prototype, 3 * BAR, 0.095)
    litres = stroke_air(rest, working)
    expected = 1000 * ((3 * BAR + 101325) * working.volume
                       - (1 * BAR + 101325) * rest.volume) / 101325
    assert litres == pytest.approx(expected, rel=1e-12) and litres > 0
    assert stroke_air(working, rest) == pytest.approx(-litres, rel=1e-12)
