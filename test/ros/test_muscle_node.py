"""The node's wiring, driven from rclpy as users drive it (the numbers are the core's)."""

import json
import math
import os
import subprocess
import sys

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_core import Status, load_parameters, solve_force, solve_pressure
from sfm_muscle.msg import MuscleState
from sfm_muscle.srv import InversePressure, PredictForce

from rostest_support import AMBIENT, BEST_EFFORT, NS, RELIABLE, Inputs, NodeProcess


@pytest.fixture(scope='module')
def muscle():
    return load_parameters()


def test_force_is_the_cores_for_the_same_inputs(muscle_node, probe, muscle):
    inputs = Inputs(probe)
    # (0 Pa at 0.101 m: the stretched straight tube, 1,680 N through its fibres)
    for gauge, length in [(3e5, 0.095), (1e5, 0.1), (4e5, 0.09), (2e5, 0.08), (0.0, 0.101)]:
        state = inputs.send(gauge, length)
        expected = solve_force(muscle, gauge, length)
        probe.wait_for(lambda: inputs.forces and inputs.forces[-1].data == expected.force,
                       f'force {expected.force} N on the force topic')
        assert state.force == expected.force and state.status == int(expected.status)
        assert state.status_label == expected.status.label
        assert state.max_strain == expected.max_strain


def test_no_pull_publishes_zero_force(muscle_node, probe, muscle):
    inputs = Inputs(probe)
    state = inputs.send(0.05e5, 0.095)
    probe.wait_for(lambda: inputs.forces and inputs.forces[-1].data == 0.0,
                   '0 N on the force topic')
    assert solve_force(muscle, 0.05e5, 0.095).status is Status.SLACK
    assert state.status == MuscleState.SLACK


def test_best_effort_and_reliable_pressure_publishers_both_accepted(muscle_node, probe,
                                                                    muscle):
    for qos in (BEST_EFFORT, RELIABLE):
        inputs = Inputs(probe, pressure_qos=qos)
        state = inputs.send(2.5e5, 0.095)
        assert state.force == solve_force(muscle, 2.5e5, 0.095).force


@pytest.mark.parametrize('gauge, length', [
    (math.nan, None), (math.inf, None), (-5e3, None),           # -5 kPa: below ambient
    (None, -0.1), (None, math.nan), (None, 0.0),
])
def test_bad_inputs_publish_no_force_and_a_non_ok_state(muscle_node, probe, gauge, length):
    inputs = Inputs(probe)
    good = inputs.send(2e5, 0.095)
    probe.wait_for(lambda: inputs.forces and inputs.forces[-1].data == good.force,
                   'the force of a good input')
    probe.settle()                    # the forces of the good input's two updates
    count = len(inputs.forces)
    state = inputs.send_pressure(gauge) if length is None else inputs.send_length(length)
    assert state.status == MuscleState.INVALID_INPUT
    assert state.status_label == 'invalid_input' and math.isnan(state.force)
    probe.settle()
    assert len(inputs.forces) == count
    # and the node keeps serving
    again = inputs.send(2e5, 0.095)
    assert again.force == good.force and muscle_node.alive()


def test_no_equilibrium_publishes_no_force(probe, ros_context, muscle):
    weak = muscle.replace(fibre_area=1e-12)     # fibres that cannot hold 5 bar
    assert solve_force(weak, 5e5, 0.1).status is Status.NO_EQUILIBRIUM
    node = NodeProcess('/weak', '-p', 'fibre_area:=1e-12')
    try:
        inputs = Inputs(probe, namespace='/weak')
        state = inputs.send(5e5, 0.1)
        assert state.status == MuscleState.NO_EQUILIBRIUM and math.isnan(state.force)
        probe.settle()
        assert not inputs.forces
        response = probe.call(PredictForce, '/weak/predict_force',
                              PredictForce.Request(pressure=5e5, length=0.1))
        assert not response.success and 'no_equilibrium' in response.message
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_inverse_service_round_trip(muscle_node, probe, muscle):
    response = probe.call(InversePressure, f'{NS}/inverse_pressure',
                          InversePressure.Request(force=150.0, length=0.095))
    assert response.success, response.message
    expected = solve_pressure(muscle, 150.0, 0.095)
    assert response.pressure == expected.pressure
    assert response.state.force == pytest.approx(150.0, rel=1e-12)
    forward = probe.call(PredictForce, f'{NS}/predict_force',
                         PredictForce.Request(pressure=response.pressure, length=0.095))
    assert forward.success and forward.force == pytest.approx(150.0, rel=1e-12)


