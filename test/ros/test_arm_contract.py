"""ros2_control's topic contract end to end: the plugin's emulation drives the simulated arm.

The arm plant node and the group node run in /arm, each its own process, as
test_arm_plant.py starts them.

The probe plays joint_state_topic_hardware_interface/JointStateTopicSystem as its
write() and read() do: every cycle it publishes one sensor_msgs/JointState on
joint_commands_topic (rclcpp::QoS(1): reliable, depth 1) naming its joints in its
hardware block's order (here shuffled against the group file's, and a subset), with a
position and an effort per joint (both declared; the effort command 0.0, never
claimed), and only while the summed |state - command| of the positions is above its
trigger_joint_command_threshold (1e-5 rad); it reads joint_states_topic with
SensorDataQoS. Both topics are config/arm.ros2_control.xacro's (/arm/robot_joint_commands
and /arm/robot_joint_states), so that the block's names are the ones that drive the
arm. Nothing else talks to the nodes: the arm plant publishes the sensors, the group
node's pressure_commands drive the arm plant's regulators.
"""

import xml.etree.ElementTree as ElementTree

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState

from sfm_core.control import LoadTorque, position_command
from sfm_core.group import load_group
from sfm_core.joint import joint_forward
from sfm_muscle.msg import MuscleValues
from rostest_support import AMBIENT, ARM_PLANT, CONFIG, EXECUTABLE, ROOT, NodeProcess

ARM_FILE = CONFIG.with_name('arm.yaml')
GROUP = [str(EXECUTABLE.with_name('group_node'))]
NS = '/arm'


def _plugin_parameters() -> dict:
    """The JointStateTopicSystem's parameters in config/arm.ros2_control.xacro."""
    hardware = ElementTree.parse(ROOT / 'config' / 'arm.ros2_control.xacro').find(
        'ros2_control/hardware/{http://www.ros.org/wiki/xacro}unless')
    return {p.get('name'): p.text.strip() for p in hardware.findall('param')}


#: the plugin's topics as the arm's <ros2_control> block sets them (docs/ros2_control.md)
PLUGIN = _plugin_parameters()
#: JointStateTopicSystem's command publisher: rclcpp::QoS(1)
PLUGIN_COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: the plugin's default trigger_joint_command_threshold [rad]: no command is published
#: while the summed |position state - position command| is at most this
TRIGGER_THRESHOLD = 1e-5
#: The load torque [N m] on every joint: the arm plant's load_torque and each joint's
#: load_torque in the group node, the same (the model equals the plant), and K* of
#: every joint's position commands [N m/rad].
LOAD, STIFFNESS = 0.1, 20.0
#: Every chamber's gauge pressure [Pa] at the start: co-contracted (13-24 N m/rad), so
#: that the load turns each joint only to a rest a few mrad away until it is commanded
#: (at 0 Pa the muscles are slack and the load would carry the joint off its range).
START_PRESSURE = 1e5
#: Settled: within SETTLED rad of the commanded position, slower than RESTING rad/s.
#: The static equilibrium at the commanded pressures is theta* itself (the arm plant's
#: muscles are the group node's model, its load the one the command balances; the joint
#: inverse's root is exact to ~1e-12 rad and a fixed step keeps a rest point exactly), so
#: what is left when the test looks is the transient alone: the joint's ringing decays
#: at zeta omega_n = c / (2 I) = 50 /s (inertia 2e-4 kg m^2, damping 0.02 N m s/rad)
#: and the regulators' lag at 1 / 0.02 s, both from ~0.2 rad to 1e-6 rad within ~0.3 s
#: of the arm's time. 1e-6 rad per joint keeps three joints' sum below the plugin's
#: trigger threshold, so that the emulated plugin falls silent as the real one would.
SETTLED, RESTING = 1e-6, 1e-4
#: The plant steps slower than real time as plain Python beside the group node.
SETTLE_TIMEOUT = 120.0
#: How many of the arm plant's steps before and after a state's stamp the pressures the
#: group node held may be: a state stamped by a step's joint_states is at the last
#: pressures the group node had read, up to 18 steps older in motion here (its queue of
#: pressures behind its joint_states on a loaded machine), or a step newer (the two
#: topics are delivered apart).
BEFORE, AFTER = 200, 20
#: The trajectory: the plugin's joints (its block's order) and their positions [rad],
#: one step after the other, each held until reached. The second plugin's block is a
#: subset: the elbow is left to hold its last pressures.
TRAJECTORY = [
    (['wrist', 'shoulder', 'elbow'], [0.15, -0.2, 0.1]),
    (['elbow', 'shoulder', 'wrist'], [-0.1, 0.25, -0.05]),
    (['wrist', 'shoulder'], [0.3, 0.05]),
]


