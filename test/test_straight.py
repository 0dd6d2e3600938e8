"""The straight tube: a muscle stretched past l0 below its bulging pressure p*.

Below p* = E s (r0 - ri) / (ri r0) the wall stays straight (phi = 0). Stretched
(l > l0), its taut fibres pull F = N Ef Af (l / l0 - 1) - p pi r0^2, with dF/dl =
N Ef Af / l0 and dF/dp = -pi r0^2; not stretched, they are slack. Held over seeded
random muscles across the declared ranges, not only the prototype.
"""

import math

import numpy as np
import pytest

from sfm_core import (Status, solve_force, solve_length, solve_pressure, stiffness,
                      threshold_pressure)
from sfm_core.length import carries
from sfm_core.solve import equilibrium_at

from test_fuzz import draw_muscle


def passive_pull(muscle, pressure, length):
    """N Ef Af (l / l0 - 1) - p pi r0^2 [N], and the larger of its two terms.

    The strain as (l - l0) / l0: exact to rounding however small (l / l0 - 1 is not).
    """
    strain = (length - muscle.initial_length) / muscle.initial_length
    fibres = muscle.fibre_count * muscle.fibre_stiffness * strain
    caps = pressure * math.pi * muscle.end_cap_radius ** 2
    return fibres - caps, max(abs(fibres), abs(caps))


def stretched(rng, muscle):
    """A length between l0 and the fibres' reach, the ends included."""
    share = rng.choice([0.0, 1.0, float(rng.random()), float(rng.random()) ** 4])
    strain = max(share * muscle.max_fibre_strain, 1e-12)
    return muscle.initial_length * (1.0 + strain)


