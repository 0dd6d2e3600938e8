"""The supply tube between valve and muscle (issue 31, item 3): a lumped pneumatic line.

The valve fills the tube's volume V_t = pi d^2 L / 4, isothermal at its own pressure
P_t; its air flows on into the muscle, w, by the line's inertance (A / L) against
Hagen-Poiseuille's and Blasius's friction. Length 0 (the default) is today's plant.
The air balance counts the tube's air, P_t V_t / (R T), beside the chamber's.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from sfm_core import Status, solve_length
from sfm_core.plant import (GRAVITY, FlowValve, HangingMass, Isometric, JointLoad, Plant,
                            Regulator, simulate, step_profile, table_profile)
from sfm_core.joint import load_joint
from sfm_core.plant.feedforward import flow_feedforward, joint_flow_feedforward
from sfm_core.plant.chamber import AIR_GAS_CONSTANT, muscle_point
from sfm_core.plant.kernel import line_loss, line_loss_slope
from sfm_core.plant.settings import load_plant, plant_from_settings
from sfm_core.plant.system import air_viscosity
from sfm_core.plant.valves import conductance

from test_seams import near_prototype

AMBIENT = 101325.0
VALVE = conductance(4e-9, 0.3, 0.5)
STIFF = {'method': 'Radau', 'rtol': 1e-10}
#: a common pneumatic tube: 4 mm bore, 1 m long (12.6 cm^3)
BORE, LENGTH = 4e-3, 1.0
REPOSITORY = Path(__file__).resolve().parents[1]


def tube_volume(plant):
    """V_t = pi d^2 L / 4 [m^3]."""
    return math.pi * plant.tube_bore ** 2 * plant.tube_length / 4.0


def air(plant, trace, row, muscle):
    """The chamber's and the tube's air, isothermal, at a trace's sample [kg]."""
    gas = AIR_GAS_CONSTANT * plant.temperature
    point = muscle_point(muscle, trace.pressure[row, 0], trace.length[row, 0])
    chamber = (trace.pressure[row, 0] + AMBIENT) * (point.volume + plant.dead_volume) / gas
    tube = 0.0
    if plant.tubed:
        tube = (trace.tube_pressure[row, 0] + AMBIENT) * tube_volume(plant) / gas
    return chamber + tube


# -- no tube is today's plant ----------------------------------------------------------

@pytest.mark.parametrize('valve', [FlowValve(VALVE), FlowValve(VALVE, 6e5, 5e-3),
                                   Regulator(VALVE)])
def test_a_tube_of_length_0_is_todays_plant_to_the_bit(prototype, valve):
    today = Plant(valve, HangingMass(2.0, 20.0), prototype)
    none = Plant(valve, HangingMass(2.0, 20.0), prototype, tube_length=0.0, tube_bore=1e-3)
    assert not today.tubed and not none.tubed and none.size == today.size
    y = today.state([1e5], 0.09, 0.01)
    assert none.state([1e5], 0.09, 0.01).tolist() == y.tolist()
    command = 2e5 if isinstance(valve, Regulator) else 0.4
    assert none.rates(y, command).rates.tolist() == today.rates(y, command).rates.tolist()
    assert none.jacobian(y, command).tolist() == today.jacobian(y, command).tolist()
    a = simulate(today, step_profile(0.0, command, 0.01), 0.05, today.at_rest([0.0]),
                 method='fixed')
    b = simulate(none, step_profile(0.0, command, 0.01), 0.05, none.at_rest([0.0]),
                 method='fixed')
    assert a.length.tolist() == b.length.tolist() and b.tube_pressure is None


