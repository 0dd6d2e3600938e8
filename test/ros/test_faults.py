"""Faults injected into running nodes: each ends in the safe command, said and timed.

The nodes run as their own processes, the plant in the loop where a sensor stream is
needed. Times are the receipt times of this test's own subscriptions (the last sensor
message it heard, the safe command it heard), never sleeps; the bound is the one
docs/nodes.md promises: input_timeout plus one period of the stream.
"""

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_core import load_parameters, solve_pressure
from sfm_muscle.msg import ForceTarget, JointTarget, MuscleValues
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, RELIABLE, TIMEOUT, Inputs, NodeProcess

PLANT = [str(EXECUTABLE.with_name('plant_node'))]
RAISING = Path(__file__).resolve().parent / 'raising_node.py'
MUSCLE = load_parameters(CONFIG)


def stamp(message) -> float:
    """A message's header stamp [s]."""
    return message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec


def received(probe, message_type, topic, qos=RELIABLE):
    """``[(receipt time [s, monotonic], message)]`` of ``topic``, as they arrive.

    Its subscription is the list's ``subscription`` attribute.
    """
    box = _Received()
    box.subscription = probe.create_subscription(
        message_type, topic, lambda message: box.append((time.monotonic(), message)), qos)
    return box


class _Received(list):
    """A list of what arrived, with the subscription it arrives by."""


def said(diagnostics, name, *fragments, level=None):
    """Whether the node ``name`` said all ``fragments`` in one status on /diagnostics."""
    return any(s.name == name and all(f in s.message for f in fragments)
               and (level is None or s.level == level)
               for array in diagnostics for s in array.status)


def valued(diagnostics, name, key, *fragments):
    """Whether the node ``name``'s value ``key`` on /diagnostics held all ``fragments``."""
    return any(s.name == name and any(v.key == key and all(f in v.value for f in fragments)
                                      for v in s.values)
               for array in diagnostics for s in array.status)


def commanding(probe, namespace, commands):
    """A force_target publisher, once a 150 N target was answered with its pressure."""
    targets = probe.connected(probe.create_publisher(Float64, f'{namespace}/force_target',
                                                     RELIABLE), 'the node to take targets')
    probe.wait_for(lambda: any(m.fluid_pressure > AMBIENT + 1.0 for _, m in commands),
                   'a pressure command for 150 N',
                   again=lambda: targets.publish(Float64(data=150.0)))
    return targets


def record_figure(fault, measured, bound, note=''):
    """Append a fault's measured time to the file SFM_FAULT_FIGURES names, if it does.

    bench/bench_faults.py sets it and writes docs/reliability.md from what the run
    recorded; a plain test run records nothing. ``measured`` and ``bound`` in [s], or
    None where no safe command is due (the figure is then the note's).
    """
    path = os.environ.get('SFM_FAULT_FIGURES')
    if path:
        with open(path, 'a') as figures:
            figures.write(json.dumps({'fault': fault, 'measured': measured, 'bound': bound,
                                      'note': note}) + '\n')


