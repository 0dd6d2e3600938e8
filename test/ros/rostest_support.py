"""Helpers of the ROS tests: the node as its own process, a probe node, its inputs."""

import hashlib
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_muscle.msg import MuscleState

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'prototype.yaml'


def package_prefix() -> Path:
    """Where sfm_muscle is installed, found as ros2 run finds it: by the ament index.

    The first prefix of AMENT_PREFIX_PATH that has it (a sourced workspace's, before
    the underlay's); the pip environment's own (.venv/, as scripts/test runs the suite)
    where the variable is not set.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    if not os.environ.get('AMENT_PREFIX_PATH'):
        return Path(sys.prefix)
    try:
        return Path(get_package_prefix('sfm_muscle'))
    except PackageNotFoundError:
        pytest.fail(f'sfm_muscle is on no prefix of AMENT_PREFIX_PATH '
                    f'({os.environ["AMENT_PREFIX_PATH"]}): build and source it')


EXECUTABLE = package_prefix() / 'lib' / 'sfm_muscle' / 'muscle_node'
#: The arm plant node from its source with this interpreter: the same in a worktree (no
#: installed executable of its own) and in a clone that scripts/setup installed (python
#: ignores the template's first line).
ARM_PLANT = [sys.executable, str(ROOT / 'nodes' / 'arm_plant_node.in')]
TIMEOUT = 30.0   # the longest wait for an event: a fresh process streamed after 2-4 s
#                 quiet, after 14 s beside a load of 17 (every wait ends on its event)
AMBIENT = 101325.0
NS = '/muscle'
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class NodeProcess:
    """The muscle node started as users start it, in its own process group."""

    def __init__(self, namespace: str, *ros_args: str, params_file=CONFIG, command=None):
        if not EXECUTABLE.exists():
            pytest.fail(f'{EXECUTABLE} is missing: run scripts/setup (scripts/test does)')
        self.namespace = namespace
        files = ['--params-file', str(params_file)] if params_file is not None else []
        # the installed executable as it is, so that its first line picks the interpreter
        command = command or [str(EXECUTABLE)]
        self.process = subprocess.Popen(
            [*command, '--ros-args', *files, '-r', f'__ns:={namespace}', *ros_args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)

    def alive(self) -> bool:
        """True while the process runs."""
        return self.process.poll() is None

    def stop(self, *signals: int) -> tuple[int, str]:
        """Signals to its group, SIGINT as Ctrl-C does; returns (exit code, output).

        With several ``signals`` they follow each other 10 ms apart, as the terminal's
        Ctrl-C and ros2 launch's SIGINT do.
        """
        for number in signals or (signal.SIGINT,):
            if self.alive():
                os.killpg(self.process.pid, number)
                time.sleep(0.01)
        try:
            output, _ = self.process.communicate(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            output, _ = self.process.communicate()
        return self.process.returncode, output


class Probe(Node):
    """The test's side: publishes, subscribes, calls, and waits on events."""

    def __init__(self):
        super().__init__('sfm_test_probe')
        self.received = {}
        self._service_clients = {}

    def collect(self, message_type, topic, qos=10):
        """Subscribe to ``topic``; messages gather in ``self.received[topic]``."""
        box = self.received[topic] = []
        self.create_subscription(message_type, topic, box.append, qos)
        return box

    def wait_for(self, condition, what: str, timeout: float = TIMEOUT, again=None):
        """Spin until ``condition()`` is true; fail with ``what`` after ``timeout``.

        ``again``, if given, is called now and every 0.25 s while waiting: a first
        message can be lost while the other side's discovery of us completes.
        """
        end = time.monotonic() + timeout
        next_try = time.monotonic()
        while not condition():
            now = time.monotonic()
            if now > end:
                pytest.fail(f'timed out after {timeout} s waiting for {what}')
            if again is not None and now >= next_try:
                again()
                next_try = now + 0.25
            rclpy.spin_once(self, timeout_sec=0.02)

    def settle(self, seconds: float = 0.3):
        """Spin for a while to let messages that should not come show themselves."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.02)

    def call(self, service_type, name, request):
        """Call a service and return the response (waiting for it to appear)."""
        key = (service_type, name)
        client = self._service_clients.get(key) or self._service_clients.setdefault(
            key, self.create_client(service_type, name))
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            pytest.fail(f'service {name} did not appear')
        future = client.call_async(request)
        self.wait_for(future.done, f'a response from {name}')
        return future.result()

    def connected(self, publisher, what):
        """Wait until ``publisher`` is matched by a subscriber."""
        self.wait_for(lambda: publisher.get_subscription_count() > 0, what)
        return publisher


class Inputs:
    """Publishers of pressure and length, and the node's outputs gathered."""

    def __init__(self, probe, namespace=NS, pressure_qos=RELIABLE, reference='absolute'):
        self.probe, self.reference = probe, reference
        self.pressure = probe.connected(
            probe.create_publisher(FluidPressure, f'{namespace}/pressure', pressure_qos),
            'the node to subscribe to pressure')
        self.length = probe.connected(
            probe.create_publisher(Float64, f'{namespace}/length', RELIABLE),
            'the node to subscribe to length')
        self.forces = probe.collect(Float64, f'{namespace}/force')
        self.states = probe.collect(MuscleState, f'{namespace}/state')
        probe.wait_for(lambda: probe.count_publishers(f'{namespace}/state') > 0,
                       'the node to publish state')

    def send(self, gauge, length):
        """Publish a length and a gauge pressure; return the new state they produce."""
        return self._send(gauge, length)

    def send_pressure(self, gauge):
        """Publish only a pressure (the length stays); return the new state."""
        return self._send(gauge, None)

    def send_length(self, length):
        """Publish only a length (the pressure stays); return the new state."""
        return self._send(None, length)

    def publish(self, gauge, length):
        """Publish a length and a gauge pressure now (either None: not sent), not waiting.

        For a test that keeps the inputs fresh while it waits on something else.
        """
        if length is not None:
            self.length.publish(Float64(data=length))
        if gauge is not None:
            reading = gauge + AMBIENT if self.reference == 'absolute' else gauge
            self.pressure.publish(FluidPressure(fluid_pressure=reading))

    def _send(self, gauge, length):
        first = len(self.states)

        def publish():
            self.publish(gauge, length)

        def arrived():
            return len(self.states) > first and all((
                length is None or _same(self.states[-1].length, length),
                gauge is None or _same(self.states[-1].pressure, gauge)))

        self.probe.wait_for(arrived, f'a state of p = {gauge} Pa, l = {length} m',
                            again=publish)
        return self.states[-1]


