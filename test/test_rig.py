"""The rig between valve and muscle (issue 31, items 3-4): dead volume, spool, exponents.

Each part is optional, and 0 (None) is the plant without it. The dead volume V_d is
rigid at the chamber's pressure: it holds air, P (V + V_d) / (R T), and pulls nothing.
The spool lags the flow valve's opening behind its command, do/dt = (u - o) / tau_s.
The flow's own exponents (charging, discharging; the volume's is the plant's n) make
P V / (R T) other than the air, whose mass is then a state. The feed-forward that knows
them is followed on the plant that has them; the one that does not know them is
measured beside it.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sfm_core import Status, solve_length
from sfm_core.cli import main
from sfm_core.joint import joint_forward, load_joint
from sfm_core.plant import (GRAVITY, FlowValve, HangingMass, Isometric, JointLoad, Plant,
                            Regulator, simulate, step_profile, table_profile)
from sfm_core.plant.chamber import AIR_GAS_CONSTANT, muscle_point
from sfm_core.plant.feedforward import flow_feedforward, joint_flow_feedforward
from sfm_core.plant.settings import load_plant, plant_from_settings
from sfm_core.plant.valves import conductance, flow_valve_mass_flow

AMBIENT = 101325.0
VALVE = conductance(4e-9, 0.3, 0.5)
STIFF = {'method': 'Radau', 'rtol': 1e-10}
#: 10 cm^3 of fittings and end caps: a 4 mm bore 0.8 m long holds as much
DEAD = 1e-5
#: a small proportional valve's spool, a few milliseconds
SPOOL = 5e-3
#: Richer and Hurmuzlu's coefficients: charging 1.4, discharging 1.0 (the volume's 1.2)
EXPONENTS = {'charging_exponent': 1.4, 'discharging_exponent': 1.0}
REPOSITORY = Path(__file__).resolve().parents[1]


def air(plant, trace, row):
    """P (V + V_d) / (R T) of the chamber at a trace's sample [kg]."""
    point = muscle_point(plant.muscle, trace.pressure[row, 0], trace.length[row, 0])
    return (trace.pressure[row, 0] + AMBIENT) * (point.volume + plant.dead_volume) / (
        AIR_GAS_CONSTANT * plant.temperature)


# -- the defaults are today's plant --------------------------------------------------

def test_the_parts_at_their_defaults_leave_the_state_and_the_rates_as_they_were(prototype):
    today = Plant(FlowValve(VALVE), HangingMass(2.0, 20.0), prototype)
    spooled = Plant(FlowValve(VALVE, 6e5, SPOOL), HangingMass(2.0, 20.0), prototype)
    assert today.dead_volume == 0.0 and not today.spooled and today.size == 4
    assert not today.tracks_air and today.flow_exponents == (1.2, 1.2)
    assert spooled.spooled and spooled.size == 5          # one opening a chamber
    y = today.state([1e5], 0.09, 0.01)
    assert today.rates(y, 0.4).rates.tolist() == Plant(
        FlowValve(VALVE, 6e5, 0.0), HangingMass(2.0, 20.0), prototype, dead_volume=0.0
    ).rates(y, 0.4).rates.tolist()
    # the spool at the command's opening gives today's rates, and its own lag
    both = spooled.rates(spooled.state([1e5], 0.09, 0.01, [0.4]), 0.4).rates
    assert np.delete(both, 1).tolist() == today.rates(y, 0.4).rates.tolist()
    assert both[1] == 0.0


@pytest.mark.parametrize('build, name', [
    (lambda m: Plant(FlowValve(VALVE), Isometric(0.095), m, dead_volume=-1e-6),
     'dead_volume'),
    (lambda m: Plant(FlowValve(VALVE, 6e5, -1e-3), Isometric(0.095), m),
     'spool_time_constant'),
    (lambda m: plant_from_settings({'dead_volume': 1.0}), 'dead_volume'),
    (lambda m: plant_from_settings({'heat_exchange': 'three', 'charging_exponent': 0.5}),
     'charging_exponent'),
    (lambda m: Plant(FlowValve(VALVE), Isometric(0.095), m, discharging_exponent=1.5),
     'discharging_exponent'),
])
def test_a_part_out_of_its_range_is_refused_naming_it(prototype, build, name):
    with pytest.raises(ValueError, match=name):
        build(prototype)