def test_the_sensor_publisher_killed_mid_stream_ends_in_the_safe_command(probe, ros_context):
    # the plant streams the length at 40 Hz (a period of 25 ms) and is killed (SIGKILL);
    # the muscle node vents within input_timeout + one period of the last length. Timed
    # by the stamps, the plant's of its last step and the node's of its vent (one clock):
    # the probe's receipt times added its own lateness, and a loaded machine's probe
    # read 0.529 s where the node had kept to its bound
    timeout, period = 0.4, 1.0 / 40.0
    namespace = '/killed'
    lengths = received(probe, Float64, f'{namespace}/length')
    pressures = received(probe, FluidPressure, f'{namespace}/pressure')
    commands = received(probe, FluidPressure, f'{namespace}/pressure_command')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    plant = NodeProcess(namespace, '-p', 'publish_rate:=40.0',
                        params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
    node = NodeProcess(namespace, '-p', f'input_timeout:={timeout}')
    try:
        targets = commanding(probe, namespace, commands)
        probe.wait_for(lambda: len(lengths) > 20, 'the plant streaming')
        os.killpg(plant.process.pid, signal.SIGKILL)
        plant.process.wait(timeout=TIMEOUT)
        before = len(commands)
        probe.wait_for(lambda: any(m.fluid_pressure == AMBIENT for _, m in commands[before:]),
                       'the safe command (vent: 0 Pa gauge)', timeout=TIMEOUT)
        vent = next(stamp(m) for _, m in commands[before:] if m.fluid_pressure == AMBIENT)
        # the plant publishes its pressure and length of a step with one stamp
        last = max(stamp(m) for _, m in pressures)
        assert timeout - period <= vent - last <= timeout + period, vent - last
        record_figure('the sensor publisher (the plant, 40 Hz) killed (SIGKILL)',
                      vent - last, timeout + period,
                      f'the vent after the last length; input_timeout {timeout} s')
        # nothing computed from the stale length afterwards, and it is said
        count = len(commands)
        targets.publish(Float64(data=150.0))
        probe.settle(0.5)
        assert len(commands) == count
        probe.wait_for(lambda: said(diagnostics, f'{namespace}/muscle_node',
                                    'safe command', 'length stale'),
                       'the diagnostics to say the safe command and its cause')
        assert node.alive()
    finally:
        code, output = node.stop()
        plant.stop()
    assert code == 0, output
    assert 'Traceback' not in output


def test_no_command_is_computed_from_a_nan_or_1e30_spike(probe, ros_context):
    namespace = '/spikes'
    commands = received(probe, FluidPressure, f'{namespace}/pressure_command')
    node = NodeProcess(namespace)
    try:
        inputs = Inputs(probe, namespace=namespace)
        inputs.send(2e5, 0.095)
        targets = commanding(probe, namespace, commands)
        expected = solve_pressure(MUSCLE, 150.0, 0.095).pressure + AMBIENT
        assert commands[-1][1].fluid_pressure == pytest.approx(expected, rel=1e-9)
        for spike in (math.nan, 1e30, -1e30, math.inf):
            inputs.send_length(spike)          # the node's state shows it arrived
            count = len(commands)
            targets.publish(Float64(data=150.0))
            probe.settle(0.4)
            assert len(commands) == count, (spike, commands[count:])
        # a good length again: served, at that length
        inputs.send_length(0.095)
        count = len(commands)
        probe.wait_for(lambda: len(commands) > count, 'a command after the spikes',
                       again=lambda: targets.publish(Float64(data=150.0)))
        assert all(m.fluid_pressure == pytest.approx(expected, rel=1e-9)
                   for _, m in commands[count:])
        record_figure('NaN, 1e30, -1e30 and inf in the length stream', None, None,
                      'no command for a target at each (4 withheld, said why); the next '
                      'good length served')
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('commanded', [True, False])
def test_sigint_and_sigterm_send_the_safe_command_and_exit_0(probe, ros_context, number,
                                                             commanded):
    namespace = f'/stop_{number.name.lower()}_{"commanded" if commanded else "idle"}'
    commands = received(probe, FluidPressure, f'{namespace}/pressure_command')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = NodeProcess(namespace)
    try:
        # matched both ways: its command reaches us, its diagnostics reached us (the
        # node knows this process's readers; a command to no reader is no one's)
        probe.wait_for(lambda: commands.subscription.get_publisher_count() > 0 and any(
            s.name == f'{namespace}/muscle_node' for a in diagnostics for s in a.status),
            'the node to publish pressure_command and diagnostics')
        if commanded:
            inputs = Inputs(probe, namespace=namespace)
            inputs.send(2e5, 0.095)
            commanding(probe, namespace, commands)
        before = len(commands)
    finally:
        code, output = node.stop(number)
    # the node waited until its safe command was acknowledged: it is here
    probe.wait_for(lambda: any(m.fluid_pressure == AMBIENT for _, m in commands[before:]),
                   'the safe command sent on the way out', timeout=TIMEOUT)
    assert code == 0, output
    assert 'Traceback' not in output, output
    assert f'shutdown ({number.name})' in output, output


def change_state(probe, name, transition):
    request = ChangeState.Request(transition=Transition(id=transition))
    return probe.call(ChangeState, f'{name}/change_state', request).success


def test_deactivate_sends_the_safe_command_then_nothing_and_activate_waits_for_fresh_input(
        probe, ros_context):
    namespace = '/deactivated'
    name = f'{namespace}/muscle_node'
    commands = received(probe, FluidPressure, f'{namespace}/pressure_command')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = NodeProcess(namespace, '-p', 'safe_command:=pressure',
                       '-p', 'safe_pressure:=50000.0')
    try:
        inputs = Inputs(probe, namespace=namespace)
        inputs.send(2e5, 0.095)
        targets = commanding(probe, namespace, commands)
        before = len(commands)
        asked = time.monotonic()
        assert change_state(probe, name, Transition.TRANSITION_DEACTIVATE)
        probe.wait_for(lambda: len(commands) > before, 'the safe command')
        record_figure('deactivate (lifecycle_msgs ChangeState)', commands[-1][0] - asked,
                      None, "from the request; safe_command: pressure (50 kPa); then "
                      'nothing until a fresh length after activate')
        assert [m.fluid_pressure for _, m in commands[before:]] == [AMBIENT + 5e4]
        probe.wait_for(lambda: said(diagnostics, name, 'inactive', 'safe command',
                                    'deactivate'), 'the diagnostics to say it')
        # inactive: targets are not answered, inputs not read
        targets.publish(Float64(data=150.0))
        inputs.length.publish(Float64(data=0.095))
        probe.settle(0.4)
        assert len(commands) == before + 1
        assert change_state(probe, name, Transition.TRANSITION_ACTIVATE)
        # active again: no command from the length heard before deactivate
        targets.publish(Float64(data=150.0))
        probe.settle(0.4)
        assert len(commands) == before + 1
        count = len(commands)
        probe.wait_for(lambda: len(commands) > count, 'a command from a fresh length',
                       again=lambda: (inputs.length.publish(Float64(data=0.095)),
                                      targets.publish(Float64(data=150.0))))
        assert commands[-1][1].fluid_pressure > AMBIENT + 5e4
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_a_fault_in_a_callback_sends_the_safe_command(probe, ros_context):
    # raising_node.py makes every guarded callback raise on its first call; once the
    # node commands, force_trajectory's first call faults, and the muscle is vented
    namespace = '/faulted'
    name = f'{namespace}/muscle_node'
    commands = received(probe, FluidPressure, f'{namespace}/pressure_command')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = NodeProcess(namespace, command=[sys.executable, str(RAISING), 'muscle_node'])
    try:
        inputs = Inputs(probe, namespace=namespace)
        inputs.send(2e5, 0.095)
        commanding(probe, namespace, commands)
        trajectory = probe.connected(probe.create_publisher(
            ForceTarget, f'{namespace}/force_trajectory', RELIABLE),
            'the node to take trajectories')
        before = len(commands)
        published = time.monotonic()
        trajectory.publish(ForceTarget(force=150.0))
        probe.wait_for(lambda: any(m.fluid_pressure == AMBIENT for _, m in commands[before:]),
                       'the vent command for the fault')
        record_figure('an exception in a callback (force_trajectory)',
                      next(t for t, m in commands[before:] if m.fluid_pressure == AMBIENT)
                      - published, None, 'from the message that raised; the node lives on')
        probe.wait_for(lambda: valued(diagnostics, name, 'safe command', 'vent',
                                      'fault: MuscleNode._on_force_trajectory failed'),
                       'the safe command and its cause on /diagnostics')
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_the_plants_watchdog_vents_a_valve_no_one_commands(probe, ros_context):
    namespace = '/watchdog'
    name = f'{namespace}/plant_node'
    pressures = probe.collect(FluidPressure, f'{namespace}/pressure')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    plant = NodeProcess(namespace, '-p', 'command_timeout:=0.3',
                        params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
    try:
        command = probe.connected(probe.create_publisher(
            FluidPressure, f'{namespace}/pressure_command', RELIABLE), 'the plant to listen')
        probe.wait_for(lambda: pressures and pressures[-1].fluid_pressure > AMBIENT + 1e5,
                       'the chamber filled',
                       again=lambda: command.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5)))
        # no more commands: the valve vents by itself, and says so
        probe.wait_for(lambda: said(diagnostics, name, 'watchdog', 'vents',
                                    level=DiagnosticStatus.WARN),
                       'the watchdog on /diagnostics')
        probe.wait_for(lambda: pressures[-1].fluid_pressure < AMBIENT + 1e3,
                       'the chamber vented')
        # a command again: served
        probe.wait_for(lambda: pressures[-1].fluid_pressure > AMBIENT + 1e5,
                       'the chamber filled again',
                       again=lambda: command.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5)))
    finally:
        code, output = plant.stop()
    assert code == 0, output


