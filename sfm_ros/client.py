"""``sfm-ros``: talk to a running muscle or joint node without the ROS command line.

    sfm-ros echo force|state|pressure_command|torque|stiffness [--count N]
    sfm-ros pub --pressure P --length L [--rate HZ] [--count N]
    sfm-ros ramp --from P0 --to P1 --length L [--steps N] [--rate HZ]
    sfm-ros predict --pressure P [--length L]
    sfm-ros inverse --force F [--length L]
    sfm-ros target --force F
    sfm-ros --namespace /joint joint-pressures --angle A --torque T [--stiffness K]
    sfm-ros --namespace /arm echo forces|pressure_commands|torques|stiffnesses
    sfm-ros --namespace /arm group-pub --pressure NAME=P ... --length NAME=L ...
    sfm-ros --namespace /arm position NAME=ANGLE ... [--tolerance A]
                                                ros2_control's position commands, sent
                                                until every joint's state is there
    sfm-ros record --seconds S --out RIG.mcap   the rig's pressure, length, measured_force
                                                (Ctrl-C ends it early, the file whole)

Pressures on the command line are gauge [Pa]; ``pub`` and ``ramp`` send them as
FluidPressure in the node's reference (absolute by default: gauge + ``--ambient``).
``--namespace`` (default /muscle) selects the node, ``--timeout`` (default 10 s) how long
to wait for it, its services and each of its answers. Results print as JSON lines.

Every quantity takes its unit or SI (``--pressure -0.5bar``, ``--timeout 500ms``); inputs
are checked as the core checks them before anything starts. Exit 0 when done (also when
stopped by Ctrl-C or SIGTERM, with no traceback), 2 for bad input (one line), 3 for no
answer: the node did not come or did not answer within ``--timeout`` (an absent node), a
service answered ``success: false``, or a target gave no command.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path


#: The signals received while nothing could be stopped at once (rclpy loading).
_RECEIVED: list[int] = []


def _note(signum, frame):
    """Ctrl-C or SIGTERM while rclpy loads or starts: noted, acted on after it."""
    _RECEIVED.append(signum)


def _stop(signum, frame):
    """Ctrl-C or SIGTERM: stop where we are, quietly (the node's cleanup still runs)."""
    raise SystemExit(0)


def _stop_if_signalled() -> None:
    """End the command quietly (exit 0) if a signal came while it could not stop."""
    if _RECEIVED:
        sys.exit(0)


if __name__ == '__main__' or Path(sys.argv[0]).name == 'sfm-ros':
    # the command itself: a signal while rclpy loads ends it without a traceback too
    # (an exception raised inside a C extension's start would be an ImportError)
    signal.signal(signal.SIGINT, _note)
    signal.signal(signal.SIGTERM, _note)

import argparse  # noqa: E402 (after the signals' handlers)
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.exceptions import InvalidNamespaceException  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rclpy.validate_namespace import validate_namespace  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import FluidPressure, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from sfm_core.cli.output import Parser, negative_numbers  # noqa: E402
from sfm_core.cli.units import argument_type as _quantity, parse_quantity  # noqa: E402
from sfm_core.results import input_error  # noqa: E402
from sfm_muscle.msg import MuscleState, MuscleValues  # noqa: E402
from sfm_muscle.srv import InversePressure, JointPressures, PredictForce  # noqa: E402

from .conversions import pressure_message  # noqa: E402
from .node_support import (CONTRACT_COMMAND_QOS, OUTPUT_QOS, SENSOR_QOS,  # noqa: E402
                           end_process)

_stop_if_signalled()

TOPIC_TYPES = {'force': Float64, 'state': MuscleState, 'pressure_command': FluidPressure,
               'torque': Float64, 'stiffness': Float64, 'pressure': FluidPressure,
               'length': Float64, 'forces': MuscleValues, 'pressure_commands': MuscleValues,
               'torques': MuscleValues, 'stiffnesses': MuscleValues}
#: How long to wait for the node to appear by default [s] (``--timeout``): discovery can
#: take a few seconds.
DISCOVERY_TIMEOUT = 10.0


def _message_dict(message):
    if isinstance(message, Float64):
        return {'data': message.data}
    if isinstance(message, FluidPressure):
        return {'fluid_pressure': message.fluid_pressure}
    if isinstance(message, MuscleValues):        # a group's values, by name
        return dict(zip(message.name, message.value))
    values = {}
    for name in message.get_fields_and_field_types():
        value = getattr(message, name)
        if name == 'header':
            value = value.stamp.sec + value.stamp.nanosec * 1e-9
        elif hasattr(value, 'get_fields_and_field_types'):
            value = _message_dict(value)
        values[name] = None if isinstance(value, float) and not math.isfinite(value) else value
    return values


def _print(values) -> None:
    values = {k: None if isinstance(v, float) and not math.isfinite(v) else v
              for k, v in values.items()}
    print(json.dumps(values), flush=True)


class Client(Node):
    """A short-lived node that publishes, subscribes and calls the muscle node."""

    def __init__(self, namespace: str, timeout: float = DISCOVERY_TIMEOUT):
        super().__init__('sfm_ros_client')
        self.prefix = namespace.rstrip('/') + '/'
        self.timeout = timeout         # for the node, its services and its answers [s]

    def topic(self, name: str) -> str:
        """The muscle node's topic ``name`` under the namespace."""
        return self.prefix + name

    def wait_for_subscribers(self, publisher) -> None:
        """Wait until the node subscribes to ``publisher`` (or fail after the timeout)."""
        self._wait_for_match(publisher.get_subscription_count, publisher.topic_name,
                             'subscriber')

    def wait_for_publishers(self, subscription) -> None:
        """Wait until the node publishes to ``subscription`` (or fail after the timeout)."""
        self._wait_for_match(subscription.get_publisher_count, subscription.topic_name,
                             'publisher')

    def _wait_for_match(self, count, topic: str, what: str) -> None:
        end = time.monotonic() + self.timeout
        while count() == 0:
            if time.monotonic() > end:
                raise TimeoutError(f'no {what} on {topic} after {self.timeout} s: is the '
                                   'node running in this namespace?')
            rclpy.spin_once(self, timeout_sec=0.05)

    def call(self, service_type, name, request):
        """Call the node's service ``name`` and return its response."""
        client = self.create_client(service_type, self.topic(name))
        if not client.wait_for_service(timeout_sec=self.timeout):
            raise TimeoutError(f'service {self.topic(name)} not available')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self, future, timeout_sec=self.timeout)
        if future.result() is None:
            raise TimeoutError(f'no response from {self.topic(name)}')
        return future.result()


