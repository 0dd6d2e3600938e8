"""Tests written for the mutation run's survivors (scripts/mutate, docs/testing.md).

Each holds a behaviour no other test held, which a surviving mutant changed: mostly the
one-line messages a user reads when a file, a group or a value is refused (the house
rule: the field, the value and the range), and the edges of the checks behind them.
"""

import argparse
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from sfm_core import MuscleParameters, Status, load_parameters, solve_pressure
from sfm_core.group import GROUP_FILE, GroupJoint, MuscleGroup, group_forward, \
    group_from_flat, group_inverse
from sfm_core.params import PARAMETER_SPECS
from sfm_core.joint import JOINT_SPECS, load_joint
from sfm_core.cli.units import argument_type, bare_pressure_hint, parse_quantity
from sfm_core.parameter_file import GROUP_NODE_SETTINGS, JOINT_COMMAND_SETTINGS, \
    MUSCLE_FILE, PLANT_NODE_SETTINGS, check_settings, file_values, load_file
from sfm_core.params import prototype_file
from sfm_core.plant import GRAVITY, FlowValve, HangingMass, Isometric, JointLoad, LeftModel, \
    Plant, Regulator
from sfm_core.plant import simulation
from sfm_core.plant.settings import load_plant, plant_from_settings
from sfm_core.plant.simulation import ACCURATE_FLOOR, STABILITY_MARGIN, FixedStepper, simulate, \
    ramp_profile, sine_profile, step_profile, table_profile
from sfm_core.plant.valves import conductance, flow_valve_command, flow_valve_mass_flow

VALVE = conductance(4e-9, 0.3, 0.5)
AMBIENT = 101325.0


# -- the group ---------------------------------------------------------------------------

@pytest.fixture(scope='module')
def muscle():
    return load_parameters()


def _flat(muscle, muscles=('a', 'b'), joints=None, drop=(), extra=None):
    """A group file's flattened values: prototype muscles, joints pairing a and b."""
    values = {'muscles': list(muscles)}
    if joints is not None:
        values['joints'] = list(joints)
    for name in muscles:
        values.update({f'{name}.{key}': value for key, value in muscle.as_dict().items()})
    joint = load_joint()
    for name in joints or ():
        values.update({f'{name}.{spec.name}': getattr(joint, spec.name)
                       for spec in JOINT_SPECS})
        values.update({f'{name}.flexor': 'a', f'{name}.extensor': 'b'})
    for key in drop:
        values.pop(key)
    values.update(extra or {})
    return values


@pytest.mark.parametrize('build, message', [
    (lambda m: MuscleGroup((), ()), 'muscles: expected at least one muscle'),
    (lambda m: MuscleGroup(('a', 'b'), (m,)), '2 names for 1 muscles'),
    (lambda m: MuscleGroup(('1a',), (m,)),
     "name '1a': expected letters, digits and underscores, starting with a letter"),
    (lambda m: MuscleGroup(('a', 'b', 'a', 'b'), (m,) * 4), 'muscle names repeated: a, b'),
    (lambda m: MuscleGroup(('a', 'b', 'c', 'd'), (m,) * 4, (
        GroupJoint('a', load_joint(), 'c', 'd'), GroupJoint('b', load_joint(), 'c', 'd'))),
     'names both of a muscle and of a joint: a, b'),
    (lambda m: MuscleGroup(('a', 'b', 'c', 'd'), (m,) * 4, (
        GroupJoint('j', load_joint(), 'a', 'b'), GroupJoint('j', load_joint(), 'c', 'd'))),
     'joint names repeated: j'),
    (lambda m: MuscleGroup(('a', 'b'), (m,) * 2, (
        GroupJoint('j', load_joint(), 'a', 'zzzzzzzz'),)), "j: no muscle 'zzzzzzzz'"),
    (lambda m: MuscleGroup(('elbow_flexor', 'b'), (m,) * 2, (
        GroupJoint('j', load_joint(), 'elbow_flexr', 'b'),)),
     "j: no muscle 'elbow_flexr' (did you mean 'elbow_flexor'?)"),
])
def test_a_group_refused_says_why_in_its_own_words(muscle, build, message):
    with pytest.raises(ValueError) as error:
        build(muscle)
    assert str(error.value) == message


def test_a_group_holds_its_names_and_muscles_as_tuples_and_indexes_them(muscle):
    other = MuscleParameters(**{**muscle.as_dict(), 'initial_length': 0.12})
    group = MuscleGroup(['a', 'b'], [muscle, other])
    assert group.names == ('a', 'b') and group.muscles == (muscle, other)
    assert group.index == {'a': 0, 'b': 1} and len(group) == 2
    assert group.constants == [muscle.constants, other.constants]


def test_a_group_files_types_are_a_mapping_as_long_as_its_names():
    types = GROUP_FILE.model_types
    assert len(types) == len(list(types)) == 2 + len(PARAMETER_SPECS) + len(JOINT_SPECS) \
        + 2 + len(JOINT_COMMAND_SETTINGS)


