"""Benchmark of the running muscle node over loopback, with a bare relay as the baseline.

    .venv/bin/python bench/bench_node.py [--seconds 10] [--rate 1000]

Starts the muscle node, the joint node (the prototype joint, at 0.1 rad) and
bench/relay_node.py (on the same executor) as their own processes (own ROS domain,
localhost discovery) and publishes to each at ``--rate``, ``--seconds`` a stream in all,
in five turns: all the streams take a fifth of their messages in each turn, so that a
drift of this shared machine falls on every node and its baseline alike. Measured: the
latency from publishing a pressure to receiving the force it produces (p50, p99) and
the messages lost, for the muscle node and the relay; the same for the feed-forward
stream (force_target to pressure_command); from a torque and stiffness target to the
joint node's flexor pressure command, against the muscle node's feed-forward; and the
round trip of the inverse_pressure service.

Each message carries a distinct value, so every reply is matched to its request: the
expected force of each pressure is computed beforehand with the same core call.
"""

import argparse
import math
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import FluidPressure, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from sfm_core import load_parameters, solve_force, solve_pressure  # noqa: E402
from sfm_core.joint import joint_inverse, load_joint  # noqa: E402
from sfm_muscle.msg import JointTarget  # noqa: E402
from sfm_muscle.srv import InversePressure  # noqa: E402
from sfm_ros.node_support import OUTPUT_QOS, SENSOR_QOS  # noqa: E402

import report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
AMBIENT = 101325.0
LENGTH = 0.095
ANGLE = 0.1
#: The turns the joint node and the muscle node's feed-forward take, one after the other.
ROUNDS = 5


#: The nodes' arguments: the length or angle is sent once before a stream of targets,
#: which would otherwise go stale after input_timeout and stop the commands (the bench
#: times the path of a message, not the staleness rule)
NODE_ARGUMENTS = ('-p', 'input_timeout:=3600.0')


