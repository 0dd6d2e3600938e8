"""The group node: a robot's muscles and joints by name, each served as the single ones."""

import math
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from sfm_core import solve_force, solve_pressure
from sfm_core.group import load_group
from sfm_core.joint import joint_forward, joint_inverse
from sfm_muscle.msg import JointTargets, MuscleValues
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, NodeProcess

GROUP = [str(EXECUTABLE.with_name('group_node'))]
ARM_FILE = CONFIG.with_name('arm.yaml')


@pytest.fixture(scope='module')
def group_node(ros_context):
    node = NodeProcess('/arm', params_file=ARM_FILE, command=GROUP)
    yield node
    code, output = node.stop()
    assert code == 0, f'group_node exited with {code}:\n{output}'
    assert 'Traceback' not in output, output


@pytest.fixture(scope='module')
def arm():
    return load_group(ARM_FILE)


def single_force(muscle, pressure, length):
    """The single-muscle solve's force, as the group's stream is held to it.

    A muscle's first solve is the full search's, to the bit; later ones start from its
    last angle and agree to the search's accuracy (sfm_core.group.group_pulls).
    """
    return pytest.approx(solve_force(muscle, pressure, length).force, rel=1e-12)


def values(names, numbers, stamp=None):
    message = MuscleValues(name=list(names), value=[float(v) for v in numbers])
    if stamp is not None:
        message.header.stamp.sec = stamp
    return message


class Arm:
    """The probe's side of the group node: publishers and the outputs it collects."""

    def __init__(self, probe):
        self.probe = probe
        self.pressures = probe.connected(probe.create_publisher(MuscleValues, '/arm/pressures',
                                                                10), 'pressures')
        self.lengths = probe.connected(probe.create_publisher(MuscleValues, '/arm/lengths',
                                                              10), 'lengths')
        self.forces = probe.collect(MuscleValues, '/arm/forces')

    def send(self, lengths: dict, pressures: dict):
        """Lengths, then gauge pressures; the forces of the first answer naming them all."""
        count = len(self.forces)

        def publish():
            self.lengths.publish(values(lengths, lengths.values()))
            self.pressures.publish(values(pressures, [p + AMBIENT for p in pressures.values()]))

        def answer():
            return next((m for m in self.forces[count:]
                         if set(m.name) == set(pressures) - self.unserved), None)
        self.unserved = set()
        self.probe.wait_for(answer, f'forces of {sorted(pressures)}', again=publish)
        self.probe.settle(0.3)                 # the answers to repeated sends, drained
        message = answer()
        return dict(zip(message.name, message.value))


def test_the_groups_forces_are_the_single_muscles(group_node, probe, arm):
    inputs = Arm(probe)
    lengths = {name: 0.085 + 0.002 * i for i, name in enumerate(arm.names)}
    pressures = {name: 1e5 + 5e4 * i for i, name in enumerate(arm.names)}
    forces = inputs.send(lengths, pressures)
    assert set(forces) == set(arm.names)          # every one pulls at these inputs
    for name, force in forces.items():
        muscle = arm.muscles[arm.index[name]]
        assert force == single_force(muscle, pressures[name], lengths[name])


def test_a_partial_message_updates_only_the_names_it_carries(group_node, probe, arm):
    inputs = Arm(probe)
    inputs.send({n: 0.095 for n in arm.names}, {n: 2e5 for n in arm.names})
    forces = inputs.send({}, {'elbow_flexor': 3e5})
    assert list(forces) == ['elbow_flexor']            # only what it updated
    assert forces['elbow_flexor'] == single_force(arm.muscles[0], 3e5, 0.095)


def test_a_hostile_stream_leaves_every_valid_muscle_served(group_node, probe, arm):
    inputs = Arm(probe)
    inputs.send({n: 0.095 for n in arm.names}, {n: 2e5 for n in arm.names})
    good = {'shoulder_flexor': 2.5e5, 'wrist_extensor': 1.5e5}
    hostile = [
        # unknown names, beside good ones
        values(['nobody', 'shoulder_flexor', '', 'x' * 1000],
               [AMBIENT + 1e5, AMBIENT + good['shoulder_flexor'], 1.0, 2.0]),
        # arrays of different lengths: the extra name has no value
        values(['wrist_extensor', 'elbow_flexor'], [AMBIENT + good['wrist_extensor']]),
        # values that are not pressures
        values(arm.names, [math.nan, math.inf, -math.inf, 1e30, 5e-324, -0.0]),
        values(['elbow_flexor'] * 3, [1e308, -1e308, math.nan]),
    ]
    count = len(inputs.forces)
    for message in hostile * 20:
        inputs.pressures.publish(message)
    inputs.lengths.publish(values(['elbow_flexor', 'wrist_flexor'], [math.nan, -1.0]))
    inputs.lengths.publish(values(['elbow_extensor'], [1e30]))
    probe.settle(0.5)
    assert group_node.alive()
    served = {}
    for message in inputs.forces[count:]:
        served.update(zip(message.name, message.value))
        assert all(math.isfinite(v) for v in message.value)
    for name, pressure in good.items():
        assert served[name] == single_force(arm.muscles[arm.index[name]], pressure, 0.095)
    # and the group still serves everyone afterwards
    forces = inputs.send({n: 0.095 for n in arm.names}, {n: 2e5 for n in arm.names})
    assert set(forces) == set(arm.names)