def test_inverse_uses_the_latest_length_when_none_is_given(muscle_node, probe, muscle):
    Inputs(probe).send(2e5, 0.092)
    for length in (0.0, math.nan):
        response = probe.call(InversePressure, f'{NS}/inverse_pressure',
                              InversePressure.Request(force=300.0, length=length))
        assert response.success
        assert response.pressure == solve_pressure(muscle, 300.0, 0.092).pressure


@pytest.mark.parametrize('force, length, fragment', [
    (1e6, 0.095, 'unreachable'),
    (-1.0, 0.095, 'must be finite and >= 0'),
    (math.nan, 0.095, 'must be finite'),
    (100.0, -0.2, 'length'),
])
def test_inverse_service_refuses_with_a_reason(muscle_node, probe, force, length, fragment):
    response = probe.call(InversePressure, f'{NS}/inverse_pressure',
                          InversePressure.Request(force=force, length=length))
    assert not response.success and fragment in response.message
    assert math.isnan(response.pressure)
    assert muscle_node.alive()


@pytest.mark.parametrize('service, request_, status, fragment', [
    (InversePressure, InversePressure.Request(force=math.nan, length=0.095),
     MuscleState.INVALID_INPUT, 'force = nan N'),
    (InversePressure, InversePressure.Request(force=-1.0, length=0.095),
     MuscleState.INVALID_INPUT, 'force = -1.0 N'),
    (InversePressure, InversePressure.Request(force=100.0, length=-0.2),
     MuscleState.INVALID_INPUT, 'length = -0.2 m'),
    (InversePressure, InversePressure.Request(force=1e6, length=0.095),
     MuscleState.UNREACHABLE, 'unreachable'),
    (PredictForce, PredictForce.Request(pressure=math.nan, length=0.095),
     MuscleState.INVALID_INPUT, 'pressure nan Pa'),
    (PredictForce, PredictForce.Request(pressure=-5e3, length=0.095),
     MuscleState.INVALID_INPUT, 'pressure gauge pressure -5000 Pa'),
    (PredictForce, PredictForce.Request(pressure=2e5, length=-0.1),
     MuscleState.INVALID_INPUT, 'length = -0.1 m'),
])
def test_a_failed_answer_carries_its_true_status(muscle_node, probe, service, request_,
                                                 status, fragment):
    # the state of a refused answer is what /muscle/state would say for those inputs
    name = 'inverse_pressure' if service is InversePressure else 'predict_force'
    response = probe.call(service, f'{NS}/{name}', request_)
    assert not response.success and fragment in response.message, response.message
    assert response.state.status == status
    assert response.state.status_label == Status(status).label
    assert math.isnan(response.state.force)


def test_feed_forward_stream(muscle_node, probe, muscle):
    inputs = Inputs(probe)
    inputs.send(2e5, 0.095)
    targets = probe.connected(
        probe.create_publisher(Float64, f'{NS}/force_target', RELIABLE),
        'the node to subscribe to force_target')
    commands = probe.collect(FluidPressure, f'{NS}/pressure_command')

    def stream(target):
        # a length sensor streams beside the targets: a command needs a fresh length
        inputs.length.publish(Float64(data=0.095))
        targets.publish(Float64(data=target))

    for target in (50.0, 150.0, 1200.0):
        count = len(commands)
        probe.wait_for(lambda: len(commands) > count, 'a pressure command',
                       again=lambda: stream(target))
        gauge = commands[-1].fluid_pressure - AMBIENT     # same reference as the input
        assert solve_force(muscle, gauge, 0.095).force == pytest.approx(target, rel=1e-9)
    count = len(commands)
    targets.publish(Float64(data=1e7))                    # unreachable: no command
    targets.publish(Float64(data=-3.0))                   # invalid: no command
    probe.settle()
    assert len(commands) == count


def _parameter(name, value):
    if isinstance(value, int):
        return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                                         integer_value=value))
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))