def test_a_group_file_without_joints_is_a_group_of_muscles(muscle):
    group = group_from_flat(_flat(muscle))
    assert group.names == ('a', 'b') and group.joints == ()


@pytest.mark.parametrize('extra, message', [
    ({'a.x.fibre_area': 1.0}, "a.x.fibre_area: 'a.x' is in neither muscles nor joints"),
    ({'a.pulley_radius': 0.01}, 'a.pulley_radius: not a muscle parameter'),
])
def test_a_group_files_stray_key_is_refused_naming_it(muscle, extra, message):
    with pytest.raises(ValueError) as error:
        group_from_flat(_flat(muscle, extra=extra))
    assert str(error.value).startswith(message), str(error.value)


def test_a_group_files_joint_key_that_is_a_muscles_is_refused_as_not_the_joints(muscle):
    values = _flat(muscle, ('a', 'b'), ['j'], extra={'j.fibre_area': 1e-7})
    with pytest.raises(ValueError) as error:
        group_from_flat(values)
    assert str(error.value).startswith('j.fibre_area: not a joint parameter')


def test_a_group_files_joint_without_its_muscles_names_both(muscle):
    values = _flat(muscle, ('a', 'b'), ['j'], drop=('j.flexor', 'j.extensor'))
    with pytest.raises(ValueError) as error:
        group_from_flat(values)
    assert str(error.value) == ('missing j.flexor, j.extensor: the names of its two '
                                'muscles')


def test_a_group_files_muscle_without_parameters_names_them(muscle):
    values = _flat(muscle, drop=('b.fibre_area', 'b.fibre_count'))
    with pytest.raises(ValueError) as error:
        group_from_flat(values)
    assert str(error.value) == ('missing b.fibre_count, b.fibre_area (a group file gives '
                                'every parameter of each muscle and joint it lists)')


def _nan_but(record, **kept):
    for name in record._fields:
        value = getattr(record, name)
        if name == 'status':
            assert value is Status.INVALID_INPUT
        elif name in kept:
            assert value == kept[name], name
        else:
            assert math.isnan(value), name


def test_the_groups_entries_that_are_not_numbers_are_invalid_and_the_others_served(muscle):
    group = MuscleGroup(('a', 'b', 'c'), (muscle,) * 3)
    records = group_forward(group, [0, 1, 2], [1, 2e5, 2e5], [0.095, 0.095, 0.095])
    _nan_but(records[0])
    assert [r.status for r in records[1:]] == [Status.OK, Status.OK]
    records = group_forward(group, [0, 1], [2e5, 2e5], [None, 0.095])
    _nan_but(records[0])
    assert records[1].status is Status.OK


def test_the_groups_invalid_targets_keep_their_length_and_its_bound_holds(muscle):
    group = MuscleGroup(('a', 'b'), (muscle,) * 2)
    records = group_inverse(group, [0, 1], [-1.0, 100.0], [0.095, 0.095])
    _nan_but(records[0], length=0.095)
    assert records[1].status is Status.OK
    bound = 0.5 * records[1].pressure
    bounded = group_inverse(group, [1], [100.0], [0.095], bound)[0]
    assert bounded.status is solve_pressure(muscle, 100.0, 0.095, bound).status
    assert bounded.status is Status.UNREACHABLE


# -- the valves ----------------------------------------------------------------------------

@pytest.mark.parametrize('command', [-1.5, 1.5, -1.0 - 1e-12, 1.0 + 1e-12, math.nan])
def test_a_flow_valve_command_outside_its_range_has_no_flow(command):
    assert math.isnan(flow_valve_mass_flow(VALVE, command, 7e5, 2e5, AMBIENT))


def test_a_flow_valve_at_its_ends_flows_as_the_open_valve():
    full = flow_valve_mass_flow(VALVE, 1.0, 7e5, 2e5, AMBIENT)
    assert full > 0.0 and flow_valve_mass_flow(VALVE, 0.5, 7e5, 2e5, AMBIENT) == \
        pytest.approx(0.5 * full, rel=1e-12)
    assert flow_valve_mass_flow(VALVE, -1.0, 7e5, 2e5, AMBIENT) < 0.0


@pytest.mark.parametrize('temperature', [250.0, 293.15, 350.0])
def test_a_flow_valve_command_is_the_inverse_of_its_flow_at_any_temperature(temperature):
    for command in (0.3, -0.3):
        flow = flow_valve_mass_flow(VALVE, command, 7e5, 2e5, AMBIENT, temperature)
        found = flow_valve_command(VALVE, flow, 7e5, 2e5, AMBIENT, temperature)
        assert found.command == pytest.approx(command, rel=1e-12)
        assert found.saturated is False


