"""A seeded fuzz of every solve over the declared parameter ranges and hostile inputs.

Muscles are drawn log-uniformly across each parameter's declared range, its ends
included; inputs mix ordinary values with NaN, +-inf, 0, subnormals, 1e30, 1e300 and
huge integers. Nothing may raise but a TypeError/ValueError for a wrong type, nothing
may end NOT_CONVERGED, no pulling status may carry a non-finite force, and the kernel
as plain Python, as mypyc's build (where set-up compiled it) and as numba's must give
the same answers.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from sfm_core import (PARAMETER_SPECS, MuscleParameters, Status, solve_force, solve_length,
                      solve_pressure, stiffness, threshold_pressure)
from sfm_core import compiled, joint_kernel, kernel
from sfm_core.solve import equilibrium_at
from sfm_core.joint import (JointParameters, joint_forward, joint_inverse, least_co_contraction,
                            load_joint)

#: The kernel as plain Python, whether Python imported it so or as mypyc's build.
PLAIN_KERNEL = compiled.plain_copies('_plain')[kernel]
HOSTILE = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 2.2e-308, 1e-300, 1e30, 1e300,
           -1e30, 10 ** 400, -10 ** 400, 10 ** 30]


def draw_muscle(rng):
    """A valid muscle with every parameter log-uniform in its declared range."""
    while True:
        values = {}
        for spec in PARAMETER_SPECS:
            end = rng.random()
            if end < 0.1:
                value = spec.minimum
            elif end < 0.2:
                value = spec.maximum
            else:
                value = math.exp(rng.uniform(math.log(spec.minimum), math.log(spec.maximum)))
            values[spec.name] = round(value) if spec.integer else value
        if rng.random() < 0.3:
            values['end_cap_radius'] = values['chamber_radius']
        try:
            return MuscleParameters(**values)
        except ValueError:
            continue                  # end_cap_radius < chamber_radius: draw again


def ordinary(rng, muscle):
    pressure = float(np.exp(rng.uniform(math.log(1.0), math.log(1e9))))
    length = muscle.initial_length * float(rng.uniform(0.5, 1.1))
    return pressure, length


def check(record):
    assert isinstance(record.status, Status)
    assert record.status is not Status.NOT_CONVERGED, record
    if record.status.pulls:
        assert math.isfinite(record.force) and record.force > 0, record
    if not record.status.has_equilibrium:
        assert math.isnan(record.force), record


@pytest.mark.parametrize('seed', range(4))
def test_scalar_solves_never_raise_nor_stall(seed):
    rng = np.random.default_rng(seed)
    for _ in range(400):
        muscle = draw_muscle(rng)
        pressure, length = ordinary(rng, muscle)
        for p, length_, force in ((pressure, length, pressure * 1e-4),
                                  (rng.choice(HOSTILE), length, rng.choice(HOSTILE)),
                                  (pressure, rng.choice(HOSTILE), 1.0)):
            forward = solve_force(muscle, p, length_)
            check(forward)
            check(solve_pressure(muscle, force, length_))
            check(solve_pressure(muscle, force, length_, rng.choice(HOSTILE)))
            stiffness(muscle, forward)
            check(equilibrium_at(muscle, length_, rng.choice(HOSTILE + [0.3, 1.5])))
        threshold_pressure(muscle, length)


def test_length_solve_never_raises_nor_stalls():
    rng = np.random.default_rng(11)
    for _ in range(150):
        muscle = draw_muscle(rng)
        pressure, _ = ordinary(rng, muscle)
        for p, force in ((pressure, 0.0), (pressure, pressure * 1e-5),
                         (rng.choice(HOSTILE), rng.choice(HOSTILE))):
            record = solve_length(muscle, p, force)
            check(record)


def test_a_wrong_type_is_a_type_or_value_error(prototype):
    for bad in ('3e5', None, [1.0, 'x'], {'p': 1}):
        with pytest.raises((TypeError, ValueError)):
            solve_force(prototype, bad, 0.095)
        with pytest.raises((TypeError, ValueError)):
            solve_pressure(prototype, bad, 0.095)
        with pytest.raises(TypeError):
            equilibrium_at(prototype, 0.095, bad)
    with pytest.raises(TypeError):
        equilibrium_at(prototype, 0.095, np.array([0.5]))   # floats only


def test_the_plain_the_mypyc_and_the_numba_kernel_agree():
    rng = np.random.default_rng(5)
    pressures, lengths, forces, bounds, muscles = [], [], [], [], []
    for _ in range(300):
        muscle = draw_muscle(rng)
        for _ in range(20):
            pressure, length = ordinary(rng, muscle)
            hostile = rng.random() < 0.1
            pressures.append(rng.choice(HOSTILE) if hostile else pressure)
            lengths.append(length)
            forces.append(float(rng.uniform(0, 1)) * pressure * muscle.initial_length ** 2)
            bounds.append(1e6 if rng.random() < 0.5 else 1e9)
        muscles.append(muscle)
    for i, muscle in enumerate(muscles):
        chunk = slice(20 * i, 20 * (i + 1))
        p = np.array([float(v) if abs(v) < 1e308 else (math.inf if v > 0 else -math.inf)
                      for v in pressures[chunk]])
        length, force, bound = (np.array(v[chunk]) for v in (lengths, forces, bounds))
        for name, inputs in (('forward_loop', (p, length)),
                             ('inverse_loop', (force, length, bound))):
            outputs = []
            for loop in (getattr(PLAIN_KERNEL, name), getattr(kernel, name),
                         compiled.loop(name)):
                out, status = np.empty((12, p.size)), np.empty(p.size, dtype=np.int8)
                loop(muscle.constants, *inputs, out, status)
                outputs.append((out, status))
            (plain, plain_status), *others = outputs
            assert not np.any(plain_status == Status.NOT_CONVERGED)
            for other, other_status in others:
                np.testing.assert_array_equal(plain_status, other_status)
                np.testing.assert_allclose(other[4], plain[4], rtol=1e-13, atol=0)   # phi
                np.testing.assert_allclose(other[0], plain[0], rtol=1e-9, atol=1e-9 * np.nanmax(
                    np.abs(plain[7]), initial=1.0) * muscle.fibre_count)             # force


def test_angles_below_the_smallest_normal_float_end_the_search():
    # r0 = ri: the curve starts at 0 Pa, and a bound of 2.2e-308 Pa puts the end of the
    # branch at phi ~ 5e-322, where a relative tolerance is 0 (found by a wider fuzz)
    muscle = MuscleParameters(
        initial_length=21.783136157084087, chamber_radius=0.0545098002804842,
        end_cap_radius=0.0545098002804842, wall_thickness=0.3032467103132634,
        rubber_youngs_modulus=107028091355.52081, fibre_count=42,
        fibre_youngs_modulus=154905.5728654397, fibre_area=1.6666480475970345e-11,
        max_strain=7.935383837284224, max_fibre_strain=10.0)
    length = 22.212932105208736
    for bound in (2.2e-308, 5e-324, 1e-300):
        assert solve_pressure(muscle, 1.2e-4, length, bound).status is Status.UNREACHABLE
    for pressure in (2.2e-308, 5e-324):
        check(solve_force(muscle, pressure, length))


def draw_joint(rng):
    """A valid joint of two muscles drawn as above, over a range they both reach."""
    while True:
        flexor, extensor = draw_muscle(rng), draw_muscle(rng)
        radius = math.exp(rng.uniform(math.log(1e-4), math.log(1.0)))
        lengths = [m.initial_length * rng.uniform(0.7, 1.05) for m in (flexor, extensor)]
        span = min(rng.uniform(0.01, 0.99) * min(lengths) / radius, math.pi)
        bound = math.exp(rng.uniform(math.log(1e3), math.log(1e8)))
        try:
            return JointParameters(radius, flexor, extensor, *lengths, -span, span, bound)
        except ValueError:
            continue


def _force_resolution(muscle, force):
    """What a force [N] is known to at double precision: its fibres' term is N Ef Af strain."""
    return 1e-13 * muscle.fibre_count * muscle.fibre_stiffness + 1e-9 * abs(force)


