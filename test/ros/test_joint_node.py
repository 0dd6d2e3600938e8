"""The joint node's wiring, driven from rclpy (the numbers are sfm_core.joint's)."""

import dataclasses
import json
import math
import signal
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_core import Status
from sfm_core.joint import joint_forward, joint_inverse, least_co_contraction, load_joint
from sfm_muscle.msg import JointTarget
from sfm_muscle.srv import JointPressures

from rostest_support import AMBIENT, EXECUTABLE, RELIABLE, ROOT, NodeProcess, package_prefix

NS = '/elbow'
JOINT_CONFIG = ROOT / 'config' / 'joint.yaml'
JOINT_EXECUTABLE = [str(EXECUTABLE.with_name('joint_node'))]
BAR = 1e5


def start(namespace=NS, *ros_args, params_file=JOINT_CONFIG):
    """The joint node as its own process (the installed executable)."""
    return NodeProcess(namespace, *ros_args, params_file=params_file,
                       command=JOINT_EXECUTABLE)


@pytest.fixture(scope='module')
def joint_node(ros_context):
    node = start(NS, '-p', 'joint_name:=elbow')
    yield node
    code, output = node.stop()
    assert code == 0, f'joint_node exited with {code}:\n{output}'


@pytest.fixture(scope='module')
def joint():
    return load_joint()


class JointInputs:
    """Publishers of the joint's inputs, and its outputs gathered."""

    def __init__(self, probe, namespace=NS):
        self.probe, self.namespace = probe, namespace

        def publisher(kind, topic):
            return probe.connected(probe.create_publisher(kind, f'{namespace}/{topic}',
                                                          RELIABLE), f'the node on {topic}')

        self.joint_states = publisher(JointState, 'joint_states')
        self.pressures = [publisher(FluidPressure, f'{m}/pressure')
                          for m in ('flexor', 'extensor')]
        self.target = publisher(JointTarget, 'target')
        self.torques = probe.collect(Float64, f'{namespace}/torque')
        self.stiffnesses = probe.collect(Float64, f'{namespace}/stiffness')
        self.commands = [probe.collect(FluidPressure, f'{namespace}/{m}/pressure_command')
                         for m in ('flexor', 'extensor')]
        self.diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        for topic in ('torque', 'stiffness', 'flexor/pressure_command'):
            probe.wait_for(lambda: probe.count_publishers(f'{namespace}/{topic}') > 0,
                           f'the node to publish {topic}')

    def publish(self, angle, p1, p2, names=('shoulder', 'elbow', 'wrist')):
        """Publish an angle (of 'elbow', among others) and two gauge pressures."""
        positions = [0.3, angle, -0.2][:len(names)]
        self.joint_states.publish(JointState(name=list(names), position=positions))
        for publisher, gauge in zip(self.pressures, (p1, p2)):
            publisher.publish(FluidPressure(fluid_pressure=gauge + AMBIENT))

    def send(self, angle, p1, p2, expected):
        """Publish until the torque and stiffness of ``expected`` (a JointState) arrive."""
        def arrived():
            return (self.torques and self.torques[-1].data == expected.torque
                    and self.stiffnesses and self.stiffnesses[-1].data == expected.stiffness)

        self.probe.wait_for(arrived, f'torque {expected.torque} N m',
                            again=lambda: self.publish(angle, p1, p2))

    def diagnosis(self, level, fragment='', again=None):
        """Wait for a diagnostic of the node at ``level`` whose message has ``fragment``."""
        def seen():
            # the node's latest: other nodes of the run may publish /diagnostics too
            ours = [s for a in self.diagnostics for s in a.status
                    if s.name == f'{self.namespace}/joint_node'][-1:]
            return any(s.level == level and fragment in s.message for s in ours)
        self.probe.wait_for(seen, f'a diagnostic at level {level!r} saying {fragment!r}',
                            again=again)


