"""The node against hostile inputs, its own defects, bad start-ups and repeated signals."""

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_core import load_parameters, solve_force
from sfm_muscle.srv import InversePressure, PredictForce

from rostest_support import AMBIENT, CONFIG, EXECUTABLE, NS, RELIABLE, Inputs, NodeProcess

HOSTILE = [math.nan, math.inf, -math.inf, 0.0, 5e-324, 2.2e-308, 1e30, 1e308, -1e30]
HOSTILE_LENGTHS = [1e-300, 1e300, 0.0, 5e-324, math.nan, math.inf, -math.inf, -0.1]
FAULTY = Path(__file__).resolve().parent / 'faulty_node.py'


def published_sanely(forces, commands):
    """Every value the node published is finite and not negative."""
    assert all(math.isfinite(m.data) and m.data >= 0.0 for m in forces), \
        [m.data for m in forces]
    assert all(math.isfinite(m.fluid_pressure) and m.fluid_pressure >= AMBIENT
               for m in commands), [m.fluid_pressure for m in commands]


def test_a_hostile_stream_leaves_the_node_serving(muscle_node, probe):
    inputs = Inputs(probe)
    targets = probe.connected(probe.create_publisher(Float64, f'{NS}/force_target', RELIABLE),
                              'the node to subscribe to force_target')
    commands = probe.collect(FluidPressure, f'{NS}/pressure_command')
    inputs.send(2e5, 0.095)
    for value in HOSTILE:
        inputs.send_pressure(value)               # gauge; what the node gets is absolute
        inputs.pressure.publish(FluidPressure(fluid_pressure=value))
        targets.publish(Float64(data=value))
        for name, service, request in (
                ('predict_force', PredictForce, PredictForce.Request(pressure=value,
                                                                     length=0.095)),
                ('inverse_pressure', InversePressure, InversePressure.Request(force=value,
                                                                              length=0.095))):
            response = probe.call(service, f'{NS}/{name}', request)
            assert response.success or response.message
    for length in HOSTILE_LENGTHS:
        inputs.send_length(length)
        for name, service, request in (
                ('predict_force', PredictForce, PredictForce.Request(pressure=2e5,
                                                                     length=length)),
                ('inverse_pressure', InversePressure, InversePressure.Request(force=100.0,
                                                                              length=length))):
            response = probe.call(service, f'{NS}/{name}', request)
            assert response.success or response.message
            if response.success:
                assert math.isfinite(response.state.force)
    probe.settle()
    published_sanely(inputs.forces, commands)
    assert muscle_node.alive()
    # and the next valid input gets the core's force
    state = inputs.send(3e5, 0.095)
    expected = solve_force(load_parameters(), 3e5, 0.095).force
    probe.wait_for(lambda: inputs.forces and inputs.forces[-1].data == expected,
                   'the force of a valid input after the hostile stream')
    assert state.force == pytest.approx(expected, rel=1e-9)


def test_a_callback_that_raises_does_not_end_the_node(probe, ros_context):
    node = NodeProcess('/faulty', command=[sys.executable, str(FAULTY)])
    try:
        inputs = Inputs(probe, namespace='/faulty')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        inputs.send(2e5, 0.095)
        probe.settle()                # the forces of the good input's two updates
        count = len(inputs.forces)
        inputs.pressure.publish(FluidPressure(fluid_pressure=4242.0 + AMBIENT))
        probe.wait_for(lambda: any(
            s.name.startswith('/faulty') and s.level == DiagnosticStatus.ERROR
            and 'injected' in s.message for a in diagnostics for s in a.status),
            'an ERROR diagnostic naming the fault')
        assert len(inputs.forces) == count          # nothing published for it
        response = probe.call(PredictForce, '/faulty/predict_force',
                              PredictForce.Request(pressure=4242.0, length=0.095))
        assert not response.success and 'injected' in response.message
        assert math.isnan(response.force)
        response = probe.call(InversePressure, '/faulty/inverse_pressure',
                              InversePressure.Request(force=4242.0, length=0.095))
        assert not response.success and math.isnan(response.pressure)
        state = inputs.send(3e5, 0.095)
        assert state.force == pytest.approx(solve_force(load_parameters(), 3e5, 0.095).force,
                                            rel=1e-9)
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'Traceback' in output and output.count('fault injected by the test') >= 1


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_as_soon_as_it_is_up_ends_it_cleanly(probe, ros_context, number):
    # its topics are up before it spins: the signal can land while rclpy makes the executor.
    # A namespace of its own: the run's one probe may still see the last node's topics
    namespace = f'/early_{int(number)}'
    node = NodeProcess(namespace)
    probe.wait_for(lambda: probe.count_publishers(f'{namespace}/force') > 0,
                   'the node to come up')
    code, output = node.stop(number)
    assert code == 0 and 'Traceback' not in output, output