# -- the dead volume -----------------------------------------------------------------

def test_the_dead_volume_adds_to_the_chambers_capacity_only(prototype):
    n, gas = 1.2, AIR_GAS_CONSTANT * 293.15
    plant = Plant(FlowValve(VALVE), HangingMass(2.0), prototype, dead_volume=DEAD)
    y = plant.state([1.5e5], 0.09, 0.02)
    rates = plant.rates(y, 0.3)
    point = muscle_point(prototype, 1.5e5, 0.09)
    flow = flow_valve_mass_flow(VALVE, 0.3, 7.01325e5, 1.5e5 + AMBIENT, AMBIENT)
    absolute = 1.5e5 + AMBIENT
    expected = n * (gas * flow - absolute * point.volume_per_length * 0.02) / (
        point.volume + DEAD + n * absolute * point.volume_per_pressure)
    assert rates.rates[0] == pytest.approx(expected, rel=1e-12)
    assert rates.mass_flows[0] == pytest.approx(flow, rel=1e-12)
    # the load's rate is the muscle's pull alone: the dead volume pulls nothing
    today = Plant(FlowValve(VALVE), HangingMass(2.0), prototype).rates(y, 0.3)
    assert rates.rates[1:].tolist() == today.rates[1:].tolist()
    assert abs(rates.rates[0]) < abs(today.rates[0])


@pytest.mark.parametrize('seed', range(3))
def test_a_fill_with_the_dead_volume_and_the_spool_keeps_its_air(prototype, seed):
    # isothermal: the drawn air is the gain of P (V + V_d) / (R T), across p* too
    rng = np.random.default_rng(3140 + seed)
    supply = float(rng.uniform(2.0e5, 4.0e5))
    length = float(rng.uniform(0.095, 0.1002))
    dead = float(rng.uniform(2e-6, 3e-5))
    plant = Plant(FlowValve(VALVE, supply, float(rng.uniform(1e-3, 1e-2))), Isometric(length),
                  prototype, exponent=1.0, dead_volume=dead)
    for method, limit in (('Radau', 1e-9), ('fixed', 1e-5)):
        keywords = STIFF if method == 'Radau' else {'method': method}
        trace = simulate(plant, step_profile(0.0, 0.6, 0.01), 0.4, plant.state([0.0]),
                         **keywords)
        if trace.ended is not Status.OK:
            # the fibres past their limit near the supply: the fill up to there
            assert trace.ended is Status.FIBRE_LIMIT and trace.time[-1] > 0.05, trace.message
        assert trace.pressure[-1, 0] > max(0.5 * supply, prototype.inflation_pressure)
        drawn = trace.air_used[-1] * 1.185e-3          # normal litres -> kg
        kept = (air(plant, trace, -1) - air(plant, trace, 0)) / drawn - 1.0
        assert abs(kept) <= limit, (method, kept)


@pytest.mark.parametrize('method', ['Radau', 'fixed'])
def test_with_every_part_on_the_load_comes_to_rest_where_the_statics_say(prototype, method):
    # a fill then a closed valve: 2 kg come to rest where the model holds them at the
    # pressure the chamber ends at, as they do without the parts
    load = HangingMass(2.0, damping=50.0)
    profile = step_profile(0.5, 0.0, 0.06)
    for dead, spool, exponents in ((0.0, 0.0, {}), (DEAD, SPOOL, EXPONENTS)):
        plant = Plant(FlowValve(VALVE, 6e5, spool), load, prototype, dead_volume=dead,
                      **exponents)
        trace = simulate(plant, profile, 1.0, plant.at_rest([0.0]), method=method)
        assert trace.ended is Status.OK, trace.message
        assert trace.pressure[-1, 0] > 3e4 and abs(trace.velocity[-1]) < 1e-6
        static = solve_length(prototype, trace.pressure[-1, 0], 2.0 * GRAVITY)
        assert trace.length[-1, 0] == pytest.approx(static.length, abs=1e-6)