@pytest.mark.parametrize('field, value, build', [
    ('tube_length', -0.1, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                             tube_length=v)),
    ('tube_length', math.nan, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                                 tube_length=v)),
    ('tube_length', 101.0, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                              tube_length=v)),
    ('tube_bore', 0.0, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                          tube_length=1.0, tube_bore=v)),
    ('tube_bore', -4e-3, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                            tube_bore=v)),
    ('tube_bore', math.nan, lambda m, v: Plant(FlowValve(VALVE), Isometric(0.095), m,
                                               tube_length=1.0, tube_bore=v)),
    ('tube_length', -1.0, lambda m, v: plant_from_settings({'tube_length': v})),
    ('tube_length', math.nan, lambda m, v: plant_from_settings({'tube_length': v})),
    ('tube_bore', 0.2, lambda m, v: plant_from_settings({'tube_bore': v})),
    ('tube_bore', math.nan, lambda m, v: plant_from_settings({'tube_bore': v})),
])
def test_a_tube_out_of_its_range_is_refused_naming_the_field_value_and_range(
        prototype, field, value, build):
    with pytest.raises(ValueError) as error:
        build(prototype, value)
    message = str(error.value)
    assert field in message and repr(value) in message and 'expected' in message
    assert re_range(message), message


def re_range(message):
    """Whether ``message`` states a range (>, >=, <=)."""
    return any(sign in message for sign in ('>=', '<=', '> ', '['))


# -- the line's friction ---------------------------------------------------------------

def test_the_lines_loss_is_hagen_poiseuille_slow_and_blasius_fast():
    mu, density = air_viscosity(293.15), 3.0
    assert mu == pytest.approx(1.81e-5, rel=2e-3)
    plant = Plant(FlowValve(VALVE), Isometric(0.095), _prototype(), tube_length=LENGTH,
                  tube_bore=BORE)
    spec = plant._spec
    area = math.pi * BORE ** 2 / 4.0

    def reynolds(flow):
        return flow * BORE / (area * mu)

    slow = 1e-7                          # Re 1.8
    laminar = 32.0 * mu * LENGTH * (slow / (density * area)) / BORE ** 2
    assert reynolds(slow) < 10.0
    assert line_loss(spec.laminar, spec.turbulent, slow, density) == pytest.approx(
        laminar, rel=1e-9)
    fast = 1e-3                          # Re 1.8e4
    velocity = fast / (density * area)
    blasius = (0.3164 * reynolds(fast) ** -0.25 * LENGTH / BORE * density * velocity ** 2
               / 2.0)
    assert reynolds(fast) > 1.6e4
    assert line_loss(spec.laminar, spec.turbulent, fast, density) == pytest.approx(
        blasius, rel=1e-4)
    # odd in the flow, rising with it, and its slope the loss's
    flows = np.linspace(-2e-3, 2e-3, 41)
    losses = [line_loss(spec.laminar, spec.turbulent, w, density) for w in flows]
    assert np.all(np.diff(losses) > 0.0) and losses[0] == -losses[-1]
    for w in (-1e-3, -1e-5, 0.0, 3e-6, 5e-4):
        h = 1e-9
        numeric = (line_loss(spec.laminar, spec.turbulent, w + h, density)
                   - line_loss(spec.laminar, spec.turbulent, w - h, density)) / (2 * h)
        assert line_loss_slope(spec.laminar, spec.turbulent, w, density) == pytest.approx(
            numeric, rel=1e-5)


def _prototype():
    from sfm_core.parameter_file import load_parameters
    return load_parameters()


def test_the_rates_of_the_tube_are_its_balance(prototype):
    plant = Plant(FlowValve(VALVE, 6e5), HangingMass(2.0), prototype, tube_length=LENGTH,
                  tube_bore=BORE, exponent=1.2)
    assert plant.tubed and plant.size == 4 + 2
    y = plant.state([1e5], 0.09, 0.0)
    assert y[plant.tube_slice].tolist() == [1e5] and y[plant.line_slice].tolist() == [0.0]
    y[plant.tube_slice] = 2e5
    y[plant.line_slice] = 3e-4
    rates = plant.rates(y, 0.4)
    gas = AIR_GAS_CONSTANT * plant.temperature
    today = Plant(FlowValve(VALVE, 6e5), HangingMass(2.0), prototype)
    # the valve fills the tube at the tube's pressure: today's flow at 2 bar
    valve = today.rates(today.state([2e5], 0.09), 0.4).mass_flows[0]
    assert rates.rates[plant.tube_slice][0] == pytest.approx(
        gas * (valve - 3e-4) / tube_volume(plant), rel=1e-12)
    # the chamber is filled by the line's flow, w = 3e-4 kg/s
    assert rates.mass_flows[0] == 3e-4
    point = muscle_point(prototype, 1e5, 0.09)
    expected = 1.2 * gas * 3e-4 / (point.volume + 1.2 * (1e5 + AMBIENT)
                                   * point.volume_per_pressure)
    assert rates.rates[0] == pytest.approx(expected, rel=1e-12)
    # the line: (A / L) (P_t - P - loss), the air's mean density in the tube
    spec = plant._spec
    density = (3e5 + 2 * AMBIENT) / (2.0 * gas)
    area = math.pi * BORE ** 2 / 4.0
    assert rates.rates[plant.line_slice][0] == pytest.approx(
        area / LENGTH * (1e5 - line_loss(spec.laminar, spec.turbulent, 3e-4, density)),
        rel=1e-12)
    # the air drawn is the valve's, from the supply
    assert rates.rates[plant._layout[4]][0] == pytest.approx(valve, rel=1e-12)