@pytest.mark.parametrize('executable', ['joint_node', 'group_node'])
def test_the_joint_and_the_group_vent_every_muscle_on_sigterm(
        probe, ros_context, executable):
    namespace = f'/stop_{executable}'
    params = CONFIG.with_name('joint.yaml' if executable == 'joint_node' else 'arm.yaml')
    if executable == 'joint_node':
        topics = [(FluidPressure, f'{namespace}/{m}/pressure_command')
                  for m in ('flexor', 'extensor')]
    else:
        topics = [(MuscleValues, f'{namespace}/pressure_commands')]
    boxes = [received(probe, kind, topic) for kind, topic in topics]
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = NodeProcess(namespace, params_file=params,
                       command=[str(EXECUTABLE.with_name(executable))])
    try:
        probe.wait_for(lambda: all(b.subscription.get_publisher_count() > 0 for b in boxes)
                       and any(s.name == f'{namespace}/{executable}'
                               for a in diagnostics for s in a.status),
                       'the node to publish its commands and diagnostics')
    finally:
        code, output = node.stop(signal.SIGTERM)
    probe.wait_for(lambda: all(boxes), 'the safe commands sent on the way out')
    for box in boxes:
        message = box[-1][1]
        values = [message.fluid_pressure] if executable == 'joint_node' else message.value
        assert values and all(v == AMBIENT for v in values), values
    if executable == 'group_node':
        assert sorted(boxes[0][-1][1].name) == sorted(yaml_names(params))
    assert code == 0, output
    assert 'Traceback' not in output and 'shutdown (SIGTERM)' in output, output


def yaml_names(path):
    """The muscles a group's file lists."""
    document = yaml.safe_load(path.read_text())
    return next(iter(document.values()))['ros__parameters']['muscles']


def test_a_flow_valves_safe_command_is_u_minus_1(probe, ros_context):
    # the muscle node on a flow valve vents it fully open to exhaust on SIGTERM; its
    # safe_command 'pressure' is refused at start (a flow valve holds no set-point)
    namespace = '/stop_flow'
    valves = received(probe, Float64, f'{namespace}/valve_command')
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = NodeProcess(namespace, '-p', 'valve:=flow')
    try:
        probe.wait_for(lambda: valves.subscription.get_publisher_count() > 0 and any(
            s.name == f'{namespace}/muscle_node' for a in diagnostics for s in a.status),
            'the node to publish valve_command and diagnostics')
    finally:
        code, output = node.stop(signal.SIGTERM)
    probe.wait_for(lambda: valves, 'the safe command sent on the way out')
    assert [m.data for _, m in valves] == [-1.0]
    assert code == 0 and 'Traceback' not in output, output
    refused = NodeProcess('/refused_flow', '-p', 'valve:=flow', '-p', 'safe_command:=pressure')
    code, output = refused.process.wait(timeout=TIMEOUT * 3), refused.process.stdout.read()
    assert code == 2, output
    assert "safe_command = 'pressure': a flow valve holds no set-point" in output, output


