"""The antagonistic joint against its single-muscle solves, finite differences, round trips."""

import math

import numpy as np
import pytest

from sfm_core import Status, solve_force, stiffness
from sfm_core.joint import (JointParameters, joint_forward, joint_inverse,
                            least_co_contraction, reachable_region)

BAR = 1e5
RANGE = math.radians(30.0)


@pytest.fixture(scope='module')
def joint(prototype):
    """Two prototype muscles on a 20 mm pulley, at 10 % contraction at angle 0."""
    return JointParameters(0.02, prototype, prototype, 0.09, 0.09, -RANGE, RANGE, 4 * BAR)


def test_torque_and_stiffness_are_the_two_muscles(joint, prototype):
    for angle, p1, p2 in [(0.0, 3 * BAR, 2 * BAR), (0.3, 2 * BAR, 2.5 * BAR),
                          (-0.4, 1.5 * BAR, 3.5 * BAR)]:
        state = joint_forward(joint, angle, p1, p2)
        l1, l2 = 0.09 - 0.02 * angle, 0.09 + 0.02 * angle
        f1, f2 = solve_force(prototype, p1, l1), solve_force(prototype, p2, l2)
        k1, k2 = (stiffness(prototype, f).force_per_length for f in (f1, f2))
        assert state.status.pulls or state.status is Status.OK
        assert state.torque == pytest.approx(0.02 * (f1.force - f2.force), rel=1e-12)
        assert state.stiffness == pytest.approx(0.02 ** 2 * (k1 + k2), rel=1e-12)


@pytest.mark.parametrize('angle', [-0.4, 0.0, 0.1, 0.45])
def test_stiffness_is_minus_the_torques_slope(joint, angle):
    h = 1e-6
    state = joint_forward(joint, angle, 3 * BAR, 2 * BAR)
    slope = (joint_forward(joint, angle + h, 3 * BAR, 2 * BAR).torque
             - joint_forward(joint, angle - h, 3 * BAR, 2 * BAR).torque) / (2 * h)
    assert state.stiffness == pytest.approx(-slope, rel=1e-6)


def test_a_slack_muscle_adds_nothing(joint, prototype):
    state = joint_forward(joint, 0.0, 3 * BAR, 0.0)
    assert state.extensor.status is Status.SLACK
    f1 = solve_force(prototype, 3 * BAR, 0.09)
    assert state.torque == pytest.approx(0.02 * f1.force, rel=1e-12)


@pytest.mark.parametrize('angle', [-0.45, -0.1, 0.0, 0.2, 0.5])
def test_inverse_then_forward_round_trips_over_the_reachable_region(joint, angle):
    rng = np.random.default_rng(int(1000 * angle) % 97)
    for p1, p2 in rng.uniform(0.5 * BAR, 3.9 * BAR, (6, 2)):
        target = joint_forward(joint, angle, p1, p2)
        if not target.status.pulls:
            continue
        state = joint_inverse(joint, angle, target.torque, target.stiffness)
        assert state.status.pulls, state.status
        assert 0.0 <= state.flexor_pressure <= joint.max_pressure
        assert 0.0 <= state.extensor_pressure <= joint.max_pressure
        forward = joint_forward(joint, angle, state.flexor_pressure, state.extensor_pressure)
        assert forward.torque == pytest.approx(target.torque, rel=1e-9, abs=1e-9)
        assert forward.stiffness == pytest.approx(target.stiffness, rel=1e-9)
        # the least co-contraction that does it: no more than the pressures that made
        # the target (the stiffness need not rise with co-contraction, so a lesser pair
        # may give the same torque and stiffness; a slack muscle's pressure is any below
        # its threshold, and the solve gives it 0)
        assert state.flexor_pressure <= p1 * (1 + 1e-6)
        assert state.extensor_pressure <= p2 * (1 + 1e-6)


def test_co_contraction_raises_the_stiffness_at_the_same_torque(joint):
    least = least_co_contraction(joint, 0.1, 8.0, 0.0)
    more = least_co_contraction(joint, 0.1, 8.0, 2 * BAR)
    assert least.torque == pytest.approx(8.0, rel=1e-9)
    assert more.torque == pytest.approx(8.0, rel=1e-9)
    assert more.stiffness > least.stiffness
    assert more.extensor_pressure == 2 * BAR and least.extensor_pressure == 0.0
    assert more.flexor_pressure > least.flexor_pressure


