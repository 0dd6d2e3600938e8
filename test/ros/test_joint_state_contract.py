"""ros2_control's topic contract: the group and joint nodes as JointStateTopicSystem's robot.

The probe plays the plugin (joint_state_topic_hardware_interface/JointStateTopicSystem):
it publishes sensor_msgs/JointState commands with its QoS (rclcpp::QoS(1): reliable,
depth 1), the joints shuffled and a subset, and reads the states with its
SensorDataQoS; it publishes the sensors (angles, pressures) itself. The pressures
commanded are held to sfm_core.control's commands at those inputs, the states' effort
to sfm_core.joint's forward solve (``sfm joint forward``), to 1e-9.
"""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from sfm_core.control import (JointDynamics, LoadTorque, effort_command, joint_path,
                              position_command, trajectory_command)
from sfm_core.group import load_group
from sfm_core.joint import joint_forward, load_joint
from sfm_muscle.msg import MuscleValues
from sfm_ros import conversions
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, RELIABLE, ROOT, NodeProcess

ARM_FILE = CONFIG.with_name('arm.yaml')
GROUP = [str(EXECUTABLE.with_name('group_node'))]
JOINT = [str(EXECUTABLE.with_name('joint_node'))]
GROUP_NS, JOINT_NS = '/contract_arm', '/contract_elbow'
#: JointStateTopicSystem's command publisher: rclcpp::QoS(1)
PLUGIN_COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: the group node's joint settings for these tests: a stiffness and a load on the
#: shoulder, a damping (the velocity's feed-forward) and a stiffness on the wrist, the
#: elbow's defaults (the least co-contraction, no load)
SETTINGS = {'shoulder': (20.0, 0.2, 0.0), 'wrist': (20.0, 0.0, 0.5),
            'elbow': (math.nan, 0.0, 0.0)}
ANGLES = {'shoulder': -0.2, 'elbow': 0.05, 'wrist': 0.1}     # measured [rad]
RATES = {'shoulder': 0.0, 'elbow': -0.3, 'wrist': 0.25}      # measured [rad/s]
GAUGES = {'shoulder_flexor': 1.2e5, 'shoulder_extensor': 0.9e5, 'elbow_flexor': 2.0e5,
          'elbow_extensor': 1.5e5, 'wrist_flexor': 1.1e5, 'wrist_extensor': 1.3e5}


def _stop(node):
    code, output = node.stop()
    assert code == 0, f'exited with {code}:\n{output}'
    assert 'Traceback' not in output, output


@pytest.fixture(scope='module')
def group_node(ros_context):
    arguments = []
    for name, (stiffness, load, damping) in SETTINGS.items():
        if not math.isnan(stiffness):
            arguments += ['-p', f'{name}.command_stiffness:={stiffness}']
        arguments += ['-p', f'{name}.load_torque:={load}', '-p',
                      f'{name}.joint_damping:={damping}']
    node = NodeProcess(GROUP_NS, *arguments, params_file=ARM_FILE, command=GROUP)
    yield node
    _stop(node)


@pytest.fixture(scope='module')
def joint_node(ros_context):
    node = NodeProcess(JOINT_NS, '-p', 'joint_name:=elbow', params_file=ROOT / 'config'
                       / 'joint.yaml', command=JOINT)
    yield node
    _stop(node)


@pytest.fixture(scope='module')
def arm():
    return load_group(ARM_FILE)


def _joints(arm):
    return {joint.name: joint for joint in arm.joints}


