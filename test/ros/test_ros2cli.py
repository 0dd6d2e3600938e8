"""The README's ROS commands, run through the real ros2 command line as users type them.

ros2cli, launch and launch_ros are not on PyPI: the workplace's shared/ros2cli holds
their Jazzy sources and a build script, which this module runs once a machine (into
the user's cache, ~/.cache/sfm/ros2cli-*, by rostest_support.ROS2CLI_BUILT, reused
while it is there). Where that folder is absent (a clone outside
this workplace), or the clone has no .venv/ to build it over, the tests skip, saying
why. The numbers the commands print are checked against the core.
"""

import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy
import pytest

from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_core import load_parameters, solve_force, solve_pressure
from sfm_core.joint import joint_inverse, load_joint
from rostest_support import (ROOT, ROS2CLI_BUILT, ROS2CLI_SOURCES, TIMEOUT,
                             ros2cli_build_command, ros2cli_build_result)

SOURCES, BUILT = ROS2CLI_SOURCES, ROS2CLI_BUILT


@pytest.fixture(scope='module')
def ros2(ros_context):
    """A runner of ros2 commands in a shell set up by shared/ros2cli/env.sh."""
    if not (SOURCES / 'build.sh').exists():
        pytest.skip(f'no ros2 command line sources at {SOURCES} (the workplace\'s '
                    'shared/ros2cli): the real-CLI tests need them')
    if not (ROOT / '.venv' / 'bin' / 'python').exists():
        pytest.skip(f'no .venv/ in {ROOT}: shared/ros2cli builds over scripts/setup\'s')
    # started at collection (conftest.py), beside the rest of the suite; then checked
    # (a finished build is reused, the script says so at once)
    started = ros2cli_build_result()
    if started is not None:
        assert started[0] == 0, started[1]
    build = subprocess.run(ros2cli_build_command(), capture_output=True, text=True,
                           timeout=900)
    assert build.returncode == 0, build.stdout + build.stderr
    setup = (f'ROS2CLI={BUILT} SFM_CHECKOUT={ROOT} source {SOURCES / "env.sh"}\n')
    # a fresh shell's environment: the wheels' bootstrap of this process (its
    # LD_LIBRARY_PATH, and the mark that it ran) would stop the CLI's own
    environment = {k: v for k, v in os.environ.items()
                   if k not in ('VIRTUAL_ENV', 'PYTHONPATH', 'AMENT_PREFIX_PATH',
                                'LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE')}

    def attempt(command, timeout):
        return subprocess.run(['bash', '-c', setup + command], capture_output=True,
                              text=True, env=environment, timeout=timeout, cwd=ROOT)

    def run(command, check=True, timeout=60):
        try:
            result = attempt(command, timeout)
        except subprocess.TimeoutExpired:
            # ros2's daemon can wedge (ros2/ros2cli#702): every call that asks it hangs,
            # `ros2 daemon stop` too, as a whole suite's run here once saw from one test
            # to the module's end. It is the CLI's cache of the graph, not what is
            # tested: killed, the call is made once more, which starts a fresh one
            kill_daemon()
            result = attempt(command, timeout)
        if check:
            assert result.returncode == 0, f'{command}:\n{result.stdout}\n{result.stderr}'
        return result

    def start(command):
        return subprocess.Popen(['bash', '-c', setup + 'exec ' + command],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=environment, cwd=ROOT, start_new_session=True)
    run.start = start
    yield run
    # the daemon that ros2's graph commands start must not outlive the tests (nor a
    # wedged one, which `ros2 daemon stop` waits on for ever, the next module)
    try:
        attempt('ros2 daemon stop', timeout=15)
    except subprocess.TimeoutExpired:
        kill_daemon()


def kill_daemon():
    """SIGKILL to this run's ros2 daemon (its domain's), if it runs."""
    # its command line: ... --name ros2-daemon --ros-domain-id N --rmw-implementation ...
    mark = ['ros2-daemon', '--ros-domain-id', os.environ['ROS_DOMAIN_ID']]
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            words = cmdline.read_bytes().decode(errors='replace').split('\0')
        except OSError:
            continue                    # a process that ended meanwhile
        if any(words[i:i + 3] == mark for i in range(len(words))):
            try:
                os.kill(int(cmdline.parent.name), signal.SIGKILL)
            except ProcessLookupError:
                pass


