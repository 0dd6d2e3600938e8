"""Benchmark of the group node: 64 muscles at 1 kHz, beside a bare relay and one muscle node.

    .venv/bin/python bench/bench_group.py [--seconds 60] [--muscles 64] [--rate 1000] [--load]

Starts, each as its own process (own ROS domain, localhost discovery): the group node
serving ``--muscles`` prototype muscles (a generated parameter file), bench/relay_node.py
on the group node's executor (it republishes the same MuscleValues array and does
nothing else), and one muscle_node. It publishes at ``--rate`` to each, after a 3 s
warm-up that is not counted: all the muscles' pressures in one MuscleValues message (the
lengths sent once before), or for the muscle node one FluidPressure. The group node and
the relay take ``--seconds`` in ``--rounds`` turns, so that the machine's stalls fall on
both alike; the muscle node ``--seconds`` at once. For each: from publishing to
receiving the answer (matched by the stamp the output copies, or by the force's value),
p50 and p99 latency, the messages lost, the node's CPU (its user + system time over the
streams' wall time, in cores) and its memory (resident set at the end).

``--load``: a robot's computer runs other work. The group node and the relay take their
turns beside a load generator (:data:`LOAD_SCRIPT`: a second Python process spinning a
busy loop, at the default priority, so that it keeps one core of the machine busy; its
own CPU is measured and said in the row). The bench starts it once both nodes are up
and warmed, and kills it after their last turn; the muscle node's stream is left out.
Its row is ``bench_group --load``'s, beside the quiet run's rows of ``bench_group``.
"""

import argparse
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import FluidPressure  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from sfm_core import PARAMETER_SPECS, load_parameters  # noqa: E402
from sfm_muscle.msg import MuscleValues  # noqa: E402
from sfm_ros.node_support import OUTPUT_QOS  # noqa: E402

import report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
AMBIENT = 101325.0
LENGTH = 0.095
TICKS = os.sysconf('SC_CLK_TCK')
#: The driver's queue of answers: deep, so that the messages counted lost are the
#: node's, not the driver's (which publishes a burst, without taking answers, to catch
#: up after a stall of its own).
ANSWER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
#: Messages streamed before each measured stream and not counted: the first seconds of
#: a fresh driver and node (allocations, page faults, discovery's last traffic) lost
#: several times more messages than the rest, so whichever ran first was worse off.
WARM_UP = 3000
#: The load generator of ``--load``: one core kept busy, at the default priority, as
#: another program of the robot's computer would (no sleep, no system call: it only
#: competes for the processor, not for the network or the memory bus).
LOAD_SCRIPT = 'while True:\n    pass\n'


class LoadGenerator:
    """A second process keeping one core busy while it lives (see :data:`LOAD_SCRIPT`)."""

    def __init__(self):
        self.process = subprocess.Popen([sys.executable, '-c', LOAD_SCRIPT],
                                        start_new_session=True)
        self.cpu, self.begin = cpu_seconds(self.process.pid), time.perf_counter()

    def stop(self) -> float:
        """Kill it; the cores it took on average [1] while it ran."""
        cores = (cpu_seconds(self.process.pid) - self.cpu) / (time.perf_counter() - self.begin)
        self.process.kill()
        self.process.wait(timeout=10)
        return cores


