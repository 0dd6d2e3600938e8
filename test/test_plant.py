"""The plant in time: air kept, rest where the statics say, the feed-forward followed."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from sfm_core import Status, solve_force, solve_length
from sfm_core.plant import kernel as plant_kernel
from sfm_core.plant.chamber import AIR_GAS_CONSTANT, muscle_point, taut_angle
from sfm_core.plant.feedforward import flow_feedforward, joint_flow_feedforward
from sfm_core.joint import joint_forward, load_joint
from sfm_core.plant import (GRAVITY, FlowValve, HangingMass, Isometric, JointLoad, LeftModel,
                            Plant, Regulator)
from sfm_core.plant.settings import initial_state, started_plant
from sfm_core.plant.simulation import (FixedStepper, ramp_profile, simulate, sine_profile,
                                       step_profile, table_profile)
from sfm_core.plant.valves import (conductance, flow_valve_command, flow_valve_mass_flow,
                                   mass_flow)

AMBIENT = 101325.0
VALVE = conductance(4e-9, 0.3, 0.5)           # a small proportional valve (MPYE-5-M5 size)
METHODS = ('Radau', 'fixed')


def air(plant, trace, row):
    """P V / (R T) of the chamber at a trace's sample [kg]."""
    point = muscle_point(plant.muscle, trace.pressure[row, 0], trace.length[row, 0])
    return (trace.pressure[row, 0] + AMBIENT) * point.volume / (
        AIR_GAS_CONSTANT * plant.temperature)


# -- the slack bridge and the chamber's slopes ----------------------------------------

@pytest.mark.parametrize('length', [0.085, 0.095, 0.0999])
def test_the_slack_bridge_meets_the_model_and_its_slope_is_its_own(prototype, length):
    p_star = prototype.inflation_pressure
    below = muscle_point(prototype, 0.5 * p_star, length)
    assert below.status is Status.SLACK and below.pull == 0.0
    assert below.volume == pytest.approx(math.pi * prototype.end_cap_radius ** 2 * length)
    # the bridge's far end: the barrel whose fibres of length l0 just tighten
    phi = taut_angle(prototype, length)
    assert length * phi / math.sin(phi) == pytest.approx(prototype.initial_length, rel=1e-14)
    pressures = np.linspace(0.5 * p_star, 3 * p_star + 4e4, 4001)
    volumes = np.array([muscle_point(prototype, p, length).volume for p in pressures])
    assert np.all(np.isfinite(volumes)) and np.all(np.diff(volumes) >= -1e-15)
    # continuous across the seams: no step larger than the curve's own slope allows
    steps = np.abs(np.diff(volumes))
    assert steps.max() < 0.01 * volumes.max()
    first = next(p for p in pressures if muscle_point(prototype, p, length).status
                 is not Status.SLACK)
    model = solve_force(prototype, first, length)
    assert model.status.has_equilibrium
    for p in (0.5 * (p_star + first), 0.99 * first):
        point = muscle_point(prototype, p, length)
        h = 1e-3
        slope = (muscle_point(prototype, p + h, length).volume
                 - muscle_point(prototype, p - h, length).volume) / (2 * h)
        assert point.volume_per_pressure == pytest.approx(slope, rel=1e-6)