@pytest.mark.parametrize('flow, supply, chamber, expected', [
    (0.0, 7e5, 2e5, (0.0, False)),
    (1e-5, 2e5, 2e5, (1.0, True)),             # the chamber at the supply: nothing flows in
    (-1e-5, 7e5, AMBIENT, (-1.0, True)),       # at the exhaust's: nothing flows out
    (1.0, 7e5, 2e5, (1.0, True)),              # more than the open valve gives
])
def test_a_flow_valve_command_saturates_where_the_valve_cannot_give_the_flow(
        flow, supply, chamber, expected):
    found = flow_valve_command(VALVE, flow, supply, chamber, AMBIENT)
    assert (found.command, found.saturated) == expected
    assert found.saturated is expected[1]


@pytest.mark.parametrize('flow, supply, chamber', [(math.nan, 7e5, 2e5), (math.inf, 7e5, 2e5),
                                                   (1e-5, math.inf, 2e5),
                                                   (-1e-5, 7e5, math.nan)])
def test_a_flow_valve_command_of_values_not_finite_is_nan_and_not_saturated(flow, supply,
                                                                            chamber):
    found = flow_valve_command(VALVE, flow, supply, chamber, AMBIENT)
    assert math.isnan(found.command) and found.saturated is False


# -- the profiles ------------------------------------------------------------------------

def test_a_step_profile_steps_at_0_s_by_default():
    step = step_profile(1.0, 2.0)
    assert step.breaks == (0.0,) and step(0.0) == 2.0 and step(-1e-9) == 1.0


def test_a_table_profile_of_one_time_is_refused_in_its_words():
    with pytest.raises(ValueError) as error:
        table_profile([0.0], [1.0])
    assert str(error.value) == 'times: expected at least two, increasing'


def test_a_table_profile_names_its_first_row_that_is_not_finite():
    with pytest.raises(ValueError) as error:
        table_profile([0.0, 1.0, 2.0, 3.0],
                      [[1.0, 1.0], [math.nan, 1.0], [1.0, math.inf], [1.0, 1.0]])
    assert str(error.value) == 'values: expected one finite row per time (row [1] is not)'


# -- units -------------------------------------------------------------------------------

@pytest.mark.parametrize('text, kind, message', [
    ('abc', 'length', "'abc' is not a number (units: m, cm, mm, um; none: SI)"),
    ('3 furlong', 'length', "'3 furlong': unknown unit 'furlong' (units: m, cm, mm, um; "
                            'none: SI)'),
    ('5 m', 'ratio', "'5 m': unknown unit 'm' (units: %; none: SI)"),
])
def test_a_quantity_refused_lists_the_units_of_its_kind(text, kind, message):
    with pytest.raises(ValueError) as error:
        parse_quantity(text, kind)
    assert str(error.value) == message
    with pytest.raises(argparse.ArgumentTypeError) as error:
        argument_type(kind)(text)
    assert str(error.value) == message


@pytest.mark.parametrize('text', ['3', '1', '99.5', '-3', '0.5'])
def test_a_bare_pressure_below_100_pa_is_hinted_with_its_bar_and_kpa(text):
    value = float(text)
    assert bare_pressure_hint(text) == (
        f'{text} is read as {value:g} Pa (SI: pascals, gauge); for bar or kPa write the '
        f'unit: {text}bar = {value * 1e5:g} Pa, {text}kPa = {value * 1e3:g} Pa')


@pytest.mark.parametrize('text', ['0', '100', '150', '3bar', '3 Pa', 'abc', ''])
def test_a_pressure_with_its_unit_or_of_100_pa_and_more_is_not_hinted(text):
    assert bare_pressure_hint(text) is None


def test_the_hint_is_logged_for_a_bare_pressure_only(caplog):
    with caplog.at_level(logging.WARNING, logger='sfm_core.cli.units'):
        assert argument_type('pressure')('3') == 3.0
        assert argument_type('length')('5') == 5.0
        assert argument_type('pressure')('3bar') == 3e5
    assert [r.getMessage() for r in caplog.records] == [f'hint: {bare_pressure_hint("3")}']


# -- settings and files --------------------------------------------------------------------

def test_node_settings_are_checked_only_where_given_and_refused_in_their_words():
    check_settings({}, GROUP_NODE_SETTINGS)
    check_settings({'ambient_pressure': 1e5}, GROUP_NODE_SETTINGS)
    with pytest.raises(ValueError) as error:
        check_settings({'input_timeout': -1.0, 'ambient_pressure': 1e5}, GROUP_NODE_SETTINGS)
    assert str(error.value) == 'input_timeout = -1.0: expected a value in [0.001, 3600]'


def test_the_plant_file_is_config_plant_yaml_by_default():
    path = prototype_file().with_name('plant.yaml')
    values = file_values(path, 'plant_node')
    assert load_plant() == load_plant(path) == plant_from_settings(values)


def test_a_choice_refused_lists_the_choices():
    with pytest.raises(ValueError) as error:
        plant_from_settings({'valve': 'pneumatic'})
    assert str(error.value) == "valve = 'pneumatic': expected one of regulator, flow"