class Plugin:
    """The probe as JointStateTopicSystem beside the group node's sensors."""

    def __init__(self, probe, namespace=GROUP_NS):
        self.probe = probe
        self.angles = probe.connected(probe.create_publisher(
            JointState, f'{namespace}/joint_states', RELIABLE), 'joint_states')
        self.pressures = probe.connected(probe.create_publisher(
            MuscleValues, f'{namespace}/pressures', RELIABLE), 'pressures')
        self.commands = probe.connected(probe.create_publisher(
            JointState, f'{namespace}/robot_joint_commands', PLUGIN_COMMAND_QOS),
            'robot_joint_commands')
        self.sent = probe.collect(MuscleValues, f'{namespace}/pressure_commands')
        self.states = probe.collect(JointState, f'{namespace}/robot_joint_states',
                                    qos_profile_sensor_data)
        self.diagnostics = probe.collect(DiagnosticArray, '/diagnostics')

    def publish_sensors(self):
        """The angles, rates and pressures, once."""
        self.angles.publish(JointState(name=list(ANGLES), position=list(ANGLES.values()),
                                       velocity=[RATES[n] for n in ANGLES]))
        self.pressures.publish(MuscleValues(
            name=list(GAUGES), value=[p + AMBIENT for p in GAUGES.values()]))

    def sense(self):
        """The sensors, until the states name every joint."""
        count = len(self.states)

        def states():
            named = {}
            for message in self.states[count:]:
                named.update({n: (p, v, e) for n, p, v, e in zip(
                    message.name, message.position, message.velocity, message.effort)})
            return named if set(named) == set(ANGLES) else None
        self.probe.wait_for(states, 'the states of every joint', again=self.publish_sensors)
        return states()

    def command(self, message: JointState, muscles: set):
        """Send ``message``, the sensors fresh, until pressure commands name ``muscles``."""
        count = len(self.sent)

        def answer():
            return next((m for m in self.sent[count:] if set(m.name) == muscles), None)

        def publish():
            self.publish_sensors()
            self.commands.publish(message)
        self.probe.wait_for(answer, f'pressure commands of {sorted(muscles)}',
                            again=publish)
        message = answer()
        return {n: v - AMBIENT for n, v in zip(message.name, message.value)}

    def joint_status(self, node: str, name: str, words: str):
        """Wait for /diagnostics to say ``words`` of the status named ``node/name``."""
        full = f'{GROUP_NS}/{node}' + (f'/{name}' if name else '')

        def said():
            return any(s.name == full and words in s.message
                       for array in self.diagnostics for s in array.status)
        self.probe.wait_for(said, f'{full!r} saying {words!r}', timeout=15.0,
                            again=self.publish_sensors)


def test_the_states_effort_is_the_joints_forward_torque(group_node, probe, arm):
    states = Plugin(probe).sense()
    for name, joint in _joints(arm).items():
        position, velocity, effort = states[name]
        assert position == ANGLES[name]
        assert velocity == RATES[name]
        forward = joint_forward(joint.joint, ANGLES[name], GAUGES[joint.flexor],
                                GAUGES[joint.extensor])
        assert effort == pytest.approx(forward.torque, rel=1e-9, abs=1e-9)


def test_positions_and_efforts_shuffled_and_a_subset_are_the_cores_commands(
        group_node, probe, arm):
    plugin = Plugin(probe)
    plugin.sense()
    joints = _joints(arm)
    # the wrist by position with a rate, the shoulder by position, the elbow by effort:
    # JointStateTopicSystem gives each array one value per joint that has the interface
    # (here all three), in the order of its names
    message = JointState(name=['wrist', 'elbow', 'shoulder'], position=[0.12, math.nan, -0.1],
                         velocity=[0.4, 0.0, 0.0], effort=[0.0, 0.0, 0.0])
    # the elbow's NaN position is refused; by effort alone it is served below
    sent = plugin.command(message, {'wrist_flexor', 'wrist_extensor', 'shoulder_flexor',
                                    'shoulder_extensor'})
    stiffness, load, damping = SETTINGS['wrist']
    wrist = trajectory_command(joints['wrist'].joint, JointDynamics(1.0, damping,
                               LoadTorque(load)), 0.12, 0.4, 0.0, stiffness)
    stiffness, load, _ = SETTINGS['shoulder']
    shoulder = position_command(joints['shoulder'].joint, LoadTorque(load), -0.1, stiffness)
    assert wrist.as_asked and shoulder.as_asked
    expected = {'wrist_flexor': wrist.flexor_pressure,
                'wrist_extensor': wrist.extensor_pressure,
                'shoulder_flexor': shoulder.flexor_pressure,
                'shoulder_extensor': shoulder.extensor_pressure}
    for name, pressure in expected.items():
        assert sent[name] == pytest.approx(pressure, rel=1e-9, abs=1e-9), name
    # the velocity's feed-forward moved the wrist's pressures from the position command's
    held = position_command(joints['wrist'].joint, LoadTorque(0.0), 0.12, 20.0)
    assert abs(held.flexor_pressure - wrist.flexor_pressure) > 1.0
    plugin.joint_status('group_node', 'elbow', 'not finite')

    sent = plugin.command(JointState(name=['elbow'], effort=[0.05]),
                          {'elbow_flexor', 'elbow_extensor'})
    elbow = effort_command(joints['elbow'].joint, ANGLES['elbow'], 0.05, math.nan)
    assert elbow.as_asked
    assert sent['elbow_flexor'] == pytest.approx(elbow.flexor_pressure, rel=1e-9, abs=1e-9)
    assert sent['elbow_extensor'] == pytest.approx(elbow.extensor_pressure, rel=1e-9,
                                                   abs=1e-9)