def test_a_slack_muscle_shorter_than_its_fibres_half_circle_bridges_to_the_last_barrel():
    # r0 = ri (p* = 0) and soft fibres, at the declared ranges' edges: slack at every
    # pressure at 18 % of l0, where fibres of l0 are longer than the half circle's arc;
    # the taut angle does not exist there, and its Newton iteration went to phi = 0, a
    # barrel of infinite radius: a ZeroDivisionError
    from sfm_core import MuscleParameters
    from sfm_core.equilibrium import curve_point, state
    muscle = MuscleParameters(
        initial_length=0.5693419201541187, chamber_radius=0.00021931921708527794,
        end_cap_radius=0.00021931921708527794, wall_thickness=1.962612894050086e-07,
        rubber_youngs_modulus=79341339628.29727, fibre_count=3, fibre_youngs_modulus=1.0,
        fibre_area=4.808610546263543e-05, max_strain=115.16474204876523,
        max_fibre_strain=3.079909554414622)
    length = 0.101
    assert math.pi * length / 2 < muscle.initial_length
    assert taut_angle(muscle, length) == math.pi / 2
    last = state(muscle.constants, curve_point(muscle.constants, length, math.pi / 2,
                                               False).pressure, length, math.pi / 2)
    cylinder = math.pi * muscle.end_cap_radius ** 2 * length
    volumes = []
    for pressure in (1e-300, 1e3, 1e5, 3e5):
        point = muscle_point(muscle, pressure, length)
        assert point.status is Status.SLACK and point.pull == 0.0
        assert all(math.isfinite(v) for v in point[:6])
        assert cylinder <= point.volume <= last.volume
        volumes.append(point.volume)
    assert volumes == sorted(volumes)


# -- valves -----------------------------------------------------------------------------

@pytest.mark.parametrize('command', [-1.0, -0.37, -1e-3, 1e-3, 0.42, 1.0])
def test_the_flow_valve_command_is_the_inverse_of_its_flow(command):
    supply, chamber = 7e5, 3e5
    flow = flow_valve_mass_flow(VALVE, command, supply, chamber, AMBIENT)
    back = flow_valve_command(VALVE, flow, supply, chamber, AMBIENT)
    assert back.command == pytest.approx(command, rel=1e-12) and not back.saturated
    # more than the open valve gives: the command saturates, and says so
    more = flow_valve_command(VALVE, 2 * flow / abs(command), supply, chamber, AMBIENT)
    assert more.command == math.copysign(1.0, command) and more.saturated
    # a fill of a chamber above the supply cannot be given
    above = flow_valve_command(VALVE, abs(flow), chamber, supply, AMBIENT)
    assert above.command == 1.0 and above.saturated


def test_the_flow_is_laminar_within_a_thousandth_of_equal_pressures():
    upstream = 4e5
    at = mass_flow(VALVE, upstream, 0.999 * upstream)
    inside = [mass_flow(VALVE, upstream, r * upstream) for r in (0.9995, 0.99975)]
    assert inside[0] == pytest.approx(at / 2, rel=1e-12)
    assert inside[1] == pytest.approx(at / 4, rel=1e-12)
    assert mass_flow(VALVE, upstream, upstream) == 0.0


@pytest.mark.parametrize('build, name', [
    (lambda: FlowValve(conductance(-1e-9, 0.3)), 'sonic conductance'),
    (lambda: FlowValve(conductance(4e-9, 1.0)), 'critical pressure ratio'),
    (lambda: FlowValve(conductance(4e-9, -0.1)), 'critical pressure ratio'),
    (lambda: FlowValve(VALVE, supply_pressure=math.nan), 'supply_pressure'),
    (lambda: Regulator(VALVE, time_constant=0.0), 'time_constant'),
    (lambda: HangingMass(-2.0), 'mass'),
    (lambda: HangingMass(2.0, damping=-1.0), 'damping'),
    (lambda: Isometric(0.0), 'length'),
    (lambda: JointLoad(load_joint(), inertia=math.inf), 'inertia'),
])
def test_a_plant_out_of_its_ranges_is_refused_naming_the_value(build, name):
    with pytest.raises(ValueError, match=name):
        build()


def test_a_command_that_is_not_finite_is_refused(prototype):
    plant = Plant(FlowValve(VALVE), Isometric(0.095), prototype)
    with pytest.raises(ValueError, match='command 0 = nan'):
        simulate(plant, lambda t: math.nan, 0.01)
    with pytest.raises(ValueError, match='expected a finite number'):
        plant.rates(plant.state([1e5]), [math.inf])
    with pytest.raises(ValueError, match='values'):
        table_profile([0.0, 1.0], [0.0, math.nan])
    with pytest.raises(ValueError, match='method'):
        simulate(plant, lambda t: 0.0, 0.01, method='Euler')


# -- the chamber keeps its air ------------------------------------------------------------

