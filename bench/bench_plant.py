"""Benchmark of the plant: simulated time against wall time, and the plant node's clock.

    .venv/bin/python bench/bench_plant.py [--seconds 10]

1. One second of simulated time at 1 kHz output, the prototype at 95 mm on its
   regulator (a 3 bar step) and lifting 2 kg (a 1 bar step), by the fixed-step scheme
   the plant node uses (one Runge-Kutta step a sample), against real time (1 s; the
   target is 10x real time, 0.1 s) and against scipy's Radau on the same equations;
   and 2 kg on a flow valve driven by a 2 Hz sine of its command, as today's plant and
   with every part of the rig on (10 cm^3 of dead volume, a 5 ms spool, the flow's
   exponents 1.4 in and 1.0 out), in the same run.
2. The plant node at 1 kHz for ``--seconds``: the period between its pressure messages
   as they arrive (p50, p99) and how many of the expected ones came, against a bare
   rclpy node whose 1 kHz timer publishes the same message and does nothing else.
"""

import argparse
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
from sensor_msgs.msg import FluidPressure  # noqa: E402

from sfm_core import load_parameters  # noqa: E402
from sfm_core.plant import FlowValve, HangingMass, Isometric, Plant, Regulator  # noqa: E402
from sfm_core.plant.simulation import simulate, sine_profile, step_profile  # noqa: E402
from sfm_core.plant.valves import conductance  # noqa: E402
from sfm_ros.node_support import SENSOR_QOS  # noqa: E402