def _nanoseconds(stamp) -> int:
    return stamp.sec * 10 ** 9 + stamp.nanosec


@pytest.fixture
def arm(ros_context):
    """The arm plant and the group node in /arm, the same load on both; both exit 0."""
    settings = []
    for joint in ('shoulder', 'elbow', 'wrist'):
        settings += ['-p', f'{joint}.load_torque:={LOAD}',
                     '-p', f'{joint}.command_stiffness:={STIFFNESS}']
    nodes = {'arm_plant_node': NodeProcess(NS, '-p', f'load_torque:={LOAD}', '-p',
                                           f'initial_pressure:={START_PRESSURE}',
                                           params_file=None, command=ARM_PLANT),
             'group_node': NodeProcess(NS, *settings, params_file=ARM_FILE, command=GROUP)}
    yield nodes
    for name, node in nodes.items():
        code, output = node.stop()
        assert code == 0, f'{name} exited with {code}:\n{output}'
        assert 'Traceback' not in output, output


@pytest.fixture(scope='module')
def group():
    return load_group(ARM_FILE)


class States:
    """The group node's robot_joint_states as the plugin subscribes to them."""

    def __init__(self, probe):
        self.messages, self.latest = [], {}   # joint -> (position, velocity, effort)
        probe.create_subscription(JointState, PLUGIN['joint_states_topic'],
                                  self._on_state, qos_profile_sensor_data)

    def _on_state(self, message):
        self.messages.append(message)
        self.latest.update({n: (p, v, e) for n, p, v, e in zip(
            message.name, message.position, message.velocity, message.effort)})


class Plugin:
    """JointStateTopicSystem over ``joints`` (its hardware block's order)."""

    def __init__(self, probe, joints, states):
        self.probe, self.joints, self.states = probe, list(joints), states   # a States
        self.publisher = probe.connected(probe.create_publisher(
            JointState, PLUGIN['joint_commands_topic'], PLUGIN_COMMAND_QOS),
            'the group node subscribed to robot_joint_commands')
        self.position = dict.fromkeys(self.joints, 0.0)    # the plugin's initial commands
        self.effort = dict.fromkeys(self.joints, 0.0)
        self.stamps = set()           # of the commands it published [ns]

    def read(self):
        """The latest state of each of its joints: name -> (position, velocity, effort)."""
        return {name: self.states.latest[name] for name in self.joints
                if name in self.states.latest}

    def write(self):
        """One cycle's command, published unless the positions are within the threshold."""
        state = self.read()
        if len(state) == len(self.joints) and sum(
                abs(state[n][0] - self.position[n]) for n in self.joints) <= TRIGGER_THRESHOLD:
            return
        message = JointState(name=self.joints,
                             position=[self.position[n] for n in self.joints],
                             effort=[self.effort[n] for n in self.joints])
        message.header.stamp = self.probe.get_clock().now().to_msg()
        self.publisher.publish(message)
        self.stamps.add(_nanoseconds(message.header.stamp))