def _echo(client: Client, args) -> None:
    """Print the topic's messages: ``--count`` of them, or until stopped.

    Each wait, for the publisher and for every message, ends after ``--timeout``.
    """
    received = []
    subscription = client.create_subscription(TOPIC_TYPES[args.topic],
                                              client.topic(args.topic),
                                              lambda m: received.append(m), SENSOR_QOS)
    client.wait_for_publishers(subscription)
    count = 0
    end = time.monotonic() + client.timeout
    while args.count == 0 or count < args.count:
        rclpy.spin_once(client, timeout_sec=0.1)
        if received:
            end = time.monotonic() + client.timeout
        elif time.monotonic() > end:
            raise TimeoutError(f'no message on {subscription.topic_name} for '
                               f'{client.timeout:g} s (--timeout)')
        while received and (args.count == 0 or count < args.count):
            _print(_message_dict(received.pop(0)))
            count += 1


#: What ``record`` records: the plant node's (a rig's) sensors, as ``sfm fit --bag`` reads.
RECORDED = (('pressure', FluidPressure, 'sensor_msgs/msg/FluidPressure'),
            ('length', Float64, 'std_msgs/msg/Float64'),
            ('measured_force', Float64, 'std_msgs/msg/Float64'))


def _record(client: Client, args) -> None:
    """The rig's three topics for ``args.seconds`` into an MCAP file, as ros2 bag would.

    Ctrl-C or SIGTERM ends the recording early, between two messages: the file is closed
    whole (its index written) and its line printed with the seconds recorded.
    """
    from sfm_core.design.recording import RawRecorder
    recorder = RawRecorder(args.out)
    # once the rig is found, a stop is noted, not raised: raised inside a message's
    # write, it would leave the file's last chunk half written
    stops: list[int] = []
    handlers = {}
    start = time.monotonic()
    try:
        subscriptions = [client.create_subscription(
            message_type, client.topic(name),
            lambda data, topic=client.topic(name), kind=kind: recorder.add(
                topic, kind, data, time.time_ns()),
            SENSOR_QOS, raw=True) for name, message_type, kind in RECORDED]
        for subscription in subscriptions:
            client.wait_for_publishers(subscription)
        handlers = {number: signal.signal(number, lambda signum, frame: stops.append(signum))
                    for number in (signal.SIGINT, signal.SIGTERM)}
        print(f'sfm-ros: recording {", ".join(client.topic(name) for name, *_ in RECORDED)} '
              f'into {args.out} for {args.seconds:g} s (Ctrl-C ends it)', file=sys.stderr,
              flush=True)
        start = time.monotonic()
        end = start + args.seconds
        while time.monotonic() < end and not stops:
            rclpy.spin_once(client, timeout_sec=0.05)
    finally:
        recorder.close()
        for number, handler in handlers.items():
            signal.signal(number, handler)
    seconds = args.seconds if not stops else round(time.monotonic() - start, 3)
    _print({'out': args.out, 'messages': recorder.messages, 'seconds': seconds})