import report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: The baseline node: a 1 kHz timer that publishes a FluidPressure and nothing else.
TICKER = '''
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import FluidPressure
from sfm_ros.node_support import OUTPUT_QOS
rclpy.init()
node = rclpy.create_node('ticker')
publisher = node.create_publisher(FluidPressure, 'pressure', OUTPUT_QOS)
clock = node.get_clock()


def tick():
    message = FluidPressure(fluid_pressure=101325.0)
    message.header.stamp = clock.now().to_msg()
    publisher.publish(message)


node.create_timer(0.001, tick)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''


def best_of(count, run):
    """The least wall time [s] of ``count`` runs of ``run()``."""
    times = []
    for _ in range(count):
        begin = time.perf_counter()
        run()
        times.append(time.perf_counter() - begin)
    return min(times)


def simulation_rows():
    """Time one simulated second of each case; the report's rows."""
    muscle = load_parameters()
    valve = Regulator(conductance(4e-9, 0.3), 0.02, 6e5)
    cases = [('isometric at 95 mm, a 3 bar step', Plant(valve, Isometric(0.095), muscle),
              [0.0], step_profile(0.0, 3e5, 0.1)),
             ('2 kg hanging, a 1 bar step', Plant(valve, HangingMass(2.0, 50.0), muscle),
              [0.0], step_profile(0.0, 1e5, 0.1))]
    # the rig's parts are a flow valve's (its spool): today's flow valve beside them
    flow = conductance(4e-9, 0.3)
    # (every part: 10 cm^3 dead volume, a 5 ms spool, the three exponents and 1 m of
    # 4 mm supply tube)
    for label, spool, dead, extra in (
            ('today', 0.0, 0.0, {}),
            ('every part of the rig on', 5e-3, 1e-5,
             {'charging_exponent': 1.4, 'discharging_exponent': 1.0, 'tube_length': 1.0,
              'tube_bore': 4e-3})):
        cases.append((f'2 kg on a flow valve, a 2 Hz sine of u, {label}',
                      Plant(FlowValve(flow, 6e5, spool), HangingMass(2.0, 50.0), muscle,
                            dead_volume=dead, **extra), [5e4],
                      sine_profile(0.0, 0.3, 2.0)))
    rows = []
    for name, plant, start, profile in cases:
        initial = plant.at_rest(start)
        fixed = best_of(5, lambda: simulate(plant, profile, 1.0, initial, method='fixed'))
        stiff = best_of(1, lambda: simulate(plant, profile, 1.0, initial, method='Radau'))
        print(f'{name}: fixed-step {fixed:.3f} s, Radau {stiff:.3f} s, for 1 s simulated')
        rows.append((f'1 s simulated at 1 kHz, fixed step, {name}', f'{fixed:.3f} s',
                     f'real time 1 s; Radau {stiff:.2f} s', f'{1.0 / fixed:.1f}x real time',
                     '<= 0.1 s'))
    return rows


class Listener(Node):
    """Records when each pressure message of a namespace arrives, and its stamp."""

    def __init__(self, namespace):
        super().__init__('bench_listener')
        self.arrivals = []
        self.create_subscription(FluidPressure, f'{namespace}/pressure', self._on_pressure,
                                 SENSOR_QOS)

    def _on_pressure(self, message):
        stamp = message.header.stamp
        self.arrivals.append((time.perf_counter(), stamp.sec + 1e-9 * stamp.nanosec))


def periods(command, namespace, seconds):
    """Start ``command`` in ``namespace``: its periods [ms] and its rate [1/s].

    A dict: ``stamped`` (p50, p99) of the gaps between its messages' stamps (the node's
    own clock at each tick: its period), ``arrived`` (p50, p99) of the gaps between their
    arrivals here (the period with the delivery's and this listener's lateness), and
    ``rate`` (the messages that came a second).
    """
    process = subprocess.Popen([*command, '--ros-args', '-r', f'__ns:={namespace}'],
                               start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    listener = Listener(namespace)
    try:
        deadline = time.monotonic() + 20
        while len(listener.arrivals) < 500:             # up and streaming
            if time.monotonic() > deadline:
                raise TimeoutError(f'{namespace}: no stream')
            rclpy.spin_once(listener, timeout_sec=0.05)
        listener.arrivals.clear()
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            rclpy.spin_once(listener, timeout_sec=0.01)
        arrivals = list(listener.arrivals)
    finally:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=10)
        listener.destroy_node()

    def quantiles(times):
        gaps = sorted(b - a for a, b in zip(times, times[1:]))
        return statistics.median(gaps) * 1e3, gaps[int(0.99 * len(gaps))] * 1e3
    return {'stamped': quantiles(sorted(stamp for _, stamp in arrivals)),
            'arrived': quantiles([arrival for arrival, _ in arrivals]),
            'rate': len(arrivals) / seconds}


def main():
    """Run both benches, print them and write their rows to docs/benchmarks.md."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    args = parser.parse_args()
    rows = simulation_rows()
    rclpy.init()
    plant = periods([str(Path(sys.prefix) / 'lib' / 'sfm_muscle' / 'plant_node'),
                     '--ros-args', '--params-file', str(ROOT / 'config' / 'plant.yaml')],
                    '/bench_plant', args.seconds)
    ticker = periods([sys.executable, '-c', TICKER], '/bench_ticker', args.seconds)
    rclpy.shutdown()
    for name, measured in (('plant node', plant), ('bare 1 kHz timer', ticker)):
        print(f'{name}: period by its stamps p50 {measured["stamped"][0]:.3f} ms, p99 '
              f'{measured["stamped"][1]:.3f} ms; as they arrive p50 '
              f'{measured["arrived"][0]:.3f} ms, p99 {measured["arrived"][1]:.3f} ms; '
              f'{measured["rate"]:.0f} messages/s')
    for kind, what in (('stamped', 'its period by its stamps'),
                       ('arrived', 'the period of its messages as they arrive')):
        rows.append((f'plant_node at 1 kHz, {args.seconds:g} s: {what}, p50 / p99, rate',
                     f'{plant[kind][0]:.3f} / {plant[kind][1]:.3f} ms, {plant["rate"]:.0f}/s',
                     f'bare 1 kHz timer {ticker[kind][0]:.3f} / {ticker[kind][1]:.3f} ms, '
                     f'{ticker["rate"]:.0f}/s', f'{plant[kind][1] / ticker[kind][1]:.2f}x p99',
                     'p99 <= 2 ms' if kind == 'stamped' else ''))
    report.record('bench_plant', rows)
    return 0


if __name__ == '__main__':
    sys.exit(main())