def test_bad_entries_are_refused_per_joint_and_the_rest_served(group_node, probe, arm):
    plugin = Plugin(probe)
    plugin.sense()
    joints = _joints(arm)
    # out of range, an unknown name, and a served one
    sent = plugin.command(JointState(name=['elbow', 'nosuch', 'shoulder'],
                                     position=[2.0, 0.1, 0.05]),
                          {'shoulder_flexor', 'shoulder_extensor'})
    stiffness, load, _ = SETTINGS['shoulder']
    shoulder = position_command(joints['shoulder'].joint, LoadTorque(load), 0.05, stiffness)
    assert sent['shoulder_flexor'] == pytest.approx(shoulder.flexor_pressure, rel=1e-9,
                                                    abs=1e-9)
    plugin.joint_status('group_node', 'elbow', 'outside')
    plugin.joint_status('group_node', '', "'nosuch'")
    # arrays shorter than the names: the names past their end refused
    sent = plugin.command(JointState(name=['wrist', 'elbow'], position=[-0.05]),
                          {'wrist_flexor', 'wrist_extensor'})
    assert set(sent) == {'wrist_flexor', 'wrist_extensor'}
    plugin.joint_status('group_node', 'elbow', "none for 'elbow'")


def test_a_stale_angle_is_not_followed(ros_context, probe, arm):
    node = NodeProcess('/contract_stale', '-p', 'input_timeout:=0.3', params_file=ARM_FILE,
                       command=GROUP)
    try:
        plugin = Plugin(probe, '/contract_stale')
        plugin.sense()
        plugin.command(JointState(name=['elbow'], position=[0.1]),
                       {'elbow_flexor', 'elbow_extensor'})
        probe.settle(0.6)                      # the angles older than input_timeout
        count = len(plugin.sent)
        for _ in range(5):
            plugin.commands.publish(JointState(name=['elbow'], position=[0.2]))
            probe.settle(0.1)
        # nothing but the safe state's vent (ambient) goes out for the elbow
        followed = [dict(zip(m.name, m.value)).get('elbow_flexor', AMBIENT)
                    for m in plugin.sent[count:]]
        assert all(value == AMBIENT for value in followed), followed
        full = '/contract_stale/group_node/elbow'
        probe.wait_for(lambda: any(s.name == full and 'no fresh angle' in s.message
                                   for a in plugin.diagnostics for s in a.status),
                       'the stale angle said', timeout=15.0)
    finally:
        _stop(node)


def test_the_joint_node_keeps_the_contract_too(joint_node, probe):
    joint = load_joint()
    angle, flexor, extensor = 0.1, 2.0e5, 1.5e5

    def publisher(kind, topic, qos=RELIABLE):
        return probe.connected(probe.create_publisher(kind, f'{JOINT_NS}/{topic}', qos),
                               topic)
    angles = publisher(JointState, 'joint_states')
    pressures = [publisher(FluidPressure, f'{m}/pressure') for m in ('flexor', 'extensor')]
    commands = publisher(JointState, 'robot_joint_commands', PLUGIN_COMMAND_QOS)
    states = probe.collect(JointState, f'{JOINT_NS}/robot_joint_states',
                           qos_profile_sensor_data)
    sent = {m: probe.collect(FluidPressure, f'{JOINT_NS}/{m}/pressure_command')
            for m in ('flexor', 'extensor')}

    def sense():
        angles.publish(JointState(name=['elbow'], position=[angle], velocity=[0.5]))
        for publisher, gauge in zip(pressures, (flexor, extensor)):
            publisher.publish(FluidPressure(fluid_pressure=gauge + AMBIENT))
    probe.wait_for(lambda: states, 'a state', again=sense)
    state = states[-1]
    assert list(state.name) == ['elbow'] and state.position[0] == angle
    assert state.velocity[0] == 0.5
    forward = joint_forward(joint, angle, flexor, extensor)
    assert state.effort[0] == pytest.approx(forward.torque, rel=1e-9, abs=1e-9)

    # the plugin names every joint of its system: the others are other nodes'
    message = JointState(name=['wrist', 'elbow'], position=[0.3, -0.15])
    probe.wait_for(lambda: sent['flexor'] and sent['extensor'], 'pressure commands',
                   again=lambda: commands.publish(message))
    expected = position_command(joint, LoadTorque(0.0), -0.15, math.nan)
    assert expected.as_asked
    assert sent['flexor'][-1].fluid_pressure - AMBIENT == pytest.approx(
        expected.flexor_pressure, rel=1e-9, abs=1e-9)
    assert sent['extensor'][-1].fluid_pressure - AMBIENT == pytest.approx(
        expected.extensor_pressure, rel=1e-9, abs=1e-9)

    # refused with the reason on the node's status, no command sent
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    for bad, words in (([1.0], "position of 'elbow' = 1.0 rad outside"),
                       ([math.nan], "position of 'elbow' = nan rad is not finite")):
        count = [len(sent[m]) for m in ('flexor', 'extensor')]

        def said():
            return any(s.name == f'{JOINT_NS}/joint_node' and words in s.message
                       for array in diagnostics for s in array.status)

        def publish():
            sense()
            commands.publish(JointState(name=['elbow'], position=bad))
        probe.wait_for(said, repr(words), timeout=15.0, again=publish)
        assert [len(sent[m]) for m in ('flexor', 'extensor')] == count