def stretched_muscles(seed, count=300):
    """``(rng, muscle, length)``: seeded random muscles, each stretched at random."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        muscle = draw_muscle(rng)
        yield rng, muscle, stretched(rng, muscle)


def test_the_prototype_stretched_1_percent_pulls_1680_n_at_0_pa(prototype):
    record = solve_force(prototype, 0.0, 0.101)
    assert record.status is Status.OK and record.phi == 0.0
    assert record.force == pytest.approx(12 * 14000.0 * 0.01, rel=1e-12)
    assert record.fibre_strain == pytest.approx(0.01, rel=1e-12)
    assert record.fibre_length == 0.101 and record.curvature_radius == math.inf
    assert record.max_radius == prototype.end_cap_radius
    assert record.max_strain == pytest.approx(1 / 6, rel=1e-12)
    assert record.volume == pytest.approx(math.pi * 0.007 ** 2 * 0.101, rel=1e-12)
    # the pressure's load on the caps comes off the pull, up to p*
    at_9_kpa = solve_force(prototype, 9000.0, 0.101)
    assert at_9_kpa.phi == 0.0
    assert at_9_kpa.force == pytest.approx(1680.0 - 9000.0 * math.pi * 0.007 ** 2, rel=1e-12)
    assert stiffness(prototype, record) == pytest.approx(
        (12 * 14000.0 / 0.1, -math.pi * 0.007 ** 2), rel=1e-12)


def test_not_stretched_below_p_star_the_fibres_stay_slack(prototype):
    for length in (0.1, 0.0999, 0.09):
        for pressure in (0.0, 5000.0, prototype.inflation_pressure):
            record = solve_force(prototype, pressure, length)
            assert record.status is Status.SLACK and math.isnan(record.force)
            assert record.pull() == 0.0


@pytest.mark.parametrize('seed', range(3))
def test_straight_pull_over_random_muscles_scalar_and_array(seed):
    for rng, muscle, length in stretched_muscles(300 + seed):
        pressure = float(rng.choice([0.0, 1.0, float(rng.random())])) * muscle.inflation_pressure
        record = solve_force(muscle, pressure, length)
        expected, scale = passive_pull(muscle, pressure, length)
        assert record.phi == 0.0 and record.status in (
            Status.OK, Status.NO_PULL, Status.STRAIN_LIMIT, Status.FIBRE_LIMIT), record
        assert abs(record.force - expected) <= 1e-9 * scale, (record, expected)
        array = solve_force(muscle, np.array([pressure]), np.array([length]))
        assert array.status[0] == record.status and array.phi[0] == 0.0
        assert abs(array.force[0] - expected) <= 1e-9 * scale
        k_length, k_pressure = stiffness(muscle, record)
        assert k_length == pytest.approx(
            muscle.fibre_count * muscle.fibre_stiffness / muscle.initial_length, rel=1e-12)
        assert k_pressure == pytest.approx(-math.pi * muscle.end_cap_radius ** 2, rel=1e-12)


@pytest.mark.parametrize('seed', range(3))
def test_inverse_finds_straight_targets_at_the_caps_pressure(seed):
    # a pull the straight tube gives at p <= p* is found there: p = (N T - F) / (pi r0^2)
    checked = 0
    for rng, muscle, length in stretched_muscles(400 + seed):
        pressure = float(rng.random()) * muscle.inflation_pressure
        target, scale = passive_pull(muscle, pressure, length)
        if not target > 0.0:
            continue
        checked += 1
        found = solve_pressure(muscle, target, length, 2.0 * muscle.inflation_pressure + 1.0)
        # (at the fibres' reach, rounding may put the strain a hair past its limit)
        assert found.status.pulls or found.status is Status.FIBRE_LIMIT, found
        assert found.phi == 0.0, found
        cap_area = math.pi * muscle.end_cap_radius ** 2
        # the pressure to the rounding of the pull it is read from
        assert abs(found.pressure - pressure) <= 1e-9 * (scale / cap_area), found
        assert found.force == pytest.approx(target, rel=1e-9)
        array = solve_pressure(muscle, np.array([target]), np.array([length]),
                               2.0 * muscle.inflation_pressure + 1.0)
        assert array.status[0] == found.status and array.pressure[0] == found.pressure
    assert checked > 100


@pytest.mark.parametrize('seed', range(3))
def test_force_is_continuous_across_p_star_and_so_is_its_length_stiffness(seed):
    # the bulged branch starts where the straight one ends: as phi -> 0 its force and
    # dF/dl tend to the straight tube's at p* (dF/dp jumps: see the next test). The
    # approach can be steep (a stiff rubber on weak fibres): the limit is taken at
    # phi = 1e-14.
    checked = 0
    for _, muscle, length in stretched_muscles(500 + seed):
        p_star = muscle.inflation_pressure
        straight = solve_force(muscle, p_star, length)
        bulged = equilibrium_at(muscle, length, 1e-14)
        if not (straight.status.has_equilibrium and bulged.status.has_equilibrium):
            continue
        checked += 1
        assert straight.phi == 0.0
        k_straight, k_bulged = stiffness(muscle, straight), stiffness(muscle, bulged)
        _, scale = passive_pull(muscle, p_star, length)
        step = abs(k_bulged.force_per_pressure) * (bulged.pressure - p_star)
        assert abs(bulged.force - straight.force) <= 1e-9 * scale + 2 * step
        # dF/dl tends to the straight tube's: close at phi = 1e-14, and closer than at 1e-12
        # (the gap shrinks with phi: a limit, where a jump would stay)
        k_farther = stiffness(muscle, equilibrium_at(muscle, length, 1e-12))
        gap, farther_gap = (abs(k.force_per_length - k_straight.force_per_length)
                            for k in (k_bulged, k_farther))
        assert gap <= 0.1 * abs(k_straight.force_per_length)
        assert gap <= 0.1 * farther_gap + 1e-6 * abs(k_straight.force_per_length)
    assert checked > 100


def test_at_p_star_the_pressure_stiffness_drops_and_the_length_stiffness_holds(prototype):
    # past p* the opening barrel widens the area the pressure pushes the caps apart
    # over: F(p) has a kink there (for the prototype -1.54e-4 m^2 below, -1.66e-4 above)
    straight = stiffness(prototype, solve_force(prototype, prototype.inflation_pressure, 0.101))
    bulged = stiffness(prototype, equilibrium_at(prototype, 0.101, 1e-9))
    assert straight.force_per_pressure == pytest.approx(-math.pi * 0.007 ** 2, rel=1e-12)
    assert bulged.force_per_pressure == pytest.approx(-1.66e-4, rel=1e-2)
    assert bulged.force_per_length == pytest.approx(straight.force_per_length, rel=1e-6)


def test_threshold_pressure_of_a_stretched_muscle_is_0_and_honours_its_bound(prototype):
    assert threshold_pressure(prototype, 0.101) == 0.0        # it pulls at 0 Pa
    assert threshold_pressure(prototype, 0.09) > 1e4
    assert math.isnan(threshold_pressure(prototype, 0.09, 1e4))
    assert math.isnan(threshold_pressure(prototype, 0.101, -1.0))
    np.testing.assert_array_equal(
        threshold_pressure(prototype, np.array([0.09, 0.101]), 1e4), [math.nan, 0.0])


def test_array_inverse_honours_the_pressure_bound(prototype):
    assert solve_pressure(prototype, 1500.0, 0.095, 1e5).status is Status.UNREACHABLE
    array = solve_pressure(prototype, np.array([1500.0]), np.array([0.095]), 1e5)
    assert array.status[0] == Status.UNREACHABLE and math.isnan(array.pressure[0])


def test_a_stretched_muscle_cannot_pull_less_than_its_fibres_pass_on(prototype):
    # at 1 % stretch its least pull is at the dip just past p*: 1678.36 N
    assert solve_pressure(prototype, 1000.0, 0.101).status is Status.UNREACHABLE
    assert solve_pressure(prototype, 1679.0, 0.101).phi == 0.0
    dipped = solve_pressure(prototype, 1678.4, 0.101)
    assert dipped.status is Status.OK and dipped.phi > 0
    assert dipped.pressure > prototype.inflation_pressure


def test_the_fibre_limit_applies_to_the_straight_tube(prototype):
    reach = prototype.initial_length * (1 + prototype.max_fibre_strain)
    at_reach = solve_force(prototype, 0.0, reach)
    assert at_reach.phi == 0.0 and at_reach.status in (Status.OK, Status.FIBRE_LIMIT)
    assert at_reach.fibre_strain == pytest.approx(prototype.max_fibre_strain, rel=1e-12)
    past = solve_force(prototype, 0.0, reach * (1 + 1e-9))
    assert past.status is Status.FIBRE_LIMIT and math.isnan(past.force)


def test_length_under_a_load_on_the_straight_tube(prototype):
    # at 0 Pa the load stretches the fibres: l = l0 (1 + F / (N Ef Af))
    record = solve_length(prototype, 0.0, 100.0)
    assert record.phi == 0.0
    assert record.length == pytest.approx(0.1 * (1 + 100.0 / 168000.0), rel=1e-12)
    assert solve_length(prototype, 0.0, 0.0).length == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize('seed', range(2))
def test_every_length_state_carries_its_load_or_says_why_not(seed):
    rng = np.random.default_rng(600 + seed)
    for _ in range(150):
        muscle = draw_muscle(rng)
        p_star = muscle.inflation_pressure
        pressure = float(rng.choice([0.0, 0.5 * p_star, 2 * p_star + 1e3,
                                     math.exp(rng.uniform(0, math.log(1e8)))]))
        scale = muscle.fibre_count * muscle.fibre_stiffness * muscle.max_fibre_strain
        load = float(rng.choice([0.0, float(rng.random()) * scale]))
        record = solve_length(muscle, pressure, load)
        assert record.status is not Status.NOT_CONVERGED, record
        if record.status.has_equilibrium:
            assert carries(muscle, record, load), (record, load)
            terms = max(load, muscle.fibre_count * abs(record.fibre_tension),
                        abs(pressure) * math.pi * record.max_radius ** 2)
            assert abs(record.force - load) <= max(
                1e-9 * terms, 16 * 2.3e-16 * muscle.fibre_count * muscle.fibre_stiffness)
        else:
            assert math.isnan(record.force) and record.status in (
                Status.UNREACHABLE, Status.INVALID_INPUT), record


def test_free_contraction_at_3_bar_has_no_equilibrium(prototype):
    # the wall reaches a half circle (phi = pi / 2) while the muscle still pulls 95 N
    for load in (0.0, 50.0):
        record = solve_length(prototype, 3e5, load)
        assert record.status is Status.UNREACHABLE and math.isnan(record.length)
    assert solve_length(prototype, 3e5, 500.0).force == pytest.approx(500.0, rel=1e-12)


def test_a_barrel_whose_angle_rounds_to_0_has_the_straight_tubes_stiffness(prototype):
    # r0 = ri puts p* at 0 Pa: a subnormal pressure above it opens a barrel whose angle
    # rounds to 0, the straight tube to double precision (found by a hostile pass)
    muscle = prototype.replace(end_cap_radius=prototype.chamber_radius)
    record = solve_force(muscle, 5e-324, 0.10001)
    assert record.status is Status.OK and record.phi == 0.0
    assert stiffness(muscle, record) == pytest.approx(
        (12 * 14000.0 / 0.1, -math.pi * 0.006 ** 2), rel=1e-12)
