"""Benchmark of the running muscle node over loopback, with a bare relay as the baseline.

    .venv/bin/python bench/bench_node.py [--seconds 10] [--rate 1000]

Starts the muscle node and bench/relay_node.py as their own processes (own ROS domain,
localhost discovery) and, for each, publishes pressures at ``--rate`` for ``--seconds``
and measures the latency from publishing a pressure to receiving the force it produces
(p50, p99) and the messages lost; the same for the feed-forward stream (force_target to
pressure_command); and the round trip of the inverse_pressure service. Then the joint
node (the prototype joint, at 0.1 rad): from a torque and stiffness target to the
flexor's pressure command, against the muscle node's feed-forward stream, the two
nodes running at once and taking five turns each.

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

    rclpy.init()
    results = {}
    for name, command in (('relay', [str(ROOT / 'bench' / 'relay_node.py')]),
                          ('muscle_node', [str(Path(sys.prefix) / 'lib' / 'sfm_muscle' /
                                               'muscle_node')])):
        namespace = f'/bench_{name}'
        process = start(command, namespace, *(() if name == 'relay' else NODE_ARGUMENTS))
        driver = Driver(namespace)
        try:
            length_pub = driver.create_publisher(Float64, f'{namespace}/length', OUTPUT_QOS)

            def send_length():
                for _ in range(20):
                    length_pub.publish(Float64(data=LENGTH))
                    rclpy.spin_once(driver, timeout_sec=0.01)

            relay = name == 'relay'
            forward = driver.run_stream(
                FluidPressure, 'pressure', Float64, 'force',
                gauges, [p + AMBIENT for p in gauges] if relay else forces,
                lambda p: FluidPressure(fluid_pressure=p + AMBIENT),
                lambda m: m.data, args.rate, extra=send_length)
            stream = driver.run_stream(
                Float64, 'force_target', FluidPressure, 'pressure_command',
                targets, targets if relay else commands,
                lambda t: Float64(data=t), lambda m: m.fluid_pressure, args.rate)
            service = None if relay else driver.service_round_trips(1000)
            results[name] = (forward, stream, service)
        finally:
            driver.destroy_node()
            stop(process)
    joint, turns = joint_against_feed_forward(count, args.rate)
    rclpy.try_shutdown()

    print(f'{count} messages at {args.rate:g} Hz per stream; latency p50 / p99 [ms], lost')
    for name, (forward, stream, service) in results.items():
        (f50, f99), f_lost = forward
        (s50, s99), s_lost = stream
        print(f'{name:>12}  pressure->force  {f50:6.3f} / {f99:6.3f}  lost {f_lost:5d}   '
              f'force_target->pressure_command  {s50:6.3f} / {s99:6.3f}  lost {s_lost:5d}')
        if service:
            print(f'{"":>12}  inverse_pressure service round trip p50 / p99: '
                  f'{service[0]:.3f} / {service[1]:.3f} ms')
    (j50, j99), j_lost = joint
    print(f'{"joint_node":>12}  target->flexor/pressure_command  {j50:6.3f} / {j99:6.3f}  '
          f'lost {j_lost:5d}')
    for index, name in ((0, 'pressure->force'), (1, 'force_target->pressure_command')):
        (m50, m99), _ = results['muscle_node'][index]
        (r50, r99), _ = results['relay'][index]
        print(f'muscle_node / relay, {name}: p50 x{m50 / r50:.2f}, p99 x{m99 / r99:.2f} '
              '(target <= 1.3)')
    (m50, m99), m_lost = turns
    print(f'{"muscle_node":>12}  force_target->pressure_command, in turns with the joint '
          f'node  {m50:6.3f} / {m99:6.3f}  lost {m_lost:5d}')
    print(f'joint_node target / muscle_node feed-forward, in {ROUNDS} turns each: '
          f'p50 x{j50 / m50:.2f}, p99 x{j99 / m99:.2f} (target <= 1.2)')
    rows = []
    for index, name in ((0, 'pressure -> force'), (1, 'force_target -> pressure_command')):
        (m50, m99), m_lost = results['muscle_node'][index]
        (r50, r99), r_lost = results['relay'][index]
        rows.append((f'muscle_node {name}, {count} messages at {args.rate:g} Hz, p50 / p99',
                     f'{m50:.3f} / {m99:.3f} ms, lost {m_lost}',
                     f'bare relay {r50:.3f} / {r99:.3f} ms, lost {r_lost}',
                     f'{m50 / r50:.2f}x / {m99 / r99:.2f}x', '<= 1.3x'))
    (m50, m99), m_lost = turns
    rows.append((f'joint_node target -> flexor command, {count} messages at {args.rate:g} '
                 f'Hz in {ROUNDS} turns with the muscle node\'s feed-forward, p50 / p99',
                 f'{j50:.3f} / {j99:.3f} ms, lost {j_lost}',
                 f'muscle_node feed-forward, its turns: {m50:.3f} / {m99:.3f} ms, '
                 f'lost {m_lost}',
                 f'{j50 / m50:.2f}x / {j99 / m99:.2f}x', '<= 1.2x'))
    report.record('bench_node', rows)


def joint_against_feed_forward(count, rate, rounds=ROUNDS):
    """The joint node's target -> flexor command beside the muscle node's feed-forward.

    Both nodes run at once and take turns, ``rounds`` turns of ``count / rounds``
    messages each, so that a drift of this shared machine falls on both alike (one
    stream after the other, the ratio wandered by a fifth between runs). Returns
    ``(joint, muscle)``, each ``((p50, p99) [ms], lost)`` over all its turns.
    """
    joint, muscle = load_joint(), load_parameters()
    # distinct torques at a stiffness both muscles give with room to spare at 0.1 rad,
    # and distinct force targets (the feed-forward stream's) in each turn
    torques = [1.0 + 4.0 * k / count for k in range(count)]
    targets = [100.0 + 1400.0 * k / count for k in range(count)]
    flexor_commands = [joint_inverse(joint, ANGLE, t, 40.0).flexor_pressure + AMBIENT
                       for t in torques]
    commands = [solve_pressure(muscle, t, LENGTH).pressure + AMBIENT for t in targets]
    processes = {
        name: start([str(Path(sys.prefix) / 'lib' / 'sfm_muscle' / name)],
                    f'/bench_turns_{name}', *NODE_ARGUMENTS)
        for name in ('joint_node', 'muscle_node')}
    drivers = {name: Driver(f'/bench_turns_{name}', f'bench_driver_{name}')
               for name in processes}
    latencies = {name: [] for name in processes}
    lost = dict.fromkeys(processes, 0)
    try:
        angle_pub = drivers['joint_node'].create_publisher(
            JointState, '/bench_turns_joint_node/joint_states', OUTPUT_QOS)

        length_pub = drivers['muscle_node'].create_publisher(
            Float64, '/bench_turns_muscle_node/length', OUTPUT_QOS)

        def send_angle():
            for _ in range(20):
                angle_pub.publish(JointState(name=['joint'], position=[ANGLE]))
                rclpy.spin_once(drivers['joint_node'], timeout_sec=0.01)

        def send_length():
            for _ in range(20):
                length_pub.publish(Float64(data=LENGTH))
                rclpy.spin_once(drivers['muscle_node'], timeout_sec=0.01)
        size = count // rounds
        for turn in range(rounds):
            part = slice(turn * size, (turn + 1) * size)
            times, missing = drivers['joint_node'].run_stream(
                JointTarget, 'target', FluidPressure, 'flexor/pressure_command',
                torques[part], flexor_commands[part],
                lambda t: JointTarget(torque=t, stiffness=40.0),
                lambda m: m.fluid_pressure, rate, extra=send_angle, raw=True)
            latencies['joint_node'] += times
            lost['joint_node'] += missing
            times, missing = drivers['muscle_node'].run_stream(
                Float64, 'force_target', FluidPressure, 'pressure_command',
                targets[part], commands[part], lambda t: Float64(data=t),
                lambda m: m.fluid_pressure, rate, extra=send_length, raw=True)
            latencies['muscle_node'] += times
            lost['muscle_node'] += missing
    finally:
        for name, driver in drivers.items():
            driver.destroy_node()
            stop(processes[name])
    return tuple((percentiles(latencies[name]), lost[name])
                 for name in ('joint_node', 'muscle_node'))


if __name__ == '__main__':
    main()