def test_targets_outside_the_reachable_region_give_the_nearest_reachable(joint):
    for torque, stiff in [(8.0, 1e6), (8.0, 0.0), (1e4, 50.0), (-1e4, 50.0)]:
        state = joint_inverse(joint, 0.1, torque, stiff)
        assert state.status is Status.UNREACHABLE
        assert math.isnan(state.flexor_pressure) and math.isnan(state.extensor_pressure)
        # the muscles' records say why they hold no values
        assert state.flexor.status is state.extensor.status is Status.UNREACHABLE
        assert math.isnan(state.flexor.force) and math.isnan(state.extensor.phi)
        nearest = joint_inverse(joint, 0.1, state.reachable_torque, state.reachable_stiffness)
        assert nearest.status.pulls, (torque, stiff, nearest)
        assert nearest.torque == pytest.approx(state.reachable_torque, rel=1e-9, abs=1e-9)
        assert nearest.stiffness == pytest.approx(state.reachable_stiffness, rel=1e-9)
    state = least_co_contraction(joint, 0.1, 1e4, 0.0)
    assert state.status is Status.UNREACHABLE and 0 < state.reachable_torque < 1e4


def test_bad_inputs(joint, prototype):
    assert joint_forward(joint, 2.0, BAR, BAR).status is Status.INVALID_INPUT
    state = joint_inverse(joint, math.nan, 1.0, 50.0)
    assert state.status is state.flexor.status is Status.INVALID_INPUT
    assert least_co_contraction(joint, 0.0, 1.0, -1.0).status is Status.INVALID_INPUT
    for changes, fragment in [({'pulley_radius': 0.0}, 'pulley_radius'),
                              ({'min_angle': 1.0, 'max_angle': 0.5}, 'angle range'),
                              ({'pulley_radius': 0.5}, 'long'),
                              ({'flexor': 'prototype'}, 'flexor')]:
        values = dict(pulley_radius=0.02, flexor=prototype, extensor=prototype,
                      flexor_length=0.09, extensor_length=0.09, min_angle=-RANGE,
                      max_angle=RANGE, max_pressure=4 * BAR)
        values.update(changes)
        with pytest.raises(ValueError, match=fragment):
            JointParameters(**values)


def _round_trip(joint, angle, p1, p2):
    """The inverse of the forward state at (angle, p1, p2), checked against it."""
    target = joint_forward(joint, angle, p1, p2)
    if not target.status.pulls:
        return None
    state = joint_inverse(joint, angle, target.torque, target.stiffness)
    assert state.status.pulls, (angle, p1, p2, state.status)
    assert 0.0 <= state.flexor_pressure <= joint.max_pressure
    assert 0.0 <= state.extensor_pressure <= joint.max_pressure
    forward = joint_forward(joint, angle, state.flexor_pressure, state.extensor_pressure)
    assert forward.torque == pytest.approx(target.torque, rel=1e-9, abs=1e-9)
    assert forward.stiffness == pytest.approx(target.stiffness, rel=1e-9)
    # the state is the forward one at its pressures (to the rounding of two solves)
    assert state.torque == pytest.approx(forward.torque, rel=1e-12, abs=1e-12)
    assert state.stiffness == pytest.approx(forward.stiffness, rel=1e-12)
    return state


def test_every_reachable_target_comes_back_over_the_whole_range(joint):
    # drawn over the range's ends too, where one muscle is stretched and the other 20 %
    # contracted, and pressures from 0 (a slack muscle) to the bound
    rng = np.random.default_rng(11)
    angles = rng.uniform(joint.min_angle, joint.max_angle, 300)
    pressures = rng.uniform(0.0, joint.max_pressure, (300, 2))
    answered = [_round_trip(joint, a, *p) for a, p in zip(angles, pressures)]
    assert sum(s is not None for s in answered) > 250