def test_torque_and_stiffness_are_the_cores(joint_node, probe, joint):
    inputs = JointInputs(probe)
    for angle, p1, p2 in [(0.0, 2 * BAR, 2 * BAR), (0.3, 3 * BAR, 0.5 * BAR),
                          (-0.4, 0.0, 2.5 * BAR)]:
        expected = joint_forward(joint, angle, p1, p2)
        assert expected.status is Status.OK
        inputs.send(angle, p1, p2, expected)
    inputs.diagnosis(DiagnosticStatus.OK, 'ok')


@pytest.mark.parametrize('angle, p1, fragment', [
    (0.7, 2 * BAR, 'outside'),                 # past max_angle
    (math.nan, 2 * BAR, 'not finite'),
    (0.1, -0.1 * BAR, 'below ambient'),
])
def test_bad_inputs_publish_nothing_and_the_node_keeps_serving(joint_node, probe, joint,
                                                               angle, p1, fragment):
    inputs = JointInputs(probe)
    good = joint_forward(joint, 0.1, 2 * BAR, BAR)
    inputs.send(0.1, 2 * BAR, BAR, good)
    inputs.publish(angle, p1, BAR)
    inputs.diagnosis(DiagnosticStatus.ERROR, fragment)
    count = len(inputs.torques)
    probe.settle()
    assert len(inputs.torques) == count and joint_node.alive()
    inputs.send(0.2, 2 * BAR, BAR, joint_forward(joint, 0.2, 2 * BAR, BAR))


def test_joint_states_without_the_joint_are_ignored(joint_node, probe, joint):
    inputs = JointInputs(probe)
    good = joint_forward(joint, 0.15, 2 * BAR, BAR)
    inputs.send(0.15, 2 * BAR, BAR, good)
    inputs.joint_states.publish(JointState(name=['knee'], position=[0.4]))
    # the angle stays 0.15 rad: a new pressure is served there
    inputs.send(0.15, 2.5 * BAR, BAR, joint_forward(joint, 0.15, 2.5 * BAR, BAR))


def test_a_target_gives_the_cores_two_pressure_commands(joint_node, probe, joint):
    inputs = JointInputs(probe)
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(joint, 0.1, 2 * BAR, BAR))
    for stiffness in (20.0, math.nan):
        expected = (joint_inverse(joint, 0.1, 2.0, stiffness) if math.isfinite(stiffness)
                    else least_co_contraction(joint, 0.1, 2.0))
        assert expected.status is Status.OK
        target = JointTarget(torque=2.0, stiffness=stiffness)
        target.header.stamp.sec = 42 + len(inputs.commands[0])
        wanted = (expected.flexor_pressure + AMBIENT, expected.extensor_pressure + AMBIENT)

        def arrived():
            return all(c and c[-1].fluid_pressure == w and c[-1].header.stamp.sec
                       == target.header.stamp.sec for c, w in zip(inputs.commands, wanted))

        def stream():
            # joint_states streams beside the targets: a command needs a fresh angle
            inputs.publish(0.1, 2 * BAR, BAR)
            inputs.target.publish(target)

        probe.wait_for(arrived, f'the commands {wanted}', again=stream)


def test_an_unreachable_target_sends_no_command(joint_node, probe, joint):
    inputs = JointInputs(probe)
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(joint, 0.1, 2 * BAR, BAR))
    probe.settle()
    count = len(inputs.commands[0])
    inputs.target.publish(JointTarget(torque=500.0, stiffness=20.0))
    inputs.target.publish(JointTarget(torque=math.inf, stiffness=20.0))
    probe.settle()
    assert len(inputs.commands[0]) == count and joint_node.alive()