def _same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-9)


# -- the ros2 command line, built from the workplace's sources ---------------------------

#: The workplace's sources of the ros2 command line.
ROS2CLI_SOURCES = Path(os.environ.get('SFM_SHARED', ROOT.parent / 'shared')) / 'ros2cli'


def _ros2cli_home() -> Path:
    """Where the ros2 command line is built: once per machine, for every clone.

    The build (2 min of CPU) depends on the sources, the pinned packages it installs
    (requirements.txt, constraints.txt), the wheels' repair it runs and the interpreter,
    not on a clone: it goes to the user's cache (``$XDG_CACHE_HOME`` or ``~/.cache``),
    under a name drawn from those, so a clone with other pins builds its own. env.sh
    finds the clone's package through SFM_CHECKOUT.
    """
    digest = hashlib.sha256(sys.version.encode())
    for path in (sorted(ROS2CLI_SOURCES.glob('*')) if ROS2CLI_SOURCES.is_dir() else []) + [
            ROOT / 'requirements.txt', ROOT / 'constraints.txt',
            ROOT / 'scripts' / 'fix_ros_wheels.py']:
        if path.is_file():
            digest.update(path.name.encode() + path.read_bytes())
    cache = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return cache / 'sfm' / f'ros2cli-{digest.hexdigest()[:16]}'


ROS2CLI_BUILT = _ros2cli_home()
_ros2cli_build = {}


def start_ros2cli_build() -> None:
    """Start the build of shared/ros2cli (:data:`ROS2CLI_BUILT`) in the background, if due."""
    if _ros2cli_build or not (ROS2CLI_SOURCES / 'build.sh').exists() \
            or not (ROOT / '.venv' / 'bin' / 'python').exists() \
            or (ROS2CLI_BUILT / '.done').exists():
        return
    log = tempfile.TemporaryFile(mode='w+')
    # at a low priority: its 2 min of CPU then fill what the tests leave idle (they
    # mostly wait on the middleware) instead of slowing the ones that stream in real time;
    # the tests that need it come last
    nice = shutil.which('nice')
    command = ([nice, '-n', '10'] if nice else []) + ros2cli_build_command()
    _ros2cli_build['process'] = subprocess.Popen(command, stdout=log,
                                                 stderr=subprocess.STDOUT, text=True)
    _ros2cli_build['log'] = log


def ros2cli_build_command() -> list[str]:
    """The build's command, under a lock where flock(1) is: pytest-xdist's workers share it.

    The build script reuses a finished build at once; two at the same time into one
    folder would each write it.
    """
    build = ['bash', str(ROS2CLI_SOURCES / 'build.sh'), str(ROS2CLI_BUILT), str(ROOT)]
    flock = shutil.which('flock')
    if flock is None:
        return build
    ROS2CLI_BUILT.parent.mkdir(parents=True, exist_ok=True)
    return [flock, str(ROS2CLI_BUILT.parent / '.ros2cli.lock')] + build


def ros2cli_build_result(timeout: float = 900.0):
    """Wait for the background build; ``(exit code, output)``, or None if none started."""
    process = _ros2cli_build.get('process')
    if process is None:
        return None
    code = process.wait(timeout=timeout)
    log = _ros2cli_build['log']
    log.seek(0)
    return code, log.read()


def stop_ros2cli_build() -> None:
    """Stop a build still running (a session that ends before its tests)."""
    process = _ros2cli_build.get('process')
    if process is not None and process.poll() is None:
        process.terminate()
        process.wait(timeout=30)