def stop(process):
    """SIGINT to the launch's group, as Ctrl-C does; its exit code and output."""
    os.killpg(process.pid, signal.SIGINT)
    try:
        output, _ = process.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate()
    return process.returncode, output


def field(output: str, name: str) -> float:
    """A float field ``name=...`` of a response ros2 service call printed."""
    match = re.search(rf'\b{name}=([-+0-9.eE]+|nan|inf)', output)
    assert match, f'no {name} in {output}'
    return float(match.group(1))


def test_interface_show(ros2):
    output = ros2('ros2 interface show sfm_muscle/srv/InversePressure').stdout
    assert 'float64 force' in output and 'MuscleState state' in output
    assert 'string branch' in ros2('ros2 interface show sfm_muscle/msg/MuscleState').stdout


def test_the_muscle_node_launched_as_the_readme_says(ros2, probe):
    muscle = load_parameters()
    launch = ros2.start('ros2 launch sfm_muscle muscle.launch.py namespace:=cli_muscle '
                        f'params_file:={ROOT / "config" / "prototype.yaml"}')
    try:
        probe.wait_for(lambda: probe.count_publishers('/cli_muscle/force') > 0,
                       'the launched node to publish force')
        call = ros2('ros2 service call /cli_muscle/inverse_pressure '
                    'sfm_muscle/srv/InversePressure "{force: 150.0, length: 0.095}"').stdout
        assert 'success=True' in call
        assert field(call, 'pressure') == solve_pressure(muscle, 150.0, 0.095).pressure
        call = ros2('ros2 service call /cli_muscle/predict_force sfm_muscle/srv/PredictForce '
                    '"{pressure: 0.0, length: 0.101}"').stdout     # the straight tube
        assert field(call, 'force') == solve_force(muscle, 0.0, 0.101).force
        assert "branch='straight'" in call
        refused = ros2('ros2 service call /cli_muscle/inverse_pressure '
                       'sfm_muscle/srv/InversePressure "{force: -1.0, length: 0.095}"').stdout
        assert 'success=False' in refused and "status_label='invalid_input'" in refused
        # topics: echo the force while pressure and length are published
        echo = ros2.start('ros2 topic echo --once /cli_muscle/force std_msgs/msg/Float64')
        probe.wait_for(lambda: probe.count_subscribers('/cli_muscle/force') > 0,
                       'ros2 topic echo to subscribe')
        ros2('ros2 topic pub --times 5 -r 10 /cli_muscle/length std_msgs/msg/Float64 '
             '"{data: 0.095}"')
        ros2('ros2 topic pub --times 5 -r 10 /cli_muscle/pressure '
             'sensor_msgs/msg/FluidPressure "{fluid_pressure: 401325.0}"')
        try:
            output, _ = echo.communicate(timeout=TIMEOUT)
        finally:
            if echo.poll() is None:
                os.killpg(echo.pid, signal.SIGKILL)
        assert float(re.search(r'data: ([-+0-9.eE]+)', output).group(1)) == pytest.approx(
            solve_force(muscle, 3e5, 0.095).force, rel=1e-12)
        # parameters: one the core refuses, one it takes
        # --timeout: the CLI's own wait for the node in its graph (1 s by default, which a
        # loaded machine's daemon has missed: "Node not found" of a node that just answered)
        bad = ros2('ros2 param set --timeout 10 /cli_muscle/muscle_node end_cap_radius 0.005',
                   check=False)
        assert 'Setting parameter failed' in bad.stdout + bad.stderr
        assert 'smaller than' in bad.stdout + bad.stderr
        good = ros2('ros2 param set --timeout 10 /cli_muscle/muscle_node fibre_count 16').stdout
        assert 'Set parameter successful' in good
        call = ros2('ros2 service call /cli_muscle/predict_force sfm_muscle/srv/PredictForce '
                    '"{pressure: 300000.0, length: 0.095}"').stdout
        assert field(call, 'force') == solve_force(muscle.replace(fibre_count=16), 3e5,
                                                   0.095).force
    finally:
        code, output = stop(launch)
    assert code == 0 and 'Traceback' not in output, output


