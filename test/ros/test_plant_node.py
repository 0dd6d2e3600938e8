"""The plant node: a simulated muscle whose sensor messages the muscle node serves."""

import math
import subprocess

import numpy as np
import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from scipy.optimize import brentq
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_core import load_parameters, solve_force, solve_pressure
from sfm_core.plant.feedforward import valve_command_at
from sfm_core.joint import joint_forward, load_joint
from sfm_core.plant import FlowValve, Isometric, Plant
from sfm_core.plant.settings import initial_state, started_plant
from sfm_core.plant.simulation import simulate, step_profile
from sfm_core.plant.valves import conductance
from sfm_muscle.msg import ForceTarget, MuscleState
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, NodeProcess

PLANT = [str(EXECUTABLE.with_name('plant_node'))]
PLANT_FILE = CONFIG.with_name('plant.yaml')


@pytest.fixture(scope='module')
def plant_node(ros_context):
    """The plant in /plant: the prototype on a regulator, held at 95 mm."""
    node = NodeProcess('/plant', params_file=PLANT_FILE, command=PLANT)
    yield node
    code, output = node.stop()
    assert code == 0, f'plant_node exited with {code}:\n{output}'


def latest(box):
    return box[-1] if box else None


def test_it_streams_the_rigs_sensors_at_rest(plant_node, probe):
    pressures = probe.collect(FluidPressure, '/plant/pressure')
    lengths = probe.collect(Float64, '/plant/length')
    probe.wait_for(lambda: len(pressures) >= 200 and len(lengths) >= 200, 'sensor messages')
    assert all(m.fluid_pressure == AMBIENT for m in pressures)    # absolute, at rest: 0 Pa
    assert all(m.data == 0.095 for m in lengths)
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in pressures]
    assert all(b >= a for a, b in zip(stamps, stamps[1:])) and stamps[0] > 0


def test_a_pressure_command_fills_the_chamber_to_it(plant_node, probe):
    pressures = probe.collect(FluidPressure, '/plant/pressure')
    command = probe.connected(probe.create_publisher(FluidPressure, '/plant/pressure_command',
                                                     10), 'the plant subscribed')
    probe.wait_for(lambda: pressures and abs(pressures[-1].fluid_pressure - AMBIENT - 2e5)
                   < 1e-3, 'the chamber at 2 bar',
                   again=lambda: command.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5)))
    # a command that is not finite, or below ambient, is refused: the last one holds
    for bad in (math.nan, math.inf, -5.0):
        command.publish(FluidPressure(fluid_pressure=bad))
    probe.settle(0.3)
    assert all(math.isfinite(m.fluid_pressure) for m in pressures)
    assert abs(pressures[-1].fluid_pressure - AMBIENT - 2e5) < 1e-3


def test_it_refuses_a_bad_parameter_naming_it(plant_node, probe):
    for name, value, reason in (('mass', -2.0, 'mass = -2.0'),
                                ('valve_conductance', 0.0, 'valve_conductance'),
                                ('valve_critical_ratio', 1.0, 'valve_critical_ratio'),
                                ('polytropic_exponent', math.nan, 'polytropic_exponent'),
                                # beyond the model at rest: 5 bar at 95 mm
                                ('initial_pressure', 5e6, 'at the start')):
        request = SetParameters.Request(parameters=[Parameter(
            name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                            double_value=value))])
        result = probe.call(SetParameters, '/plant/plant_node/set_parameters', request)
        assert not result.results[0].successful, name
        assert reason in result.results[0].reason or 'range' in result.results[0].reason, (
            name, result.results[0].reason)


@pytest.mark.parametrize('argument, reason', [
    ('mass:=-2.0', 'mass'), ('valve_conductance:=0.0', 'valve_conductance'),
    ('valve_critical_ratio:=1.0', 'valve_critical_ratio'), ('valve:=pneumatic', 'valve'),
    ('muscle_file:=/no/such.yaml', 'does not exist'),
    ('tube_length:=-1.0', 'tube_length'), ('tube_bore:=0.0', 'tube_bore'),
    # 1 mg hanging on the fibres: no fixed step at 1 kHz follows it
    ('load:=mass mass:=1e-6', 'to stay stable')])
def test_it_refuses_to_start_with_a_bad_parameter_in_one_line(ros_context, argument,
                                                              reason):
    arguments = [word for setting in argument.split() for word in ('-p', setting)]
    node = NodeProcess('/bad_plant', *arguments, params_file=PLANT_FILE, command=PLANT)
    try:
        code = node.process.wait(timeout=30)
        output = node.process.stdout.read()
    except subprocess.TimeoutExpired:          # it started: stop it, and fail below
        code, output = node.stop()
    assert code == 2, output
    fatal = [line for line in output.splitlines() if 'FATAL' in line]
    assert len(fatal) == 1 and reason in fatal[0] and 'Traceback' not in output, output