def _publish(client: Client, args, pressures) -> None:
    pressure_pub = client.create_publisher(FluidPressure, client.topic('pressure'),
                                           OUTPUT_QOS)
    length_pub = client.create_publisher(Float64, client.topic('length'), OUTPUT_QOS)
    forces = []
    force_sub = client.create_subscription(Float64, client.topic('force'),
                                           lambda m: forces.append(m.data), SENSOR_QOS)
    client.wait_for_subscribers(pressure_pub)
    client.wait_for_subscribers(length_pub)
    client.wait_for_publishers(force_sub)
    period = 1.0 / args.rate
    for gauge in pressures:
        pace = time.monotonic() + period
        end = time.monotonic() + client.timeout
        answered = len(forces)
        while True:
            length_pub.publish(Float64(data=args.length))
            pressure_pub.publish(pressure_message(gauge, args.reference, args.ambient,
                                                  client.get_clock().now().to_msg()))
            # the node's side of the match can lag ours, and a best-effort pair or answer
            # sent before it is lost (a one-shot pub then printed a null force): the
            # pair again every 0.2 s until a force comes, within --timeout
            resend = time.monotonic() + 0.2
            while time.monotonic() < resend and len(forces) == answered:
                rclpy.spin_once(client, timeout_sec=0.05)
            if len(forces) > answered or time.monotonic() > end:
                break
        while time.monotonic() < pace:
            rclpy.spin_once(client, timeout_sec=max(0.0, pace - time.monotonic()))
        _print({'pressure': gauge, 'length': args.length,
                'force': forces[-1] if len(forces) > answered else None})