@pytest.mark.parametrize('method, length, start, supply, limit', [
    # from 0 Pa through the slack bridge into the barrel; through the straight tube
    ('Radau', 0.095, 0.0, 6e5, 1e-6),
    ('Radau', 0.1002, 0.0, 2.5e5, 1e-6),
    # the fixed scheme keeps the air to its truncation error; it steps to each seam of
    # dV/dp and starts again beyond it (the tube that leaves its caps at p*, where a
    # step across lost 2e-4 at 1 ms): test_seams holds it to 1e-5 across them
    ('fixed', 0.1002, 2e4, 2.5e5, 1e-6),
    ('fixed', 0.095, 0.0, 6e5, 1e-5),
])
def test_an_isothermal_fill_keeps_the_air_that_came_in(prototype, method, length, start,
                                                       supply, limit):
    plant = Plant(FlowValve(VALVE, supply), Isometric(length), prototype, exponent=1.0)
    trace = simulate(plant, step_profile(0.0, 0.6, 0.01), 0.3, plant.state([start]),
                     method=method)
    assert trace.ended is Status.OK, trace.message
    assert trace.pressure[-1, 0] > 0.5 * supply
    assert Status.OK in set(trace.status[:, 0])
    drawn = trace.air_used[-1] * 1.185e-3          # normal litres -> kg
    kept = air(plant, trace, -1) - air(plant, trace, 0)
    assert kept == pytest.approx(drawn, rel=limit)


@pytest.mark.parametrize('method', METHODS)
def test_a_closed_chamber_on_a_moving_load_keeps_p_v_to_the_n(prototype, method):
    plant = Plant(FlowValve(VALVE), HangingMass(2.0, damping=5.0), prototype, exponent=1.3)
    rest = plant.at_rest([1e5])
    start = plant.state([1e5], rest[1] + 2e-3)        # released 2 mm below its rest
    trace = simulate(plant, lambda t: 0.0, 0.2, start, method=method)
    assert trace.ended is Status.OK, trace.message
    assert np.ptp(trace.length) > 1e-3               # it moved, and the volume with it
    volumes = np.array([muscle_point(prototype, p, l).volume
                        for p, l in zip(trace.pressure[:, 0], trace.length[:, 0])])
    invariant = (trace.pressure[:, 0] + AMBIENT) * volumes ** 1.3
    assert np.ptp(invariant) <= 1e-6 * invariant[0]
    assert trace.air_used[-1] == 0.0


# -- at rest where the statics say ---------------------------------------------------------

@pytest.mark.parametrize('method', METHODS)
def test_a_slow_ramp_with_a_hanging_mass_ends_at_the_static_length(prototype, method):
    load = HangingMass(2.0, damping=50.0)
    plant = Plant(Regulator(VALVE, 0.02), load, prototype)
    start = plant.at_rest([0.0])
    assert start[2] > prototype.initial_length          # hanging on the straight tube
    trace = simulate(plant, ramp_profile(0.0, 1.2e5, 0.1, 1.1), 2.0, start, method=method)
    assert trace.ended is Status.OK, trace.message
    assert trace.pressure[-1, 0] == pytest.approx(1.2e5, rel=1e-9)
    static = solve_length(prototype, trace.pressure[-1, 0], 2.0 * GRAVITY)
    assert trace.length[-1, 0] == pytest.approx(static.length, abs=1e-6)
    assert trace.force[-1, 0] == pytest.approx(2.0 * GRAVITY, rel=1e-6)


@pytest.mark.parametrize('method', METHODS)
def test_the_joint_at_rest_under_a_load_torque_ends_where_its_torque_balances(method):
    joint = load_joint()
    plant = Plant(Regulator(VALVE, 0.02), JointLoad(joint, 2e-4, 0.02, 1.0))
    pressures = (2e5, 1.5e5)
    trace = simulate(plant, lambda t: pressures, 0.6, plant.state(pressures, 0.0),
                     method=method)
    assert trace.ended is Status.OK, trace.message
    balanced = brentq(lambda a: joint_forward(joint, a, *pressures).torque + 1.0,
                      joint.min_angle, joint.max_angle, xtol=1e-15)
    assert trace.position[-1] == pytest.approx(balanced, abs=1e-6)