@pytest.mark.parametrize('valve', [FlowValve(VALVE, 6e5, 5e-3), Regulator(VALVE)])
def test_the_jacobian_of_the_tube_is_the_rates_slopes(prototype, valve):
    plant = Plant(valve, HangingMass(2.0, 20.0), prototype, tube_length=LENGTH,
                  tube_bore=BORE, charging_exponent=1.4, discharging_exponent=1.0)
    y = plant.state([1e5], 0.09, 0.01)
    y[plant.tube_slice] = 1.6e5
    y[plant.line_slice] = 2e-4
    if plant.spooled:
        y[1] = 0.3
    else:
        y[1] = 2.5e5
    command = 0.3 if plant.spooled else 2.5e5
    jac = plant.jacobian(y, command)
    chamber, opening, air = 0, 1, plant.air_slice.start
    tube, line = plant.tube_slice.start, plant.line_slice.start
    # the tube's rows in every state they depend on, and the line's flow in the chamber's
    for row, column in ((tube, chamber), (tube, opening), (tube, tube), (tube, line),
                        (line, chamber), (line, tube), (line, line), (chamber, line),
                        (air, line)):
        h = 1e-6 * max(abs(y[column]), 1e-3 if column == line else 1.0)
        up, down = y.copy(), y.copy()
        up[column] += h
        down[column] -= h
        numeric = (plant.rates(up, command).rates[row]
                   - plant.rates(down, command).rates[row]) / (2 * h)
        assert jac[row, column] == pytest.approx(numeric, rel=1e-5), (row, column)


# -- the air kept, the statics unchanged, the fill slowed --------------------------------

@pytest.mark.parametrize('seed', range(4))
def test_a_fill_through_a_tube_keeps_its_air(prototype, seed):
    # isothermal: the air drawn is the gain of the chamber's and the tube's, across p*
    rng = np.random.default_rng(3700 + seed)
    muscle = near_prototype(rng, prototype, 0.2)
    supply = float(rng.uniform(2.0e5, 4.0e5))
    share = float(rng.uniform(0.93, 0.99)) if seed % 2 == 0 else 1.002
    length = float(rng.uniform(0.3, 3.0))
    bore = float(rng.uniform(2e-3, 6e-3))
    plant = Plant(FlowValve(VALVE, supply), Isometric(share * muscle.initial_length),
                  muscle, exponent=1.0, tube_length=length, tube_bore=bore)
    start = plant.state([0.0])
    for method, limit in (('Radau', 1e-9), ('fixed', 1e-5)):
        keywords = STIFF if method == 'Radau' else {'method': method}
        trace = simulate(plant, step_profile(0.0, 0.6, 0.01), 0.3, start, **keywords)
        if trace.ended is not Status.OK:
            assert trace.ended is Status.FIBRE_LIMIT and trace.time[-1] > 0.02
        assert trace.pressure[-1, 0] > muscle.inflation_pressure
        drawn = trace.air_used[-1] * 1.185e-3          # normal litres -> kg
        kept = (air(plant, trace, -1, muscle) - air(plant, trace, 0, muscle)) / drawn - 1.0
        assert abs(kept) <= limit, (method, kept, length, bore)