def _group_publish(client: Client, args) -> None:
    """Publish a group's named pressures and lengths ``--count`` times at ``--rate``.

    After each pair, print the forces the node answers with for that stamp (it stamps
    its outputs with the input's); ``null`` if none came within ``--timeout``.
    """
    pressures = client.create_publisher(MuscleValues, client.topic('pressures'), OUTPUT_QOS)
    lengths = client.create_publisher(MuscleValues, client.topic('lengths'), OUTPUT_QOS)
    answers = {}                       # stamp -> the latest forces the node sent for it
    forces = client.create_subscription(
        MuscleValues, client.topic('forces'),
        lambda m: answers.__setitem__((m.header.stamp.sec, m.header.stamp.nanosec),
                                      dict(zip(m.name, m.value))), SENSOR_QOS)
    client.wait_for_subscribers(pressures)
    client.wait_for_subscribers(lengths)
    # the answer is lost if the node's publisher has not matched ours yet
    client.wait_for_publishers(forces)
    absolute = args.reference == 'absolute'
    expected = {n for n, _ in args.pressure} & {n for n, _ in args.length}
    for _ in range(args.count):
        stamp = client.get_clock().now().to_msg()
        length_array = MuscleValues(name=[n for n, _ in args.length],
                                    value=[v for _, v in args.length])
        pressure_array = MuscleValues(name=[n for n, _ in args.pressure],
                                      value=[v + args.ambient if absolute else v
                                             for _, v in args.pressure])
        length_array.header.stamp = pressure_array.header.stamp = stamp
        key = (stamp.sec, stamp.nanosec)
        pace = time.monotonic() + 1.0 / args.rate
        end = time.monotonic() + client.timeout
        while True:
            lengths.publish(length_array)
            pressures.publish(pressure_array)
            # the node's side of the match can lag ours, and a best-effort answer sent
            # before it is lost: the same stamped pair again, until the answer comes
            resend = time.monotonic() + 0.2
            while time.monotonic() < resend and not expected <= set(answers.get(key, ())):
                rclpy.spin_once(client, timeout_sec=0.05)
            if not expected or expected <= set(answers.get(key, ())) or \
                    time.monotonic() > end:
                break
        while time.monotonic() < pace:
            rclpy.spin_once(client, timeout_sec=max(0.0, pace - time.monotonic()))
        _print({'forces': answers.pop(key, None)})


def _position(client: Client, args) -> int:
    """Send the joints' positions as JointStateTopicSystem does until the states reach them.

    One sensor_msgs/JointState on ``robot_joint_commands`` (the plugin's QoS: reliable,
    depth 1) every 0.1 s, a controller's cycle, until every named joint's state on
    ``robot_joint_states`` is within ``--tolerance`` of its position; then the states,
    one JSON line. Exit 3 if they are not there within ``--timeout``.
    """
    wanted = dict(args.joints)
    commands = client.create_publisher(JointState, client.topic('robot_joint_commands'),
                                       CONTRACT_COMMAND_QOS)
    latest = {}          # joint -> (position [rad], velocity [rad/s], effort [N m])
    client.create_subscription(
        JointState, client.topic('robot_joint_states'),
        lambda m: latest.update({n: (p, v, e) for n, p, v, e in zip(
            m.name, m.position, m.velocity, m.effort)}), qos_profile_sensor_data)
    client.wait_for_subscribers(commands)

    def reached() -> bool:
        return all(name in latest and abs(latest[name][0] - angle) <= args.tolerance
                   for name, angle in wanted.items())
    message = JointState(name=list(wanted), position=list(wanted.values()))
    end = time.monotonic() + client.timeout
    while not reached() and time.monotonic() < end:
        message.header.stamp = client.get_clock().now().to_msg()
        commands.publish(message)
        cycle = time.monotonic() + 0.1
        while time.monotonic() < cycle and not reached():
            rclpy.spin_once(client, timeout_sec=0.02)
    answer = {'position': wanted, 'reached': reached(),
              'state': {name: dict(zip(('position', 'velocity', 'effort'), latest[name]))
                        for name in wanted if name in latest}}
    if not answer['reached']:
        answer['message'] = (f'not within {args.tolerance:g} rad after {client.timeout:g} '
                             's: the node refuses a joint it does not know, a position '
                             'outside its range, or one without a fresh angle (its '
                             '/diagnostics say why)')
    _print(answer)
    return 0 if answer['reached'] else 3


def _positive(kind: str, expected: str):
    """An argparse type: a finite ``kind`` above 0, bare (SI) or with its unit (500ms, 1kHz)."""
    def positive(text: str) -> float:
        try:
            value = parse_quantity(text, kind)
        except ValueError:
            value = math.nan
        if not 0.0 < value < math.inf:
            raise argparse.ArgumentTypeError(f'{text!r}: expected {expected}, a finite number > 0')
        return value
    return positive