@pytest.mark.parametrize('method', METHODS)
def test_a_start_beyond_the_model_is_refused_naming_it(prototype, method):
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), prototype)
    with pytest.raises(ValueError, match='initial: a state beyond the model, chamber 0: '
                                         'fibre_limit'):
        simulate(plant, lambda t: 1e5, 0.01, plant.state([5e6]), method=method)


@pytest.mark.parametrize('method', METHODS)
def test_a_chamber_too_small_for_its_rates_ends_the_run_saying_so(prototype, method):
    # 1e-310 m: a volume of 1.5e-314 m^3, whose slopes overflow; the Jacobian's
    # eigenvalues (a LinAlgError) and scipy's step had no finite number to take
    plant = Plant(Regulator(VALVE, 0.02), Isometric(1e-310), prototype)
    with np.errstate(all='ignore'):
        trace = simulate(plant, step_profile(0.0, 1e5, 0.0), 0.01, method=method)
    assert trace.ended is Status.INVALID_INPUT and 'chamber 0' in trace.message
    assert np.all(np.isfinite(trace.pressure))


def test_a_state_past_the_model_ends_the_run_saying_why(prototype):
    # 2 kg is too light for 3 bar: the wall wraps past a half circle before it holds it
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(2.0, damping=50.0), prototype)
    trace = simulate(plant, ramp_profile(0.0, 3e5, 0.1, 1.1), 2.0, method='fixed')
    assert trace.ended is Status.NO_EQUILIBRIUM and 'chamber 0' in trace.message
    assert trace.time[-1] < 2.0 and np.all(np.isfinite(trace.pressure))
    assert np.all(np.isfinite(trace.force))


# -- the feed-forward, followed with no feedback ------------------------------------------

FEED_LOADS = [Isometric(0.095), HangingMass(2.0, damping=50.0, spring_stiffness=2e4,
                                            spring_length=0.1)]


@pytest.fixture(scope='module')
def feed(prototype):
    time = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    force = 150.0 + 100.0 * np.sin(2.0 * np.pi * time)
    runs = {}
    for load in FEED_LOADS:
        plant = Plant(FlowValve(VALVE, 6e5), load, prototype)
        runs[type(load).__name__] = plant, flow_feedforward(plant, time, force)
    return runs


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('load', ['Isometric', 'HangingMass'])
def test_the_plant_follows_the_feed_forward_within_one_percent(feed, load, method):
    plant, ff = feed[load]
    assert np.all(np.isfinite(ff.command)) and not ff.saturated.any()
    assert ff.command.min() < 0.0 < ff.command.max()          # it fills and it vents
    trace = simulate(plant, table_profile(ff.time, ff.command), ff.time[-1],
                     ff.initial_state(plant), method=method)
    assert trace.ended is Status.OK, trace.message
    error = trace.force[:, 0] - ff.force
    assert np.sqrt(np.mean(error ** 2)) <= 0.01 * np.sqrt(np.mean(ff.force ** 2))
    if load == 'HangingMass':
        assert np.ptp(trace.length) > 5e-3                      # the load moved


def test_the_feed_forward_flow_is_the_chambers_balance(feed):
    plant, ff = feed['HangingMass']
    i = 700
    rates = plant.rates(plant.state([ff.pressure[i]], ff.length[i], ff.length_rate[i]),
                        [ff.command[i]])
    assert rates.mass_flows[0] == pytest.approx(ff.mass_flow[i], rel=1e-9)
    assert rates.rates[0] == pytest.approx(ff.pressure_rate[i], rel=1e-9)