# -- the spool -----------------------------------------------------------------------

@pytest.mark.parametrize('method', ['Radau', 'fixed'])
def test_the_spool_opens_with_its_first_order_lag(prototype, method):
    # a closed valve told to open half way: it passes (1 - exp(-t / tau_s)) / 2 of the
    # open valve's flow at the chamber's pressure, choked from the supply
    plant = Plant(FlowValve(VALVE, 6e5, SPOOL), Isometric(0.095), prototype)
    keywords = STIFF if method == 'Radau' else {'method': method}
    trace = simulate(plant, lambda t: 0.5, 0.03, plant.state([0.0]), **keywords)
    assert trace.ended is Status.OK, trace.message
    open_flow = np.array([flow_valve_mass_flow(VALVE, 1.0, 7.01325e5, p + AMBIENT, AMBIENT)
                          for p in trace.pressure[:, 0]])
    opening = trace.mass_flow[:, 0] / open_flow
    expected = 0.5 * (1.0 - np.exp(-trace.time / SPOOL))
    # the fixed step's truncation, (h / tau_s)^5 / 120 a step of h = 1 ms: 2.6e-6 seen
    assert np.max(np.abs(opening - expected)) < (1e-9 if method == 'Radau' else 1e-5)
    assert trace.command[0, 0] == 0.5 and opening[0] == 0.0


def test_the_fixed_step_follows_the_spool_through_its_turn(prototype):
    # filling, then told to vent: the opening crosses 0 at 20 ms + tau_s ln 2 between
    # samples (a seam: the flow turns from the supply's to the exhaust's)
    plant = Plant(FlowValve(VALVE, 6e5, SPOOL), HangingMass(2.0, 50.0), prototype,
                  dead_volume=DEAD)
    profile = step_profile(0.5, -0.5, 0.02)
    start = plant.at_rest([1e5])
    stiff = simulate(plant, profile, 0.1, start, **STIFF)
    fixed = simulate(plant, profile, 0.1, start, method='fixed')
    assert stiff.ended is fixed.ended is Status.OK, fixed.message
    turn = 0.02 + SPOOL * math.log(2.0)
    assert np.all(stiff.mass_flow[(stiff.time > 0.0) & (stiff.time < turn - 1e-3), 0] > 0)
    assert np.all(stiff.mass_flow[stiff.time > turn + 1e-3, 0] < 0.0)
    # (0.12 Pa and 1.8e-8 m seen)
    assert np.max(np.abs(fixed.pressure - stiff.pressure)) < 10.0
    assert np.max(np.abs(fixed.length - stiff.length)) < 1e-6


def test_the_jacobian_of_the_spool_and_the_dead_volume_is_the_rates_slopes(prototype):
    plant = Plant(FlowValve(VALVE, 6e5, SPOOL), HangingMass(2.0, 20.0), prototype,
                  dead_volume=DEAD)
    y = plant.state([1e5], 0.09, 0.01, [0.3])
    jac = plant.jacobian(y, (0.5,))
    for column in (1, 3):            # the opening and the velocity: the rates are linear
        h = 1e-6
        up, down = y.copy(), y.copy()
        up[column] += h
        down[column] -= h
        slope = (plant.rates(up, 0.5).rates - plant.rates(down, 0.5).rates) / (2 * h)
        # (the air drawn is no state the rates depend on: its row is left 0)
        assert jac[:4, column] == pytest.approx(slope[:4], rel=1e-6, abs=1e-9)
    assert jac[1, 1] == -1.0 / SPOOL


# -- the flow's own exponents, and the air mass a state --------------------------------

