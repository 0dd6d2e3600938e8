"""The arm plant beside the group node: the whole arm of config/arm.yaml simulated.

The arm plant publishes what the group node reads (every muscle's pressure, every
joint's angle) and follows the group node's pressure_commands; a joint target sent to
the group node moves the simulated joints to the static equilibrium the core gives at
the commanded pressures.
"""

import math
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from scipy.optimize import brentq
from sensor_msgs.msg import JointState

from sfm_core.group import load_group
from sfm_core.joint import joint_forward, joint_inverse
from sfm_muscle.msg import JointTargets, MuscleValues
from rostest_support import (AMBIENT, ARM_PLANT, BEST_EFFORT, CONFIG, EXECUTABLE,
                             NodeProcess)

ARM_FILE = CONFIG.with_name('arm.yaml')
GROUP = [str(EXECUTABLE.with_name('group_node'))]
#: Each joint's target at angle 0: a torque [N m] at a stiffness [N m/rad] (co-contracted,
#: reachable at rest; each joint comes to rest 0.03-0.05 rad from 0).
TARGETS = {'shoulder': (2.0, 40.0), 'elbow': (-1.5, 30.0), 'wrist': (1.0, 30.0)}
#: The plant steps slower than real time as plain Python beside the group node: a second
#: of the arm's time takes up to ~10 s of the test's on a loaded machine.
SETTLE_TIMEOUT = 90.0


@pytest.fixture
def arm(ros_context):
    """The arm plant and the group node in /arm; both must exit cleanly."""
    nodes = {'arm_plant_node': NodeProcess('/arm', params_file=None, command=ARM_PLANT),
             'group_node': NodeProcess('/arm', params_file=ARM_FILE, command=GROUP)}
    yield nodes
    for name, node in nodes.items():
        code, output = node.stop()
        assert code == 0, f'{name} exited with {code}:\n{output}'
        assert 'Traceback' not in output, output


@pytest.fixture(scope='module')
def group():
    return load_group(ARM_FILE)


def equilibrium(member, flexor, extensor):
    """The angle [rad] where the joint's torque at these gauge pressures is 0 (no load)."""
    return brentq(lambda angle: joint_forward(member.joint, angle, flexor, extensor).torque,
                  -0.4, 0.4, xtol=1e-14)


class Rig:
    """The probe's side: the arm's streams, the group node's commands and targets."""

    def __init__(self, probe):
        self.probe = probe
        self.joints = probe.collect(JointState, '/arm/joint_states', BEST_EFFORT)
        self.pressures = probe.collect(MuscleValues, '/arm/pressures', BEST_EFFORT)
        self.commands = probe.collect(MuscleValues, '/arm/pressure_commands')
        self.torques = probe.collect(MuscleValues, '/arm/torques', BEST_EFFORT)
        self.diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        self.targets = probe.connected(
            probe.create_publisher(JointTargets, '/arm/joint_targets', 10),
            'the group node subscribed to joint_targets')
        # the group node serves every joint: it reads the arm plant's angles and pressures
        probe.wait_for(lambda: any(len(m.name) == 3 for m in self.torques),
                       "the group node's torques of the arm's three joints", timeout=30.0)
        probe.wait_for(lambda: self.joints and self.pressures,
                       "the arm plant's joint_states and pressures")

    def positions(self):
        """The latest joint_states: ``({joint: angle [rad]}, {joint: rate [rad/s]})``."""
        message = self.joints[-1]
        return (dict(zip(message.name, message.position)),
                dict(zip(message.name, message.velocity)))

    def gauges(self):
        """The latest pressures, gauge [Pa], by muscle."""
        message = self.pressures[-1]
        return {name: value - AMBIENT for name, value in zip(message.name, message.value)}

    def send(self, names, torques, stiffnesses):
        """One joint_targets message (once: each answer depends on the angle then)."""
        count = len(self.commands)
        self.targets.publish(JointTargets(name=names, torque=torques, stiffness=stiffnesses))
        self.probe.wait_for(lambda: len(self.commands) > count,
                            "the group node's pressure_commands")
        command = self.commands[count]
        return {name: value - AMBIENT for name, value in zip(command.name, command.value)}

    def settle_at(self, expected, what):
        """Wait until every joint of ``expected`` is there within 1e-6 rad, at rest.

        Returns the stamp of the joint_states message that showed it.
        """
        def there():
            if not self.joints:
                return False
            positions, velocities = self.positions()
            return all(abs(positions[name] - angle) < 1e-6 and abs(velocities[name]) < 1e-4
                       for name, angle in expected.items())
        self.probe.wait_for(there, what, timeout=SETTLE_TIMEOUT)
        return self.joints[-1].header.stamp

    def gauges_at(self, stamp):
        """The gauges [Pa] of the first pressures message stamped at or after ``stamp``.

        The arm plant publishes both streams every tick, best effort, and the probe takes
        one message at a time: the latest pressures it holds when the joints show a state
        can be older than that state. In one clean-clone run on a loaded machine it was
        1.2 kPa short of its set-point, from the chambers' filling, when the joints had
        settled at the equilibrium of the set-points.
        """
        def key(time):
            return (time.sec, time.nanosec)
        self.probe.wait_for(lambda: key(self.pressures[-1].header.stamp) >= key(stamp),
                            'a pressures message as new as the joint_states')
        message = next(m for m in self.pressures if key(m.header.stamp) >= key(stamp))
        return {name: value - AMBIENT for name, value in zip(message.name, message.value)}