def test_the_muscle_and_its_simulation_launched_together(ros2, probe):
    # plant.launch.py: a force target step brings the simulated pressure to the command
    # and the force to the target; the plant's sensors are never other than finite
    muscle = load_parameters()
    launch = ros2.start('ros2 launch sfm_muscle plant.launch.py namespace:=cli_plant')
    try:
        forces = probe.collect(Float64, '/cli_plant/force')
        pressures = probe.collect(FluidPressure, '/cli_plant/pressure')
        commands = probe.collect(FluidPressure, '/cli_plant/pressure_command')
        # each subscription is matched on its own: wait for both streams
        probe.wait_for(lambda: len(forces) > 10 and pressures,
                       'the simulated muscle\'s forces and pressures')
        assert forces[-1].data == 0.0                       # at rest at 0 Pa: slack
        target = probe.connected(probe.create_publisher(
            Float64, '/cli_plant/force_target', 10), 'the muscle node subscribed')
        probe.wait_for(lambda: commands, 'a pressure command',
                       again=lambda: target.publish(Float64(data=400.0)))
        commanded = commands[-1].fluid_pressure - 101325.0
        assert commanded == solve_pressure(muscle, 400.0, 0.095).pressure
        probe.wait_for(lambda: abs(pressures[-1].fluid_pressure - 101325.0 - commanded)
                       <= 1e-2 * commanded and abs(forces[-1].data - 400.0) <= 4.0,
                       'the simulated pressure at the command, the force at 400 N')
        probe.settle(0.5)                                   # and settled there
        assert forces[-1].data == pytest.approx(400.0, rel=1e-6)
        assert all(math.isfinite(m.fluid_pressure) for m in pressures)
    finally:
        code, output = stop(launch)
    assert code == 0 and 'Traceback' not in output, output
    assert 'simulating the muscle' in output and 'serving the muscle model' in output


def test_the_joint_node_launched_as_the_readme_says(ros2, probe):
    joint = load_joint()
    launch = ros2.start('ros2 launch sfm_muscle joint.launch.py namespace:=cli_joint')
    try:
        probe.wait_for(lambda: probe.count_publishers('/cli_joint/torque') > 0,
                       'the launched joint node to publish torque')
        call = ros2('ros2 service call /cli_joint/joint_pressures '
                    'sfm_muscle/srv/JointPressures '
                    '"{angle: 0.1, torque: 2.0, stiffness: 20.0}"').stdout
        expected = joint_inverse(joint, 0.1, 2.0, 20.0)
        assert 'success=True' in call
        assert field(call, 'flexor_pressure') == expected.flexor_pressure
        assert field(call, 'extensor_pressure') == expected.extensor_pressure
        call = ros2('ros2 service call /cli_joint/joint_pressures '
                    'sfm_muscle/srv/JointPressures '
                    '"{angle: 0.1, torque: .inf, stiffness: 20.0}"', check=False).stdout
        assert 'success=False' in call and 'torque = inf N m' in call
    finally:
        code, output = stop(launch)
    assert code == 0 and 'Traceback' not in output, output


#: Each node's executable and the parameter file it starts with first.
NODE_FILES = {'muscle_node': 'prototype.yaml', 'joint_node': 'joint.yaml',
              'plant_node': 'plant.yaml', 'group_node': 'arm.yaml'}


def wait_up(probe, diagnostics, namespace, what, since=0.0):
    """Wait for the node in ``namespace`` to publish its diagnostics stamped after ``since``.

    ``since``: a time.time() [s]; the node's stamps are the system clock's.
    """
    probe.wait_for(lambda: any(
        s.name.startswith(namespace) and a.header.stamp.sec + 1e-9 * a.header.stamp.nanosec
        > since for a in diagnostics for s in a.status), what, timeout=TIMEOUT + 10)