def test_a_target_past_the_valve_saturates_and_says_where(prototype):
    plant = Plant(FlowValve(VALVE, 6e5), Isometric(0.095), prototype)
    time = np.linspace(0.0, 0.1, 101)
    ff = flow_feedforward(plant, time, 150.0 + 2e3 * time)       # 200 N in 0.1 s: fine
    assert not ff.saturated.any()
    fast = flow_feedforward(plant, time, 150.0 + 2e5 * time * (time < 0.002))
    assert fast.saturated.any() and set(np.abs(fast.command[fast.saturated])) == {1.0}
    far = flow_feedforward(plant, time, np.full(101, 1e5))       # beyond the supply
    assert np.all(far.status == Status.UNREACHABLE) and np.all(np.isnan(far.command))


def test_halving_the_fixed_step_changes_the_results_by_under_1e_4(feed):
    for plant, ff in feed.values():
        profile = table_profile(ff.time, ff.command)
        runs = [simulate(plant, profile, ff.time[-1], ff.initial_state(plant),
                         method='fixed', step=step) for step in (1e-3, 5e-4)]
        for name in ('pressure', 'force', 'length'):
            a, b = (getattr(run, name) for run in runs)
            assert np.max(np.abs(a - b)) <= 1e-4 * np.max(np.abs(a)), name


def test_a_light_load_on_the_fibres_is_stepped_within_its_stable_step(prototype):
    # 50 g rings on the straight tube's fibres faster than one 1 ms step can follow
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(0.05), prototype)
    start = plant.at_rest([0.0])
    assert plant.step_limit(start, 0.0) < 0.6e-3
    profile = step_profile(0.0, 1e5, 0.05)
    stiff = simulate(plant, profile, 0.5, start, rtol=1e-10)
    stepped = simulate(plant, profile, 0.5, start, method='fixed')
    one_step = simulate(plant, profile, 0.5, start, method='fixed', step=1e-3)
    assert stiff.ended is stepped.ended is Status.OK, stepped.message
    assert np.max(np.abs(stepped.length - stiff.length)) < 1e-6       # 3.1e-8 m seen
    # one unstable step a millisecond until the barrel's seam, where the fibres let go:
    # 7.6 um off (18 mm where the seam was not located, the stiff tube stepped across)
    n = len(one_step.time)
    assert np.max(np.abs(one_step.length - stiff.length[:n])) > 1e-6     # what it fixes


def test_a_regulator_faster_than_the_step_is_followed_within_its_range(prototype):
    # tau = 0.5 ms at 1 kHz: one Runge-Kutta step is stable (z = 1.95), but its last
    # stage overshot the set-point by 280 kPa, below 0 Pa absolute, and the state was NaN
    plant = Plant(Regulator(VALVE, 5.12e-4), Isometric(0.095), prototype, exponent=1.0)
    state = np.array([28425.3, 458265.3, 0.095, 0.0, 6.18e-5])
    stepper = FixedStepper(plant, 1e-3)
    for _ in range(20):
        state, _ = stepper.advance(state, (153041.4,), 0.0)
        assert np.all(np.isfinite(state)) and state[1] >= 153041.4 - 1e-6
    assert stepper.steps >= 2
    assert state[1] == pytest.approx(153041.4, rel=1e-6)


def draw_setting(rng, setting):
    """A value of a plant setting within its declared range.

    Its ends, its default, or log-uniform between (uniform where the range holds 0).
    """
    if setting.choices:
        return str(rng.choice(setting.choices))
    low, high = setting.minimum, setting.maximum
    pick = rng.random()
    if pick < 0.15:
        return low
    if pick < 0.3:
        return high
    if pick < 0.6:
        return setting.default
    if low > 0.0:
        return float(np.exp(rng.uniform(np.log(low), np.log(high))))
    return float(rng.uniform(low, min(high, 10.0 * abs(setting.default) + 1.0)))