def test_parameters_are_validated_as_a_whole(muscle_node, probe, muscle):
    service = f'{NS}/muscle_node/set_parameters'
    inputs = Inputs(probe)
    before = inputs.send(3e5, 0.095).force
    # rejected by the descriptor's range, and by the core's cross-field rule
    for name, value, fragment in [('fibre_count', 1, ''),
                                  ('end_cap_radius', 0.005, 'smaller than')]:
        result = probe.call(SetParameters, service, SetParameters.Request(
            parameters=[_parameter(name, value)])).results[0]
        assert not result.successful and fragment in result.reason
    assert inputs.send(3e5, 0.095).force == before
    # an atomic set with one bad value changes nothing
    result = probe.call(SetParametersAtomically, f'{NS}/muscle_node/set_parameters_atomically',
                        SetParametersAtomically.Request(parameters=[
                            _parameter('fibre_count', 16),
                            _parameter('chamber_radius', 0.008)])).result
    assert not result.successful and 'chamber_radius' in result.reason
    assert inputs.send(3e5, 0.095).force == before
    # accepted: the model changes, as the core says it should
    result = probe.call(SetParameters, service, SetParameters.Request(
        parameters=[_parameter('fibre_count', 16)])).results[0]
    assert result.successful
    assert inputs.send(3e5, 0.095).force == solve_force(
        muscle.replace(fibre_count=16), 3e5, 0.095).force
    probe.call(SetParameters, service, SetParameters.Request(
        parameters=[_parameter('fibre_count', muscle.fibre_count)]))
    assert inputs.send(3e5, 0.095).force == before


def test_diagnostics_report_ok_then_error(muscle_node, probe):
    inputs = Inputs(probe)
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')

    def latest(level, cause):
        # the node's latest diagnostic: other nodes of the run may publish /diagnostics too
        def ours():
            return [s for a in diagnostics for s in a.status
                    if s.name == f'{NS}/muscle_node'][-1:]
        return lambda: any(s.level == level and cause in s.message for s in ours())

    def held(gauge, length):
        # the inputs sent again while the test waits: the diagnostic comes at 1 Hz and an
        # input sent once is stale after input_timeout (1 s), which is a WARN of its own
        return lambda: inputs.publish(gauge, length)

    def served_at(gauge, length):
        def again():
            targets.publish(Float64(data=150.0))
            inputs.publish(gauge, length)
        return again

    targets = probe.connected(probe.create_publisher(Float64, f'{NS}/force_target',
                                                     RELIABLE), 'force_target')
    inputs.send(2e5, 0.095)
    # with a good target: the module's node WARNs for a target an earlier test refused
    # until one is served
    probe.wait_for(latest(DiagnosticStatus.OK, 'ok: valid equilibrium'), 'an OK diagnostic',
                   again=served_at(2e5, 0.095))
    inputs.send(math.nan, 0.095)
    probe.wait_for(latest(DiagnosticStatus.ERROR, 'invalid_input'),
                   'an ERROR diagnostic for the NaN pressure', again=held(math.nan, 0.095))
    inputs.send(2e5, 0.07)        # strain above the limit
    probe.wait_for(latest(DiagnosticStatus.WARN, 'strain_limit'),
                   'a WARN diagnostic for the strain', again=held(2e5, 0.07))