@pytest.mark.parametrize('seed', range(2))
def test_with_its_own_exponents_the_air_mass_and_the_tubes_are_the_air_drawn(
        prototype, seed):
    rng = np.random.default_rng(3750 + seed)
    muscle = near_prototype(rng, prototype, 0.2)
    supply = float(rng.uniform(2.0e5, 4.0e5))
    plant = Plant(FlowValve(VALVE, supply, 5e-3), HangingMass(1.0, 30.0), muscle,
                  dead_volume=1e-5, charging_exponent=1.4, discharging_exponent=1.0,
                  tube_length=float(rng.uniform(0.5, 2.0)))
    start = plant.at_rest([5e4])
    trace = simulate(plant, step_profile(0.0, 0.6, 0.01), 0.3, start, **STIFF)
    assert trace.ended is Status.OK, trace.message
    gas = AIR_GAS_CONSTANT * plant.temperature
    held = trace.air_mass[:, 0] + (trace.tube_pressure[:, 0] + AMBIENT) * tube_volume(
        plant) / gas
    drawn = trace.air_used[-1] * 1.185e-3
    assert (held[-1] - held[0]) / drawn - 1.0 == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('method', ['Radau', 'fixed'])
def test_the_tube_leaves_the_statics_where_they_were(prototype, method):
    # a regulator lifts 2 kg to 1.5 bar: at rest the tube is at the chamber's pressure
    # with no flow, and the load where solve_length holds it, with the tube or without
    load = HangingMass(2.0, damping=50.0)
    ends = {}
    for length in (0.0, LENGTH, 3.0):
        plant = Plant(Regulator(VALVE, 0.02), load, prototype, tube_length=length)
        trace = simulate(plant, step_profile(0.0, 1.5e5, 0.01), 1.5, plant.at_rest([0.0]),
                         method=method)
        assert trace.ended is Status.OK, trace.message
        assert abs(trace.velocity[-1]) < 1e-6
        assert trace.pressure[-1, 0] == pytest.approx(1.5e5, abs=0.1)
        if plant.tubed:
            # (the line's last ringing, lightly damped by its laminar friction: 0.04 Pa)
            assert trace.tube_pressure[-1, 0] == pytest.approx(trace.pressure[-1, 0],
                                                               abs=1.0)
        ends[length] = end = trace.length[-1, 0]
        static = solve_length(prototype, trace.pressure[-1, 0], 2.0 * GRAVITY)
        assert end == pytest.approx(static.length, abs=1e-6), length
    for length, end in ends.items():
        assert end == pytest.approx(ends[0.0], abs=1e-6), length


def test_a_longer_tube_fills_the_muscle_later(prototype):
    # a step of the flow valve: the chamber's half-supply pressure comes later, and the
    # first 10 kPa too (the line's delay), the longer the tube; both integrators
    rises = {}
    for method in ('Radau', 'fixed'):
        halves, firsts = [], []
        for length in (0.0, 0.25, 0.5, 1.0, 2.0, 4.0):
            plant = Plant(FlowValve(VALVE, 3e5), Isometric(0.095), prototype,
                          tube_length=length)
            trace = simulate(plant, step_profile(0.0, 1.0, 0.01), 0.4, plant.state([0.0]),
                             method=method)
            assert trace.ended is Status.OK, trace.message
            pressure = trace.pressure[:, 0]
            halves.append(trace.time[np.argmax(pressure > 1.5e5)])
            firsts.append(trace.time[np.argmax(pressure > 1e4)])
            # the line's inertia carries its air on past the supply's pressure, by little
            assert np.max(pressure) <= 3e5 * (1.0 + 1e-2)    # 833 Pa for 2 m seen
        assert np.all(np.diff(halves) > 0.0), (method, halves)
        assert np.all(np.diff(firsts) >= 0.0) and firsts[-1] > firsts[0], (method, firsts)
        rises[method] = halves
    # the fixed step's rise where the stiff solver's is, to a sample
    assert np.max(np.abs(np.subtract(rises['fixed'], rises['Radau']))) <= 1e-3