def test_the_muscle_node_serves_the_simulated_muscle(ros_context, probe):
    # the loop of scripts/run: a force target, its pressure command, the plant's fill,
    # and the force the muscle node publishes for the plant's pressure and length
    plant = NodeProcess('/loop', params_file=PLANT_FILE, command=PLANT)
    muscle = NodeProcess('/loop')
    try:
        forces = probe.collect(Float64, '/loop/force')
        probe.wait_for(lambda: len(forces) > 10, 'forces of the simulated muscle')
        target = probe.connected(probe.create_publisher(Float64, '/loop/force_target', 10),
                                 'the muscle node subscribed')
        probe.wait_for(lambda: abs(forces[-1].data - 150.0) < 1e-6 * 150.0,
                       'the simulated muscle at 150 N',
                       again=lambda: target.publish(Float64(data=150.0)))
        pressures = probe.collect(FluidPressure, '/loop/pressure')
        probe.wait_for(lambda: pressures, 'the plant\'s pressure')
        gauge = pressures[-1].fluid_pressure - AMBIENT
        assert solve_force(load_parameters(), gauge, 0.095).force == pytest.approx(
            150.0, rel=1e-6)
    finally:
        results = [plant.stop(), muscle.stop()]
    assert all(code == 0 for code, _ in results), results


def test_a_flow_valve_command_for_each_stamped_target(ros_context, probe):
    # the muscle node with a flow valve: each stamped target's command from its rate
    # since the last one, at the latest length, as the core's feed-forward computes it
    node = NodeProcess('/flow', '-p', 'valve:=flow', '-p', 'valve_conductance:=5e-9')
    try:
        commands = probe.collect(Float64, '/flow/valve_command')
        length = probe.connected(probe.create_publisher(Float64, '/flow/length', 10),
                                 'the node subscribed to length')
        target = probe.connected(probe.create_publisher(ForceTarget, '/flow/force_trajectory',
                                                        10), 'the node subscribed')
        probe.wait_for(lambda: probe.count_publishers('/flow/force') > 0, 'the node')
        pressure = probe.create_publisher(FluidPressure, '/flow/pressure', 10)
        states = probe.collect(MuscleState, '/flow/state')

        def sensors():
            length.publish(Float64(data=0.095))
            pressure.publish(FluidPressure(fluid_pressure=AMBIENT + 7e4))
        probe.wait_for(lambda: states, 'the length taken', again=sensors)
        first = ForceTarget(force=150.0)
        first.header.stamp.sec = 100
        probe.wait_for(lambda: commands, 'a first command', again=lambda: target.publish(first))
        assert commands[-1].data == 0.0                      # no rate yet: hold
        second = ForceTarget(force=160.0)
        second.header.stamp.sec, second.header.stamp.nanosec = 100, 10_000_000   # +10 ms
        count = len(commands)
        target.publish(second)
        probe.wait_for(lambda: len(commands) > count, 'the second command')
    finally:
        code, output = node.stop()
    assert code == 0, output
    muscle = load_parameters()
    plant = Plant(FlowValve(conductance(5e-9, 0.3, 0.5), 6e5), Isometric(0.095), muscle)
    low, high = (solve_pressure(muscle, f, 0.095).pressure for f in (150.0, 160.0))
    _, expected = valve_command_at(plant, high, (high - low) / 0.01, 0.095)
    assert 0.0 < commands[-1].data == pytest.approx(expected.command, rel=1e-9)


def test_a_simulated_joint_rests_where_its_torque_balances_the_load(ros_context, probe):
    # load: joint: two chambers under flexor/ and extensor/, the angle on joint_states
    node = NodeProcess('/sim_joint', '-p', 'load:=joint', '-p', 'load_torque:=1.0',
                       '-p', 'joint_name:=elbow', params_file=PLANT_FILE, command=PLANT)
    try:
        states = probe.collect(JointState, '/sim_joint/joint_states')
        flexor = probe.collect(FluidPressure, '/sim_joint/flexor/pressure')
        commands = [probe.connected(probe.create_publisher(
            FluidPressure, f'/sim_joint/{m}/pressure_command', 10), f'{m} commands')
            for m in ('flexor', 'extensor')]
        pressures = (2e5, 1.5e5)
        joint = load_joint()
        balanced = brentq(lambda a: joint_forward(joint, a, *pressures).torque + 1.0,
                          joint.min_angle, joint.max_angle, xtol=1e-15)

        def command():
            for publisher, gauge in zip(commands, pressures):
                publisher.publish(FluidPressure(fluid_pressure=AMBIENT + gauge))
        # at rest, and the flexor's chamber at its command (its own stream, read as it
        # comes: under load it lagged the joint's by a few Pa of the fill)
        probe.wait_for(lambda: states and abs(states[-1].position[0] - balanced) < 1e-6
                       and abs(states[-1].velocity[0]) < 1e-4 and flexor
                       and abs(flexor[-1].fluid_pressure - AMBIENT - 2e5) < 1.0,
                       'the joint at rest, the flexor at 2 bar', again=command, timeout=30.0)
        assert states[-1].name == ['elbow']
        assert all(math.isfinite(s.position[0]) for s in states)
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'two in a joint' in output