def test_an_unknown_plant_setting_is_refused_with_the_declared_ones():
    with pytest.raises(ValueError) as error:
        plant_from_settings({'mas': 2.0, 'bogus': 1.0})
    declared = ', '.join(s.name for s in PLANT_NODE_SETTINGS)
    assert str(error.value) == f"unknown plant settings ['bogus', 'mas']; declared: {declared}"


@pytest.mark.parametrize('name, value, message', [
    ('mass', 2e6, 'mass = 2000000.0: expected a value in [1e-06, 1e+06]'),
    ('length', 200.0, 'length = 200.0: expected a value in [1e-06, 100]'),
])
def test_a_setting_beyond_its_declared_range_is_refused_in_its_words(name, value, message):
    # beyond the declared range, where the plant's own record would take it
    with pytest.raises(ValueError) as error:
        plant_from_settings({'load': 'mass' if name == 'mass' else 'isometric', name: value})
    assert str(error.value) == message


def test_the_joint_file_is_the_plants_joint(tmp_path):
    text = prototype_file().with_name('joint.yaml').read_text()
    path = tmp_path / 'joint.yaml'
    path.write_text(text.replace('pulley_radius: 0.02 ', 'pulley_radius: 0.025'))
    plant = plant_from_settings({'load': 'joint', 'joint_file': str(path)})
    assert plant.load.joint == load_joint(path) and plant.load.joint.pulley_radius == 0.025
    assert plant_from_settings({'load': 'joint'}).load.joint == load_joint()


def test_a_muscle_file_missing_parameters_names_them_and_why(tmp_path, muscle):
    values = muscle.as_dict()
    del values['fibre_area'], values['fibre_count']
    path = tmp_path / 'short.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v!r}\n' for k, v in values.items()))
    with pytest.raises(ValueError) as error:
        load_parameters(path)
    assert str(error.value) == (
        f"{path}: missing fibre_count, fibre_area (a parameter file gives every model "
        "parameter, so that none is left at the prototype's value by mistake)")


def test_an_unknown_key_like_no_declared_one_is_refused_without_a_guess(tmp_path, muscle):
    path = tmp_path / 'stray.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v!r}\n' for k, v in muscle.as_dict().items()) + '    qqqqqqqqqqqq: 1.0\n')
    with pytest.raises(ValueError) as error:
        load_parameters(path)
    assert str(error.value).startswith(f"{path}: unknown parameter 'qqqqqqqqqqqq'; declared: ")


def _muscle_file(muscle, key='/**/muscle_node'):
    """A muscle node's parameter file's text, its one section keyed ``key``."""
    return f'{key}:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v!r}\n' for k, v in muscle.as_dict().items())


def test_a_section_keyed_by_the_bare_node_name_is_refused_in_a_namespace(tmp_path, muscle):
    # rcl applies 'muscle_node:' to /muscle_node only: the node in /arm would start on
    # the prototype's values, so the file is refused for it, and taken outside any
    path = tmp_path / 'bare.yaml'
    path.write_text(_muscle_file(muscle, 'muscle_node'))
    assert load_file(path, MUSCLE_FILE) == muscle
    assert load_file(path, MUSCLE_FILE, namespace='/') == muscle
    with pytest.raises(ValueError) as error:
        load_file(path, MUSCLE_FILE, namespace='/arm')
    assert str(error.value) == (
        f"{path}: section 'muscle_node' applies only to a node outside any namespace, and "
        'this one is /arm/muscle_node: key it "/**/muscle_node"')


def test_a_section_of_another_namespace_is_not_the_nodes(tmp_path, muscle):
    path = tmp_path / 'leg.yaml'
    path.write_text(_muscle_file(muscle, '/leg/muscle_node'))
    assert load_file(path, MUSCLE_FILE, namespace='/leg') == muscle
    assert load_file(path, MUSCLE_FILE) == muscle    # None: any namespace
    with pytest.raises(ValueError) as error:
        load_file(path, MUSCLE_FILE, namespace='/arm')
    assert str(error.value) == (f'{path}: no section for /arm/muscle_node '
                                '(expected "/**/muscle_node: ros__parameters: ...")')


def test_a_directory_given_as_a_parameter_file_is_refused_saying_so(tmp_path):
    with pytest.raises(ValueError) as error:
        file_values(tmp_path, 'muscle_node')
    assert str(error.value) == f'parameter file {tmp_path} is a directory, not a file'


def test_a_file_the_system_will_not_read_is_refused_with_its_reason(tmp_path, monkeypatch):
    # as a file without read permission (which root, running CI, reads all the same)
    path = tmp_path / 'locked.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters: {}\n')

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, 'Permission denied', str(self))

    monkeypatch.setattr(Path, 'read_text', refuse)
    with pytest.raises(ValueError) as error:
        file_values(path, 'muscle_node')
    assert str(error.value) == f'cannot read parameter file {path}: Permission denied'