@pytest.mark.parametrize('executable', list(NODE_FILES))
def test_a_nodes_param_dump_starts_it_again(ros2, probe, tmp_path, executable):
    # the dump lists rclpy's own parameters (use_sim_time, start_type_description_service),
    # which the start-up check refused: dump-then-relaunch ended in FATAL for every node
    from diagnostic_msgs.msg import DiagnosticArray
    from rostest_support import CONFIG, EXECUTABLE, NodeProcess
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    namespace = f'/dump_{executable}'
    command = [str(EXECUTABLE.with_name(executable))]
    node = NodeProcess(namespace, params_file=CONFIG.with_name(NODE_FILES[executable]),
                       command=command)
    try:
        wait_up(probe, diagnostics, namespace, f'{executable} to come up')
        # (a CLI just started may not have discovered the node yet: "Node not found"
        # after the default 1 s)
        result = ros2(f'ros2 param dump --timeout 10 {namespace}/{executable}', check=False)
        assert result.returncode == 0, result.stdout + result.stderr
        dump = result.stdout
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'use_sim_time: false' in dump and 'start_type_description_service' in dump, dump
    dumped = tmp_path / 'dump.yaml'
    dumped.write_text(dump)
    since = time.time()         # (the first node's last diagnostics may still come)
    again = NodeProcess(namespace, params_file=dumped, command=command)
    try:
        wait_up(probe, diagnostics, namespace, f'{executable} to start from its dump',
                since)
        assert again.alive()
    finally:
        code, output = again.stop()
    assert code == 0 and 'FATAL' not in output and 'Traceback' not in output, output


def test_a_one_shot_target_is_answered_every_time_while_the_sensors_stream(ros2, probe):
    # the muscle node beside the simulated plant (1 kHz of sensor messages), as
    # scripts/run starts them; a target published once by the CLI is answered 20 of 20
    # times (the command topics took best effort: 13 of 20 were answered). --keep-alive 3,
    # as docs/nodes.md says: -w 1 waits for the CLI to match the node, not the node to
    # match the CLI, and with the default 0.1 s the 8th or 9th target was lost while two
    # busy loops held both cores (the node never saw it), and with 1 s 2 of 12 beside the
    # suite's other three workers; reliable, it is sent again once
    # the node has matched, for as long as the CLI lives. Four CLIs at once, each its own
    # target (so each answer names its target): four publishers on one topic, and a
    # quarter of the time of one after another
    from rostest_support import CONFIG, EXECUTABLE, NodeProcess
    namespace = '/oneshot'
    commands = probe.collect(FluidPressure, f'{namespace}/pressure_command')
    plant = NodeProcess(namespace, params_file=CONFIG.with_name('plant.yaml'),
                        command=[str(EXECUTABLE.with_name('plant_node'))])
    muscle = NodeProcess(namespace)
    try:
        forces = probe.collect(Float64, f'{namespace}/force')
        probe.wait_for(lambda: len(forces) > 100, 'the muscle node serving the plant')
        probe.wait_for(lambda: probe.count_publishers(f'{namespace}/pressure_command') >= 1,
                       'the muscle node to publish pressure_command')
        muscle_parameters = load_parameters()
        # the plant holds the muscle at 95 mm (config/plant.yaml: isometric); the command
        # in absolute pressure, the node's reference (gauge + ambient)
        expected = {target: solve_pressure(muscle_parameters, target, 0.095).pressure
                    + 101325.0 for target in 150.0 + 5.0 * numpy.arange(20)}
        assert len(set(expected.values())) == 20
        targets = list(expected)
        for first in range(0, 20, 4):
            batch = targets[first:first + 4]
            clis = [ros2.start(f'ros2 topic pub --once -w 1 --keep-alive 3 '
                               f'{namespace}/force_target std_msgs/msg/Float64 '
                               f'"{{data: {target}}}"') for target in batch]
            said = [cli.communicate(timeout=60)[0] for cli in clis]
            # answered while the CLIs lingered (their keep-alive), or soon after
            end = time.monotonic() + 5.0
            while len(commands) < first + len(batch) and time.monotonic() < end:
                probe.settle(0.05)
            answered = {m.fluid_pressure for m in commands}
            missing = [t for t in targets[:first + len(batch)] if expected[t] not in answered]
            if missing or len(commands) != first + len(batch):
                code, output = muscle.stop()
                pytest.fail(f'targets {missing} N unanswered ({len(commands)} answers to '
                            f'{first + len(batch)}); the CLIs said:\n' + '\n'.join(said)
                            + f'\nthe muscle node:\n{output[-3000:]}')
        probe.settle(0.5)
        assert len(commands) == 20
        assert sorted(m.fluid_pressure for m in commands) == sorted(expected.values())
        assert plant.alive() and muscle.alive()
    finally:
        results = [process.stop() for process in (muscle, plant)]
    assert all(code == 0 for code, _ in results), results