def test_the_service_answers_as_the_core(joint_node, probe, joint):
    inputs = JointInputs(probe)
    inputs.send(-0.2, 2 * BAR, BAR, joint_forward(joint, -0.2, 2 * BAR, BAR))
    service = f'{NS}/joint_pressures'
    for angle in (0.25, math.nan):             # NaN: the latest measured angle, -0.2
        expected = joint_inverse(joint, -0.2 if math.isnan(angle) else angle, -1.0, 25.0)
        response = probe.call(JointPressures, service, JointPressures.Request(
            angle=angle, torque=-1.0, stiffness=25.0))
        assert response.success and response.status == 'ok', response.message
        assert (response.flexor_pressure, response.extensor_pressure) == (
            expected.flexor_pressure, expected.extensor_pressure)
        forward = joint_forward(joint, expected.angle, response.flexor_pressure,
                                response.extensor_pressure)
        assert forward.torque == pytest.approx(-1.0, rel=1e-9)
        assert forward.stiffness == pytest.approx(25.0, rel=1e-9)


@pytest.mark.parametrize('angle, torque, stiffness, status, fragment', [
    (0.1, 500.0, 20.0, 'unreachable', 'nearest reachable'),
    (0.1, 1.0, 1e6, 'unreachable', 'nearest reachable'),
    (2.0, 1.0, 20.0, 'invalid_input', 'outside'),
    (0.1, math.inf, 20.0, 'invalid_input', 'torque = inf N m'),
    (0.1, 1.0, -math.inf, 'invalid_input', 'stiffness = -inf N m/rad'),
])
def test_the_service_refuses_with_the_nearest_reachable_target(
        joint_node, probe, joint, angle, torque, stiffness, status, fragment):
    response = probe.call(JointPressures, f'{NS}/joint_pressures', JointPressures.Request(
        angle=angle, torque=torque, stiffness=stiffness))
    assert not response.success and response.status == status
    assert fragment in response.message, response.message
    assert math.isnan(response.flexor_pressure) and math.isnan(response.extensor_pressure)
    if status == 'unreachable':
        nearest = joint_inverse(joint, angle, response.reachable_torque,
                                response.reachable_stiffness)
        assert nearest.status is Status.OK


def _parameter(name, value):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))


def test_parameters_are_validated_as_a_whole(joint_node, probe, joint):
    inputs = JointInputs(probe)
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(joint, 0.1, 2 * BAR, BAR))
    service = f'{NS}/joint_node/set_parameters'
    for name, value, fragment in [('pulley_radius', 20.0, ''),           # the descriptor
                                  ('flexor.end_cap_radius', 0.005, 'smaller than'),
                                  ('max_angle', -0.6, 'angle range')]:
        result = probe.call(SetParameters, service, SetParameters.Request(
            parameters=[_parameter(name, value)])).results[0]
        assert not result.successful and fragment in result.reason
    changed = dataclasses.replace(joint, flexor=joint.flexor.replace(fibre_area=3e-7))
    result = probe.call(SetParameters, service, SetParameters.Request(
        parameters=[_parameter('flexor.fibre_area', 3e-7)])).results[0]
    assert result.successful
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(changed, 0.1, 2 * BAR, BAR))
    probe.call(SetParameters, service, SetParameters.Request(
        parameters=[_parameter('flexor.fibre_area', joint.flexor.fibre_area)]))
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(joint, 0.1, 2 * BAR, BAR))


def test_a_misspelled_nested_parameter_is_one_fatal_line(ros_context, tmp_path):
    text = JOINT_CONFIG.read_text().replace('fibre_area:', 'fibre_aera:', 1)
    path = tmp_path / 'joint.yaml'
    path.write_text(text)
    node = start('/bad_joint', params_file=path)
    output, _ = node.process.communicate(timeout=30)
    lines = [line for line in output.splitlines() if line.strip()]
    assert node.process.returncode == 2, output
    assert len(lines) == 1 and '[FATAL]' in lines[0]
    assert "flexor.fibre_aera" in lines[0] and "did you mean 'flexor.fibre_area'" in lines[0]


def test_sigterm_ends_it_cleanly(ros_context, probe):
    node = start('/joint_to_stop')
    JointInputs(probe, '/joint_to_stop')
    code, output = node.stop(signal.SIGTERM)
    assert code == 0 and 'Traceback' not in output, output