def test_namespace_places_the_node(probe, ros_context):
    node = NodeProcess('/left_arm/biceps', '-p', 'pressure_reference:=gauge')
    try:
        inputs = Inputs(probe, namespace='/left_arm/biceps', reference='gauge')
        state = inputs.send(3e5, 0.095)
        assert state.force == solve_force(load_parameters(), 3e5, 0.095).force
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_stale_inputs_warn(probe, ros_context):
    node = NodeProcess('/stale', '-p', 'input_timeout:=0.2')
    try:
        inputs = Inputs(probe, namespace='/stale')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        inputs.send(2e5, 0.095)
        probe.wait_for(lambda: any(
            s.name.startswith('/stale') and s.level == DiagnosticStatus.WARN
            and 'stale' in s.message for a in diagnostics for s in a.status),
            'a stale-input warning')
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_sfm_ros_client_talks_to_the_node(muscle_node, probe, muscle):
    client = [sys.executable, '-m', 'sfm_ros.client', '--namespace', NS]
    environment = dict(os.environ)
    result = subprocess.run(client + ['inverse', '--force', '150', '--length', '0.095'],
                            capture_output=True, text=True, env=environment, timeout=60)
    assert result.returncode == 0, result.stderr
    answer = json.loads(result.stdout.splitlines()[-1])
    assert answer['success'] and answer['pressure'] == solve_pressure(muscle, 150.0,
                                                                      0.095).pressure
    # an answer with success: false is printed, and exits with 3 for scripts to stop on
    result = subprocess.run(client + ['inverse', '--force', '1e9', '--length', '0.095'],
                            capture_output=True, text=True, env=environment, timeout=60)
    answer = json.loads(result.stdout.splitlines()[-1])
    assert result.returncode == 3 and not answer['success'] and answer['pressure'] is None
    assert answer['state']['status'] == Status.UNREACHABLE
    result = subprocess.run(client + ['pub', '--pressure', '3e5', '--length', '0.095',
                                      '--count', '3'],
                            capture_output=True, text=True, env=environment, timeout=60)
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.splitlines()[-1])
    assert last['force'] == solve_force(muscle, 3e5, 0.095).force
    result = subprocess.run(client + ['--namespace', '/nobody', '--timeout', '0.5',
                                      'predict', '--pressure', '1e5'], capture_output=True,
                            text=True, env=environment, timeout=60)
    assert result.returncode == 3 and 'not available' in result.stderr     # no answer
    result = subprocess.run(client + ['--timeout', '0', 'predict', '--pressure', '1e5'],
                            capture_output=True, text=True, env=environment, timeout=60)
    assert result.returncode == 2 and "'0': expected seconds" in result.stderr


def test_state_is_stamped_with_the_newest_input(muscle_node, probe):
    inputs = Inputs(probe)
    inputs.send(2e5, 0.095)
    stamp = probe.get_clock().now().to_msg()
    stamp.sec += 1000                          # unmistakably the message's own stamp
    reading = FluidPressure(fluid_pressure=2.2e5 + AMBIENT)
    reading.header.stamp = stamp
    probe.wait_for(lambda: inputs.states and inputs.states[-1].pressure == 2.2e5,
                   'the state of the stamped pressure',
                   again=lambda: inputs.pressure.publish(reading))
    state = inputs.states[-1]
    assert (state.header.stamp.sec, state.header.stamp.nanosec) == (stamp.sec,
                                                                    stamp.nanosec)
    # a length (Float64 has no stamp) is stamped with its arrival time
    before = probe.get_clock().now().nanoseconds
    state = inputs.send_length(0.094)
    stamped = state.header.stamp.sec * 10**9 + state.header.stamp.nanosec
    assert before - 10**9 <= stamped <= probe.get_clock().now().nanoseconds


def test_no_command_from_a_stale_length(probe, ros_context, muscle):
    # once the length is older than input_timeout, a force target sends no command and
    # the diagnostics say ERROR; a fresh length brings the commands back
    node = NodeProcess('/stale', '-p', 'input_timeout:=0.3')
    try:
        inputs = Inputs(probe, namespace='/stale')
        targets = probe.connected(
            probe.create_publisher(Float64, '/stale/force_target', RELIABLE),
            'the node to subscribe to force_target')
        commands = probe.collect(FluidPressure, '/stale/pressure_command')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')

        def fresh_target():
            inputs.length.publish(Float64(data=0.095))
            targets.publish(Float64(data=150.0))

        inputs.send(2e5, 0.095)
        probe.wait_for(lambda: commands, 'a pressure command', again=fresh_target)

        def said(level, fragment):
            def ours():         # the node's latest: other nodes publish /diagnostics too
                return [s for a in diagnostics for s in a.status
                        if s.name == '/stale/muscle_node'][-1:]
            return lambda: any(s.level == level and fragment in s.message for s in ours())

        # targets alone, the length no longer streaming
        probe.wait_for(said(DiagnosticStatus.ERROR, 'length is stale'),
                       'an ERROR saying the length is stale',
                       again=lambda: targets.publish(Float64(data=150.0)))
        count = len(commands)
        targets.publish(Float64(data=150.0))
        probe.settle()
        assert len(commands) == count
        probe.wait_for(lambda: len(commands) > count, 'a command from a fresh length',
                       again=fresh_target)
        probe.wait_for(lambda: not said(DiagnosticStatus.ERROR, '')(),
                       'the ERROR to clear', again=fresh_target)
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output
