"""Helpers of the ROS tests: the node as its own process, and a probe node."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.node import Node

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'prototype.yaml'
EXECUTABLE = Path(sys.prefix) / 'lib' / 'sfm_muscle' / 'muscle_node'
TIMEOUT = 10.0   # discovery of a fresh process took 2-4 s here now and then


class NodeProcess:
    """The muscle node started as users start it, in its own process group."""

    def __init__(self, namespace: str, *ros_args: str):
        if not EXECUTABLE.exists():
            pytest.fail(f'{EXECUTABLE} is missing: run scripts/setup (scripts/test does)')
        self.namespace = namespace
        self.process = subprocess.Popen(
            [sys.executable, str(EXECUTABLE), '--ros-args', '--params-file', str(CONFIG),
             '-r', f'__ns:={namespace}', *ros_args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)

    def alive(self) -> bool:
        """True while the process runs."""
        return self.process.poll() is None

    def stop(self) -> tuple[int, str]:
        """SIGINT to its group, as Ctrl-C does; returns (exit code, output)."""
        if self.alive():
            os.killpg(self.process.pid, signal.SIGINT)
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

    def collect(self, message_type, topic, qos=10):
        """Subscribe to ``topic``; messages gather in ``self.received[topic]``."""
        box = self.received.setdefault(topic, [])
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
        client = self.create_client(service_type, name)
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            pytest.fail(f'service {name} did not appear')
        future = client.call_async(request)
        self.wait_for(future.done, f'a response from {name}')
        return future.result()

    def connected(self, publisher, what):
        """Wait until ``publisher`` is matched by a subscriber."""
        self.wait_for(lambda: publisher.get_subscription_count() > 0, what)
        return publisher