@pytest.mark.parametrize('angle, p1, p2', [
    # past defects of the sampled search: a stiffness peak between two samples
    # (unreachable), and a bracket it could not close (not_converged)
    (0.5157954679139872, 108899.66700835463, 200102.0161267697),
    (-0.4945885952720317, 46149.97329624013, 373286.6219807663),
])
def test_stored_targets_near_the_range_ends(joint, angle, p1, p2):
    assert _round_trip(joint, angle, p1, p2) is not None


def test_arrays_of_angles_give_the_scalar_answers(joint):
    angles = np.linspace(-0.4, 0.4, 7)
    states = joint_inverse(joint, angles, 2.0, np.array([[20.0], [30.0]]))
    assert states.flexor_pressure.shape == (2, 7) and states.status.dtype == np.int8
    for i, stiff in enumerate((20.0, 30.0)):
        for k, angle in enumerate(angles):
            scalar = joint_inverse(joint, float(angle), 2.0, stiff)
            assert states.status[i, k] == scalar.status
            np.testing.assert_array_equal(states.flexor_pressure[i, k], scalar.flexor_pressure)
            assert states.flexor.force[i, k] == pytest.approx(scalar.flexor.force, nan_ok=True)
    forward = joint_forward(joint, angles, 2e5, 1e5)
    assert forward.torque[3] == joint_forward(joint, 0.0, 2e5, 1e5).torque
    with pytest.raises(TypeError):
        joint_forward(joint, 'zero', 2e5, 1e5)


def test_a_stiffness_in_the_jump_where_the_antagonist_starts_to_pull(joint):
    # the extensor's strongest torque at 0.1 rad: slack flexor, K = 45.1 N m/rad; the
    # flexor's threshold stiffness adds 7.7 N m/rad the moment it pulls, so 52.35 lies
    # in the gap, and the nearest reachable is its upper side (this search used to run
    # out of iterations on a pull shrinking to 0)
    least = least_co_contraction(joint, 0.1, -38.78410261456891)
    state = joint_inverse(joint, 0.1, -38.78410261456891, 52.35)
    assert state.status is Status.UNREACHABLE
    assert least.stiffness < 52.35 < state.reachable_stiffness < 53.0
    nearest = joint_inverse(joint, 0.1, state.reachable_torque, state.reachable_stiffness)
    assert nearest.status.pulls and nearest.flexor.status.pulls


def test_reachable_region_refuses_an_angle_outside_the_range(joint):
    for angle in (math.nan, math.inf, 0.6, 10 ** 400):
        with pytest.raises(ValueError, match='expected one in'):
            reachable_region(joint, angle)


# -- the passive pull of a stretched muscle -------------------------------------------

def passive(muscle, length):
    """N Ef Af (l / l0 - 1) [N]: a stretched muscle's pull at 0 Pa, its straight tube's."""
    return muscle.fibre_count * muscle.fibre_stiffness * (
        length - muscle.initial_length) / muscle.initial_length


@pytest.mark.parametrize('angle', [-RANGE, RANGE])
def test_at_the_range_ends_the_stretched_muscle_pulls_at_0_pa(joint, prototype, angle):
    # 0.5 % stretch: 840 N through the fibres, 16 N m on the 20 mm pulley, and the
    # stiffness of the fibres r^2 N Ef Af / l0
    state = joint_forward(joint, angle, 0.0, 0.0)
    l1, l2 = joint.lengths(angle)
    stretched = max(l1, l2)
    assert stretched > prototype.initial_length
    assert state.status is Status.OK
    assert state.torque == pytest.approx(
        -math.copysign(0.02 * passive(prototype, stretched), angle), rel=1e-12)
    assert state.stiffness == pytest.approx(
        0.02 ** 2 * prototype.fibre_count * prototype.fibre_stiffness / 0.1, rel=1e-12)


def test_the_passive_pull_takes_over_past_the_rest_length(joint):
    # the flexor reaches l0 at -0.5 rad (l = 0.09 + 0.02 * 0.5): slack before, taut after
    assert joint_forward(joint, -0.49, 0.0, 0.0).torque == 0.0
    assert joint_forward(joint, -0.51, 0.0, 0.0).torque > 3.0