def test_the_fixed_step_follows_the_stiff_solution_through_a_tube(prototype):
    plant = Plant(FlowValve(VALVE, 6e5), HangingMass(2.0, 50.0), prototype,
                  tube_length=LENGTH)
    start = plant.at_rest([5e4])
    profile = step_profile(0.0, 0.5, 0.01)
    stiff = simulate(plant, profile, 0.2, start, **STIFF)
    fixed = simulate(plant, profile, 0.2, start, method='fixed')
    assert stiff.ended is fixed.ended is Status.OK, fixed.message
    assert np.max(np.abs(fixed.pressure - stiff.pressure)) < 10.0
    assert np.max(np.abs(fixed.tube_pressure - stiff.tube_pressure)) < 10.0
    assert np.max(np.abs(fixed.length - stiff.length)) < 1e-6


# -- the feed-forward: the tube's volume known, its line left out ------------------------

def _tracking(plant, ff):
    """The rms error [N] of the pull behind the feed-forward's target, no feedback."""
    trace = simulate(plant, table_profile(ff.time, ff.command), ff.time[-1],
                     ff.initial_state(plant), method='fixed')
    assert trace.ended is Status.OK, trace.message
    return float(np.sqrt(np.mean((trace.force[:, 0] - ff.force) ** 2)))


def test_the_feed_forward_knows_the_tubes_volume_and_leaves_out_its_line(prototype):
    # the example target (150 +- 100 N at 1 Hz, isometric at 95 mm) through 1 m of 4 mm
    # tube: the feed-forward that fills the tube's volume too is followed far closer
    # than today's, and the line it leaves out (loss, inertance) is what remains
    time = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    force = 150.0 + 100.0 * np.sin(2.0 * np.pi * time)
    rms = np.sqrt(np.mean(force ** 2))
    today = Plant(FlowValve(VALVE, 6e5), Isometric(0.095), prototype)
    plant = Plant(FlowValve(VALVE, 6e5), Isometric(0.095), prototype, tube_length=LENGTH)
    ff = flow_feedforward(plant, time, force)
    unaware = flow_feedforward(today, time, force)
    assert np.all(np.isfinite(ff.command)) and not ff.saturated.any()
    # the valve's flow is the chamber's and the tube's, V_t dp/dt / (R T)
    gas = AIR_GAS_CONSTANT * plant.temperature
    assert ff.mass_flow == pytest.approx(unaware.mass_flow + tube_volume(plant)
                                         * ff.pressure_rate / gas, rel=1e-9, abs=1e-15)
    aware, blind = _tracking(plant, ff) / rms, _tracking(plant, unaware) / rms
    print(f'\n1 m tube, rms/rms(F): aware {aware:.2g}, unaware {blind:.2g}')
    assert aware < 0.25 * blind
    assert aware > _tracking(today, unaware) / rms       # the line is left out


def test_the_joints_feed_forward_asks_for_each_tubes_air_too():
    joint = load_joint()
    time = np.arange(0.0, 1.0 + 5e-4, 1e-3)
    angle = 0.1 * np.sin(np.pi * time)
    load = JointLoad(joint, 2e-4, 0.02, 0.5)
    today = joint_flow_feedforward(Plant(FlowValve(VALVE, 6e5), load), time, angle, 20.0)
    plant = Plant(FlowValve(VALVE, 6e5), load, tube_length=0.5, tube_bore=3e-3)
    ff = joint_flow_feedforward(plant, time, angle, 20.0)
    gas = AIR_GAS_CONSTANT * plant.temperature
    for mine, theirs in ((ff.flexor, today.flexor), (ff.extensor, today.extensor)):
        assert np.all(np.isfinite(mine.command))
        assert mine.mass_flow == pytest.approx(theirs.mass_flow + tube_volume(plant)
                                               * mine.pressure_rate / gas, rel=1e-9,
                                               abs=1e-15)
    assert ff.initial_state(plant).shape == (plant.size,)


# -- the settings: the file, the command line ------------------------------------------

def test_the_repositorys_plant_file_declares_no_tube(prototype):
    path = REPOSITORY / 'config' / 'plant.yaml'
    assert 'tube_length: 0.0' in path.read_text()
    assert not load_plant(path).tubed
    rig = plant_from_settings({'valve': 'flow', 'tube_length': 2.0, 'tube_bore': 3e-3})
    assert rig.tubed and rig.tube_length == 2.0 and rig.tube_bore == 3e-3
    assert plant_from_settings({'tube_length': 1.0}).tube_bore == 4e-3
