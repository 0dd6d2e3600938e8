"""A group of named muscles and joints: its file, and solves equal to the single ones."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sfm_core import Status, solve_force, solve_pressure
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


HOSTILE = [math.nan, math.inf, -math.inf, 1e30, -1e30, 5e-324, -0.0, 0.0, -5.0, 1e308]


@pytest.mark.parametrize('seed', range(3))
def test_the_group_solves_are_the_single_muscle_solves_bit_for_bit(seed):
    rng = np.random.default_rng(900 + seed)
    muscles = [draw_muscle(rng) for _ in range(16)]
    group = MuscleGroup([f'm{i}' for i in range(16)], muscles)
    indices = list(rng.integers(0, 16, 64))
    pressures = [float(v) for v in rng.uniform(0, 6e5, 64)]
    lengths = [muscles[i].initial_length * float(rng.uniform(0.7, 1.03)) for i in indices]
    for k in range(0, 63, 7):                           # hostile entries among them
        pressures[k] = HOSTILE[k % len(HOSTILE)]
        lengths[k + 1] = HOSTILE[(k + 3) % len(HOSTILE)]
    records = group_forward(group, indices, pressures, lengths)
    pulls, statuses = group_pulls(group, indices, pressures, lengths)
    for i, p, l, record, pull, status in zip(indices, pressures, lengths, records, pulls,
                                             statuses):
        single = solve_force(muscles[i], p, l)
        assert record.status == single.status == status
        assert np.array_equal(np.array(record[:-1]), np.array(single[:-1]), equal_nan=True)
        # the node's one compiled call: the pull the single record says, to the bit
        assert pull == single.pull() or (math.isnan(pull) and math.isnan(single.pull()))
    forces = [float(v) for v in rng.uniform(0, 2e3, 64)]
    forces[3], forces[9] = math.nan, -1.0
    records = group_inverse(group, indices, forces, lengths, 6e5)
    for i, f, l, record in zip(indices, forces, lengths, records):
        if math.isnan(f) or f < 0 or not (math.isfinite(l) and l > 0):
            assert record.status is Status.INVALID_INPUT
            continue
        single = solve_pressure(muscles[i], f, l, 6e5)
        assert record.status == single.status
        assert np.array_equal(np.array(record[:-1]), np.array(single[:-1]), equal_nan=True)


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