def test_least_co_contraction_where_the_flexor_pulls_passively(joint, prototype):
    # at -30 degrees the flexor alone gives 15.86 N m at 0 Pa: 15 N m needs the extensor
    # to pull against it, 16 N m the flexor a little pressure
    l1, l2 = joint.lengths(-RANGE)
    for torque in (15.0, 0.0, -5.0):
        state = least_co_contraction(joint, -RANGE, torque)
        assert state.status.pulls and state.torque == pytest.approx(torque, abs=1e-9)
        assert state.flexor_pressure == 0.0 and state.extensor_pressure > 0.0
        assert state.flexor.force == pytest.approx(passive(prototype, l1), rel=1e-12)
    more = least_co_contraction(joint, -RANGE, 16.0)
    assert more.status.pulls and more.torque == pytest.approx(16.0, rel=1e-12)
    assert more.extensor_pressure == 0.0 and more.flexor_pressure > 0.0


def test_least_co_contraction_at_zero_torque_holds_the_stronger_muscle(joint):
    # at 0.1 rad the extensor is the longer muscle: at 1 bar it pulls more than the
    # flexor, so at zero torque it holds the preload and the flexor is raised to match
    for angle, held in ((0.1, 'extensor'), (-0.1, 'flexor')):
        state = least_co_contraction(joint, angle, 0.0, 1 * BAR)
        raised = 'flexor' if held == 'extensor' else 'extensor'
        assert state.status.pulls and state.torque == pytest.approx(0.0, abs=1e-9)
        assert getattr(state, f'{held}_pressure') == 1 * BAR
        assert getattr(state, f'{raised}_pressure') > 1 * BAR


def test_inverse_round_trips_with_a_stretched_muscle_on_its_straight_tube(joint, prototype):
    angle = -RANGE
    for p1 in (0.0, 5000.0, 0.9 * prototype.inflation_pressure):
        for p2 in (1 * BAR, 2.5 * BAR):
            target = joint_forward(joint, angle, p1, p2)
            assert target.flexor.phi == 0.0 and target.status.pulls
            state = joint_inverse(joint, angle, target.torque, target.stiffness)
            assert state.status.pulls, (p1, p2, state.status)
            back = joint_forward(joint, angle, state.flexor_pressure, state.extensor_pressure)
            assert back.torque == pytest.approx(target.torque, rel=1e-9, abs=1e-9)
            assert back.stiffness == pytest.approx(target.stiffness, rel=1e-9)


def test_nearest_reachable_targets_are_finite_and_reached(joint):
    # targets far outside the region, at angles over the range and a hair off them: the
    # nearest reachable target is a state the inverse then reaches
    angles = [float(a) + k * 1e-13 for a in np.linspace(-RANGE, RANGE, 9)
              for k in (-3, 0, 3)]
    targets = [(1e4, 50.0), (-1e4, 50.0), (1e4, 1e5), (0.0, 1e5), (15.0, 700.0),
               (3.0, 1.0), (-1e4, 0.0)]
    unreachable = 0
    for angle in (min(max(a, -RANGE), RANGE) for a in angles):
        for torque, stiffness_target in targets:
            state = joint_inverse(joint, angle, torque, stiffness_target)
            if state.status is not Status.UNREACHABLE:
                continue
            unreachable += 1
            assert math.isfinite(state.reachable_torque), (angle, torque, stiffness_target)
            assert math.isfinite(state.reachable_stiffness), (angle, torque, stiffness_target)
            nearest = joint_inverse(joint, angle, state.reachable_torque,
                                    state.reachable_stiffness)
            assert nearest.status.pulls, (angle, torque, stiffness_target, nearest.status)
    assert unreachable > 100


def test_where_a_muscle_is_past_its_fibres_reach_nothing_is_reachable_and_it_says_why(
        prototype):
    # at -0.7 rad the flexor would be 104 mm long, past l0 (1 + 2 %): no pressure helps
    wide = JointParameters(0.02, prototype, prototype, 0.09, 0.09, -0.7, 0.7, 4 * BAR)
    for state in (joint_inverse(wide, -0.7, 1.0, 50.0), least_co_contraction(wide, -0.7, 1.0)):
        assert state.status is Status.FIBRE_LIMIT, state.status
    assert joint_forward(wide, -0.7, 0.0, 0.0).status is Status.FIBRE_LIMIT
    assert reachable_region(wide, -0.7).torque.size == 0