#: A time above 0 [s] and a rate above 0 [Hz], for the options that take them.
_positive_seconds = _positive('time', 'seconds')
_positive_rate = _positive('frequency', 'a rate [Hz]')


def _count(least: int):
    """An argparse type: a whole number of at least ``least``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = least - 1
        if value < least:
            raise argparse.ArgumentTypeError(f'{text!r}: expected a whole number >= {least}')
        return value
    parse.__name__ = 'count'
    return parse


def _named(kind: str):
    """An argparse type: ``NAME=VALUE`` with the value in SI units or with its unit."""
    value_type = _quantity(kind)

    def parse(text: str):
        name, sep, value = text.partition('=')
        if not sep or not name:
            raise argparse.ArgumentTypeError(f'{text!r}: expected NAME=VALUE')
        return name, value_type(value)
    parse.__name__ = f'named {kind}'
    return parse


def _target(client: Client, args) -> int:
    target_pub = client.create_publisher(Float64, client.topic('force_target'), OUTPUT_QOS)
    commands = []
    client.create_subscription(FluidPressure, client.topic('pressure_command'),
                               lambda m: commands.append(m.fluid_pressure), SENSOR_QOS)
    client.wait_for_subscribers(target_pub)
    end = time.monotonic() + client.timeout
    while not commands and time.monotonic() < end:
        target_pub.publish(Float64(data=args.force))
        rclpy.spin_once(client, timeout_sec=0.2)
    # the command is in the node's reference; its gauge value beside it, as inverse gives
    command = commands[0] if commands else None
    gauge = None if command is None else (
        command - args.ambient if args.reference == 'absolute' else command)
    answer = {'force_target': args.force, 'pressure_command': command,
              'reference': args.reference, 'gauge_pressure': gauge}
    if command is None:
        answer['message'] = ('no command came: the node sends none for an unreachable '
                             'target, or without a fresh length (its /diagnostics say why)')
    _print(answer)
    return 0 if command is not None else 3


def _parser() -> argparse.ArgumentParser:
    parser = Parser(prog='sfm-ros', description=__doc__.split('\n')[0])
    parser.add_argument('--namespace', default='/muscle', help='the node\'s namespace')
    parser.add_argument('--reference', choices=('absolute', 'gauge'), default='absolute',
                        help="the node's pressure_reference (default absolute)")
    parser.add_argument('--ambient', type=_quantity('pressure'), default=101325.0,
                        help='ambient pressure [Pa] for absolute readings')
    parser.add_argument('--timeout', type=_positive_seconds, default=DISCOVERY_TIMEOUT,
                        help='how long to wait for the node, its services and its answers '
                        f'[s] (default {DISCOVERY_TIMEOUT:g})')
    commands = parser.add_subparsers(dest='command', required=True)
    echo = commands.add_parser('echo', help='print messages of a topic')
    echo.add_argument('topic', choices=sorted(TOPIC_TYPES))
    echo.add_argument('--count', type=_count(0), default=0, help='stop after N (0: never)')
    pub = commands.add_parser('pub', help='publish a pressure and a length')
    pub.add_argument('--pressure', type=_quantity('pressure'),
                     required=True, help='gauge pressure [Pa]')
    pub.add_argument('--length', type=_quantity('length'), required=True, help='length [m]')
    pub.add_argument('--rate', type=_positive_rate, default=10.0, help='messages per second')
    pub.add_argument('--count', type=_count(1), default=1, help='how many times')
    ramp = commands.add_parser('ramp', help='publish a ramp of pressures at one length')
    ramp.add_argument('--from', dest='start', type=_quantity('pressure'),
                      required=True, help='[Pa] gauge')
    ramp.add_argument('--to', dest='stop', type=_quantity('pressure'),
                      required=True, help='[Pa] gauge')
    ramp.add_argument('--length', type=_quantity('length'), required=True, help='length [m]')
    ramp.add_argument('--steps', type=_count(2), default=11, help='how many pressures')
    ramp.add_argument('--rate', type=_positive_rate, default=10.0, help='steps per second')
    predict = commands.add_parser('predict', help='call predict_force')
    predict.add_argument('--pressure', type=_quantity('pressure'),
                         required=True, help='gauge [Pa]')
    predict.add_argument('--length', type=_quantity('length'), default=0.0,
                         help='length [m]; 0: the latest measured one')
    inverse = commands.add_parser('inverse', help='call inverse_pressure')
    inverse.add_argument('--force', type=_quantity('force'),
                         required=True, help='target force [N]')
    inverse.add_argument('--length', type=_quantity('length'), default=0.0,
                         help='length [m]; 0: the latest measured one')
    group = commands.add_parser('group-pub', help="publish a group's named pressures and "
                                'lengths, print its forces')
    group.add_argument('--pressure', type=_named('pressure'), action='append', default=[],
                       metavar='NAME=P', help='a muscle\'s gauge pressure [Pa]')
    group.add_argument('--length', type=_named('length'), action='append', default=[],
                       metavar='NAME=L', help='a muscle\'s length [m]')
    group.add_argument('--rate', type=_positive_rate, default=10.0,
                       help='messages per second')
    group.add_argument('--count', type=_count(1), default=1, help='how many times')
    position = commands.add_parser('position', help="send joints' positions on "
                                   'robot_joint_commands until the states reach them')
    position.add_argument('joints', type=_named('angle'), nargs='+', metavar='NAME=ANGLE',
                          help='a joint\'s position [rad] (or 10deg)')
    position.add_argument('--tolerance', type=_positive('angle', 'an angle [rad]'),
                          default=1e-4, help='reached within this [rad] (default 1e-4)')
    record = commands.add_parser('record', help="record the rig's pressure, length and "
                                 'measured_force into an MCAP file (for sfm fit --bag)')
    record.add_argument('--seconds', type=_positive_seconds, required=True)
    record.add_argument('--out', required=True, metavar='FILE.mcap')
    target = commands.add_parser('target', help='send one force_target, print the command')
    target.add_argument('--force', type=_quantity('force'), required=True, help='target force [N]')
    joint = commands.add_parser('joint-pressures', help="call a joint node's joint_pressures")
    joint.add_argument('--angle', type=_quantity('angle'), default=math.nan,
                       help='joint angle [rad]; default: the latest measured one')
    joint.add_argument('--torque', type=_quantity('torque'),
                       required=True, help='target torque [N m]')
    joint.add_argument('--stiffness', type=_quantity('stiffness'), default=math.nan,
                       help='target stiffness [N m/rad]; default: the least co-contraction')
    return parser


def _request(args):
    """The service call a service command asks for: (type, name, request), or None."""
    if args.command == 'predict':
        return PredictForce, 'predict_force', PredictForce.Request(pressure=args.pressure,
                                                                   length=args.length)
    if args.command == 'inverse':
        return InversePressure, 'inverse_pressure', InversePressure.Request(
            force=args.force, length=args.length)
    if args.command == 'joint-pressures':
        return JointPressures, 'joint_pressures', JointPressures.Request(
            angle=args.angle, torque=args.torque, stiffness=args.stiffness)
    return None


def _check(args) -> None:
    """Refuse the inputs the node would refuse, before anything starts (exit 2).

    By the core's own rules (:func:`sfm_core.results.input_error`), as ``sfm`` does.
    """
    namespace = args.namespace.rstrip('/') or '/'
    try:
        validate_namespace(namespace if namespace.startswith('/') else '/' + namespace)
    except InvalidNamespaceException as error:
        reason = str(error).splitlines()[0].replace('Invalid namespace: ', '').rstrip(':')
        raise ValueError(f'--namespace {args.namespace!r}: {reason}') from None
    if not 0.0 <= args.ambient <= 1e7:          # the nodes' ambient_pressure range
        raise ValueError(f'--ambient = {args.ambient!r} Pa: expected a finite pressure in '
                         '[0, 1e+07] Pa')
    checks = []
    if args.command in ('pub', 'ramp'):
        checks.append(('--length', 'length', args.length))
    if args.command == 'pub':
        checks.append(('--pressure', 'pressure', args.pressure))
    if args.command == 'ramp':
        checks += [('--from', 'pressure', args.start), ('--to', 'pressure', args.stop)]
    if args.command == 'predict':
        checks.append(('--pressure', 'pressure', args.pressure))
    if args.command in ('inverse', 'target'):
        checks.append(('--force', 'force', args.force))
    if args.command == 'joint-pressures':
        checks.append(('--torque', 'torque', args.torque))
        # NaN: the latest angle, the least co-contraction; infinities are no target
        for option, value in (('--angle', args.angle), ('--stiffness', args.stiffness)):
            if math.isinf(value):
                raise ValueError(f'{option} = {value!r}: must be finite')
    if args.command in ('predict', 'inverse') and args.length != 0.0:
        checks.append(('--length', 'length', args.length))     # 0: the latest measured
    if args.command == 'position':
        for name, angle in args.joints:
            if not math.isfinite(angle):
                raise ValueError(f'position {name}={angle!r} rad: must be finite')
    if args.command == 'group-pub':
        checks += [(f'--pressure {n}', 'pressure', v) for n, v in args.pressure]
        checks += [(f'--length {n}', 'length', v) for n, v in args.length]
    for option, rule, value in checks:
        error = input_error(rule, value)
        if error:
            raise ValueError(f'{option}{error[len(rule):]}')


def main(argv=None) -> int:
    """Run one client command against the node.

    Exit 0 when done or stopped by a signal, 2 for bad input (one line, before anything
    starts), 3 when the node does not come or answer within ``--timeout``, answers a
    service call with ``success: false`` or a target with no command (the answer is
    printed all the same).
    """
    try:
        args = _parser().parse_args(negative_numbers(sys.argv[1:] if argv is None else argv))
    except SystemExit as stop:            # --help (0) or an argparse error (2, one line)
        return int(stop.code or 0)
    try:
        _check(args)
    except ValueError as error:
        print(f'sfm-ros: error: {error}', file=sys.stderr)
        return 2
    # our own handlers: rclpy's would shut the context down under a spin (a traceback);
    # noted while rclpy starts, then stopping at once; the caller's again at the end
    # (main called in a program of its own)
    handlers = {number: signal.signal(number, _note)
                for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        client = Client(args.namespace, args.timeout)
    except BaseException:
        for number, handler in handlers.items():
            signal.signal(number, handler)
        raise
    for number in handlers:
        signal.signal(number, _stop)
    try:
        _stop_if_signalled()
        service = _request(args)
        if service is not None:
            response = client.call(*service)
            _print(_message_dict(response))
            return 0 if response.success else 3
        if args.command == 'echo':
            _echo(client, args)
        elif args.command == 'pub':
            _publish(client, args, [args.pressure] * args.count)
        elif args.command == 'group-pub':
            _group_publish(client, args)
        elif args.command == 'record':
            _record(client, args)
        elif args.command == 'position':
            return _position(client, args)
        elif args.command == 'ramp':
            steps = args.steps
            _publish(client, args, [args.start + (args.stop - args.start) * i / (steps - 1)
                                    for i in range(steps)])
        else:
            return _target(client, args)
    except KeyboardInterrupt:
        pass
    except TimeoutError as error:
        print(f'sfm-ros: {error}', file=sys.stderr)
        return 3
    except BrokenPipeError:          # `sfm-ros echo force | head`: the reader has enough
        sys.stderr.close()
    finally:
        client.destroy_node()
        rclpy.try_shutdown()
        for number, handler in handlers.items():
            signal.signal(number, handler)
    return 0


def command() -> None:
    """The ``sfm-ros`` command: :func:`main` on the process's arguments, then its exit."""
    end_process(main())


if __name__ == '__main__':
    command()