def test_a_position_trajectory_through_the_plugins_topics(arm, probe, group):
    joints = {member.name: member for member in group.joints}
    states = States(probe)
    # every pressures message of the arm plant, by stamp: the group node's inputs
    pressures = {}

    def on_pressures(message):
        pressures[_nanoseconds(message.header.stamp)] = {
            n: v - AMBIENT for n, v in zip(message.name, message.value)}
    probe.create_subscription(MuscleValues, f'{NS}/pressures', on_pressures,
                              QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    sent = probe.collect(MuscleValues, f'{NS}/pressure_commands',
                         QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    # and the arm plant's pressures reaching the probe: each subscription is matched on
    # its own, and a run whose pressures came late had no state to check (0 > 100)
    probe.wait_for(lambda: len(states.latest) == 3 and len(pressures) > 10,
                   "the group node's states of the arm's three joints, and the arm plant's "
                   'pressures', timeout=30.0)
    held = {}                                     # joint -> the position it was sent
    for names, positions in TRAJECTORY:
        plugin = Plugin(probe, names, states)
        plugin.position.update(zip(names, positions))
        held.update(zip(names, positions))
        count = len(sent)

        def reached():
            latest = states.latest
            return all(name in latest and abs(latest[name][0] - angle) < SETTLED
                       and abs(latest[name][1]) < RESTING for name, angle in held.items())
        probe.wait_for(reached, f'every joint at {held}', timeout=SETTLE_TIMEOUT,
                       again=plugin.write)

        # the pressures the group node sent for these commands (stamped with their
        # stamps): the core's position command (theta* against the load at K*), whose
        # torque balances the load there
        def answered():
            return [m for m in sent[count:] if _nanoseconds(m.header.stamp) in plugin.stamps]
        probe.wait_for(answered, "the group node's pressure_commands for them")
        answers = answered()
        assert answers and all(set(m.name) == {
            m for n in names for m in (joints[n].flexor, joints[n].extensor)}
            for m in answers)
        assert all(list(m.value) == list(answers[0].value) for m in answers)
        gauges = {n: v - AMBIENT for n, v in zip(answers[0].name, answers[0].value)}
        for name, angle in zip(names, positions):
            member = joints[name]
            command = position_command(member.joint, LoadTorque(LOAD), angle, STIFFNESS)
            assert command.reason == ''
            assert gauges[member.flexor] == pytest.approx(command.flexor_pressure, rel=1e-9)
            assert gauges[member.extensor] == pytest.approx(command.extensor_pressure,
                                                            rel=1e-9)
            state = joint_forward(member.joint, angle, gauges[member.flexor],
                                  gauges[member.extensor])
            assert state.torque == pytest.approx(-LOAD, abs=1e-9)
            assert state.stiffness == pytest.approx(STIFFNESS, rel=1e-9)

    # each state's effort: sfm joint forward's torque at its angle and at the pressures
    # the group node held then: the arm plant's message of its stamp, or one near it
    # (BEFORE, AFTER). Each step's pressures give another torque while the joints move
    # (~1e-5 N m apart), so an effort computed otherwise matches none of them to 1e-9.
    # (300 of them, spread over the whole run: the solves are plain Python here)
    stamps = sorted(pressures)
    order = {stamp: index for index, stamp in enumerate(stamps)}
    checked, unmatched = 0, []
    messages = states.messages
    for message in messages[::max(1, len(messages) // 300)]:
        stamp = _nanoseconds(message.header.stamp)
        if stamp not in order:
            continue
        at = order[stamp]
        candidates = [pressures[s] for s in stamps[max(at - BEFORE, 0):at + AFTER + 1]]
        for name, angle, effort in zip(message.name, message.position, message.effort):
            member = joints[name]
            torques = [joint_forward(member.joint, angle, p[member.flexor],
                                     p[member.extensor]).torque for p in candidates]
            if min(abs(effort - t) for t in torques) > 1e-9:
                unmatched.append((name, effort, torques))
            checked += 1
    assert checked > 100
    # a state whose pressures never reached the probe (its three 1 kHz subscriptions lose
    # a message now and then: colcon test's run saw one such state of some 300) matches
    # none of its neighbours; a few may, never many: an effort computed otherwise than
    # joint_forward at the held pressures matches none at all
    assert len(unmatched) <= 0.02 * checked, (len(unmatched), checked, unmatched[:3])