@pytest.mark.parametrize('command, way', [(0.3, 1.4), (-0.3, 1.0)])
def test_the_flow_brings_its_heat_by_its_ways_exponent(prototype, command, way):
    n, gas = 1.2, AIR_GAS_CONSTANT * 293.15
    plant = Plant(FlowValve(VALVE), HangingMass(2.0), prototype, dead_volume=DEAD,
                  **EXPONENTS)
    assert plant.tracks_air and plant.size == 5
    y = plant.state([1.5e5], 0.09, 0.02)
    rates = plant.rates(y, command)
    point = muscle_point(prototype, 1.5e5, 0.09)
    absolute = 1.5e5 + AMBIENT
    flow = flow_valve_mass_flow(VALVE, command, 7.01325e5, absolute, AMBIENT)
    expected = (way * gas * flow - n * absolute * point.volume_per_length * 0.02) / (
        point.volume + DEAD + n * absolute * point.volume_per_pressure)
    assert rates.rates[0] == pytest.approx(expected, rel=1e-12)
    assert rates.rates[plant.air_slice][0] == flow          # dm/dt = q, either way
    assert y[plant.air_slice][0] == pytest.approx(
        absolute * (point.volume + DEAD) / gas, rel=1e-12)


@pytest.mark.parametrize('method', ['Radau', 'fixed'])
def test_the_air_mass_keeps_the_balance_for_every_exponent(prototype, method):
    # a fill across p* charging at 1.4: the air drawn is the air mass gained, while
    # P (V + V_d) / (R T) overstates it (the air is warmer than the plant); isothermal,
    # the state is P (V + V_d) / (R T) itself
    keywords = STIFF if method == 'Radau' else {'method': method}
    limit = 1e-9 if method == 'Radau' else 1e-5
    for exponents, isothermal in ((EXPONENTS, False),
                                  ({'charging_exponent': 1.0, 'discharging_exponent': 1.0},
                                   True)):
        plant = Plant(FlowValve(VALVE, 3e5, SPOOL), Isometric(0.095), prototype,
                      exponent=1.0 if isothermal else 1.2, dead_volume=DEAD, **exponents)
        trace = simulate(plant, step_profile(0.0, 0.6, 0.01), 0.3, plant.state([0.0]),
                         **keywords)
        assert trace.ended is Status.OK, trace.message
        assert trace.pressure[-1, 0] > prototype.inflation_pressure
        drawn = np.sum(trace.air_used[-1]) * 1.185e-3          # normal litres -> kg
        gained = trace.air_mass[-1, 0] - trace.air_mass[0, 0]
        assert gained == pytest.approx(drawn, rel=1e-12)
        pv = np.array([air(plant, trace, row) for row in range(len(trace.time))])
        if isothermal:
            assert np.max(np.abs(pv / trace.air_mass[:, 0] - 1.0)) <= limit
        else:
            warmer = pv / trace.air_mass[:, 0]             # T_air / T
            assert warmer[0] == pytest.approx(1.0, rel=1e-12) and np.max(warmer) > 1.05


def test_a_closed_chamber_keeps_its_air_and_p_v_to_the_volumes_n(prototype):
    plant = Plant(FlowValve(VALVE), HangingMass(2.0, damping=5.0), prototype,
                  exponent=1.3, **EXPONENTS)
    rest = plant.at_rest([1e5])
    start = plant.state([1e5], rest[1] + 2e-3)
    trace = simulate(plant, lambda t: 0.0, 0.2, start, method='fixed')
    assert trace.ended is Status.OK, trace.message
    assert np.ptp(trace.length) > 1e-3               # it moved, and the volume with it
    volumes = np.array([muscle_point(prototype, p, l).volume
                        for p, l in zip(trace.pressure[:, 0], trace.length[:, 0])])
    invariant = (trace.pressure[:, 0] + AMBIENT) * volumes ** 1.3
    assert np.ptp(invariant) <= 1e-6 * invariant[0]
    assert np.ptp(trace.air_mass) == 0.0