def signals_blocked(pid: int, timeout: float = 5.0) -> bool:
    """Wait until the process has SIGINT and SIGTERM blocked (its first line's env did)."""
    wanted = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            status = Path(f'/proc/{pid}/status').read_text()
        except OSError:
            return False
        mask = int(next(line for line in status.splitlines()
                        if line.startswith('SigBlk:')).split()[1], 16)
        if mask & wanted == wanted:
            return True
    return False


@pytest.mark.parametrize('executable', ['muscle_node', 'joint_node', 'plant_node',
                                        'group_node'])
def test_a_signal_at_any_instant_of_start_up_ends_it_cleanly(ros_context, executable):
    # the instant is what is tested: from the moment env (the executable's first line)
    # has blocked the signals, through Python importing its site packages (where a
    # KeyboardInterrupt used to end it with a traceback), to when the node is up. Before
    # that moment only env itself is running, a millisecond or a few under load
    command = [str(EXECUTABLE.with_name(executable))]
    params = {'joint_node': 'joint.yaml', 'plant_node': 'plant.yaml',
              'group_node': 'arm.yaml'}.get(executable, 'prototype.yaml')
    delays = [0.0] + [0.001 * 1.45 ** k for k in range(15)]
    if executable != 'muscle_node':
        delays = delays[::3]           # their start-up is run()'s, swept in full for one
    for index, delay in enumerate(delays):
        node = NodeProcess(f'/starting{index}', params_file=CONFIG.with_name(params),
                           command=command)
        assert signals_blocked(node.process.pid), 'env did not block the signals'
        time.sleep(delay)
        code, output = node.stop(signal.SIGINT if index % 2 else signal.SIGTERM)
        assert code == 0, (delay, output)
        assert 'Traceback' not in output and 'Fatal' not in output, (delay, output)


@pytest.mark.parametrize('signals', [
    (signal.SIGINT,), (signal.SIGINT, signal.SIGINT), (signal.SIGINT,) * 3,
    (signal.SIGTERM,), (signal.SIGTERM, signal.SIGINT)])
def test_signals_under_a_1_khz_stream_end_it_cleanly(probe, ros_context, signals):
    node = NodeProcess('/signals')
    try:
        inputs = Inputs(probe, namespace='/signals')
        inputs.send(2e5, 0.095)
        stream = probe.create_timer(0.001, lambda: inputs.pressure.publish(
            FluidPressure(fluid_pressure=2.5e5 + AMBIENT)))
        count = len(inputs.forces)
        probe.wait_for(lambda: len(inputs.forces) > count + 100, 'a stream of forces')
    finally:
        code, output = node.stop(*signals)
        probe.destroy_timer(stream)
    assert code == 0, output
    assert 'Traceback' not in output, output