def _stamp_seconds(stamp):
    """A stamp's time [s], computed as the node computes it (from its nanoseconds)."""
    return (stamp.sec * 10 ** 9 + stamp.nanosec) * 1e-9


def _path_command(joint, name, sample):
    """The core's command at a path's sample, as the node dispatches it."""
    stiffness, load, damping = SETTINGS[name]
    if sample.velocity != 0.0:
        return trajectory_command(joint, JointDynamics(1.0, damping, LoadTorque(load)),
                                  sample.position, sample.velocity, 0.0, stiffness)
    return position_command(joint, LoadTorque(load), sample.position, stiffness)


def _trajectory(names, start_ns, offsets, positions, velocities=None):
    message = JointTrajectory(joint_names=names)
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(start_ns, 10 ** 9)
    for index, offset in enumerate(offsets):
        point = JointTrajectoryPoint(positions=[p[index] for p in positions])
        if velocities is not None:
            point.velocities = [v[index] for v in velocities]
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            round(offset * 1e9), 10 ** 9)
        message.points.append(point)
    return message


def test_a_trajectory_is_interpolated_into_the_cores_position_commands(
        group_node, probe, arm):
    plugin = Plugin(probe)
    plugin.sense()
    joints = _joints(arm)
    trajectories = probe.connected(probe.create_publisher(
        JointTrajectory, f'{GROUP_NS}/joint_trajectory', RELIABLE), 'joint_trajectory')
    now = probe.get_clock().now().nanoseconds
    # the wrist and the shoulder (a subset, out of the group's order), by cubic splines
    first = _trajectory(['wrist', 'shoulder'], now + 200_000_000, [0.4, 1.2],
                        [(0.15, 0.05), (-0.1, -0.3)], [(0.3, 0.0), (-0.2, 0.0)])
    # then the wrist alone, linear: it replaces the rest of the wrist's, not the shoulder's
    start = _stamp_seconds(first.header.stamp)
    paths = {'wrist': joint_path(start, [0.4, 1.2], [0.15, 0.05], [0.3, 0.0],
                                 angle=ANGLES['wrist'], rate=RATES['wrist']),
             'shoulder': joint_path(start, [0.4, 1.2], [-0.1, -0.3], [-0.2, 0.0],
                                    angle=ANGLES['shoulder'], rate=RATES['shoulder'])}
    # (0.7 s of it at 100 Hz: a stall of the loaded machine cannot take the whole of it,
    # as a 0.3 s one once did, leaving only its held end)
    second = _trajectory(['wrist'], now + 600_000_000, [0.7], [(-0.2,)])
    replaced = joint_path(_stamp_seconds(second.header.stamp), [0.7], [-0.2],
                          angle=ANGLES['wrist'])
    count = len(plugin.sent)
    trajectories.publish(first)
    probe.settle(0.05)
    trajectories.publish(second)

    def commanded(name):
        # (a stall of this loaded machine past input_timeout would vent the whole group
        # by the safe state's rule: that message is not the trajectory's)
        return [(_stamp_seconds(m.header.stamp), dict(zip(m.name, m.value)))
                for m in plugin.sent[count:] if f'{name}_flexor' in m.name
                and not (len(m.name) == len(GAUGES) and set(m.value) == {AMBIENT})]

    def ended():
        return any(t >= paths['shoulder'].end for t, _ in commanded('shoulder'))
    # the angles kept fresh while the paths are followed
    probe.wait_for(ended, 'the shoulder at its trajectory\'s end',
                   again=plugin.publish_sensors)
    probe.settle(0.3)

    def pressures(name, command):
        return {f'{name}_flexor': command.flexor_pressure,
                f'{name}_extensor': command.extensor_pressure}

    def same(values, expected):
        return all(values[k] - AMBIENT == pytest.approx(v, rel=1e-9, abs=1e-9)
                   for k, v in expected.items())
    shoulder = commanded('shoulder')
    assert len(shoulder) > 20                   # at trajectory_rate, 100 Hz
    for time, values in shoulder:
        assert same(values, pressures('shoulder', _path_command(
            joints['shoulder'].joint, 'shoulder', paths['shoulder'].sample(time))))
    # its last command is its last point's, held: no command follows it
    assert shoulder[-1][0] >= paths['shoulder'].end
    assert sum(t >= paths['shoulder'].end for t, _ in shoulder) == 1
    wrist, after = commanded('wrist'), 0
    for time, values in wrist:
        new = same(values, pressures('wrist', _path_command(
            joints['wrist'].joint, 'wrist', replaced.sample(time))))
        old = same(values, pressures('wrist', _path_command(
            joints['wrist'].joint, 'wrist', paths['wrist'].sample(time))))
        assert new or old, time
        after += new and not old and time > replaced.times[0]
    assert after > 5                       # the replacement followed, not the first
    assert wrist[-1][0] >= replaced.end and same(wrist[-1][1], pressures('wrist', (
        position_command(joints['wrist'].joint, LoadTorque(0.0), -0.2, 20.0))))