def test_the_fixed_step_follows_a_regulator_that_fills_and_vents_back(prototype):
    # the rate has a kink where the regulator's flow turns (charging 1.4, discharging
    # 1.0): a seam both integrators stop at
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(2.0, 50.0), prototype,
                  dead_volume=DEAD, **EXPONENTS)
    profile = step_profile(3e5, 1e5, 0.05)
    start = plant.at_rest([1e5])
    stiff = simulate(plant, profile, 0.2, start, **STIFF)
    fixed = simulate(plant, profile, 0.2, start, method='fixed')
    assert stiff.ended is fixed.ended is Status.OK, fixed.message
    assert stiff.mass_flow[:, 0].min() < 0.0 < stiff.mass_flow[:, 0].max()
    assert np.max(np.abs(fixed.pressure - stiff.pressure)) < 10.0
    assert np.max(np.abs(fixed.length - stiff.length)) < 1e-6
    # as close as the pressures, 10 Pa of 2 bar absolute: 1.0e-5 seen, from the first ms
    assert np.max(np.abs(fixed.air_mass - stiff.air_mass)) < 5e-5 * stiff.air_mass[0, 0]


# -- the feed-forward knows them -------------------------------------------------------

PARTS = {'none': (0.0, 0.0, {}), 'dead volume': (DEAD, 0.0, {}), 'spool': (0.0, SPOOL, {}),
         'exponents': (0.0, 0.0, EXPONENTS), 'all three': (DEAD, SPOOL, EXPONENTS)}


def _tracking(plant, ff, method='fixed'):
    """The rms error [N] of the pull behind the feed-forward's target, no feedback."""
    trace = simulate(plant, table_profile(ff.time, ff.command), ff.time[-1],
                     ff.initial_state(plant), method=method)
    assert trace.ended is Status.OK, trace.message
    return float(np.sqrt(np.mean((trace.force[:, 0] - ff.force) ** 2)))


@pytest.fixture(scope='module')
def target():
    time = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    return time, 150.0 + 100.0 * np.sin(2.0 * np.pi * time)


@pytest.mark.parametrize('load, valve', [
    (Isometric(0.095), VALVE),
    # the default valve opens 0.999 of the way for this target on the spring without
    # the rig, and saturates with its dead volume (169 of 2001 samples): one twice its size
    (HangingMass(2.0, damping=50.0, spring_stiffness=2e4, spring_length=0.1),
     conductance(8e-9, 0.3, 0.5))], ids=['isometric', 'mass on a spring'])
def test_the_feed_forward_that_knows_the_rig_is_followed_on_it(prototype, target, load,
                                                               valve):
    time, force = target
    today = Plant(FlowValve(valve, 6e5), load, prototype)
    unaware = flow_feedforward(today, time, force)
    rms = np.sqrt(np.mean(force ** 2))
    seen = {}
    for name, (dead, spool, exponents) in PARTS.items():
        plant = Plant(FlowValve(valve, 6e5, spool), load, prototype, dead_volume=dead,
                      **exponents)
        ff = flow_feedforward(plant, time, force)
        assert np.all(np.isfinite(ff.command)) and not ff.saturated.any()
        aware = _tracking(plant, ff) / rms
        blind = _tracking(plant, unaware) / rms
        seen[name] = aware, blind
        assert aware <= 0.01, (name, seen)
        if name != 'none':
            assert blind > 10.0 * aware, (name, seen)      # the part matters
    print(f'\n{type(load).__name__} rms/rms(F), aware vs unaware:', json.dumps(
        {k: [f'{v:.2g}' for v in vs] for k, vs in seen.items()}))


def test_every_part_on_both_integrators_follow_the_feed_forward(prototype, target):
    time, force = target
    plant = Plant(FlowValve(VALVE, 6e5, SPOOL), Isometric(0.095), prototype,
                  dead_volume=DEAD, **EXPONENTS)
    ff = flow_feedforward(plant, time, force)
    # the command leads the opening (by up to 0.0039 of the valve here)
    assert ff.opening is not None and np.max(np.abs(ff.command - ff.opening)) > 1e-3
    rms = np.sqrt(np.mean(force ** 2))
    assert _tracking(plant, ff, 'Radau') <= 0.01 * rms


def test_the_feed_forwards_flow_is_the_balance_with_the_dead_volume(prototype, target):
    time, force = target
    plant = Plant(FlowValve(VALVE, 6e5, SPOOL), Isometric(0.095), prototype,
                  dead_volume=DEAD, **EXPONENTS)
    ff = flow_feedforward(plant, time, force)
    i = 700
    rates = plant.rates(plant.state([ff.pressure[i]], None, 0.0, [ff.opening[i]]),
                        [ff.command[i]])
    assert rates.mass_flows[0] == pytest.approx(ff.mass_flow[i], rel=1e-9)
    assert rates.rates[0] == pytest.approx(ff.pressure_rate[i], rel=1e-9)
    # the command leads the opening by the spool's lag: u = o + tau_s do/dt
    assert rates.rates[1] == pytest.approx(np.gradient(ff.opening, time)[i], rel=1e-3)