@pytest.mark.parametrize('seed', range(2))
def test_the_plant_node_stepping_random_settings_and_commands_stays_finite(seed):
    # what the plant node does, over its declared ranges: a start it cannot step is
    # refused (ValueError), a state beyond the model ends the run (LeftModel), and every
    # state it would publish is finite; once, a Runge-Kutta stage took a regulator's
    # output below 0 Pa absolute, and its flow made the next state NaN
    from sfm_core.parameter_file import PLANT_NODE_SETTINGS
    rng = np.random.default_rng(4100 + seed)
    fixed = {'muscle_file', 'joint_file', 'joint_name', 'pressure_reference',
             'input_timeout'}
    outcomes = {'refused': 0, 'ran': 0, 'left': 0}
    # until each outcome is seen 3 times (at most 200 draws): how many draws that takes
    # moves with the random stream, which each setting added to the schema shifts
    for _ in range(200):
        if min(outcomes.values()) >= 3:
            break
        values = {s.name: draw_setting(rng, s) for s in PLANT_NODE_SETTINGS
                  if s.name not in fixed and rng.random() < 0.5}
        # at 100 Hz and more: a slower rate is the same steps, more of them a message
        values['publish_rate'] = max(values.get('publish_rate', 1000.0), 100.0)
        try:
            plant = started_plant(values)
        except ValueError:
            outcomes['refused'] += 1
            continue
        state, commands = initial_state(plant, values)
        stepper = FixedStepper(plant, 1.0 / values['publish_rate'])
        low, high = plant.valve.command_range()
        try:
            for interval in range(30):
                if interval % 10 == 0:
                    commands = [float(rng.uniform(low, high)) for _ in commands]
                state, _ = stepper.advance(state, tuple(commands), 0.0)
                assert np.all(np.isfinite(state)), (values, commands, state)
            outcomes['ran'] += 1
        except LeftModel:
            outcomes['left'] += 1
    assert min(outcomes.values()) >= 3, outcomes


def test_the_plain_and_the_mypyc_plant_kernel_agree():
    # the same source as plain Python, whatever Python imported: over the node's
    # declared settings, states about its start and commands across the valve's range
    from sfm_core.parameter_file import PLANT_NODE_SETTINGS
    source = Path(plant_kernel.__file__).with_name('kernel.py')
    spec = importlib.util.spec_from_file_location('sfm_core.plant._plain_kernel', source)
    plain = importlib.util.module_from_spec(spec)
    plain.__package__ = 'sfm_core.plant'
    spec.loader.exec_module(plain)
    rng = np.random.default_rng(4300)
    fixed = {'muscle_file', 'joint_file', 'joint_name', 'pressure_reference',
             'input_timeout'}
    compared = failed = 0
    for _ in range(80):
        values = {s.name: draw_setting(rng, s) for s in PLANT_NODE_SETTINGS
                  if s.name not in fixed and rng.random() < 0.5}
        try:
            plant = started_plant(values)
        except ValueError:
            continue
        state, _ = initial_state(plant, values)
        low, high = plant.valve.command_range()
        for _ in range(10):
            y = (state * rng.uniform(0.9, 1.1, state.size)).tolist()
            y[:plant.chambers] = rng.uniform(0.0, 6e5, plant.chambers).tolist()
            commands = rng.uniform(low, high, plant.chambers).tolist()
            outputs = []
            for module in (plain, plant_kernel):
                points = []
                angles = [math.nan] * plant.chambers
                dy, chamber, status = module.plant_rates(plant._spec, y, commands, angles,
                                                         points)
                stepped = module.rk4_steps(plant._spec, y, [], [commands] * 5, 1e-4, angles)
                outputs.append((chamber, status, dy, points, stepped))
            (chamber, status, dy, points, stepped), other = outputs
            assert (chamber, status, stepped[1:]) == (other[0], other[1], other[4][1:])
            failed += chamber >= 0
            if chamber < 0:
                np.testing.assert_allclose(other[2], dy, rtol=1e-12, atol=1e-300)
                np.testing.assert_allclose(other[3], points, rtol=1e-12, atol=1e-300)
            if stepped[1] < 0:
                np.testing.assert_allclose(other[4][0], stepped[0], rtol=1e-12, atol=1e-300)
            compared += 1
    assert compared > 200 and 0 < failed < compared