@pytest.mark.parametrize('seed', range(3))
def test_joints_over_the_declared_ranges(seed):
    rng = np.random.default_rng(100 + seed)
    targets = solved = 0
    for _ in range(40):
        joint = draw_joint(rng)
        for _ in range(5):
            angle = float(rng.uniform(joint.min_angle, joint.max_angle))
            p1, p2 = (float(v) for v in rng.uniform(0.0, joint.max_pressure, 2))
            target = joint_forward(joint, angle, p1, p2)
            assert isinstance(target.status, Status)
            if target.status not in (Status.OK, Status.STRAIN_LIMIT):
                assert math.isnan(target.torque) and math.isnan(target.stiffness)
                continue
            targets += 1
            state = joint_inverse(joint, angle, target.torque, target.stiffness)
            assert state.status is not Status.NOT_CONVERGED, (angle, p1, p2)
            if not state.status.pulls:
                assert math.isnan(state.flexor_pressure) and math.isnan(state.extensor_pressure)
                continue
            solved += 1
            assert 0.0 <= state.flexor_pressure <= joint.max_pressure
            assert 0.0 <= state.extensor_pressure <= joint.max_pressure
            back = joint_forward(joint, angle, state.flexor_pressure, state.extensor_pressure)
            resolution = joint.pulley_radius * (
                _force_resolution(joint.flexor, target.flexor.force if target.flexor.status.pulls
                                  else 0.0)
                + _force_resolution(joint.extensor, target.extensor.force
                                    if target.extensor.status.pulls else 0.0))
            assert abs(back.torque - target.torque) <= max(resolution, 1e-9 * abs(
                target.torque)) * 10, (angle, p1, p2)
        for value in HOSTILE:
            for state in (joint_forward(joint, 0.0, value, value),
                          joint_inverse(joint, 0.0, value, 1.0),
                          joint_inverse(joint, 0.0, 1.0, value),
                          least_co_contraction(joint, 0.0, value)):
                assert isinstance(state.status, Status)
    # a target only some other pair of pressures gives (a muscle's pull reached by two
    # pressures, the least not the one drawn; or below its force's resolution) is the
    # rare miss
    assert solved >= 0.9 * targets, (solved, targets)


