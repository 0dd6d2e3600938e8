"""Benchmark of the simulated arm: 3 joints at 1 kHz through the group node and the arm plant.

    .venv/bin/python bench/bench_arm.py [--seconds 60] [--rate 1000] [--rounds 6]

Starts, each as its own process (own ROS domain, localhost discovery): the arm plant
node (nodes/arm_plant_node.in: config/arm.yaml's three joints at 1 kHz) and the group
node (config/arm.yaml) in one namespace, as ``scripts/run --arm`` does, and
bench/relay_node.py on the group node's executor (it republishes each joint_targets as
a pressure_commands and does nothing else). It publishes ``joint_targets`` for all three
joints at ``--rate`` to each, after a 3 s warm-up that is not counted: a small torque
(0 to 0.01 N m, a new one each message, so that no solve repeats the last one's inputs)
at 30 N m/rad, which holds every joint near its angle 0. The group node and the relay
take ``--seconds`` in ``--rounds`` turns, so that the machine's stalls fall on both
alike; the arm plant runs throughout. For each: from publishing a target to receiving
its pressure_commands (matched by the stamp the output copies), p50 and p99 latency, the
messages lost, and the CPU (user + system time over the streams' wall time, in cores) of
the group node and the arm plant together; the arm plant's joint_states rate received,
and the machine's load average over the run (others' work on the same cores).

Before the nodes, the arm plant's own tick in this process: ``ArmStepper.advance`` and
``reading`` of the three joints at 1 kHz under set-points as the group node sends them
for these targets (a 0.43 Pa sawtooth a tick about each joint's pressures), the CPU per
tick (the least of 8 blocks of ``--ticks``), beside the part of it spent in the
Runge-Kutta kernel (``rk4_branch_steps``, timed in the same blocks): what is left is the
Python around it.

Run it from a clone that scripts/setup set up: as plain Python (no mypyc kernels) the
arm plant steps slower than real time.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from sfm_muscle.msg import JointTargets, MuscleValues  # noqa: E402
from sfm_ros.node_support import OUTPUT_QOS  # noqa: E402

import report  # noqa: E402
from bench_group import (ANSWER_QOS, WARM_UP, Driver, cpu_seconds,  # noqa: E402
                         percentiles, resident_mb, stamped)

ROOT = Path(__file__).resolve().parent.parent
JOINTS = ['shoulder', 'elbow', 'wrist']
#: Each target's stiffness [N m/rad]: co-contracted, so that the joints hold still.
STIFFNESS = 30.0


#: Each joint's set-points at the targets' torque 0 and STIFFNESS [Pa] gauge (the joint
#: inverse at angle 0), about which the tick's commands move.
SET_POINTS = {'shoulder': 129529.03, 'elbow': 129529.03, 'wrist': 241225.78}


def tick_cost(ticks):
    """The arm plant's tick in this process: (CPU us per tick, the kernel's us of it).

    The least of 8 blocks of ``ticks`` ticks, after 3 s of the arm's time to settle.
    """
    import sfm_core.plant.system as system
    from sfm_core.control.arm import ArmStepper, arm_initial_states, started_arm
    kernel, spent = system.rk4_branch_steps, [0.0]

    def timed(*args):
        begin = time.process_time()
        try:
            return kernel(*args)
        finally:
            spent[0] += time.process_time() - begin
    arm = started_arm({})
    stepper = ArmStepper(arm, 1e-3)
    states, now = arm_initial_states(stepper, {}), 0.0
    blocks = []
    system.rk4_branch_steps = timed
    try:
        for tick in range(3000 + 8 * ticks):
            if tick >= 3000 and (tick - 3000) % ticks == 0:
                spent[0], begin = 0.0, time.process_time()
            offset = 0.43 * (tick % 100)
            commands = {name: [SET_POINTS[name] + offset, SET_POINTS[name] - offset]
                        for name in arm.names}
            states = stepper.advance(states, commands, now)
            stepper.reading(states)
            now += stepper.interval
            if tick >= 3000 and (tick - 3000) % ticks == ticks - 1:
                blocks.append(((time.process_time() - begin) / ticks * 1e6,
                               spent[0] / ticks * 1e6))
    finally:
        system.rk4_branch_steps = kernel
    return min(blocks)


def start(command, namespace, *ros_args):
    """A node as its own process in ``namespace``, its output discarded."""
    return subprocess.Popen([*command, '--ros-args', *ros_args, '-r', f'__ns:={namespace}'],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def stop(process) -> float:
    """Stop a node (SIGINT); its memory [MB] just before."""
    memory = resident_mb(process.pid)
    os.killpg(process.pid, signal.SIGINT)
    process.wait(timeout=20)
    return memory


class TargetStream:
    """A node's joint_targets (the driver's) and its pressure_commands, matched by stamp."""

    def __init__(self, driver, namespace, pids, rate):
        self.driver, self.pids, self.rate, self.arrived = driver, pids, rate, {}
        self.targets = driver.create_publisher(JointTargets, f'{namespace}/joint_targets',
                                               OUTPUT_QOS)
        answers = driver.create_subscription(MuscleValues, f'{namespace}/pressure_commands',
                                             self._on_answer, ANSWER_QOS)
        driver.wait_match(self.targets, answers)
        # the group node answers once it has the joints' angles: targets until it does
        deadline = time.monotonic() + 60
        while not self.arrived:
            if time.monotonic() > deadline:
                raise TimeoutError(f'no pressure_commands from {namespace}')
            self.targets.publish(self._message(10 ** 9 - 1))
            rclpy.spin_once(driver, timeout_sec=0.1)
        self.measure(10 ** 9, WARM_UP)        # its stamps lie past every measured one

    def _on_answer(self, message):
        stamp = message.header.stamp
        key = stamp.sec * 1000000 + stamp.nanosec // 1000
        if key not in self.arrived:
            self.arrived[key] = time.perf_counter()

    def _message(self, key):
        torque = 1e-4 * (key % 100)
        return stamped(JointTargets(name=JOINTS, torque=[torque] * 3,
                                    stiffness=[STIFFNESS] * 3), key)

    def measure(self, first, count):
        """Stream targets keyed first + 1 ... first + count: (latencies, lost, cpu, wall).

        ``cpu``: the CPU seconds of all of ``pids`` over the stream.
        """
        period = 1.0 / self.rate
        driver = self.driver
        cpu = sum(cpu_seconds(pid) for pid in self.pids)
        sent = {}
        begin = time.perf_counter()
        for index in range(count):
            due = begin + index * period
            while time.perf_counter() < due:
                rclpy.spin_once(driver, timeout_sec=max(0.0, due - time.perf_counter()))
            sent[first + 1 + index] = time.perf_counter()
            self.targets.publish(self._message(first + 1 + index))
        wall = time.perf_counter() - begin
        cpu = sum(cpu_seconds(pid) for pid in self.pids) - cpu
        drain = time.perf_counter() + 1.0
        while time.perf_counter() < drain:
            rclpy.spin_once(driver, timeout_sec=0.01)
        latencies = [self.arrived[key] - t for key, t in sent.items() if key in self.arrived]
        return latencies, count - len(latencies), cpu, wall


def run(count, rate, rounds):
    """The group node (beside the arm plant) and the relay, in turns, pooled.

    Returns ``{name: ((p50, p99), lost, cores, MB)}`` and the arm plant's share of the
    group's cores, its joint_states rate [1/s] and memory [MB].
    """
    arm_file = str(ROOT / 'config' / 'arm.yaml')
    processes = {
        'arm_plant': start([sys.executable, str(ROOT / 'nodes' / 'arm_plant_node.in')],
                           '/bench_arm', '-p', f'group_file:={arm_file}'),
        'group': start([str(Path(sys.prefix) / 'lib' / 'sfm_muscle' / 'group_node')],
                       '/bench_arm', '--params-file', arm_file),
        'relay': start([sys.executable, str(ROOT / 'bench' / 'relay_node.py'), '--events'],
                       '/bench_relay'),
    }
    driver = Driver()
    states = []
    driver.create_subscription(JointState, '/bench_arm/joint_states',
                               lambda message: states.append(None), ANSWER_QOS)
    try:
        streams = {
            'group': TargetStream(driver, '/bench_arm', [processes['group'].pid,
                                                         processes['arm_plant'].pid], rate),
            'relay': TargetStream(driver, '/bench_relay', [processes['relay'].pid], rate)}
        pooled = {name: ([], 0, 0.0, 0.0) for name in streams}
        plant_cpu, plant_states, plant_wall = 0.0, 0, 0.0
        share = count // rounds
        for turn in range(rounds):
            for name, stream in streams.items():
                if name == 'group':
                    cpu, received = cpu_seconds(processes['arm_plant'].pid), len(states)
                latencies, lost, cores, wall = stream.measure(turn * share, share)
                if name == 'group':
                    plant_cpu += cpu_seconds(processes['arm_plant'].pid) - cpu
                    plant_states += len(states) - received
                    plant_wall += wall
                all_latencies, all_lost, all_cpu, all_wall = pooled[name]
                pooled[name] = (all_latencies + latencies, all_lost + lost, all_cpu + cores,
                                all_wall + wall)
    finally:
        driver.destroy_node()
        memory = {name: stop(process) for name, process in processes.items()}
    results = {name: (percentiles(latencies), lost, cpu / wall, memory[name])
               for name, (latencies, lost, cpu, wall) in pooled.items()}
    return results, (plant_cpu / plant_wall, plant_states / plant_wall, memory['arm_plant'])


def main():
    """Run the streams, print them and write their rows to docs/benchmarks.md."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--rounds', type=int, default=6,
                        help='turns of the group node and the relay (default 6)')
    parser.add_argument('--ticks', type=int, default=500,
                        help='ticks in each block of the in-process tick (default 500)')
    args = parser.parse_args()
    count = int(args.seconds * args.rate)
    tick_us, kernel_us = tick_cost(max(args.ticks, 1))
    print(f'arm plant tick, 3 joints at 1 kHz: {tick_us:.0f} us CPU, the RK4 kernel '
          f'{kernel_us:.0f} us of it')
    rclpy.init()
    load = os.getloadavg()[0]
    streams, (plant_cores, plant_rate, plant_mb) = run(count, args.rate, max(args.rounds, 1))
    load = (load + os.getloadavg()[0]) / 2      # the 1 min average at the start and end
    rclpy.shutdown()
    (g50, g99), g_lost, g_cpu, g_mb = streams['group']
    (r50, r99), r_lost, r_cpu, r_mb = streams['relay']
    print(f'group_node + arm_plant_node: p50 {g50:.3f} ms, p99 {g99:.3f} ms, lost {g_lost}, '
          f'CPU {g_cpu:.2f} cores (the arm plant {plant_cores:.2f}, {plant_rate:.0f} '
          f'joint_states/s), {g_mb:.0f} + {plant_mb:.0f} MB')
    print(f'relay: p50 {r50:.3f} ms, p99 {r99:.3f} ms, lost {r_lost}, CPU {r_cpu:.2f} '
          f'cores, {r_mb:.0f} MB')
    print(f'load average {load:.1f} on {os.cpu_count()} cores')
    label = (f'3 joints at {args.rate:g} Hz, {args.seconds:g} s in {args.rounds} turns '
             f'with the relay, load average {load:.1f}')
    report.record('bench_arm', [
        ('arm plant tick in process (ArmStepper.advance + reading), 3 joints at 1 kHz, '
         'CPU per tick', f'{tick_us:.0f} us', f'the RK4 kernel within it: {kernel_us:.0f} us',
         f'{tick_us / kernel_us:.2f}x the kernel', '<= 1000 us (a core at 1 kHz)'),
        (f'group_node beside arm_plant_node, {label}: joint_targets -> pressure_commands '
         'p50 / p99', f'{g50:.3f} / {g99:.3f} ms, lost {g_lost}',
         f'bare relay, same executor: {r50:.3f} / {r99:.3f} ms, lost {r_lost}',
         f'{g50 / r50:.2f}x / {g99 / r99:.2f}x', 'p99 <= 2 ms, 0 lost'),
        (f'group_node + arm_plant_node, {label}: CPU together',
         f'{g_cpu:.2f} cores (arm plant {plant_cores:.2f}, {plant_rate:.0f} '
         f'joint_states/s), {g_mb:.0f} + {plant_mb:.0f} MB',
         f'relay {r_cpu:.2f} cores, {r_mb:.0f} MB', f'{g_cpu / r_cpu:.1f}x the relay',
         '<= 1 core'),
    ])
    return 0


if __name__ == '__main__':
    sys.exit(main())