def test_a_file_that_is_not_utf8_is_refused_naming_the_byte(tmp_path):
    path = tmp_path / 'latin1.yaml'
    path.write_bytes('# café\n'.encode('latin-1'))
    with pytest.raises(ValueError) as error:
        file_values(path, 'muscle_node')
    assert str(error.value) == f'cannot read parameter file {path}: not UTF-8 text (byte 5)'


def test_malformed_yaml_is_refused_with_its_line_and_the_parsers_problem(tmp_path):
    path = tmp_path / 'open.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters:\n    a: [1, 2\n')
    with pytest.raises(ValueError) as error:
        file_values(path, 'muscle_node')
    # the problem alone: the parser's full text spans lines, and this is one
    assert str(error.value) == (f"parameter file {path} is not valid YAML at line 4: "
                                "expected ',' or ']', but got '<stream end>'")


def test_a_control_character_in_a_file_is_refused_as_yaml_without_a_line(tmp_path):
    # the reader's error: it has no mark (no line) and no problem, only its own text
    path = tmp_path / 'bell.yaml'
    path.write_text('/**/muscle_node:\n  ros__parameters:\n    a: "\x07"\n')
    with pytest.raises(ValueError) as error:
        file_values(path, 'muscle_node')
    assert str(error.value).startswith(
        f'parameter file {path} is not valid YAML: unacceptable character #x0007: ')


def test_an_unknown_key_is_refused_with_every_declared_name_listed(tmp_path, muscle):
    path = tmp_path / 'stray.yaml'
    path.write_text(_muscle_file(muscle) + '    qqqqqqqqqqqq: 1.0\n')
    with pytest.raises(ValueError) as error:
        load_parameters(path)
    declared = str(error.value).split('; declared: ', 1)[1]
    assert declared.split(', ') == list(MUSCLE_FILE.types)
    assert {spec.name for spec in PARAMETER_SPECS} | {'valve', 'use_sim_time'} <= set(
        declared.split(', '))


# -- the plant -----------------------------------------------------------------------------

def test_a_hanging_mass_and_its_spring_pull_the_muscle_at_rest_with_their_load_force(muscle):
    # M g less the spring's k (l - l0): where the muscle rests it pulls exactly that
    load = HangingMass(2.0, damping=5.0, spring_stiffness=300.0, spring_length=0.09)
    assert load.load_force(0.1) == pytest.approx(2.0 * GRAVITY - 300.0 * 0.01, rel=1e-12)
    assert load.load_force(0.08) == pytest.approx(2.0 * GRAVITY + 300.0 * 0.01, rel=1e-12)
    plant = Plant(Regulator(VALVE, 0.02), load, muscle)
    state = plant.at_rest([2e5])
    length = plant.position(state)
    pull = plant.rates(state, [2e5]).points[0].pull
    assert pull == pytest.approx(load.load_force(length), rel=1e-9)
    assert abs(load.load_force(length) - 2.0 * GRAVITY) > 1.0    # the spring's share shows


def test_a_plant_step_is_one_runge_kutta_step_from_its_rates(muscle):
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), muscle)
    start = plant.state([2e5])
    after = plant.step(start, [3e5], 0.0, 1e-4)
    assert np.array_equal(after, plant.advance(start, [3e5], 0.0, 1e-4)[0])
    assert np.array_equal(after, plant.step(start, lambda t: [3e5], 0.0, 1e-4))
    # over a step a 200th of the time constant, the regulator's output (the state that
    # moves first) moves by its rate's step to 1 %, towards the set-point
    rates = plant.rates(start, [3e5]).rates
    moving = int(np.argmax(np.abs(rates)))
    assert rates[moving] > 0.0
    assert (after - start)[moving] == pytest.approx(1e-4 * rates[moving], rel=1e-2)


@pytest.mark.parametrize('build, message', [
    (lambda m: HangingMass(0.0), 'mass = 0.0 kg: expected a finite number > 0'),
    (lambda m: HangingMass(2.0, spring_stiffness=-1.0),
     'spring_stiffness = -1.0 N/m: expected a finite number >= 0'),
    (lambda m: Plant(Regulator(VALVE, 0.02), Isometric(0.095), m, charging_exponent=0.99),
     'charging_exponent = 0.99 : expected a finite number >= 1 and <= 1.4'),
    (lambda m: Plant(Regulator(VALVE, 0.02), Isometric(0.095), m, discharging_exponent=1.5),
     'discharging_exponent = 1.5 : expected a finite number >= 1 and <= 1.4'),
    (lambda m: Plant(Regulator(VALVE, 0.02), Isometric(0.095)),
     'muscle: expected MuscleParameters for this load'),
])
def test_a_plant_record_refused_says_why_in_its_own_words(muscle, build, message):
    # the field, its value, its unit and its range, as the house rule has it
    with pytest.raises(ValueError) as error:
        build(muscle)
    assert str(error.value) == message