def test_a_stale_length_vents_the_whole_group(probe, ros_context):
    # the group's commands come from each muscle's latest length: once a commanded
    # muscle's length stream stops, every muscle of the group is vented, once
    timeout = 0.4
    namespace = '/stale_arm'
    params = CONFIG.with_name('arm.yaml')
    muscles = yaml_names(params)
    commands = received(probe, MuscleValues, f'{namespace}/pressure_commands')
    node = NodeProcess(namespace, '-p', f'input_timeout:={timeout}', params_file=params,
                       command=[str(EXECUTABLE.with_name('group_node'))])
    try:
        lengths = probe.connected(probe.create_publisher(
            MuscleValues, f'{namespace}/lengths', RELIABLE), 'the group to take lengths')
        targets = probe.connected(probe.create_publisher(
            MuscleValues, f'{namespace}/force_targets', RELIABLE), 'the group to take targets')

        def fresh_target():
            lengths.publish(MuscleValues(name=['elbow_flexor'], value=[0.095]))
            targets.publish(MuscleValues(name=['elbow_flexor'], value=[150.0]))
        probe.wait_for(lambda: any(m.value and m.value[0] > AMBIENT + 1.0
                                   for _, m in commands), 'a command for 150 N',
                       again=fresh_target)
        # (a target still in flight may be answered after the first: the vent is the
        # first message at 0 Pa gauge, once, and nothing follows it)

        def vent(message):
            return len(message.name) > 1 and all(v == AMBIENT for v in message.value)
        probe.wait_for(lambda: any(vent(m) for _, m in commands), 'the safe command',
                       timeout=TIMEOUT)
        probe.settle(0.5)
        assert [vent(m) for _, m in commands].count(True) == 1
        receipt, message = commands[-1]
        assert vent(message) and sorted(message.name) == sorted(muscles)
        sent = commands[-2][0]          # the last command answered: no length since
        # the last length went out at most 0.25 s (the again's cadence) before the
        # command it answered: the vent follows that command by input_timeout less up
        # to 0.25 s, and by no more than input_timeout, one check (2 %) and 0.1 s of
        # the middleware's latency (the killed plant's test above times it precisely)
        assert timeout - 0.3 <= receipt - sent <= timeout * 1.02 + 0.1, receipt - sent
        record_figure("a group's length stream stopped", receipt - sent,
                      timeout * 1.02 + 0.1, 'the vent of every muscle after the last command '
                      'answered (the last length up to 0.25 s before it)')
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_a_stale_angle_vents_both_muscles_of_the_joint(probe, ros_context):
    timeout = 0.4
    namespace = '/stale_joint'
    flexor = received(probe, FluidPressure, f'{namespace}/flexor/pressure_command')
    extensor = received(probe, FluidPressure, f'{namespace}/extensor/pressure_command')
    node = NodeProcess(namespace, '-p', f'input_timeout:={timeout}',
                       params_file=CONFIG.with_name('joint.yaml'),
                       command=[str(EXECUTABLE.with_name('joint_node'))])
    try:
        states = probe.connected(probe.create_publisher(
            JointState, f'{namespace}/joint_states', RELIABLE), 'the joint to take angles')
        targets = probe.connected(probe.create_publisher(
            JointTarget, f'{namespace}/target', RELIABLE), 'the joint to take targets')

        def fresh_target():
            states.publish(JointState(name=['joint'], position=[0.1]))
            targets.publish(JointTarget(torque=1.0, stiffness=20.0))
        probe.wait_for(lambda: flexor and flexor[-1][1].fluid_pressure > AMBIENT + 1.0,
                       'a command for 1 N m', again=fresh_target)
        # (a target still in flight may be answered after the first: the vent is the
        # first command at 0 Pa gauge, once, and nothing follows it)
        probe.wait_for(lambda: all(any(m.fluid_pressure == AMBIENT for _, m in box)
                                   for box in (flexor, extensor)),
                       'the safe commands', timeout=TIMEOUT)
        probe.settle(0.5)
        for box in (flexor, extensor):
            assert [m.fluid_pressure for _, m in box].count(AMBIENT) == 1
            assert box[-1][1].fluid_pressure == AMBIENT
        receipt = flexor[-1][0]
        sent = flexor[-2][0]            # the last command answered: no angle since
        # as the group's test: within input_timeout of the last angle, by its bounds
        assert timeout - 0.3 <= receipt - sent <= timeout * 1.02 + 0.1, receipt - sent
        record_figure("a joint's angle stream stopped", receipt - sent, timeout * 1.02 + 0.1,
                      'the vent of both muscles after the last command answered')
    finally:
        code, output = node.stop()
    assert code == 0, output