def test_a_joint_target_moves_every_joint_to_the_cores_equilibrium(arm, probe, group):
    rig = Rig(probe)
    positions, _ = rig.positions()
    assert positions == {'shoulder': 0.0, 'elbow': 0.0, 'wrist': 0.0}    # at rest, 0 Pa
    assert all(value == 0.0 for value in rig.gauges().values())
    names = list(TARGETS)
    sent = rig.send(names, [t for t, _ in TARGETS.values()], [k for _, k in TARGETS.values()])
    # the group node's inverse at the angle the arm plant published (0 rad)
    expected = {}
    for member in group.joints:
        torque, stiffness = TARGETS[member.name]
        state = joint_inverse(member.joint, 0.0, torque, stiffness)
        assert sent[member.flexor] == pytest.approx(state.flexor_pressure, rel=1e-9)
        assert sent[member.extensor] == pytest.approx(state.extensor_pressure, rel=1e-9)
        expected[member.name] = equilibrium(member, sent[member.flexor],
                                            sent[member.extensor])
        # each joint moves: its torque at 0 turns it until the pair balances
        assert abs(expected[member.name]) > 0.02
        assert math.copysign(1.0, expected[member.name]) == math.copysign(1.0, torque)
    settled = rig.settle_at(expected, f'every joint at its equilibrium {expected}')
    gauges = rig.gauges_at(settled)
    for name, pressure in sent.items():     # the regulators at their set-points, nearly
        assert gauges[name] == pytest.approx(pressure, abs=1.0)


def test_bad_commands_are_refused_per_joint_and_the_others_served(arm, probe, group):
    rig = Rig(probe)
    # to the group node: a NaN torque (shoulder) and an unknown joint (knee) refused
    sent = rig.send(['shoulder', 'knee', 'elbow', 'wrist'], [math.nan, 1.0, -1.5, 1.0],
                    [40.0, 30.0, 30.0, 30.0])
    assert list(sent) == ['elbow_flexor', 'elbow_extensor', 'wrist_flexor', 'wrist_extensor']
    by_name = {member.name: member for member in group.joints}
    expected = {name: equilibrium(by_name[name], sent[f'{name}_flexor'],
                                  sent[f'{name}_extensor']) for name in ('elbow', 'wrist')}
    rig.settle_at({**expected, 'shoulder': 0.0}, 'elbow and wrist moved, the shoulder held')

    # to the arm plant: a NaN set-point and an unknown muscle refused, the rest served
    commands = probe.connected(probe.create_publisher(MuscleValues, '/arm/pressure_commands',
                                                      10), 'the arm plant subscribed')
    extensor = sent['elbow_extensor'] + 5e3
    commands.publish(MuscleValues(name=['elbow_flexor', 'bogus', 'elbow_extensor'],
                                  value=[math.nan, AMBIENT + 2e5, AMBIENT + extensor]))
    moved = {**expected, 'shoulder': 0.0,
             'elbow': equilibrium(by_name['elbow'], sent['elbow_flexor'], extensor)}
    assert moved['elbow'] < expected['elbow'] - 1e-4    # the extensor's pull the stronger
    rig.settle_at(moved, 'the elbow at its extensor\'s new set-point, the rest held')

    def said():
        return any(status.name.endswith('arm_plant_node') and 'unknown muscle' in status.message
                   and 'elbow_flexor refused' in status.message
                   for array in rig.diagnostics for status in array.status)
    probe.wait_for(said, "the arm plant's diagnostics saying both refusals")
    # each chamber back at its set-point: the elbow's move changed both chambers' volumes,
    # and their regulators restore them in their own time (4.7 Pa off once the angle had
    # settled, on a loaded machine); the flexor's set-point the one it held
    held = {'elbow_flexor': sent['elbow_flexor'], 'elbow_extensor': extensor,
            'wrist_flexor': sent['wrist_flexor'], 'wrist_extensor': sent['wrist_extensor']}
    probe.wait_for(lambda: all(abs(rig.gauges()[name] - value) <= 1.0
                               for name, value in held.items()),
                   'each chamber at its set-point, the NaN one held')
    gauges = rig.gauges()
    assert gauges['elbow_flexor'] == pytest.approx(sent['elbow_flexor'], abs=1.0)   # held
    assert gauges['elbow_extensor'] == pytest.approx(extensor, abs=1.0)
    for muscle in ('wrist_flexor', 'wrist_extensor'):     # the other joints as they were
        assert gauges[muscle] == pytest.approx(sent[muscle], abs=1.0)
    assert gauges['shoulder_flexor'] == gauges['shoulder_extensor'] == 0.0