def start(command, namespace, *ros_args):
    """Start a node process in ``namespace``, in its own process group."""
    return subprocess.Popen([sys.executable, *command, '--ros-args', '-r',
                             f'__ns:={namespace}', *ros_args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(process):
    """Stop a node process with SIGINT, as Ctrl-C does."""
    os.killpg(process.pid, signal.SIGINT)
    process.wait(timeout=10)


def percentiles(latencies):
    """Median and 99th percentile of ``latencies`` [s], in ms."""
    ordered = sorted(latencies)
    if not ordered:
        return float('nan'), float('nan')
    return (statistics.median(ordered) * 1e3,
            ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] * 1e3)


class Driver(Node):
    """Publishes at a fixed rate and matches each reply to its request by value."""

    def __init__(self, namespace, name='bench_driver'):
        super().__init__(name)
        self.ns = namespace
        self.received = {}

    def run_stream(self, in_type, in_topic, out_type, out_topic, values, expected,
                   make_message, read_reply, rate, extra=None, raw=False):
        """Publish ``values`` at ``rate``; return ((p50, p99) [ms], messages lost).

        With ``raw``, the latencies themselves [s] in place of (p50, p99).
        """
        publisher = self.create_publisher(in_type, f'{self.ns}/{in_topic}', OUTPUT_QOS)
        arrivals = {}
        lookup = {value: index for index, value in enumerate(expected)}

        def on_reply(message):
            index = lookup.get(read_reply(message))
            if index is not None and index not in arrivals:
                arrivals[index] = time.perf_counter()

        subscription = self.create_subscription(out_type, f'{self.ns}/{out_topic}',
                                                on_reply, SENSOR_QOS)
        deadline = time.monotonic() + 15
        while publisher.get_subscription_count() == 0 or subscription.get_publisher_count() == 0:
            if time.monotonic() > deadline:
                raise TimeoutError(f'{self.ns}: no match on {in_topic} / {out_topic}')
            rclpy.spin_once(self, timeout_sec=0.05)
        if extra:
            extra()
        sent = {}
        period = 1.0 / rate
        start_time = time.perf_counter()
        for index, value in enumerate(values):
            due = start_time + index * period
            while time.perf_counter() < due:
                rclpy.spin_once(self, timeout_sec=max(0.0, due - time.perf_counter()))
            sent[index] = time.perf_counter()
            publisher.publish(make_message(value))
        drain = time.perf_counter() + 1.0
        while time.perf_counter() < drain:
            rclpy.spin_once(self, timeout_sec=0.01)
        self.destroy_subscription(subscription)
        self.destroy_publisher(publisher)
        latencies = [arrivals[i] - sent[i] for i in arrivals]
        return (latencies if raw else percentiles(latencies)), len(values) - len(arrivals)

    def service_round_trips(self, count):
        """Call inverse_pressure ``count`` times; return (p50, p99) [ms]."""
        client = self.create_client(InversePressure, f'{self.ns}/inverse_pressure')
        client.wait_for_service(timeout_sec=15)
        times = []
        for index in range(count):
            request = InversePressure.Request(force=100.0 + index, length=LENGTH)
            begin = time.perf_counter()
            future = client.call_async(request)
            # spin_once in a loop: spin_until_future_complete adds ms of its own here
            while not future.done():
                rclpy.spin_once(self, timeout_sec=0.001)
            times.append(time.perf_counter() - begin)
        return percentiles(times)


def main():
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0)
    args = parser.parse_args()
    count = int(args.seconds * args.rate)
    muscle = load_parameters()
    # distinct values, within what the muscle pulls with its fibres below their limit:
    # 2-3 bar, and 100-1500 N at 5 % contraction (outside, the node rightly stays silent);
    # the pressures in steps of 1e5 / 2^n Pa, exact through the node's gauge + ambient -
    # ambient, so that each force matches the one computed here to the bit
    step = 1e5 / 2 ** math.ceil(math.log2(count))
    gauges = [2e5 + step * k for k in range(count)]
    targets = [100.0 + 1400.0 * k / count for k in range(count)]
    forces = [solve_force(muscle, p, LENGTH).force for p in gauges]
    assert all((p + AMBIENT) - AMBIENT == p for p in gauges)
    commands = [solve_pressure(muscle, t, LENGTH).pressure + AMBIENT for t in targets]

    torques = [1.0 + 4.0 * k / count for k in range(count)]
    joint = load_joint()
    # distinct torques at a stiffness both muscles give with room to spare at 0.1 rad
    flexor_commands = [joint_inverse(joint, ANGLE, t, 40.0).flexor_pressure + AMBIENT
                       for t in torques]
    library = Path(sys.prefix) / 'lib' / 'sfm_muscle'
    # the relay on the muscle and joint nodes' executor (rclpy's default)
    commands_of = {'relay': [str(ROOT / 'bench' / 'relay_node.py')],
                   'muscle_node': [str(library / 'muscle_node')],
                   'joint_node': [str(library / 'joint_node')]}
    #: per stream: its node, in and out topics and types, values sent, replies expected,
    #: the message of a value, the value of a reply
    streams = {
        ('relay', 'forward'): (FluidPressure, 'pressure', Float64, 'force', gauges,
                               [p + AMBIENT for p in gauges], _pressure, _data),
        ('muscle_node', 'forward'): (FluidPressure, 'pressure', Float64, 'force', gauges,
                                     forces, _pressure, _data),
        ('relay', 'feed'): (Float64, 'force_target', FluidPressure, 'pressure_command',
                            targets, targets, _float, _fluid),
        ('muscle_node', 'feed'): (Float64, 'force_target', FluidPressure,
                                  'pressure_command', targets, commands, _float, _fluid),
        ('joint_node', 'target'): (JointTarget, 'target', FluidPressure,
                                   'flexor/pressure_command', torques, flexor_commands,
                                   _joint_target, _fluid)}

    rclpy.init()
    processes = {name: start(command, f'/bench_{name}',
                             *(() if name == 'relay' else NODE_ARGUMENTS))
                 for name, command in commands_of.items()}
    drivers = {name: Driver(f'/bench_{name}', f'bench_driver_{name}') for name in processes}
    latencies = {stream: [] for stream in streams}
    lost = dict.fromkeys(streams, 0)
    try:
        inputs = {name: _input_sender(driver, name) for name, driver in drivers.items()}
        size = count // ROUNDS
        # all the streams in turns, ROUNDS of them: a drift of this shared machine falls
        # on each node and its baseline alike (one node after the other, the joint
        # node's ratio wandered from 1.14x to 1.32x in three runs on a quiet machine)
        for turn in range(ROUNDS):
            part = slice(turn * size, (turn + 1) * size)
            for (name, kind), (in_type, in_topic, out_type, out_topic, values, expected,
                               make, read) in streams.items():
                times, missing = drivers[name].run_stream(
                    in_type, in_topic, out_type, out_topic, values[part], expected[part],
                    make, read, args.rate, extra=inputs[name], raw=True)
                latencies[name, kind] += times
                lost[name, kind] += missing
        service = drivers['muscle_node'].service_round_trips(1000)
    finally:
        for name, driver in drivers.items():
            driver.destroy_node()
            stop(processes[name])
    rclpy.try_shutdown()
    measured = {stream: (percentiles(latencies[stream]), lost[stream]) for stream in streams}

    print(f'{count} messages at {args.rate:g} Hz per stream, in {ROUNDS} turns; latency '
          'p50 / p99 [ms], lost')
    for (name, kind), ((p50, p99), missing) in measured.items():
        print(f'{name:>12}  {STREAM_NAMES[kind]:<34} {p50:6.3f} / {p99:6.3f}  '
              f'lost {missing:5d}')
    print(f'{"muscle_node":>12}  inverse_pressure service round trip p50 / p99: '
          f'{service[0]:.3f} / {service[1]:.3f} ms')
    for kind in ('forward', 'feed'):
        (m50, m99), _ = measured['muscle_node', kind]
        (r50, r99), _ = measured['relay', kind]
        print(f'muscle_node / relay, {STREAM_NAMES[kind]}: p50 x{m50 / r50:.2f}, '
              f'p99 x{m99 / r99:.2f} (target <= 1.3)')
    (j50, j99), j_lost = measured['joint_node', 'target']
    (m50, m99), m_lost = measured['muscle_node', 'feed']
    print(f'joint_node target / muscle_node feed-forward: p50 x{j50 / m50:.2f}, '
          f'p99 x{j99 / m99:.2f} (target <= 1.2)')
    rows = []
    for kind in ('forward', 'feed'):
        (m50, m99), m_lost = measured['muscle_node', kind]
        (r50, r99), r_lost = measured['relay', kind]
        rows.append((f'muscle_node {STREAM_NAMES[kind].replace("->", " -> ")}, {count} '
                     f'messages at {args.rate:g} Hz in {ROUNDS} turns with the relay and '
                     'the joint node, p50 / p99',
                     f'{m50:.3f} / {m99:.3f} ms, lost {m_lost}',
                     f'bare relay, same executor: {r50:.3f} / {r99:.3f} ms, lost {r_lost}',
                     f'{m50 / r50:.2f}x / {m99 / r99:.2f}x', '<= 1.3x'))
    (m50, m99), m_lost = measured['muscle_node', 'feed']
    rows.append((f'joint_node target -> flexor command, {count} messages at {args.rate:g} '
                 f'Hz in {ROUNDS} turns with the muscle node and the relay, p50 / p99',
                 f'{j50:.3f} / {j99:.3f} ms, lost {j_lost}',
                 f'muscle_node feed-forward, same turns: {m50:.3f} / {m99:.3f} ms, '
                 f'lost {m_lost}', f'{j50 / m50:.2f}x / {j99 / m99:.2f}x', '<= 1.2x'))
    rows.append(('muscle_node inverse_pressure service round trip, 1000 calls, p50 / p99',
                 f'{service[0]:.3f} / {service[1]:.3f} ms', '', '', ''))
    report.record('bench_node', rows)


#: The streams' names as the bench prints them.
STREAM_NAMES = {'forward': 'pressure->force', 'feed': 'force_target->pressure_command',
                'target': 'target->flexor/pressure_command'}


def _pressure(gauge):
    return FluidPressure(fluid_pressure=gauge + AMBIENT)


def _float(value):
    return Float64(data=value)


def _joint_target(torque):
    return JointTarget(torque=torque, stiffness=40.0)


def _data(message):
    return message.data


def _fluid(message):
    return message.fluid_pressure


def _input_sender(driver, name):
    """What ``name`` needs before a stream: the length (muscle, relay) or the angle."""
    if name == 'joint_node':
        publisher = driver.create_publisher(JointState, f'{driver.ns}/joint_states',
                                            OUTPUT_QOS)
        message = JointState(name=['joint'], position=[ANGLE])
    else:
        publisher = driver.create_publisher(Float64, f'{driver.ns}/length', OUTPUT_QOS)
        message = Float64(data=LENGTH)

    def send():
        for _ in range(20):
            publisher.publish(message)
            rclpy.spin_once(driver, timeout_sec=0.01)
    return send


if __name__ == '__main__':
    main()