def test_the_diagnostics_report_each_muscle(group_node, probe, arm):
    inputs = Arm(probe)
    inputs.send({n: 0.095 for n in arm.names}, {n: 2e5 for n in arm.names})
    inputs.pressures.publish(values(['wrist_flexor'], [math.nan]))
    arrays = probe.collect(DiagnosticArray, '/diagnostics')
    prefix = '/arm/group_node/'

    def reported():
        for array in reversed(arrays):             # the latest that says it
            statuses = {s.name: s for s in array.status}
            wrist = statuses.get(prefix + 'wrist_flexor')
            if wrist is not None and 'not finite' in wrist.message:
                return statuses
        return None

    def publish():
        # the others' inputs kept fresh meanwhile (a loaded machine's wait can outlast
        # input_timeout, and a stale input is rightly a WARN), the wrist's not finite
        good = [n for n in arm.names if n != 'wrist_flexor']
        inputs.lengths.publish(values(good, [0.095] * len(good)))
        inputs.pressures.publish(values(good + ['wrist_flexor'],
                                        [2e5 + AMBIENT] * len(good) + [math.nan]))
    probe.wait_for(reported, 'a diagnostic of the bad wrist_flexor pressure', again=publish)
    statuses = reported()
    assert all(prefix + name in statuses for name in arm.names)
    assert statuses[prefix + 'elbow_flexor'].message == 'ok'


def test_a_joint_gives_the_joint_nodes_torque_and_stiffness(group_node, probe, arm):
    inputs = Arm(probe)
    elbow = next(j for j in arm.joints if j.name == 'elbow')
    torques = probe.collect(MuscleValues, '/arm/torques')
    stiffnesses = probe.collect(MuscleValues, '/arm/stiffnesses')
    states = probe.connected(probe.create_publisher(JointState, '/arm/joint_states', 10),
                             'joint_states')
    pressures = {'elbow_flexor': 3e5, 'elbow_extensor': 2e5}
    # the pressures first (at the lengths of 0.1 rad), then the angle
    inputs.send(dict(zip(pressures, elbow.joint.lengths(0.1))), pressures)
    count = (len(torques), len(stiffnesses))
    probe.wait_for(lambda: any('elbow' in m.name for m in torques[count[0]:]) and any(
        'elbow' in m.name for m in stiffnesses[count[1]:]), 'the elbow\'s torque and '
        'stiffness', again=lambda: states.publish(JointState(name=['elbow'], position=[0.1])))
    state = joint_forward(elbow.joint, 0.1, 3e5, 2e5)
    torque = dict(zip(torques[-1].name, torques[-1].value))['elbow']
    stiffness = dict(zip(stiffnesses[-1].name, stiffnesses[-1].value))['elbow']
    assert torque == state.torque and stiffness == state.stiffness


def test_targets_give_the_cores_pressure_commands(group_node, probe, arm):
    inputs = Arm(probe)
    inputs.send({n: 0.095 for n in arm.names}, {n: 2e5 for n in arm.names})
    commands = probe.collect(MuscleValues, '/arm/pressure_commands')
    targets = probe.connected(probe.create_publisher(MuscleValues, '/arm/force_targets', 10),
                              'force_targets')
    wanted = {'shoulder_flexor': 150.0, 'wrist_extensor': 500.0, 'nobody': 1.0,
              'elbow_flexor': -3.0}
    probe.wait_for(lambda: commands, 'pressure commands',
                   again=lambda: targets.publish(values(wanted, wanted.values())))
    sent = dict(zip(commands[-1].name, commands[-1].value))
    assert set(sent) == {'shoulder_flexor', 'wrist_extensor'}     # the others refused
    for name in sent:
        expected = solve_pressure(arm.muscles[arm.index[name]], wanted[name], 0.095,
                                  1e6).pressure
        assert sent[name] == expected + AMBIENT
    # a joint's torque and stiffness target: both its muscles' commands
    states = probe.connected(probe.create_publisher(JointState, '/arm/joint_states', 10),
                             'joint_states')
    joint_targets = probe.connected(probe.create_publisher(JointTargets, '/arm/joint_targets',
                                                           10), 'joint_targets')
    count = len(commands)

    def publish():
        states.publish(JointState(name=['shoulder'], position=[0.1]))
        joint_targets.publish(JointTargets(name=['shoulder'], torque=[2.0], stiffness=[20.0]))
    probe.wait_for(lambda: len(commands) > count and 'shoulder_extensor' in commands[-1].name,
                   'the shoulder\'s commands', again=publish)
    sent = dict(zip(commands[-1].name, commands[-1].value))
    shoulder = next(j for j in arm.joints if j.name == 'shoulder')
    state = joint_inverse(shoulder.joint, 0.1, 2.0, 20.0)
    assert sent['shoulder_flexor'] == state.flexor_pressure + AMBIENT
    assert sent['shoulder_extensor'] == state.extensor_pressure + AMBIENT


@pytest.mark.parametrize('argument, reason', [
    ('elbow.flexor:=elbo_flexor', "did you mean 'elbow_flexor'"),
    ('elbw_flexor.fibre_area:=1.0e-7', "did you mean 'elbow_flexor'"),
    ('elbow_flexor.fibre_count:=2.5', 'elbow_flexor.fibre_count = 2.5 is a double'),
])
def test_it_refuses_to_start_on_a_bad_file_in_one_line(ros_context, argument, reason):
    node = NodeProcess('/bad_arm', '-p', argument, params_file=ARM_FILE, command=GROUP)
    try:
        code = node.process.wait(timeout=30)
        output = node.process.stdout.read()
    except subprocess.TimeoutExpired:
        code, output = node.stop()
    fatal = [line for line in output.splitlines() if 'FATAL' in line]
    assert code == 2 and len(fatal) == 1 and reason in fatal[0], output