def test_the_ends_of_a_plants_ranges_are_its_own(muscle):
    # a bound that is '>= low' takes low itself, one that is '> low' does not
    assert HangingMass(2.0, damping=0.0, spring_stiffness=0.0).spring_stiffness == 0.0
    for exponent in (1.0, 1.4):
        plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), muscle,
                      charging_exponent=exponent, discharging_exponent=exponent)
        assert plant.flow_exponents == (exponent, exponent)


# -- the fixed-step scheme -----------------------------------------------------------------

def test_the_fixed_stepper_counts_its_steps_again_at_its_state_every_recheck(muscle):
    # 0.5 kg filling towards 3 bar: its stable step moves with the pressure, within one
    # branch; RECHECK_INTERVALS intervals after its last count, the stepper counts
    # again at the state it reached (0.65 ms -> 0.96 ms here), with no seam to prompt it
    plant = Plant(Regulator(VALVE, 0.005), HangingMass(0.5, damping=20.0), muscle)
    stepper = FixedStepper(plant, 1e-2)
    state, time, recounts = plant.at_rest([1e5]), 0.0, []
    for _ in range(25):
        before = stepper.bound
        state, _ = stepper.advance(state, (3e5,), time)
        time += 1e-2
        limit, accurate = plant.step_limits(state, (3e5,))
        here = min(1e-2, STABILITY_MARGIN * limit, max(accurate, ACCURATE_FLOOR))
        if stepper.seams == 0 and stepper.bound != before:
            recounts.append((before, stepper.bound, here))
    assert recounts, 'no recount without a seam'
    for before, bound, here in recounts:
        assert bound == pytest.approx(here, rel=1e-12) and abs(bound / before - 1) > 0.1


def _laminar_flow_valve_plant(muscle):
    """A flow valve 10x the default's, its chamber within the laminar band of 3 bar."""
    plant = Plant(FlowValve(conductance(4e-8, 0.3, 0.5), 3e5), Isometric(0.095), muscle)
    return plant, plant.state([3e5 * (1 - 1e-4)])


def test_a_new_held_command_that_stiffens_the_chamber_is_counted_at_once(muscle):
    # u = 0.05 -> 1 at a chamber 30 Pa under its supply: the stable step falls from
    # 11 ms to 0.57 ms. Counted at the last interval's end, at u = 0.05, the stepper took
    # 1 ms steps beyond it for the next 14 intervals, silently, 4.6 Pa from the run at
    # 16 steps an interval in the first
    plant, state = _laminar_flow_valve_plant(muscle)
    stepper, reference, fine, time = FixedStepper(plant, 1e-3), state, \
        FixedStepper(plant, 1e-3, steps=16), 0.0
    for index in range(12):
        command = (0.05,) if index < 5 else (1.0,)
        limit = plant.step_limit(state, command)
        state, _ = stepper.advance(state, command, time)
        reference, _ = fine.advance(reference, command, time)
        time += 1e-3
        assert stepper.bound <= STABILITY_MARGIN * limit, (index, stepper.bound, limit)
        assert abs(state[0] - reference[0]) < 0.2, (index, state[0] - reference[0])
    assert stepper.steps == 2


def test_a_state_not_the_last_intervals_end_is_counted_at_itself(muscle):
    # 0.5 kg filling towards 3 bar: the step its ringing allows grows from 0.64 ms to
    # 0.96 ms within one branch; handed its state at 1.28 bar again (a caller's own),
    # the stepper counts there, not at the last interval's end
    plant = Plant(Regulator(VALVE, 0.005), HangingMass(0.5, damping=20.0), muscle)
    stepper, state, states = FixedStepper(plant, 1e-2), plant.at_rest([1e5]), []
    for index in range(25):
        state, _ = stepper.advance(state, (3e5,), 1e-2 * index)
        states.append(state)
    earlier = states[5]
    assert plant.branches(state, plant.rates(state, (3e5,))) == \
        plant.branches(earlier, plant.rates(earlier, (3e5,)))
    limit, accurate = plant.step_limits(earlier, (3e5,))
    here = min(1e-2, STABILITY_MARGIN * limit, max(accurate, ACCURATE_FLOOR))
    assert stepper.bound > 1.3 * here
    stepper.advance(earlier, (3e5,), 0.25)
    assert stepper.bound == pytest.approx(here, rel=1e-12)


#: u 0.05 -> 1 as a profile on the 6th interval's edge at 1 kHz, and nearly so: each was
#: stepped on the count of u = 0.05 beyond the stable step at 1 (4.57, 1.87, 1.24, 0.39
#: and 4.57 Pa off the fine run; 0.02-0.12 Pa counted where the openings move)
MOVING_OPENINGS = {
    'a step on the edge': step_profile(0.05, 1.0, at=5e-3),
    'a step 1 ulp after an edge': step_profile(0.05, 1.0, at=9 * 0.001),
    'a ramp between edges': ramp_profile(0.05, 1.0, 0.005, 0.006),
    'a table of rows on edges': table_profile([0.0, 0.005, 0.006, 0.007, 0.008, 0.05],
                                              [0.05, 0.05, 0.4, 0.7, 1.0, 1.0]),
    'a function that jumps': lambda t: 1.0 if t >= 0.005 else 0.05,
}


