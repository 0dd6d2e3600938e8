"""A group of named muscles and joints: its file, and solves equal to the single ones."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sfm_core import Status, kernel, solve_force, solve_pressure
from sfm_core.equilibrium import curve_point
from sfm_core.group import (MuscleGroup, group_forward, group_from_flat, group_inverse,
                            group_pulls, load_group)
from sfm_core.params import flattened

from test_fuzz import draw_muscle

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / 'config' / 'arm.yaml'


def arm_values():
    document = yaml.safe_load(ARM.read_text())
    return flattened(document['/**/group_node']['ros__parameters'])


def test_the_arm_has_six_muscles_in_three_joints(prototype):
    group = load_group()
    assert len(group) == 6
    assert [j.name for j in group.joints] == ['shoulder', 'elbow', 'wrist']
    assert all(m == prototype for m in group.muscles)
    wrist = group.joints[2]
    assert (wrist.flexor, wrist.extensor) == ('wrist_flexor', 'wrist_extensor')
    assert wrist.joint.pulley_radius == 0.015 and wrist.joint.flexor == prototype


EPS = np.finfo(float).eps
HOSTILE = [math.nan, math.inf, -math.inf, 1e30, -1e30, 5e-324, -0.0, 0.0, -5.0, 1e308]


@pytest.mark.parametrize('seed', range(3))
def test_the_group_solves_are_the_single_muscle_solves_bit_for_bit(seed):
    rng = np.random.default_rng(900 + seed)
    drawn = [draw_muscle(rng) for _ in range(16)]
    muscles = [drawn[i] for i in rng.integers(0, 16, 64)]
    group = MuscleGroup([f'm{i}' for i in range(64)], muscles)
    indices = [int(i) for i in rng.permutation(64)[:48]]   # a partial message's, in its order
    pressures = [float(v) for v in rng.uniform(0, 6e5, 64)]
    lengths = [m.initial_length * float(rng.uniform(0.7, 1.03)) for m in muscles]
    for k in range(0, 63, 7):                           # hostile entries among them
        pressures[k] = HOSTILE[k % len(HOSTILE)]
        lengths[k + 1] = HOSTILE[(k + 3) % len(HOSTILE)]
    records = group_forward(group, indices, [pressures[i] for i in indices],
                            [lengths[i] for i in indices])
    pulls, statuses = group_pulls(group, pressures, lengths, indices)
    for i, record, pull, status in zip(indices, records, pulls, statuses):
        single = solve_force(muscles[i], pressures[i], lengths[i])
        assert record.status == single.status == status
        assert np.array_equal(np.array(record[:-1]), np.array(single[:-1]), equal_nan=True)
        # the node's one compiled call: the pull the single record says, to the bit
        assert pull == single.pull() or (math.isnan(pull) and math.isnan(single.pull()))
    muscles = [muscles[i] for i in indices]
    lengths = [lengths[i] for i in indices]
    forces = [float(v) for v in rng.uniform(0, 2e3, 64)]
    forces[3], forces[9] = math.nan, -1.0
    records = group_inverse(group, indices, forces[:48], lengths, 6e5)
    for muscle, f, l, record in zip(muscles, forces, lengths, records):
        if math.isnan(f) or f < 0 or not (math.isfinite(l) and l > 0):
            assert record.status is Status.INVALID_INPUT
            continue
        single = solve_pressure(muscle, f, l, 6e5)
        assert record.status == single.status
        assert np.array_equal(np.array(record[:-1]), np.array(single[:-1]), equal_nan=True)


def warm_starts(rng, phi):
    """Starting angles for a warm search: near the root, anywhere, the domain's ends."""
    near = [phi * (1.0 + d) for d in (1e-9, -1e-6, 1e-3, -0.05)] if phi > 0 else []
    return near + [float(rng.uniform(0.0, math.pi / 2)), 1e-12, math.pi / 2 * (1 - 1e-12),
                   0.0, math.nan, -1.0]