def bad_start(tmp_path, *arguments, params_file=CONFIG):
    """Start the node with ``arguments``; its exit code and output (it must refuse)."""
    node = NodeProcess('/bad', *arguments, params_file=params_file)
    try:
        output, _ = node.process.communicate(timeout=30)
    finally:
        if node.alive():               # it should have refused to start: do not leak it
            node.stop()
    return node.process.returncode, output


def parameter_file(tmp_path, text, name='muscle.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


PROTOTYPE = CONFIG.read_text()


# (arguments, the prototype's file with (old, new) replaced as '{file}', fragment)
BAD_START_UPS = {
    'missing file': (['--params-file', '/nowhere/muscle.yaml'], None, 'does not exist'),
    'a directory': (['--params-file', '{dir}'], None, 'is a directory'),
    'unreadable': (['--params-file', '{binary}'], None, 'not UTF-8 text'),
    'malformed YAML': (['--params-file', '{file}'], ('ros__parameters:', '[ros__parameters'),
                       'not valid YAML'),
    'no argument': (['--params-file'], None, '--params-file needs an argument'),
    'wrong type': (['--params-file', '{file}'], ('fibre_count: 12', 'fibre_count: twelve'),
                   "fibre_count = 'twelve' is a string"),
    'integer for a double': (['--params-file', '{file}'], ('max_strain: 4.5', 'max_strain: 4'),
                             'decimal point'),
    'invalid set': (['--params-file', '{file}'],
                    ('end_cap_radius: 0.007', 'end_cap_radius: 0.001'), 'end_cap_radius'),
    'unknown key': (['--params-file', '{file}'], ('fibre_area:', 'fibre_aera:'),
                    "did you mean 'fibre_area'"),
    'unknown -p': (['-p', 'fibre_aera:=3e-7'], None, "did you mean 'fibre_area'"),
    'a section for no namespace': (['--params-file', '{file}'],
                                   ('/**/muscle_node:', 'muscle_node:'), '"/**/muscle_node"'),
}


@pytest.mark.parametrize('case', BAD_START_UPS)
def test_a_bad_start_up_is_one_fatal_line_and_exit_code_2(ros_context, tmp_path, case):
    arguments, replace, fragment = BAD_START_UPS[case]
    resolved = []
    for argument in arguments:
        if argument == '{dir}':
            argument = str(tmp_path)
        elif argument == '{binary}':       # (as root, permissions do not stop a read)
            argument = tmp_path / 'binary.yaml'
            argument.write_bytes(b'\xff\xfe\x00muscle')
            argument = str(argument)
        elif argument == '{file}':
            assert replace[0] in PROTOTYPE, replace
            argument = str(parameter_file(tmp_path, PROTOTYPE.replace(*replace, 1)))
        resolved.append(argument)
    code, output = bad_start(tmp_path, *resolved)
    lines = [line for line in output.splitlines() if line.strip()]
    assert code == 2, output
    assert len(lines) == 1 and '[FATAL]' in lines[0] and fragment in lines[0], output


def test_a_file_that_misses_a_model_parameter_is_refused(ros_context, tmp_path):
    text = ''.join(line for line in PROTOTYPE.splitlines(keepends=True)
                   if not line.lstrip().startswith('fibre_area'))
    code, output = bad_start(tmp_path, params_file=parameter_file(tmp_path, text))
    assert code == 2 and 'missing fibre_area' in output and output.count('\n') == 1, output


@pytest.mark.parametrize('code', [0, 2, 3])
def test_the_process_ends_with_its_code_and_its_output_whole(code):
    # end_process skips the exit-time teardown (os._exit): the code is the node's, and
    # what it printed last, through a pipe (block-buffered), is not lost
    script = ('from sfm_ros.node_support import end_process\n'
              'import sys\n'
              'print("last words", end="")\n'
              'sys.stderr.write("and on stderr")\n'
              f'end_process({code})\n'
              'print("never")\n')
    ended = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                           timeout=60)
    assert (ended.returncode, ended.stdout, ended.stderr) == (code, 'last words',
                                                              'and on stderr')