@pytest.mark.parametrize('name', list(MOVING_OPENINGS))
def test_openings_that_move_in_a_profile_are_counted_where_they_stiffen(muscle, name):
    plant, state = _laminar_flow_valve_plant(muscle)
    profile = MOVING_OPENINGS[name]
    stepped = simulate(plant, profile, 0.02, state, method='fixed')
    fine = simulate(plant, profile, 0.02, state, method='fixed', step=1e-3 / 16)
    assert stepped.ended is Status.OK, stepped.message
    assert np.max(np.abs(stepped.pressure[:, 0] - fine.pressure[:, 0])) < 0.2


@pytest.mark.parametrize('valve', ['regulator', 'spool', 'flow'])
def test_only_a_flow_valve_without_a_spool_steps_stiffer_at_other_commands(muscle, valve):
    # the property the stepper's recount on a new command rests on: at one state, the
    # step limits at three commands are the same where the commands enter only a lag
    build = {'regulator': lambda: Regulator(conductance(4e-8, 0.3, 0.5), 0.02, 3e5),
             'spool': lambda: FlowValve(conductance(4e-8, 0.3, 0.5), 3e5, 0.003),
             'flow': lambda: FlowValve(conductance(4e-8, 0.3, 0.5), 3e5)}[valve]
    plant = Plant(build(), Isometric(0.095), muscle)
    state = plant.state([3e5 * (1 - 1e-4)])
    commands = [(2.9e5,), (2.99e5,), (3e5,)] if valve == 'regulator' else \
        [(0.05,), (0.3,), (1.0,)]
    limits = [plant.step_limits(state, command) for command in commands]
    assert plant.stiffness_follows_commands is (valve == 'flow')
    if valve == 'flow':
        assert limits[0][0] > 10 * limits[2][0]
    else:
        assert limits[1:] == limits[:1] * 2


def test_the_fixed_steppers_step_is_never_longer_than_its_interval(muscle):
    # an isometric chamber whose stable step (4.6 ms) is beyond the 1 ms interval
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), muscle)
    stepper = FixedStepper(plant, 1e-3)
    stepper.advance(plant.state([1e5]), (3e5,), 0.0)
    assert plant.step_limit(plant.state([1e5]), (3e5,)) > 4e-3
    assert (stepper.steps, stepper.bound) == (1, 1e-3)


def test_a_fixed_step_that_is_not_the_interval_divided_by_a_whole_number_is_refused(muscle):
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), muscle)
    start = plant.state([1e5])
    with pytest.raises(ValueError) as error:
        simulate(plant, lambda t: 3e5, 0.01, start, method='fixed', step=3.334e-4)
    assert str(error.value) == ('step = 0.0003334 s: expected the output interval 0.001 s '
                                'divided by a whole number')
    # the interval itself is one step, as a stepper of steps=1 takes it
    one = simulate(plant, lambda t: 3e5, 0.01, start, method='fixed', step=1e-3)
    stepper, state = FixedStepper(plant, 1e-3, steps=1), start
    for index in range(10):
        state, _ = stepper.advance(state, lambda t: 3e5, index * 1e-3)
    assert one.pressure[-1, 0] == state[0] and 1e5 < state[0] < 3e5
    with pytest.raises(ValueError) as error:
        FixedStepper(plant, 1e-3, steps=0)
    assert str(error.value) == 'steps = 0: expected a whole number >= 1'


def test_an_interval_past_its_most_seams_is_stepped_through_and_the_run_goes_on(
        muscle, monkeypatch):
    # 50 g dropped 2 mm onto the fibres crosses up to 3 seams an interval at 1 kHz
    # (onto the fibres and off, 23 intervals of 300 crossing 2 or more); with at most
    # one an interval, each interval's rest past it is stepped through at the count of
    # the side it reached, and the run goes on (the fixed stepper's guard against a
    # state chattering on a seam, which no other test reaches)
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(0.05), muscle)
    start = plant.state([0.0], 0.098)
    located = simulate(plant, lambda t: 0.0, 0.3, start, method='fixed')
    monkeypatch.setattr(simulation, 'MAX_SEAMS', 1)
    stepper, state, most = FixedStepper(plant, 1e-3), start, 0
    for index in range(60):
        state, _ = stepper.advance(state, (0.0,), 1e-3 * index)
        most = max(most, stepper.seams)
    assert most == 1
    capped = simulate(plant, lambda t: 0.0, 0.3, start, method='fixed')
    assert capped.ended is Status.OK, capped.message
    # (1.5e-5 m and 24 Pa seen: a bounce's second seam stepped through, not located)
    assert np.max(np.abs(capped.length - located.length)) < 5e-5
    assert np.min(capped.length[100:]) == pytest.approx(0.098, abs=5e-5)