@pytest.mark.parametrize('seed', range(4))
def test_a_warm_started_solve_is_the_full_search_from_any_start(seed):
    # across the declared ranges and every branch: the straight tube, slack, barrels
    # near p*, near the peak, past it; from any start the result is the full search's
    # (a start proves its root is the first, or the full search runs)
    rng = np.random.default_rng(4100 + seed)
    muscles, pressures, lengths, angles, singles = [], [], [], [], []
    for _ in range(100):
        muscle = draw_muscle(rng)
        c = muscle.constants
        length = muscle.initial_length * float(rng.uniform(0.6, 1.0 + muscle.max_fibre_strain))
        # a barrel's pressure (the curve's at an angle past the slack one), and pressures
        # log-uniform about the bulging pressure p*
        start = kernel.slack_angle(c, length)
        barrel = curve_point(c, length, float(rng.uniform(start, math.pi / 2))).pressure
        for pressure in (barrel, c.inflation_pressure * float(np.exp(rng.uniform(-3, 5)))):
            single = solve_force(muscle, pressure, length)
            for start in warm_starts(rng, single.phi if math.isfinite(single.phi) else 0.0):
                muscles.append(muscle)
                pressures.append(pressure)
                lengths.append(length)
                angles.append(start)
                singles.append(single)
    group = MuscleGroup([f'm{i}' for i in range(len(muscles))], muscles)
    pulls, statuses = group_pulls(group, pressures, lengths, angles=angles)
    for muscle, single, pull, status, phi in zip(muscles, singles, pulls, statuses, angles):
        assert status == single.status
        if math.isnan(single.pull()):
            assert math.isnan(pull)
            continue
        # to the searches' accuracy in the angle (the full one's stop, on its curvature
        # estimate, was seen 23 eps from the root), through the force's slope there, and
        # the rounding of F = N T - p pi r^2: a force of a few N can be a difference of
        # large terms
        c = muscle.constants
        slope = (curve_point(c, single.length, single.phi).force_slope
                 if single.phi > 0 else 0.0)
        terms = (c.fibre_count * abs(single.fibre_tension)
                 + single.pressure * math.pi * single.max_radius ** 2)
        assert pull == pytest.approx(single.pull(), rel=1e-12, abs=EPS * (
            64 * single.phi * abs(slope) + 16 * terms))
        if math.isfinite(single.phi):      # the angle kept for the next solve: the solve's
            assert phi == pytest.approx(single.phi, rel=1e-13)
    assert sum(1 for single in singles if single.phi > 0) > 600     # barrels, mostly


def test_a_warm_stream_at_1_khz_follows_the_full_search():
    # a muscle streamed as a node sees it: each solve starts from the last one's angle
    group = load_group()
    angles = [math.nan] * len(group)
    lengths = [0.095] * len(group)
    for step in range(200):
        pressures = [2e5 + 500.0 * step + 1e3 * i for i in range(len(group))]
        pulls, statuses = group_pulls(group, pressures, lengths, angles=angles)
        for muscle, p, l, pull in zip(group.muscles, pressures, lengths, pulls):
            assert pull == pytest.approx(solve_force(muscle, p, l).force, rel=1e-13)


def test_group_pulls_wants_one_value_per_muscle():
    group = load_group()
    with pytest.raises(ValueError, match=r'one per muscle of the group \(6\), not 5 and 6'):
        group_pulls(group, [2e5] * 5, [0.095] * 6)
    with pytest.raises(ValueError, match=r'angles: one per muscle of the group \(6\), not 2'):
        group_pulls(group, [2e5] * 6, [0.095] * 6, angles=[0.1, 0.2])


@pytest.mark.parametrize('change, message', [
    ({'elbow.flexor': 'elbo_flexor'}, "no such muscle (did you mean 'elbow_flexor'?)"),
    ({'elbow.extensor': 'wrist_extensor'}, "'wrist_extensor' is already elbow's"),
    ({'muscles': 'elbow_flexor'}, 'muscles: expected a list of names'),
    ({'elbw_flexor.fibre_area': 1e-7}, "'elbw_flexor' is in neither muscles nor joints "
     "(did you mean 'elbow_flexor'?)"),
    ({'elbow_flexor.fibre_aera': 1e-7}, "not a muscle parameter (did you mean 'fibre_area'"),
    ({'elbow_flexor.end_cap_radius': 0.001}, 'elbow_flexor: '),
    ({'elbow.max_angle': -0.6}, 'elbow: '),
    ({'joints': ['shoulder', 'elbow', 'wrist', 'shoulder_flexor']},
     'shoulder_flexor.flexor'),
])
def test_a_bad_group_is_refused_naming_the_muscle_or_joint(change, message):
    values = arm_values()
    values.update(change)
    with pytest.raises(ValueError) as refused:
        group_from_flat(values)
    assert message in str(refused.value)


def test_a_missing_parameter_is_named():
    values = arm_values()
    del values['wrist_extensor.fibre_count']
    with pytest.raises(ValueError, match='missing wrist_extensor.fibre_count'):
        group_from_flat(values)


@pytest.mark.parametrize('names', [['a', 'a'], ['a b'], [], ['9lives']])
def test_names_must_be_unique_ros_tokens(prototype, names):
    with pytest.raises(ValueError):
        MuscleGroup(names, [prototype] * len(names))


def test_a_group_file_is_judged_by_the_one_rule(tmp_path):
    text = ARM.read_text().replace('fibre_count: 12 ', 'fibre_count: 12.0 ', 1)
    bad = tmp_path / 'arm.yaml'
    bad.write_text(text)
    with pytest.raises(ValueError, match='shoulder_flexor.fibre_count = 12.0 is a double'):
        load_group(bad)