def test_the_joint_follows_the_feed_forward_that_knows_the_rig():
    joint = load_joint()
    time = np.arange(0.0, 1.0 + 5e-4, 1e-3)
    angle = 0.1 * np.sin(np.pi * time)
    errors = {}
    for name, (dead, spool, exponents) in (('none', PARTS['none']),
                                           ('all three', PARTS['all three'])):
        plant = Plant(FlowValve(VALVE, 6e5, spool), JointLoad(joint, 2e-4, 0.02, 0.5),
                      dead_volume=dead, **exponents)
        ff = joint_flow_feedforward(plant, time, angle, 20.0)
        assert np.all(ff.status == Status.OK)
        commands = np.column_stack([ff.flexor.command, ff.extensor.command])
        trace = simulate(plant, table_profile(time, commands), time[-1],
                         ff.initial_state(plant), method='fixed')
        assert trace.ended is Status.OK, trace.message
        torque = np.array([joint_forward(joint, a, p1, p2).torque
                           for a, (p1, p2) in zip(trace.position, trace.pressure)])
        assert np.sqrt(np.mean((torque - ff.torque) ** 2)) <= 0.01 * np.sqrt(np.mean(
            ff.torque ** 2))
        errors[name] = float(np.sqrt(np.mean((trace.position - angle) ** 2)))
        assert np.max(np.abs(trace.position - angle)) <= 1e-3 * 0.1
    print('\njoint angle rms [rad]:', errors)


# -- the settings: the file, the command line ----------------------------------------

def test_the_repositorys_plant_file_declares_the_parts_off(prototype):
    path = REPOSITORY / 'config' / 'plant.yaml'
    assert 'dead_volume: 0.0' in path.read_text() and 'spool_time_constant: 0.0' in (
        path.read_text())
    plant = load_plant(path)
    assert plant.dead_volume == 0.0 and not plant.spooled
    assert 'heat_exchange: one' in path.read_text() and not plant.tracks_air
    rig = plant_from_settings({'valve': 'flow', 'dead_volume': DEAD,
                               'spool_time_constant': SPOOL, 'heat_exchange': 'three'})
    assert rig.dead_volume == DEAD and rig.valve.spool_time_constant == SPOOL and rig.spooled
    assert rig.flow_exponents == (1.4, 1.0) and rig.exponent == 1.2 and rig.tracks_air
    # a regulator has no spool, and one exponent has no others: their settings unread
    regulated = plant_from_settings({'spool_time_constant': SPOOL, 'charging_exponent': 1.1})
    assert not regulated.spooled and not regulated.tracks_air


@pytest.mark.parametrize('parts', [
    # its spool opening, its volume larger (11.8 kPa against 14.6 kPa seen)
    [f'dead_volume={DEAD}', f'spool_time_constant={SPOOL}'],
    # the tube fills first
    ['tube_length=2.0', 'tube_bore=4e-3'],
], ids=['dead volume and spool', 'tube'])
def test_sfm_simulate_takes_the_parts_with_with(capsys, parts):
    runs = {}
    for extra in ([], [option for part in parts for option in ('--with', part)]):
        assert main(['simulate', '--plant', str(REPOSITORY / 'config' / 'plant.yaml'),
                     '--with', 'valve=flow', *extra, '--step', '0.5', '--at', '0',
                     '--duration', '0.05', '--json']) == 0
        table = json.loads(capsys.readouterr().out)
        runs[bool(extra)] = dict(zip(table['columns'], table['rows'][10]))
    # 10 ms in, the rig with its parts has less pressure than the valve alone
    assert 0.0 < runs[True]['pressure_Pa'] < 0.9 * runs[False]['pressure_Pa']