def group_file(count: int, folder: Path) -> Path:
    """A group node's parameter file of ``count`` prototype muscles, m0 ... m{count-1}."""
    muscle = load_parameters()
    lines = ['/**/group_node:', '  ros__parameters:',
             f'    muscles: [{", ".join(f"m{i}" for i in range(count))}]',
             '    input_timeout: 3600.0']
    for i in range(count):
        lines.append(f'    m{i}:')
        lines += [f'      {spec.name}: {getattr(muscle, spec.name)!r}'
                  for spec in PARAMETER_SPECS]
    path = folder / 'group.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return path


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def resident_mb(pid: int) -> float:
    """A process's resident set [MB]."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return math.nan


class Driver(Node):
    """Publishes at a fixed rate; an answer is matched to its message by the stamp."""

    def __init__(self):
        super().__init__('bench_group_driver')

    def wait_match(self, publisher, subscription):
        """Wait until ``publisher`` and ``subscription`` are both matched."""
        deadline = time.monotonic() + 20
        while publisher.get_subscription_count() == 0 or \
                subscription.get_publisher_count() == 0:
            if time.monotonic() > deadline:
                raise TimeoutError('no match')
            rclpy.spin_once(self, timeout_sec=0.05)

    def stream(self, pid, publisher, make, count, rate):
        """Publish ``make(i)`` for i < ``count`` at ``rate``, then drain the answers 1 s.

        Returns ``(sent, cpu, wall)``: each message's send time by i, the node's CPU
        seconds over the stream and the stream's wall time [s].
        """
        sent = {}
        period = 1.0 / rate
        cpu = cpu_seconds(pid)
        begin = time.perf_counter()
        for index in range(count):
            due = begin + index * period
            while time.perf_counter() < due:
                rclpy.spin_once(self, timeout_sec=max(0.0, due - time.perf_counter()))
            sent[index] = time.perf_counter()
            publisher.publish(make(index))
        wall = time.perf_counter() - begin
        cpu = cpu_seconds(pid) - cpu
        drain = time.perf_counter() + 1.0
        while time.perf_counter() < drain:
            rclpy.spin_once(self, timeout_sec=0.01)
        return sent, cpu, wall


def stamped(message, index):
    """``message`` stamped with ``index`` (microseconds), the key of its answer."""
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(index, 1000000)
    message.header.stamp.nanosec *= 1000
    return message


def percentiles(latencies):
    """Median and 99th percentile of ``latencies`` [s], in ms."""
    ordered = sorted(latencies)
    return (statistics.median(ordered) * 1e3,
            ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] * 1e3)


class GroupStream:
    """A group node (or the relay) as its own process, and the driver's ends of its topics.

    Its muscles' lengths are sent once, then a warm-up stream that is not counted.
    """

    def __init__(self, driver, name, command, file, muscles, rate):
        namespace = f'/bench_{name}'
        args = ['--params-file', str(file)] if file else []
        self.process = subprocess.Popen(
            [sys.executable, *command, '--ros-args', *args, '-r', f'__ns:={namespace}'],
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.driver, self.rate, self.arrived = driver, rate, {}
        self.names = [f'm{i}' for i in range(muscles)]
        self.pressures = driver.create_publisher(MuscleValues, f'{namespace}/pressures',
                                                 OUTPUT_QOS)
        lengths = driver.create_publisher(MuscleValues, f'{namespace}/lengths', OUTPUT_QOS)
        answers = driver.create_subscription(MuscleValues, f'{namespace}/forces',
                                             self._on_answer, ANSWER_QOS)
        driver.wait_match(self.pressures, answers)
        for _ in range(20):
            lengths.publish(MuscleValues(name=self.names, value=[LENGTH] * muscles))
            rclpy.spin_once(driver, timeout_sec=0.02)
        # each message new pressures (2-2.5 bar, a step of 1 Pa a message), so that no
        # solve repeats the last one's inputs
        self.absolute = [2e5 + 1e3 * (i % 50) + AMBIENT for i in range(muscles)]
        self.measure(10 ** 9, WARM_UP)        # its stamps lie past every measured one

    def _on_answer(self, message):
        stamp = message.header.stamp
        key = stamp.sec * 1000000 + stamp.nanosec // 1000
        if key not in self.arrived:
            self.arrived[key] = time.perf_counter()

    def _message(self, key):
        step = float(key % 10000)
        return stamped(MuscleValues(name=self.names, value=[p + step for p in self.absolute]),
                       key)

    def measure(self, first, count):
        """Stream messages keyed first + 1 ... first + count: (latencies, lost, cpu, wall)."""
        sent, cpu, wall = self.driver.stream(
            self.process.pid, self.pressures, lambda i: self._message(first + 1 + i), count,
            self.rate)
        arrived = self.arrived
        latencies = [arrived[first + 1 + i] - t for i, t in sent.items()
                     if first + 1 + i in arrived]
        return latencies, count - len(latencies), cpu, wall

    def close(self):
        """Stop the process; its memory [MB] just before."""
        memory = resident_mb(self.process.pid)
        os.killpg(self.process.pid, signal.SIGINT)
        self.process.wait(timeout=20)
        return memory


def run_groups(file, muscles, count, rate, rounds, load=False):
    """The group node and the relay, in turns: ``rounds`` streams of each, pooled.

    In turns, so that the machine's stalls (a virtual machine's: they drop a burst of
    messages, whichever node runs) fall on both alike. ``load``: the turns beside a
    :class:`LoadGenerator`. Each: ``((p50, p99), lost, cores, MB)``, and the load's
    cores (None without it).
    """
    driver = Driver()
    streams = {}
    generator, load_cores = None, None
    try:
        streams['group'] = GroupStream(
            driver, 'group', [str(Path(sys.prefix) / 'lib' / 'sfm_muscle' / 'group_node')],
            file, muscles, rate)
        streams['relay'] = GroupStream(
            driver, 'relay', [str(ROOT / 'bench' / 'relay_node.py'), '--events'], None,
            muscles, rate)
        pooled = {name: ([], 0, 0.0, 0.0) for name in streams}
        share = count // rounds
        if load:
            generator = LoadGenerator()
        for turn in range(rounds):
            for name, stream in streams.items():
                latencies, lost, cpu, wall = stream.measure(turn * share, share)
                all_latencies, all_lost, all_cpu, all_wall = pooled[name]
                pooled[name] = (all_latencies + latencies, all_lost + lost, all_cpu + cpu,
                                all_wall + wall)
        if generator is not None:
            load_cores = generator.stop()
            generator = None
    finally:
        if generator is not None:      # (a turn failed: the load ends with the bench)
            generator.stop()
        memory = {name: stream.close() for name, stream in streams.items()}
        driver.destroy_node()
    return {name: (percentiles(latencies), lost, cpu / wall, memory[name])
            for name, (latencies, lost, cpu, wall) in pooled.items()}, load_cores


def run_muscle(count, rate):
    """One muscle node at the same rate: pressure -> force, matched by value."""
    namespace = '/bench_single'
    process = subprocess.Popen(
        [sys.executable, str(Path(sys.prefix) / 'lib' / 'sfm_muscle' / 'muscle_node'),
         '--ros-args', '-p', 'input_timeout:=3600.0', '-r', f'__ns:={namespace}'],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    driver = Driver()
    try:
        from sfm_core import solve_force
        muscle = load_parameters()
        pressure = driver.create_publisher(FluidPressure, f'{namespace}/pressure', OUTPUT_QOS)
        length = driver.create_publisher(Float64, f'{namespace}/length', OUTPUT_QOS)
        step = 1e5 / 2 ** math.ceil(math.log2(count))
        gauges = [2e5 + step * k for k in range(count)]
        lookup = {solve_force(muscle, p, LENGTH).force: k for k, p in enumerate(gauges)}
        arrived = {}

        def on_force(message):
            k = lookup.get(message.data)
            if k is not None and k not in arrived:
                arrived[k] = time.perf_counter()
        answers = driver.create_subscription(Float64, f'{namespace}/force', on_force,
                                             ANSWER_QOS)
        driver.wait_match(pressure, answers)
        for _ in range(20):
            length.publish(Float64(data=LENGTH))
            rclpy.spin_once(driver, timeout_sec=0.02)
        # warm-up, not counted: pressures below the measured ones, whose forces it ignores
        driver.stream(process.pid, pressure,
                      lambda k: FluidPressure(fluid_pressure=1e5 + k + AMBIENT), WARM_UP, rate)
        arrived.clear()
        sent, cpu, wall = driver.stream(
            process.pid, pressure, lambda k: FluidPressure(fluid_pressure=gauges[k] + AMBIENT),
            count, rate)
        latencies = [arrived[k] - sent[k] for k in arrived]
        return percentiles(latencies), count - len(arrived), cpu / wall, resident_mb(process.pid)
    finally:
        driver.destroy_node()
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=20)


def main():
    """Run the three streams, print them and write their rows to docs/benchmarks.md."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--muscles', type=int, default=64)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--rounds', type=int, default=6,
                        help='turns of the group node and the relay (default 6)')
    parser.add_argument('--load', action='store_true',
                        help='the turns beside a second process keeping one core busy '
                        '(the muscle node left out)')
    args = parser.parse_args()
    count = int(args.seconds * args.rate)
    rclpy.init()
    with tempfile.TemporaryDirectory() as folder:
        file = group_file(args.muscles, Path(folder))
        streams, load_cores = run_groups(file, args.muscles, count, args.rate,
                                         max(args.rounds, 1), args.load)
    group, relay = streams['group'], streams['relay']
    label = (f'{args.muscles} muscles at {args.rate:g} Hz, {args.seconds:g} s in '
             f'{args.rounds} turns with the relay')
    if args.load:
        rclpy.shutdown()
        return report_loaded(group, relay, label, load_cores)
    single = run_muscle(count, args.rate)
    rclpy.shutdown()
    for name, ((p50, p99), lost, cores, memory) in (('group_node', group), ('relay', relay),
                                                    ('muscle_node', single)):
        print(f'{name:>12}: p50 {p50:.3f} ms, p99 {p99:.3f} ms, lost {lost}, '
              f'CPU {cores:.2f} cores, {memory:.0f} MB')
    (g50, g99), g_lost, g_cpu, g_mb = group
    (r50, r99), r_lost, r_cpu, r_mb = relay
    (s50, s99), s_lost, s_cpu, s_mb = single
    report.record('bench_group', [
        (f'group_node, {label}: pressures -> forces p50 / p99',
         f'{g50:.3f} / {g99:.3f} ms, lost {g_lost}',
         f'bare relay, same executor: {r50:.3f} / {r99:.3f} ms, lost {r_lost}',
         f'{g50 / r50:.2f}x / {g99 / r99:.2f}x', 'p50 <= 1.3x, lost <= relay'),
        (f'group_node, {label}: CPU, memory', f'{g_cpu:.2f} cores, {g_mb:.0f} MB',
         f'one muscle_node at {args.rate:g} Hz: {s_cpu:.2f} cores, {s_mb:.0f} MB '
         f'(p50 {s50:.3f} ms, lost {s_lost}); relay {r_cpu:.2f} cores, {r_mb:.0f} MB',
         f'{g_mb / s_mb:.2f}x one node\'s memory', '< 0.5 core, <= 120 MB'),
    ])
    return 0


def report_loaded(group, relay, label: str, load_cores: float) -> int:
    """Print the loaded run and write its row (``bench_group --load``)."""
    for name, ((p50, p99), lost, cores, memory) in (('group_node', group), ('relay', relay)):
        print(f'{name:>12}: p50 {p50:.3f} ms, p99 {p99:.3f} ms, lost {lost}, '
              f'CPU {cores:.2f} cores, {memory:.0f} MB (beside the load)')
    print(f'load generator: {load_cores:.2f} cores')
    (g50, g99), g_lost, _, _ = group
    (r50, r99), r_lost, _, _ = relay
    report.record('bench_group --load', [
        (f'group_node, {label}, beside a second process keeping one core busy (a busy '
         f'loop, {load_cores:.2f} cores): pressures -> forces p50 / p99',
         f'{g50:.3f} / {g99:.3f} ms, lost {g_lost}',
         f'bare relay, same executor, same load: {r50:.3f} / {r99:.3f} ms, lost {r_lost}',
         f'{g50 / r50:.2f}x / {g99 / r99:.2f}x', 'p50 <= 1.3x, lost <= relay'),
    ])
    return 0


if __name__ == '__main__':
    sys.exit(main())