def test_the_warm_started_steps_follow_the_full_searchs(prototype):
    # the stepper starts each solve from the last angle; plain steps search afresh:
    # 2 kg lifted off the straight tube onto the barrel and back, the same run to 1e-9
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(2.0, 20.0), prototype)
    profile = step_profile(0.0, 2e5, 0.02)
    warm = cold = plant.at_rest([0.0])
    angles = [math.nan]
    branches = set()
    for index in range(150):
        time = 1e-3 * index
        command = (0.0,) if 40 <= index < 60 or index >= 100 else profile
        warm, start = plant.advance(warm, command, time, 5e-4, steps=2, angles=angles)
        cold = plant.advance(cold, command, time, 5e-4, steps=2)[0]
        # the straight tube, or the barrel with the angle the next solve starts from
        branches.add((start.points[0].volume_per_pressure == 0.0, angles[0] > 0.0))
        np.testing.assert_allclose(warm, cold, rtol=1e-9, atol=1e-12)
    assert {(True, False), (False, True)} <= branches


@pytest.mark.parametrize('keywords', [{'steps': 0}, {'steps': 1.5}, {'angles': [0.1, 0.2]},
                                      {'angles': (math.nan,)}])
def test_steps_and_warm_angles_out_of_their_form_are_refused(prototype, keywords):
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), prototype)
    with pytest.raises(ValueError, match=next(iter(keywords))):
        plant.advance(plant.at_rest([1e5]), (1e5,), 0.0, 1e-3, **keywords)


@pytest.mark.parametrize('case', ['mass on the barrel', 'mass on the straight tube',
                                  'joint', 'flow valve, isometric'])
def test_the_jacobian_is_the_rates_slopes(prototype, case):
    # exact in the load's rows and in the columns the rates are linear in (the
    # velocity, a regulator's output); the pressures' own slopes are first order only
    regulator = Regulator(VALVE, 0.02)
    if case == 'joint':
        plant = Plant(regulator, JointLoad(load_joint(), 2e-4, 0.02, 1.0))
        y = plant.state([1.5e5, 2.5e5], 0.1, 0.3)
        commands = (2e5, 2e5)
    elif case == 'flow valve, isometric':
        plant = Plant(FlowValve(VALVE), Isometric(0.095), prototype)
        y, commands = plant.state([2e5]), (0.4,)
    else:
        plant = Plant(regulator, HangingMass(2.0, 20.0, 300.0, 0.05), prototype)
        pressure = 1e5 if case == 'mass on the barrel' else 0.0
        y = plant.at_rest([pressure])
        y[plant._layout[1]] = pressure + 1e4      # the regulator's output on its way up
        y[plant._layout[3]] = 0.01
        commands = (pressure + 2e4,)
    jac = plant.jacobian(y, commands)
    differences = np.empty_like(jac)
    for column in range(len(y)):
        h = 1e-7 * max(abs(y[column]), 1e-3 if column >= plant.chambers else 1e3)
        up, down = y.copy(), y.copy()
        up[column] += h
        down[column] -= h
        differences[:, column] = (plant.rates(up, commands).rates
                                  - plant.rates(down, commands).rates) / (2 * h)
    _, regulated, x_index, v_index, _ = plant._layout
    exact = [(v_index, column) for column in range(len(y))]
    exact += [(row, v_index) for row in range(plant.chambers)] + [(x_index, v_index)]
    exact += [(i, regulated.start + i) for i in range(plant.chambers) if plant.regulated]
    for row, column in exact:
        scale = np.max(np.abs(differences[row])) + 1e-300
        assert jac[row, column] == pytest.approx(differences[row, column], rel=1e-5,
                                                 abs=1e-7 * scale), (row, column)
    # the pressures move the load, except where it is held
    moving = not isinstance(plant.load, Isometric)
    assert bool(np.all(jac[v_index, :plant.chambers] != 0.0)) is moving


def test_a_load_too_light_for_the_fixed_step_ends_the_run_saying_so(prototype):
    plant = Plant(Regulator(VALVE, 0.02), HangingMass(1e-6), prototype)
    trace = simulate(plant, step_profile(0.0, 1e5, 0.0), 0.1, method='fixed')
    assert trace.ended is Status.NOT_CONVERGED and len(trace.time) == 1
    assert 'stable' in trace.message and 'Radau' in trace.message
    # a slow output rate is many steps to a sample, not a refusal
    slow = simulate(Plant(Regulator(VALVE, 0.02), HangingMass(2.0), prototype),
                    step_profile(0.0, 1e5, 0.0), 1.0, rate=5.0, method='fixed')
    assert slow.ended is Status.OK and len(slow.time) == 6


