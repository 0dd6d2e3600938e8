"""Laws that hold over a range, drawn by hypothesis: profiles, units, settings, groups.

The profiles' periods and their values at their breaks; every unit the command line
takes read as its definition and back; every plant setting reaching the plant it
builds; a group's solves equal to the single muscle's for any part of a message.
SFM_HYPOTHESIS_EXAMPLES sets the examples per law (100 by default).
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sfm_core import MuscleParameters, Status, load_parameters, solve_force, solve_pressure
from sfm_core.cli.units import UNITS, argument_type, parse_quantity
from sfm_core.group import MuscleGroup, group_forward, group_inverse, group_pulls
from sfm_core.parameter_file import PLANT_NODE_SETTINGS
from sfm_core.plant import FlowValve, HangingMass, Isometric, JointLoad, LeftModel, Plant, \
    Regulator
from sfm_core.plant.settings import initial_state, plant_from_settings
from sfm_core.plant.simulation import ACCURATE_FLOOR, MAX_STEP, STABILITY_MARGIN, FixedStepper, \
    ramp_profile, sine_profile, step_profile, table_profile
from sfm_core.plant.valves import conductance

from test_fuzz import draw_muscle
from test_slips import DEFINED

EXAMPLES = int(os.environ.get('SFM_HYPOTHESIS_EXAMPLES', 100))
LAW = settings(max_examples=EXAMPLES, deadline=None,
               suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(-1e7, 1e7, allow_nan=False)
instants = st.floats(-10.0, 10.0, allow_nan=False)


# -- the profiles ----------------------------------------------------------------------

@LAW
@given(mean=finite, amplitude=st.floats(1.0, 1e6), frequency=st.floats(0.01, 100.0),
       phase=st.floats(-math.pi, math.pi), t=st.floats(0.0, 10.0))
def test_a_sine_repeats_each_period_and_peaks_where_its_argument_is_a_right_angle(
        mean, amplitude, frequency, phase, t):
    sine = sine_profile(mean, amplitude, frequency, phase)
    scale = abs(mean) + amplitude
    period = 1.0 / frequency
    assert float(sine(t + period)) == pytest.approx(float(sine(t)), abs=1e-7 * scale)
    peak = (0.25 - phase / (2 * math.pi)) * period + period
    assert float(sine(peak)) == pytest.approx(mean + amplitude, abs=1e-9 * scale)
    assert float(sine(peak + 0.5 * period)) == pytest.approx(mean - amplitude,
                                                             abs=1e-9 * scale)
    assert sine.breaks == ()


@LAW
@given(before=finite, after=finite, at=instants, t=instants)
def test_a_step_is_before_until_its_break_and_after_from_it(before, after, at, t):
    step = step_profile(before, after, at)
    assert step.breaks == (at,)
    assert step(at) == after
    assert step(t) == (after if t >= at else before)


@LAW
@given(start=finite, end=finite, begin=instants, length=st.floats(1e-3, 10.0),
       share=st.floats(0.0, 1.0))
def test_a_ramp_holds_its_ends_and_is_linear_between_its_breaks(start, end, begin,
                                                                length, share):
    finish = begin + length
    assume(finish > begin)
    ramp = ramp_profile(start, end, begin, finish)
    scale = abs(start) + abs(end) + 1.0
    assert ramp.breaks == (begin, finish)
    assert float(ramp(begin)) == pytest.approx(start, abs=1e-12 * scale)
    assert float(ramp(finish)) == pytest.approx(end, abs=1e-9 * scale)
    assert float(ramp(begin - 1.0)) == start
    # (start + 1 (end - start): within a rounding of the end)
    assert float(ramp(finish + 1.0)) == pytest.approx(end, abs=1e-15 * scale)
    assert float(ramp(begin + share * (finish - begin))) == pytest.approx(
        start + share * (end - start), abs=1e-9 * scale)


def test_a_ramp_that_does_not_rise_in_time_is_refused():
    with pytest.raises(ValueError, match='finish > begin'):
        ramp_profile(0.0, 1.0, 2.0, 2.0)


@st.composite
def tables(draw):
    """Increasing times (at least two) and a row of values for each."""
    gaps = draw(st.lists(st.floats(1e-3, 10.0), min_size=1, max_size=8))
    start = draw(instants)
    times = list(start + np.cumsum([0.0, *gaps]))
    assume(all(b > a for a, b in zip(times, times[1:])))
    columns = draw(st.integers(1, 2))
    values = draw(st.lists(st.lists(finite, min_size=columns, max_size=columns),
                           min_size=len(times), max_size=len(times)))
    return times, values


@LAW
@given(table=tables(), share=st.floats(0.0, 1.0))
def test_a_table_is_its_rows_at_its_times_linear_between_and_held_beyond(table, share):
    times, values = table
    profile = table_profile(times, values)
    for t, row in zip(times, values):
        assert list(profile(t)) == pytest.approx(row, abs=1e-9 * (1 + np.abs(row).max()))
    assert list(profile(times[0] - 1.0)) == values[0]
    assert list(profile(times[-1] + 1.0)) == values[-1]
    for (t0, a), (t1, b) in zip(zip(times, values), zip(times[1:], values[1:])):
        middle = t0 + share * (t1 - t0)
        expected = [x + share * (y - x) for x, y in zip(a, b)]
        assert list(profile(middle)) == pytest.approx(
            expected, abs=1e-7 * (1 + max(map(abs, a + b))))


@LAW
@given(table=tables(), at=st.integers(0, 8))
def test_a_table_with_a_time_repeated_is_refused(table, at):
    times, values = table
    at = at % (len(times) - 1)
    times[at + 1] = times[at]
    with pytest.raises(ValueError, match='times'):
        table_profile(times, values)


# -- units ---------------------------------------------------------------------------

def test_every_unit_the_command_line_takes_has_its_definition_here():
    assert {kind: set(units) - {''} for kind, units in UNITS.items()} == {
        kind: set(units) for kind, units in DEFINED.items()}


units = st.sampled_from([(kind, unit) for kind, table in DEFINED.items() for unit in table])


@LAW
@given(kind_unit=units, value=st.floats(-1e12, 1e12, allow_nan=False),
       space=st.sampled_from(['', ' ']))
def test_a_quantity_written_in_any_unit_reads_back_as_its_si_value(kind_unit, value, space):
    kind, unit = kind_unit
    size = DEFINED[kind][unit]
    si = value * size
    text = f'{value!r}{space}{unit}'
    assert parse_quantity(text, kind) == pytest.approx(si, rel=1e-15, abs=1e-300)
    assert argument_type(kind)(text) == parse_quantity(text, kind)
    # and an SI value written in the unit (as sfm prints it back) is that value
    assert parse_quantity(f'{si / size!r}{unit}', kind) == pytest.approx(si, rel=1e-15,
                                                                         abs=1e-300)


@LAW
@given(kind_unit=units, value=st.floats(-1e6, 1e6, allow_nan=False))
def test_a_bare_number_is_si_and_a_foreign_unit_is_refused(kind_unit, value):
    kind, unit = kind_unit
    assert parse_quantity(repr(value), kind) == value
    foreign = next(u for k, table in DEFINED.items() if k != kind for u in table
                   if u not in UNITS[kind])
    with pytest.raises(ValueError, match='unknown unit'):
        parse_quantity(f'{value!r}{foreign}', kind)


# -- the plant's settings ---------------------------------------------------------------

#: Where each setting lands in the plant it builds (None: not the plant's, checked below).
LANDS = {
    'valve_conductance': lambda p: p.valve.conductance.sonic,
    'valve_critical_ratio': lambda p: p.valve.conductance.critical_ratio,
    'valve_subsonic_index': lambda p: p.valve.conductance.subsonic_index,
    'supply_pressure': lambda p: p.valve.supply_pressure,
    'temperature': lambda p: p.temperature,
    'polytropic_exponent': lambda p: p.exponent,
    'ambient_pressure': lambda p: p.ambient,
    'regulator_time_constant': lambda p: p.valve.time_constant,
    'length': lambda p: p.load.length,
    'mass': lambda p: p.load.mass,
    'damping': lambda p: p.load.damping,
    'spring_stiffness': lambda p: p.load.spring_stiffness,
    'spring_length': lambda p: p.load.spring_length,
    'inertia': lambda p: p.load.inertia,
    'joint_damping': lambda p: p.load.damping,
    'load_torque': lambda p: p.load.load_torque,
    'dead_volume': lambda p: p.dead_volume,
    'spool_time_constant': lambda p: p.valve.spool_time_constant,
    'charging_exponent': lambda p: p.charging_exponent,
    'discharging_exponent': lambda p: p.discharging_exponent,
    'tube_length': lambda p: p.tube_length,
    'tube_bore': lambda p: p.tube_bore,
}
#: The settings a plant does not hold, and who takes them.
ELSEWHERE = {'muscle_file', 'joint_file', 'valve', 'load',     # choose what is built
             'heat_exchange',
             'initial_pressure', 'initial_angle', 'initial_length',  # initial_state
             'joint_name', 'publish_rate', 'pressure_reference', 'input_timeout',  # the node
             'load_cell_noise'}                                 # its simulated load cell
#: Which load (and valve) a setting acts under.
UNDER = {'length': {'load': 'isometric'}, 'regulator_time_constant': {'valve': 'regulator'},
         'spool_time_constant': {'valve': 'flow'},
         **{name: {'heat_exchange': 'three'}
            for name in ('charging_exponent', 'discharging_exponent')},
         **{name: {'load': 'mass'} for name in ('mass', 'damping', 'spring_stiffness',
                                                'spring_length')},
         **{name: {'load': 'joint'} for name in ('inertia', 'joint_damping', 'load_torque')}}
NUMERIC = [s for s in PLANT_NODE_SETTINGS if s.minimum is not None]


def test_every_plant_setting_lands_somewhere_known():
    assert {s.name for s in PLANT_NODE_SETTINGS} == set(LANDS) | ELSEWHERE


@st.composite
def setting_values(draw):
    """A numeric setting of the plant and a value in its declared range."""
    setting = draw(st.sampled_from([s for s in NUMERIC if s.name in LANDS]))
    low, high = setting.minimum, setting.maximum
    if low > 0.0:
        value = math.exp(draw(st.floats(math.log(low), math.log(high))))
        value = min(max(value, low), high)
    else:
        value = draw(st.floats(low, high))
    return setting.name, value


@LAW
@given(named=setting_values(), valve=st.sampled_from(['regulator', 'flow']))
def test_each_setting_reaches_the_plant_it_builds(named, valve):
    name, value = named
    values = {'valve': valve, **UNDER.get(name, {}), name: value}
    if values['valve'] != valve:
        return
    plant = plant_from_settings(values)
    assert LANDS[name](plant) == value
    # and the others stay at their defaults
    for setting in NUMERIC:
        other = setting.name
        if other in LANDS and other != name and _applies(other, values):
            assert LANDS[other](plant) == setting.default, other


#: The choices' defaults, under which a setting acts unless UNDER says otherwise.
DEFAULTS = {'load': 'isometric', 'valve': 'regulator', 'heat_exchange': 'one'}


def _applies(name, values):
    return all(values.get(key, default) == wanted for key, wanted in UNDER.get(name, {}).items()
               for default in [DEFAULTS[key]])


def test_every_setting_at_the_ends_of_its_declared_range_builds_a_plant():
    for setting in NUMERIC:
        values = {**UNDER.get(setting.name, {})}
        for end in (setting.minimum, setting.maximum):
            plant_from_settings({**values, setting.name: end})


@pytest.mark.parametrize('valve, load, kinds', [
    ('regulator', 'isometric', (Regulator, Isometric)), ('flow', 'mass', (FlowValve, HangingMass)),
    ('regulator', 'joint', (Regulator, JointLoad))])
def test_the_valve_and_load_chosen_are_built(valve, load, kinds):
    plant = plant_from_settings({'valve': valve, 'load': load})
    assert (type(plant.valve), type(plant.load)) == kinds
    assert plant.chambers == (2 if load == 'joint' else 1)


@LAW
@given(pressure=st.floats(0.0, 3e5), angle=st.floats(-0.3, 0.3),
       valve=st.sampled_from(['regulator', 'flow']))
def test_the_start_is_at_the_initial_pressure_and_angle(pressure, angle, valve):
    values = {'valve': valve, 'load': 'joint', 'initial_pressure': pressure,
              'initial_angle': angle}
    plant = plant_from_settings(values)
    state, commands = initial_state(plant, values)
    assert list(state[:2]) == [pressure, pressure]
    assert plant.position(state) == angle and plant.velocity(state) == 0.0
    assert commands == ([pressure] * 2 if valve == 'regulator' else [0.0, 0.0])


def test_the_muscle_file_is_the_plants_muscle(tmp_path, prototype):
    other = MuscleParameters(**{**prototype.as_dict(), 'initial_length': 0.12})
    path = tmp_path / 'other.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v!r}\n' for k, v in other.as_dict().items()))
    assert plant_from_settings({'muscle_file': str(path)}).muscle == other
    assert plant_from_settings({}).muscle == load_parameters()


# -- the fixed stepper: counted at every new command that can stiffen the plant ----------

def _plant(valve, log_conductance, supply):
    flow = conductance(10.0 ** log_conductance, 0.3, 0.5)
    built = {'regulator': lambda: Regulator(flow, 0.02, supply),
             'spool': lambda: FlowValve(flow, supply, 0.003),
             'flow': lambda: FlowValve(flow, supply)}[valve]()
    return Plant(built, Isometric(0.095), load_parameters())


@LAW
@given(log_conductance=st.floats(-9.0, -6.5), supply=st.floats(1e5, 4e5),
       below=st.floats(0.3, 5.0), first=st.floats(0.02, 1.0), second=st.floats(0.02, 1.0))
def test_a_flow_valves_new_command_is_counted_at_itself(log_conductance, supply, below,
                                                        first, second):
    # a chamber 10^-below of its supply under it (its laminar band from 3 on), one
    # opening, then another: the interval at the new one is counted there, at its state
    assume(first != second)             # (the same one keeps the count: no new command)
    plant = _plant('flow', log_conductance, supply)
    stepper = FixedStepper(plant, 1e-3)
    state = plant.state([supply * (1.0 - 10.0 ** -below)])
    try:
        state, _ = stepper.advance(state, (first,), 0.0)
        limit, accurate = plant.step_limits(state, (second,))
        stepper.advance(state, (second,), 1e-3)
    except LeftModel:                   # (TooStiff among them: said, not stepped)
        assume(False)
    assume(stepper.seams == 0)          # (a seam counts again within the interval)
    assert stepper.bound == min(1e-3, MAX_STEP, STABILITY_MARGIN * limit,
                                max(accurate, ACCURATE_FLOOR))


@LAW
@given(valve=st.sampled_from(['regulator', 'spool']), log_conductance=st.floats(-9.0, -6.5),
       supply=st.floats(1e5, 4e5), below=st.floats(0.3, 5.0),
       output=st.floats(0.0, 1.0), first=st.floats(0.0, 1.0), second=st.floats(0.0, 1.0))
def test_a_regulators_or_spools_step_limits_are_the_same_at_any_command(
        valve, log_conductance, supply, below, output, first, second):
    # what the stepper's keeping its count at their new commands rests on: the command
    # enters only a lag's rate, linearly (a set-point as a share of the supply, an
    # opening; the lag's own state anywhere in its range)
    plant = _plant(valve, log_conductance, supply)
    scale = supply if valve == 'regulator' else 1.0
    pressure = supply * (1.0 - 10.0 ** -below)
    state = (plant.state([pressure], openings=[output]) if valve == 'spool'
             else plant.state([pressure]))
    if valve == 'regulator':
        state[plant.chambers] = output * supply    # (its output pressure, a state)
    assert not plant.stiffness_follows_commands
    try:
        limits = [plant.step_limits(state, (share * scale,)) for share in (first, second)]
    except LeftModel:
        assume(False)
    assert limits[1] == pytest.approx(limits[0], rel=1e-9)


# -- a group's solves: the single muscle's, for any part of a message ----------------------

def _group(seed, count=5):
    rng = np.random.default_rng(seed)
    muscles = [draw_muscle(rng) for _ in range(count)]
    return MuscleGroup([f'm{i}' for i in range(count)], muscles)


GROUPS = [_group(seed) for seed in range(3)]
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-1e3, 2e6), st.floats(0.0, 0.2))


@st.composite
def partial_messages(draw):
    """A group, some of its muscles in any order, and a pressure and a length for each."""
    group = draw(st.sampled_from(GROUPS))
    indices = draw(st.lists(st.integers(0, len(group) - 1), unique=True, max_size=len(group)))
    pressures = draw(st.lists(values, min_size=len(indices), max_size=len(indices)))
    lengths = [m.initial_length * draw(st.floats(0.5, 1.05)) if draw(st.booleans())
               else draw(values) for m in (group.muscles[i] for i in indices)]
    return group, indices, pressures, lengths


def _same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


@LAW
@given(message=partial_messages())
def test_the_groups_pulls_are_each_muscles_own_solve(message):
    group, indices, pressures, lengths = message
    whole_p, whole_l = [math.nan] * len(group), [math.nan] * len(group)
    for i, p, length in zip(indices, pressures, lengths):
        whole_p[i], whole_l[i] = p, length
    pulls, statuses = group_pulls(group, whole_p, whole_l, indices)
    records = group_forward(group, indices, pressures, lengths)
    assert len(pulls) == len(statuses) == len(records) == len(indices)
    for i, p, length, pull, status, record in zip(indices, pressures, lengths, pulls,
                                                  statuses, records):
        single = solve_force(group.muscles[i], p, length)
        assert Status(status) is single.status and record.status is single.status
        assert _same(pull, single.pull()), (i, p, length)
        assert _same(record.force, single.force)


@LAW
@given(message=partial_messages(), bound=st.floats(1e3, 1e7))
def test_the_groups_pressures_are_each_muscles_own_inverse(message, bound):
    group, indices, forces, lengths = message
    records = group_inverse(group, indices, forces, lengths, bound)
    assert len(records) == len(indices)
    for i, force, length, record in zip(indices, forces, lengths, records):
        single = solve_pressure(group.muscles[i], force, length, bound)
        assert record.status is single.status, (i, force, length)
        assert _same(record.pressure, single.pressure)