def test_the_plain_and_the_mypyc_joint_newton_agree():
    # the joint inverse's Newton as plain Python (its source loaded again) against the
    # module Python imported (mypyc's build where set-up compiled it): the same floats
    spec = importlib.util.spec_from_file_location(
        'sfm_core._plain_joint_kernel', Path(joint_kernel.__file__).with_name('joint_kernel.py'))
    plain = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plain)
    rng = np.random.default_rng(9)
    # drawn joints, and the prototype, whose targets the Newton mostly settles on
    joints = [draw_joint(rng) for _ in range(150)] + [load_joint()] * 50
    settled = 0
    for joint in joints:
        angle = float(rng.uniform(joint.min_angle, joint.max_angle))
        l1, l2 = joint.lengths(angle)
        r = joint.pulley_radius
        for _ in range(5):
            # a target the joint gives (the forward solve at pressures under its bound),
            # or now and then one drawn wide of anything it gives
            state = joint_forward(joint, angle, *rng.uniform(0, joint.max_pressure, 2))
            torque, stiffness = ((state.torque, state.stiffness) if rng.random() < 0.8
                                 and math.isfinite(state.torque) else rng.normal(0, 1e3, 2))
            inputs = (joint.flexor.constants, l1, joint.extensor.constants, l2,
                      float(torque) / r, float(stiffness) / (r * r))
            ours = plain.wall_angle_newton(*inputs)
            theirs = joint_kernel.wall_angle_newton(*inputs)
            assert (ours is None) == (theirs is None), inputs
            if ours is not None:
                settled += 1
                assert tuple(ours) == tuple(theirs), inputs
    assert settled > 80      # the draw reaches the Newton's answers, not only its refusals