# -- faults with the plant in the loop: a burst, a parameter change, a restart, a second
# publisher (issue 29 item 4). The plant streams pressure and length at RATE; every
# force_target the node takes is answered by exactly one pressure_command computed from
# the latest length (isometric: 95 mm), so commands and targets are counted one for one.

RATE = 40.0                     # [Hz] the plant's sensor stream in these tests
#: [s] the muscle node's input_timeout where a stale input is not the fault tested: a
#: loaded machine stalled the plant's 40 Hz stream past 0.4 s, and the node vented (as
#: it should, for a stale length)
STALL = 2.0
#: [s] the wait for a fresh node process to stream: its start (the imports, rclpy's)
#: took 14 s beside a load of 17 on this machine's 2 cores
START = 3 * TIMEOUT
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: [N] the targets the tests count, and the command for each: unlike the start's 150
#: N, whose republished copies (sent until one was answered) may be answered late, a
#: reliable message sent before the node's reader matched waiting for the middleware's
#: heartbeat
FORCE = 140.0
EXPECTED = solve_pressure(MUSCLE, FORCE, 0.095).pressure + AMBIENT


class Loop:
    """The plant streaming at RATE and the muscle node commanding it, in one namespace."""

    def __init__(self, probe, namespace, *muscle_args, plant_args=()):
        self.probe, self.namespace = probe, namespace
        self.name = f'{namespace}/muscle_node'
        self.lengths = received(probe, Float64, f'{namespace}/length', DEEP)
        # (each a step of the plant: the restart's test counts them)
        self.pressures = received(probe, FluidPressure, f'{namespace}/pressure', DEEP)
        # deep: the probe, busy publishing a burst, takes its messages late, and a
        # reliable keep-last 10 reader of its own lost 9 of 20 commands meanwhile
        self.commands = received(probe, FluidPressure, f'{namespace}/pressure_command',
                                 DEEP)
        self.diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        self.plant = NodeProcess(namespace, '-p', f'publish_rate:={RATE}', *plant_args,
                                 params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
        self.node = NodeProcess(namespace, *muscle_args)
        self.sent = 0               # targets published once the node took the first
        #: the commands not counted: answers to the start's targets, sent until one was
        self.ignored = [solve_pressure(MUSCLE, 150.0, 0.095).pressure + AMBIENT]

    def start(self):
        """Wait for the stream and a first command; the targets' publisher."""
        self.probe.wait_for(lambda: len(self.lengths) > 5, 'the plant streaming',
                            timeout=START)
        self.targets = commanding(self.probe, self.namespace, self.commands)
        return self.targets

    def target(self, publisher=None, force=FORCE):
        """Publish one target, counted."""
        (publisher or self.targets).publish(Float64(data=force))
        self.sent += 1

    def served(self, start):
        """The commands since ``start`` (an index of ``commands``), the ignored left out."""
        return [(t, m) for t, m in self.commands[start:] if not any(
            m.fluid_pressure == pytest.approx(p, rel=1e-9) for p in self.ignored)]

    def answered(self, start, what):
        """Wait until every target counted since ``start`` (len(commands)) is answered."""
        end = time.monotonic() + TIMEOUT
        while len(self.served(start)) < self.sent and time.monotonic() < end:
            rclpy.spin_once(self.probe, timeout_sec=0.02)
        self.probe.settle(0.3)          # and no more than those
        assert len(self.served(start)) == self.sent, (
            f'{what}: {len(self.served(start))} commands for {self.sent} targets')

    def vents(self, since=0):
        """The receipt times of the vent commands (0 Pa gauge) since ``since``."""
        return [t for t, m in self.commands[since:] if m.fluid_pressure == AMBIENT]

    def stop(self):
        """Both stopped; the muscle node's (exit code, output)."""
        result = self.node.stop()
        self.plant.stop()
        return result


def test_a_burst_of_ten_times_the_sensor_rate_is_served_without_a_safe_command(
        probe, ros_context):
    # a second sender streams pressure and length at 10 x the plant's rate for 1 s (a
    # driver's catch-up after a stall), the same readings as the plant's; targets come
    # at 20 Hz meanwhile: each is answered once, from a fresh length, none is vented
    loop = Loop(probe, '/burst', '-p', f'input_timeout:={STALL}')
    try:
        loop.start()
        pressure = probe.create_publisher(FluidPressure, '/burst/pressure', RELIABLE)
        length = probe.create_publisher(Float64, '/burst/length', RELIABLE)
        probe.connected(length, 'the node to take the burst')
        start, loop.sent = len(loop.commands), 0
        reading = loop.lengths[-1][1].data
        # the plant's reading as it is (it follows the commands: nearly EXPECTED)
        level = loop.pressures[-1][1].fluid_pressure
        # 10 x RATE for 1 s, each reading at its time (at once where the probe fell
        # behind: a burst all the same), a target with every 20th
        readings = int(10 * RATE)
        began = time.monotonic()
        for index in range(readings):
            due = began + index / (10 * RATE)
            while time.monotonic() < due:
                rclpy.spin_once(probe, timeout_sec=max(0.0, due - time.monotonic()))
            pressure.publish(FluidPressure(fluid_pressure=level))
            length.publish(Float64(data=reading))
            if index % 20 == 19:
                loop.target()
        took = time.monotonic() - began
        loop.answered(start, 'every target of the burst answered')
        burst = loop.served(start)
        assert loop.sent == readings // 20 and not loop.vents(start), burst
        assert all(m.fluid_pressure == pytest.approx(EXPECTED, rel=1e-9) for _, m in burst)
        # the fault clears: the plant's stream alone, served as before
        count, loop.sent = len(loop.commands), 0
        loop.target()
        loop.answered(count, 'a target after the burst')
        assert loop.served(count)[-1][1].fluid_pressure == pytest.approx(EXPECTED, rel=1e-9)
        record_figure('a burst of 10 x the sensor rate for 1 s', None, None,
                      f'{readings} readings in {took:.2f} s beside the plant\'s; '
                      f'{len(burst)} targets, {len(burst)} answered, no safe command')
        assert loop.node.alive()
    finally:
        code, output = loop.stop()
    assert code == 0, output


def set_parameter(probe, name, parameter, value):
    """The node's answer (SetParametersResult) to one parameter set, as ros2 param set."""
    request = SetParameters.Request(parameters=[
        Parameter(parameter, value=value).to_parameter_msg()])
    return probe.call(SetParameters, f'{name}/set_parameters', request).results[0]


def test_a_parameter_changed_mid_stream_applies_between_two_commands(probe, ros_context):
    # targets at 20 Hz while the plant streams; a refused change leaves the model as it
    # was, an accepted one (a stiffer rubber) applies from one command to the next: each
    # command is the old model's or the new one's, the old never after the new
    stiffer = MUSCLE.replace(rubber_youngs_modulus=1.5e6)
    after = solve_pressure(stiffer, FORCE, 0.095).pressure + AMBIENT
    loop = Loop(probe, '/reparameterised', '-p', f'input_timeout:={STALL}')
    try:
        loop.start()
        # (a start's target answered late would be the new model's 150 N)
        loop.ignored.append(solve_pressure(stiffer, 150.0, 0.095).pressure + AMBIENT)
        start, loop.sent = len(loop.commands), 0
        timer = probe.create_timer(0.05, loop.target)
        probe.wait_for(lambda: len(loop.served(start)) >= 5, 'commands streaming')
        refused = set_parameter(probe, loop.name, 'end_cap_radius', 0.005)
        assert not refused.successful
        assert 'end_cap_radius' in refused.reason and '0.005' in refused.reason, refused
        probe.wait_for(lambda: len(loop.served(start)) >= 10, 'commands after it')
        asked = time.monotonic()
        accepted = set_parameter(probe, loop.name, 'rubber_youngs_modulus', 1.5e6)
        took = time.monotonic() - asked
        assert accepted.successful, accepted.reason
        count = len(loop.commands)
        probe.wait_for(lambda: len(loop.commands) - count >= 5, 'commands after the change')
        probe.destroy_timer(timer)
        loop.answered(start, 'every target answered')
        values = [m.fluid_pressure for _, m in loop.served(start)]
        models = [0 if v == pytest.approx(EXPECTED, rel=1e-9) else
                  1 if v == pytest.approx(after, rel=1e-9) else None for v in values]
        assert None not in models, values
        assert models == sorted(models) and models[0] == 0 and models[-1] == 1, models
        assert not loop.vents(start)
        record_figure('a parameter changed mid-stream (set_parameters)', None, None,
                      f'answered in {took * 1e3:.0f} ms; {len(values)} targets, '
                      f'{len(values)} answered, {models.count(0)} by the old model then '
                      f'{models.count(1)} by the new; the refused change none; no safe '
                      'command')
        assert loop.node.alive()
    finally:
        code, output = loop.stop()
    assert code == 0, output


def test_the_muscle_node_killed_and_restarted_while_the_plant_runs(probe, ros_context):
    # the node commands at 20 Hz and is killed (SIGKILL: no safe command of its own);
    # the plant's watchdog takes the valve to its safe state (hold: a regulator keeps its
    # set-point) command_timeout after the last command; a node started again in its
    # place serves a new target from the plant's fresh stream, and the plant follows it.
    # (Hold, not vent: the plant's fixed step leaves the model venting to ambient at 40
    # Hz, which the watchdog's vent test avoids at 1 kHz.)
    timeout, period = 0.4, 1.0 / RATE
    namespace = '/restarted'
    plant_name = f'{namespace}/plant_node'
    diagnostics = received(probe, DiagnosticArray, '/diagnostics', DEEP)
    loop = Loop(probe, namespace, '-p', f'input_timeout:={STALL}',
                plant_args=('-p', f'command_timeout:={timeout}',
                            '-p', 'command_timeout_action:=hold'))
    try:
        loop.start()
        start, loop.sent = len(loop.commands), 0
        timer = probe.create_timer(0.05, loop.target)
        probe.wait_for(lambda: len(loop.served(start)) >= 5, 'commands streaming')
        probe.wait_for(lambda: loop.pressures[-1][1].fluid_pressure
                       == pytest.approx(EXPECTED, abs=1.0), 'the chamber at the command')
        probe.destroy_timer(timer)
        loop.answered(start, 'every target before the kill answered')
        os.killpg(loop.node.process.pid, signal.SIGKILL)
        loop.node.process.wait(timeout=TIMEOUT)
        killed = time.monotonic()
        last = loop.commands[-1][0]

        def watchdog():
            return next(((t, a) for t, a in diagnostics if t > last and any(
                s.name == plant_name and 'watchdog' in s.message and 'holds' in s.message
                for s in a.status)), None)
        probe.wait_for(lambda: watchdog() is not None, "the plant's watchdog")
        safe, _ = watchdog()
        # the watchdog counts the plant's own (simulated) time, within one step of
        # command_timeout after the plant took the command; on the wall clock, as the
        # group's and the joint's stale tests, 0.1 s more for the command's way there and
        # the word's back (the plant's pressure messages between the two were no count of
        # its steps: 13, 14 and 18 of the 16 arrived in three runs beside a load of 11-16);
        # 0.05 s less below: the last command reaches this probe late by as much where the
        # probe shares the cores with other tests (0.374 s seen beside three workers)
        assert timeout - period - 0.05 <= safe - last <= timeout + period + 0.1, safe - last
        held = len(loop.pressures)
        probe.settle(0.5)
        assert len(loop.pressures) > held + 5
        assert all(m.fluid_pressure == pytest.approx(EXPECTED, abs=1.0)
                   for _, m in loop.pressures[held:])
        # started again: each command from the fresh stream, for the new target
        count = len(loop.commands)
        lower = solve_pressure(MUSCLE, 100.0, 0.095).pressure + AMBIENT
        first = solve_pressure(MUSCLE, 110.0, 0.095).pressure + AMBIENT
        loop.ignored.append(first)      # (the new node's first target, sent until answered)
        loop.node = NodeProcess(namespace, '-p', f'input_timeout:={STALL}')
        loop.targets = probe.create_publisher(Float64, f'{namespace}/force_target',
                                              RELIABLE)
        probe.wait_for(lambda: len(loop.commands) > count, 'a command of the new node',
                       again=lambda: loop.targets.publish(Float64(data=110.0)),
                       timeout=START)
        again, loop.sent = len(loop.commands), 0
        timer = probe.create_timer(0.05, lambda: loop.target(force=100.0))
        probe.wait_for(lambda: len(loop.served(again)) >= 5, 'commands again')
        probe.destroy_timer(timer)
        loop.answered(again, 'every target after the restart answered')
        # each of the new node's commands from the fresh stream: the first target's or
        # the counted ones', nothing else
        assert all(m.fluid_pressure == pytest.approx(first, rel=1e-9)
                   for _, m in loop.commands[count:again]), loop.commands[count:again]
        assert all(m.fluid_pressure == pytest.approx(lower, rel=1e-9)
                   for _, m in loop.served(again)), loop.served(again)
        probe.wait_for(lambda: loop.pressures[-1][1].fluid_pressure
                       == pytest.approx(lower, abs=1.0), 'the plant at the new command')
        record_figure('the muscle node killed (SIGKILL) and started again',
                      safe - last, timeout + period + 0.1,
                      f"the plant's watchdog (command_timeout {timeout} s, hold) after the "
                      f'last command, {safe - killed:.3f} s after the kill; the node '
                      f'started again answered {loop.sent} of {loop.sent} targets')
        assert loop.node.alive()
    finally:
        code, output = loop.stop()
    assert code == 0, output


def test_a_second_publisher_on_the_target_topic_has_each_target_answered(probe, ros_context):
    # two controllers on one force_target (140 N and 100 N, interleaved at 20 Hz each):
    # the node answers each target once, from the fresh stream (each publisher's in
    # its order; the two streams' interleaving is the middleware's); none vents;
    # the first alone again once the second is gone
    lower = solve_pressure(MUSCLE, 100.0, 0.095).pressure + AMBIENT
    loop = Loop(probe, '/two_publishers', '-p', f'input_timeout:={STALL}')
    try:
        first = loop.start()
        second = rclpy.create_node('sfm_test_second_controller')
        try:
            other = second.create_publisher(Float64, '/two_publishers/force_target',
                                            RELIABLE)
            probe.wait_for(lambda: other.get_subscription_count() > 0,
                           'the node to match the second publisher')
            start, loop.sent, order = len(loop.commands), 0, []

            def both():
                loop.target(first, FORCE)
                loop.target(other, 100.0)
                order.extend((EXPECTED, lower))
            timer = probe.create_timer(0.05, both)
            probe.wait_for(lambda: len(loop.served(start)) >= 20, 'both answered')
            probe.destroy_timer(timer)
            loop.answered(start, 'every target of both answered')
        finally:
            second.destroy_node()
        values = [m.fluid_pressure for _, m in loop.served(start)]
        assert sorted(values) == pytest.approx(sorted(order), rel=1e-9)
        assert not loop.vents(start)
        count, loop.sent = len(loop.commands), 0
        loop.target(first, FORCE)
        loop.answered(count, 'the first controller alone again')
        assert loop.served(count)[-1][1].fluid_pressure == pytest.approx(EXPECTED, rel=1e-9)
        record_figure('a second publisher on force_target', None, None,
                      f'{len(values)} targets of two publishers, {len(values)} answered; '
                      'no safe command')
        assert loop.node.alive()
    finally:
        code, output = loop.stop()
    assert code == 0, output


@pytest.mark.parametrize('valve', ['regulator', 'flow'])
def test_the_plants_watchdog_holds_a_valve_whose_safe_state_is_hold(probe, ros_context,
                                                                    valve):
    # command_timeout_action: hold; a regulator keeps its set-point (its chamber goes on
    # to it and stays), a flow valve closes (u = 0: its air stays in)
    namespace = f'/watchdog_hold_{valve}'
    name = f'{namespace}/plant_node'
    pressures = received(probe, FluidPressure, f'{namespace}/pressure', DEEP)
    diagnostics = received(probe, DiagnosticArray, '/diagnostics', DEEP)
    plant = NodeProcess(namespace, '-p', f'publish_rate:={RATE}', '-p', f'valve:={valve}',
                        '-p', 'command_timeout:=0.3', '-p', 'command_timeout_action:=hold',
                        params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
    try:
        if valve == 'regulator':
            kind, topic, filling, next_one = FluidPressure, 'pressure_command', \
                FluidPressure(fluid_pressure=AMBIENT + 2e5), \
                FluidPressure(fluid_pressure=AMBIENT + 5e4)
        else:
            # a slow fill (u = 0.05): at u = 0.5 a probe that sees the stream late on a
            # loaded machine sent fills for longer, and the chamber held near the fibres'
            # limit (4-5 bar at 95 mm), where the next fill left the model and froze the
            # plant short of "filling again" (twice, in CI runs)
            kind, topic, filling, next_one = Float64, 'valve_command', Float64(data=0.05), \
                Float64(data=0.05)
        command = probe.create_publisher(kind, f'{namespace}/{topic}', RELIABLE)
        probe.wait_for(lambda: command.get_subscription_count() > 0 and pressures,
                       'the plant to listen and stream', timeout=START)
        published = []             # the commands' times, on the clock the plant stamps by

        def fill():
            command.publish(filling)
            published.append(probe.get_clock().now())
        probe.wait_for(lambda: pressures and pressures[-1][1].fluid_pressure > AMBIENT + 1e5,
                       'the chamber filled', again=fill)
        last = published[-1]

        def watchdog():
            # the plant's word stamped after the last command (one the watchdog said
            # between two fills under load can arrive after the last: it does not count)
            return next((Time.from_msg(a.header.stamp) for _, a in diagnostics if any(
                s.name == name and 'watchdog' in s.message and 'holds' in s.message
                and s.level == DiagnosticStatus.WARN for s in a.status)
                and Time.from_msg(a.header.stamp) > last), None)
        probe.wait_for(lambda: watchdog() is not None, 'the watchdog on /diagnostics')
        said_at = watchdog()
        if valve == 'regulator':     # the set-point held: the chamber reaches it, and stays
            probe.wait_for(lambda: pressures[-1][1].fluid_pressure
                           == pytest.approx(AMBIENT + 2e5, abs=1.0), 'the set-point')

        def after():
            # the plant's steps from the one that said it (it speaks, then steps), by the
            # plant's own stamps: the probe takes a backlog of pressures after the word
            # when the machine is loaded, and those were still filling (a flake)
            return [m.fluid_pressure for _, m in pressures
                    if Time.from_msg(m.header.stamp) >= said_at]
        probe.wait_for(lambda: len(after()) > 2, 'steps after the watchdog')
        probe.settle(0.5)
        held = after()
        if valve == 'regulator':     # from the step that reached the set-point on
            held = held[next(i for i, p in enumerate(held)
                             if p == pytest.approx(AMBIENT + 2e5, abs=1.0)):]
        assert len(held) > 5
        level = held[0]
        assert level > AMBIENT + 1e5
        assert all(p == pytest.approx(level, abs=1.0) for p in held), held
        # a command again: served (the regulator down to 50 kPa, the flow valve filling)
        if valve == 'regulator':
            probe.wait_for(lambda: pressures[-1][1].fluid_pressure < AMBIENT + 6e4,
                           'the chamber at the next command',
                           again=lambda: command.publish(next_one))
        else:
            probe.wait_for(lambda: pressures[-1][1].fluid_pressure > level + 1e4,
                           'the chamber filling again',
                           again=lambda: command.publish(next_one))
    finally:
        code, output = plant.stop()
    assert code == 0, output
    assert 'valve holds' in output, output
    record_figure(f"no command to the plant's {valve} valve (command_timeout 0.3 s, hold)",
                  (said_at - last).nanoseconds * 1e-9, None, "the watchdog's word (the "
                  "plant's stamp) after the last command on the wall clock (the plant's steps "
                  "count it); the pressure held within 1 Pa "
                  'for 0.5 s after it; the next command served')