def test_an_interval_past_its_most_seams_follows_the_profile_as_it_moves(muscle, monkeypatch):
    # at no seam allowed, each interval is the rest stepped through at once: plain
    # Runge-Kutta steps at the stepper's count, the profile read at each stage (a 50 Hz
    # sine of 1 bar moves its set-point by up to 0.31 bar within the 1 ms interval), not
    # held at its value at the interval's start
    plant = Plant(Regulator(VALVE, 0.002), HangingMass(0.5, damping=20.0), muscle)
    profile = sine_profile(2e5, 1e5, 50.0)
    monkeypatch.setattr(simulation, 'MAX_SEAMS', 0)
    stepper, state = FixedStepper(plant, 1e-3), plant.at_rest([2e5])
    for index in range(10):
        time = 1e-3 * index
        stepped, _ = stepper.advance(state, profile, time)
        steps, step = stepper.steps, 1e-3 / stepper.steps
        followed, _ = plant.advance(state, profile, time, step, steps=steps)
        held, _ = plant.advance(state, plant.held(profile(time)), time, step, steps=steps)
        assert np.allclose(stepped, followed, rtol=1e-9, atol=1e-9), index
        # (held, the regulator's output ends 0.7-6.6 kPa off, the chamber 0.7-67 Pa)
        assert np.max(np.abs(held - followed)) > 100.0
        state = stepped


@pytest.mark.parametrize('opening', [0.3, -0.3])
def test_the_jacobians_slope_in_a_spools_opening_is_the_rates_on_its_side(muscle, opening):
    # the flow is linear in the opening on each side of 0: towards the supply (o > 0) and
    # the exhaust (o < 0) its slope is that side's open flow, which the rates' show
    plant = Plant(FlowValve(VALVE, 4e5, spool_time_constant=0.005), Isometric(0.095), muscle)
    spool = plant._layout[1].start
    y = plant.state([2e5], openings=[opening])
    commands = (opening,)
    h = 1e-4
    up, down = y.copy(), y.copy()
    up[spool] += h
    down[spool] -= h
    slope = (plant.rates(up, commands).rates[0] - plant.rates(down, commands).rates[0]) / (
        2 * h)
    assert slope > 0.0     # more opening: more in, or less out
    assert plant.jacobian(y, commands)[0, spool] == pytest.approx(slope, rel=1e-6)


def test_the_jacobians_slope_in_the_joints_angle_holds_its_gravity_loads_turn():
    # m g d sin(theta + offset) turns with the angle: d/dtheta is m g d cos(theta + offset),
    # which the rates' central difference in the angle shows beside the muscles' own slopes
    load = JointLoad(load_joint(), 2e-4, 0.02, load_mass=0.5, load_arm=0.1, load_offset=0.3)
    plant = Plant(Regulator(VALVE, 0.02), load, exponent=1.2)
    _, _, angle, speed, _ = plant._layout
    y = plant.state([2e5, 1e5], 0.2)
    h = 1e-6
    up, down = y.copy(), y.copy()
    up[angle] += h
    down[angle] -= h
    commands = (2e5, 1e5)
    slope = (plant.rates(up, commands).rates[speed]
             - plant.rates(down, commands).rates[speed]) / (2 * h)
    assert plant.jacobian(y, commands)[speed, angle] == pytest.approx(slope, rel=1e-5)
    # without the load's mass, the slope differs by its turn over the inertia
    bare = Plant(Regulator(VALVE, 0.02), JointLoad(load_joint(), 2e-4, 0.02), exponent=1.2)
    turn = 0.5 * GRAVITY * 0.1 * math.cos(0.2 + 0.3) / 2e-4
    assert plant.jacobian(y, commands)[speed, angle] - bare.jacobian(y, commands)[
        speed, angle] == pytest.approx(turn, rel=1e-9)


def test_a_plant_step_whose_stage_leaves_the_model_says_which_chamber_and_why(muscle):
    # a set-point of 100 bar, 50 ms at once: a stage's pressure stretches the fibres past
    # their limit; the refusal names the chamber and the model's reason
    plant = Plant(Regulator(VALVE, 0.005), Isometric(0.095), muscle)
    start = plant.state([2e5])
    assert np.all(np.isfinite(plant.step(start, (1e7,), 0.0, 1e-3)))
    with pytest.raises(LeftModel) as error:
        plant.step(start, (1e7,), 0.0, 5e-2)
    assert (error.value.status, error.value.chamber) == (Status.FIBRE_LIMIT, 0)
    assert str(error.value) == f'chamber 0: fibre_limit ({Status.FIBRE_LIMIT.meaning})'