def sample_by_sample(lengths, reference):
    """Match each published length to the next sample of ``reference`` within 1e-6 m.

    At most 50 samples on (a lost message skips samples); a length with no such sample
    fails the test, but where fewer than 50 are left: messages lost there can carry the
    stream past the reference's end. Returns (the last matched index, how many messages
    matched past 0).
    """
    index, matched = 0, 0
    for message in lengths:
        ahead = np.flatnonzero(np.abs(reference[index:index + 50] - message.data) < 1e-6)
        if not ahead.size and index + 50 >= len(reference):
            break
        assert ahead.size, (matched, index, message.data, reference[index:index + 3])
        index += int(ahead[0])
        matched += index > 0
        if index >= len(reference) - 1:
            break
    return index, matched


def test_a_light_load_lifted_off_its_fibres_follows_the_stiff_solution(ros_context, probe):
    # 50 g at rest on the straight tube's fibres (a stable step of 0.48 ms), lifted onto
    # the barrel by a 1 bar step: the lengths the node publishes, sample by sample, are
    # Radau's (rtol 1e-10) of the same start and command to 1e-6 m. The node holds the
    # command from the tick it came, as a step there; a lost message skips a sample.
    settings = {'load': 'mass', 'mass': 0.05, 'damping': 0.0}
    plant = started_plant(settings)
    start, _ = initial_state(plant, settings)
    stiff = simulate(plant, step_profile(0.0, 1e5, 0.0), 0.4, start, rtol=1e-10)
    assert np.ptp(stiff.length) > 1e-3
    arguments = [part for name, value in settings.items()
                 for part in ('-p', f'{name}:={value}')]
    node = NodeProcess('/light', *arguments, params_file=PLANT_FILE, command=PLANT)
    try:
        lengths = probe.collect(Float64, '/light/length', qos=1000)
        probe.wait_for(lambda: len(lengths) > 10, 'lengths at rest')
        command = probe.connected(probe.create_publisher(
            FluidPressure, '/light/pressure_command', 10), 'the plant subscribed')
        probe.wait_for(lambda: abs(lengths[-1].data - start[2]) > 1e-4, 'the lift',
                       again=lambda: command.publish(FluidPressure(
                           fluid_pressure=AMBIENT + 1e5)))
        probe.wait_for(lambda: len(lengths) > 1000, 'the lift\'s lengths')
    finally:
        code, output = node.stop()
    assert code == 0, output
    reference = stiff.length[:, 0]
    index, matched = sample_by_sample(lengths, reference)
    assert index >= 300 and matched >= 250, (index, matched)


def test_a_light_load_dropped_from_slack_follows_the_stiff_solution(ros_context, probe):
    # 50 g held still at 98 mm (slack) and let go at activation (issue 33): the lengths
    # the node publishes, sample by sample, are Radau's (rtol 1e-10) of the same start to
    # 1e-6 m, as it falls onto its fibres and bounces off them. Started unconfigured, so
    # that the probe hears it from its first step; a lost message skips a sample.
    settings = {'load': 'mass', 'mass': 0.05, 'damping': 0.0, 'initial_length': 0.098}
    plant = started_plant(settings)
    start, commands = initial_state(plant, settings)
    stiff = simulate(plant, step_profile(0.0, 0.0), 0.35, start, rtol=1e-10)
    assert np.max(stiff.length) > plant.muscles[0].initial_length      # it hits them
    arguments = ['-p', 'autostart:=false']
    arguments += [part for name, value in settings.items() for part in ('-p', f'{name}:={value}')]
    node = NodeProcess('/drop', *arguments, params_file=PLANT_FILE, command=PLANT)
    try:
        request = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE))
        assert probe.call(ChangeState, '/drop/plant_node/change_state', request).success
        lengths = []
        subscription = probe.create_subscription(Float64, '/drop/length', lengths.append, 1000)
        probe.wait_for(lambda: subscription.get_publisher_count() > 0, 'the plant\'s length')
        request = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))
        assert probe.call(ChangeState, '/drop/plant_node/change_state', request).success
        probe.wait_for(lambda: len(lengths) > 340, 'the drop\'s lengths')
    finally:
        code, output = node.stop()
    assert code == 0, output
    reference = stiff.length[:, 0]
    index, matched = sample_by_sample(lengths, reference)
    assert index >= 300 and matched >= 250, (index, matched)
    assert np.max(reference[:index + 1]) > plant.muscles[0].initial_length