def test_sigterm_ends_both_with_exit_0_and_the_arm_vented(arm, probe):
    rig = Rig(probe)
    sent = rig.send(list(TARGETS), [t for t, _ in TARGETS.values()],
                    [k for _, k in TARGETS.values()])
    probe.wait_for(lambda: all(abs(rig.gauges()[name] - pressure) < 1e-3 * pressure
                               for name, pressure in sent.items()),
                   'the chambers at their set-points', timeout=SETTLE_TIMEOUT)
    count = len(rig.commands)
    code, output = arm['group_node'].stop(signal.SIGTERM)
    assert code == 0, output
    assert 'Traceback' not in output, output
    # its safe command: every muscle vented (0 Pa gauge, absolute ambient), in one message
    probe.wait_for(lambda: len(rig.commands) > count, "the group node's safe command")
    vent = rig.commands[count]
    assert sorted(vent.name) == sorted(sent) and all(v == AMBIENT for v in vent.value)
    probe.wait_for(lambda: all(p < 100.0 for p in rig.gauges().values()),
                   'every chamber vented by the arm plant', timeout=SETTLE_TIMEOUT)
    code, output = arm['arm_plant_node'].stop(signal.SIGTERM)
    assert code == 0, output
    assert 'simulating the arm: 3 joints (shoulder, elbow, wrist), 6 muscles' in output


def test_the_watchdog_vents_every_valve_after_command_timeout(ros_context, probe, group):
    # the arm plant alone: a command fills every chamber, then no command for 0.2 s of the
    # arm's time and every valve vents (command_timeout_action: vent), said on diagnostics
    node = NodeProcess('/arm_watchdog', '-p', 'command_timeout:=0.2', params_file=None,
                       command=ARM_PLANT)
    try:
        latest, peak = [], {}

        def on_pressures(message):
            latest[:] = [message]
            for name, value in zip(message.name, message.value):
                peak[name] = max(peak.get(name, 0.0), value - AMBIENT)
        probe.create_subscription(MuscleValues, '/arm_watchdog/pressures', on_pressures,
                                  BEST_EFFORT)
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        commands = probe.connected(
            probe.create_publisher(MuscleValues, '/arm_watchdog/pressure_commands', 10),
            'the arm plant subscribed')
        fill = MuscleValues(name=list(group.names), value=[AMBIENT + 1e5] * len(group))
        # the command served first: each chamber filling towards 1 bar (0.2 s of the
        # valve's flow take it to about 0.44 bar); sent again until then, as the first can
        # go before the plant has matched the probe (the probe's match is not the plant's:
        # a clean clone's CI run saw no chamber fill, and the watchdog's word from start-up)
        probe.wait_for(lambda: set(peak) == set(group.names) and min(peak.values()) > 3e4,
                       'every chamber filling', again=lambda: commands.publish(fill))

        def vented():
            return bool(latest) and all(v - AMBIENT < 100.0 for v in latest[0].value) and \
                any('watchdog: no command for 0.2 s' in status.message
                    for array in diagnostics for status in array.status
                    if status.name == '/arm_watchdog/arm_plant_node')
        probe.wait_for(vented, 'every chamber vented by the watchdog', timeout=SETTLE_TIMEOUT)
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'every valve vents (set-point 0 Pa gauge) until the next command' in output


def _set(probe, service, name, value):
    request = SetParameters.Request(parameters=[Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                        double_value=value))])
    return probe.call(SetParameters, service, request).results[0]


def test_a_parameter_change_builds_the_arm_again_and_a_bad_one_is_refused(
        ros_context, probe):
    node = NodeProcess('/arm_params', params_file=None, command=ARM_PLANT)
    service = '/arm_params/arm_plant_node/set_parameters'
    try:
        joints = probe.collect(JointState, '/arm_params/joint_states', BEST_EFFORT)
        probe.wait_for(lambda: joints, 'the arm plant\'s joint_states')
        # outside the joints' range: an angle the group node would not read
        refused = _set(probe, service, 'initial_angle', 0.7)
        assert not refused.successful
        assert 'shoulder: initial_angle = 0.7 rad outside its range' in refused.reason
        refused = _set(probe, service, 'inertia', 0.0)
        assert not refused.successful and 'inertia' in refused.reason
        assert _set(probe, service, 'initial_angle', 0.1).successful
        probe.wait_for(lambda: list(joints[-1].position) == [0.1, 0.1, 0.1],
                       'every joint at rest at its new initial angle')
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'parameters set, the arm starts again at rest: initial_angle = 0.1' in output