def test_a_regulator_step_brings_the_chamber_to_its_set_point(prototype):
    plant = Plant(Regulator(VALVE, 0.02), Isometric(0.095), prototype)
    trace = simulate(plant, step_profile(0.0, 3e5, 0.0), 0.5, method='fixed')
    assert trace.pressure[-1, 0] == pytest.approx(3e5, rel=1e-6)
    assert trace.force[-1, 0] == pytest.approx(solve_force(prototype, 3e5, 0.095).force,
                                               rel=1e-6)
    assert np.all(np.diff(trace.pressure[:, 0]) >= -1e-6)     # a fill does not overshoot
    sine = simulate(plant, sine_profile(2e5, 5e4, 2.0), 0.2, plant.state([2e5]),
                    method='fixed')
    assert sine.ended is Status.OK and np.ptp(sine.pressure) > 1e4


@pytest.mark.parametrize('method', METHODS)
def test_the_joint_follows_its_flow_valves_feed_forward(method):
    # an angle trajectory at a stiffness, against a load torque: both valves' commands
    # from the joint inverse, and the joint moves through it with no feedback
    joint = load_joint()
    plant = Plant(FlowValve(VALVE, 6e5), JointLoad(joint, 2e-4, 0.02, 0.5))
    time = np.arange(0.0, 1.0 + 5e-4, 1e-3)
    angle = 0.1 * np.sin(np.pi * time)
    ff = joint_flow_feedforward(plant, time, angle, 20.0)
    assert np.all(ff.status == Status.OK)
    for muscle in (ff.flexor, ff.extensor):
        assert not muscle.saturated.any() and muscle.command.min() < 0 < muscle.command.max()
    commands = np.column_stack([ff.flexor.command, ff.extensor.command])
    trace = simulate(plant, table_profile(time, commands), time[-1], ff.initial_state(plant),
                     method=method)
    assert trace.ended is Status.OK, trace.message
    torque = np.array([joint_forward(joint, a, p1, p2).torque
                       for a, (p1, p2) in zip(trace.position, trace.pressure)])
    assert np.sqrt(np.mean((torque - ff.torque) ** 2)) <= 0.01 * np.sqrt(np.mean(
        ff.torque ** 2))
    assert np.max(np.abs(trace.position - angle)) <= 1e-3 * 0.1


def test_held_takes_every_form_of_commands_alike_and_refuses_a_wrong_count():
    # a list of Python floats takes a short way past numpy: the same answers, the same
    # refusals as an array, numpy floats or one number for every chamber
    plant = Plant(Regulator(VALVE, 0.02), JointLoad(load_joint(), 2e-4, 0.02, 1.0))
    top = plant.held(1e9)[0]
    for commands in ([2e5, 7e9], (2e5, 7e9), np.array([2e5, 7e9]),
                     [np.float64(2e5), np.float64(7e9)], [[2e5], [7e9]]):
        assert plant.held(commands) == (2e5, top)
    assert plant.held([-1.0]) == plant.held(-1.0) == plant.held(np.array([-1.0])) \
        == (plant.held(-1e9)[0],) * 2
    for wrong in ([], [1e5, 1e5, 1e5], (1e5,) * 3, np.zeros(0)):
        with pytest.raises(ValueError, match=f'commands: expected 2, got {len(wrong)}'):
            plant.held(wrong)
    for bad in ([math.nan, 1e5], (1e5, math.inf)):
        with pytest.raises(ValueError, match='expected a finite number'):
            plant.held(bad)
    for bad in (None, 'open', [None, 1e5], ['1 bar', 1e5]):
        with pytest.raises(ValueError) as error:
            plant.held(bad)
        assert str(error.value) == (f'commands = {bad!r}: expected numbers, one per chamber '
                                    'or one for all')