def test_the_client_calls_the_service(joint_node, probe, joint):
    # as the README's worked example: sfm-ros --namespace /elbow joint-pressures ...
    result = subprocess.run([str(package_prefix() / 'bin' / 'sfm-ros'), '--namespace', NS,
                             'joint-pressures', '--angle', '0.1', '--torque', '2',
                             '--stiffness', '20'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    answer = json.loads(result.stdout)
    expected = joint_inverse(joint, 0.1, 2.0, 20.0)
    assert answer['success'] and answer['status'] == 'ok'
    assert answer['flexor_pressure'] == expected.flexor_pressure
    assert answer['extensor_pressure'] == expected.extensor_pressure


HOSTILE = [math.nan, math.inf, -math.inf, 0.0, -1.0, 5e-324, 1e30, 1e300, -1e300, 1e-300]


def test_a_hostile_stream_leaves_the_node_serving(joint_node, probe, joint):
    inputs = JointInputs(probe)
    inputs.send(0.1, 2 * BAR, BAR, joint_forward(joint, 0.1, 2 * BAR, BAR))
    service = f'{NS}/joint_pressures'
    for value in HOSTILE:
        inputs.joint_states.publish(JointState(name=['elbow'], position=[value]))
        inputs.joint_states.publish(JointState(name=['elbow', 'knee'], position=[0.2]))
        for publisher in inputs.pressures:
            publisher.publish(FluidPressure(fluid_pressure=value))
        inputs.target.publish(JointTarget(torque=value, stiffness=value))
        inputs.target.publish(JointTarget(torque=2.0, stiffness=value))
        for request in (JointPressures.Request(angle=value, torque=2.0, stiffness=20.0),
                        JointPressures.Request(angle=0.1, torque=value, stiffness=value)):
            response = probe.call(JointPressures, service, request)
            assert response.message
            if response.success:
                assert 0.0 <= response.flexor_pressure <= joint.max_pressure
                assert 0.0 <= response.extensor_pressure <= joint.max_pressure
    probe.settle()
    assert joint_node.alive()
    assert all(math.isfinite(m.data) for m in inputs.torques + inputs.stiffnesses)
    assert all(AMBIENT <= m.fluid_pressure <= AMBIENT + joint.max_pressure
               for c in inputs.commands for m in c)
    # and the next valid inputs get the core's values
    inputs.send(-0.2, 1.5 * BAR, 2.5 * BAR, joint_forward(joint, -0.2, 1.5 * BAR, 2.5 * BAR))


def test_a_pressure_reference_it_does_not_know_is_refused_at_start(ros_context):
    # it used to start and read every pressure as gauge
    node = start('/bad_reference', '-p', 'pressure_reference:=absolut')
    output, _ = node.process.communicate(timeout=30)
    assert node.process.returncode == 2, output
    assert '[FATAL]' in output and "pressure_reference = 'absolut'" in output, output


def test_no_command_from_a_stale_angle(ros_context, probe, joint):
    # joint_states that no longer list the joint leave its angle to go stale: the
    # targets then send no commands (ERROR in the diagnostics) until it comes again
    node = start('/stale_elbow', '-p', 'joint_name:=elbow', '-p', 'input_timeout:=0.3')
    try:
        inputs = JointInputs(probe, namespace='/stale_elbow')
        target = JointTarget(torque=2.0, stiffness=math.nan)

        def fresh():
            inputs.publish(0.1, 2 * BAR, BAR)
            inputs.target.publish(target)

        probe.wait_for(lambda: inputs.commands[0], 'a pressure command', again=fresh)

        def other_joints():
            inputs.joint_states.publish(JointState(name=['knee'], position=[0.4]))
            inputs.target.publish(target)

        inputs.diagnosis(DiagnosticStatus.ERROR, 'is stale', again=other_joints)
        count = len(inputs.commands[0])
        other_joints()
        probe.settle()
        assert len(inputs.commands[0]) == count
        probe.wait_for(lambda: len(inputs.commands[0]) > count, 'a command again',
                       again=fresh)
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output