def test_a_bad_trajectory_is_refused_per_joint(group_node, probe, arm):
    plugin = Plugin(probe)
    plugin.sense()
    trajectories = probe.connected(probe.create_publisher(
        JointTrajectory, f'{GROUP_NS}/joint_trajectory', RELIABLE), 'joint_trajectory')
    # the elbow out of its range, an unknown joint; the wrist's points served
    message = _trajectory(['elbow', 'nosuch', 'wrist'], 0, [0.1, 0.2],
                          [(1.5, 0.0), (0.0, 0.0), (0.05, 0.06)])
    count = len(plugin.sent)
    trajectories.publish(message)
    probe.wait_for(lambda: any('wrist_flexor' in m.name for m in plugin.sent[count:]),
                   'the wrist commanded', again=plugin.sense)
    assert not any('elbow_flexor' in m.name for m in plugin.sent[count:])
    plugin.joint_status('group_node', 'elbow', 'joint_trajectory refused: position 1.5 rad')
    plugin.joint_status('group_node', '', "joint_trajectory: unknown joint(s) 'nosuch'")


def test_a_commands_entries_are_read_by_name_and_refused_with_the_reason():
    requests = {r.name: r for r in conversions.joint_requests(
        ['a', 'b', 'c', 'd', 'e'], [0.1, math.nan, 0.2], [0.5, 0.0, math.inf],
        [], 'topic')}
    assert requests['a'] == ('a', 0.1, 0.5, None, None)
    assert 'position of \'b\' = nan rad is not finite' in requests['b'].error
    assert 'velocity of \'c\' = inf rad/s is not finite' in requests['c'].error
    for name in 'de':
        assert requests[name].error == (f'topic: 3 position values for 5 names: none '
                                        f'for {name!r}')
    effort, = conversions.joint_requests(['a'], [], [math.nan], [0.3], 'topic')
    # a NaN velocity is none (a controller's unset command): the effort is served
    assert effort.position is None and effort.effort == 0.3 and effort.error is None
    nothing, = conversions.joint_requests(['a'], [], [0.1], [], 'topic')
    assert nothing.error == "topic: 'a' without a position or an effort"


def test_hostile_commands_leave_every_valid_joint_served(group_node, probe, arm):
    plugin = Plugin(probe)
    plugin.sense()
    hostile = [
        JointState(name=['', 'x' * 1000, 'elbow'], position=[math.inf, -math.inf, 1e308]),
        JointState(name=[], position=[1.0, 2.0, 3.0], effort=[4.0]),
        JointState(name=['wrist'] * 3, effort=[1e308, -1e308, math.nan]),
        JointState(name=['shoulder', 'elbow'], position=[], velocity=[1e308], effort=[]),
        JointState(name=['elbow'], effort=[math.inf]),
        JointState(name=['wrist'], position=[0.01], velocity=[math.inf]),
    ]
    for message in hostile * 10:
        plugin.commands.publish(message)
    probe.settle(0.5)
    assert group_node.alive()
    # and every joint is served afterwards
    sent = plugin.command(JointState(name=['elbow', 'wrist', 'shoulder'],
                                     position=[0.0, 0.0, 0.0]),
                          {m for j in arm.joints for m in (j.flexor, j.extensor)})
    assert all(math.isfinite(v) for v in sent.values())
