"""What the package's nodes share: QoS, descriptors, guarded callbacks, the lifecycle, main().

Each node is one class on :class:`ModelNode`, a managed (lifecycle) node; its module's
``main`` is :func:`run` with the node's class and its parameter file's
:class:`~sfm_core.parameter_file.FileSchema`. The lifecycle and the safe-state rule
(docs/nodes.md, "Lifecycle and the safe state") are :class:`ModelNode`'s: a node gives
what configuring it means, the inputs its commands depend on, and its safe command.
"""

from __future__ import annotations

import faulthandler
import functools
import gc
import logging
import math
import os
import re
import signal
import sys
import time
import traceback
from typing import Callable, NoReturn

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.logging import LoggingSeverity
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time

from sfm_core.parameter_file import FileSchema
from sfm_core.params import ParameterSpec

from . import startup

#: Inputs from sensor drivers: the sensor-data profile (rclpy's qos_profile_sensor_data,
#: 10 deep): best effort accepts both best-effort and reliable publishers; a short queue
#: keeps the newest sample, which is all the model wants.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
#: A group's arrays in: as SENSOR_QOS, with 100 ms of messages at 1 kHz. A partial
#: message updates only the names it carries, so one dropped is an update lost, not a
#: sample superseded; a deeper queue carries a stall of the machine (or a driver's
#: catch-up burst after one) that overflowed 10, and the node drains it at ~0.1 ms each.
ARRAY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: Commands and targets in (force_target, target, pressure_command, ...): reliable, so
#: that a one-shot command (``ros2 topic pub --once -w 1 --keep-alive 1``) is delivered
#: once matched, where best effort lost one in three while the sensors streamed (the
#: CLI's default 0.1 s keep-alive can end before a loaded node has matched it, and a
#: reliable message is sent again only while its publisher lives); keep-last 10: a burst of
#: commands is served to its newest. A best-effort publisher does not match it (ROS 2's
#: rule): publish commands reliable, as ``ros2 topic pub`` and rclpy do by default.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: A group's targets in: as COMMAND_QOS, 100 deep as ARRAY_QOS (a partial message is an
#: update of its names, not a sample superseded).
ARRAY_COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
#: ros2_control's commands in (JointStateTopicSystem's joint_commands_topic): its
#: publisher's own QoS, rclcpp::QoS(1): reliable, the latest command only. Its states
#: out go with rclpy's qos_profile_sensor_data, the plugin's rclcpp::SensorDataQoS().
CONTRACT_COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
#: Outputs: reliable, so that reliable and best-effort subscribers both match.
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

#: What ends a node: the terminal's Ctrl-C, ros2 launch, systemd and docker stop.
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}

#: Seconds between two throttled warnings of the same kind.
WARN_PERIOD = 5.0
#: The stale-input watchdog checks this many times per input_timeout: the safe command
#: follows an input's last message within input_timeout * (1 + 1 / WATCHDOG_CHECKS).
WATCHDOG_CHECKS = 50
#: How long [s] a stopping node waits for its safe command to be acknowledged by the
#: reliable subscribers it has, before it destroys its publishers.
SAFE_FLUSH_TIMEOUT = 1.0


#: Numbers in a message (1e30, -0.5, nan, inf), which :meth:`ModelNode.warn` leaves out of
#: a warning's cause.
_NUMBERS = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|\b(?:nan|inf)\b')


def callback_name(callback) -> str:
    """The name of a callable, for messages: ``MuscleNode._on_pressure``.

    A :func:`functools.partial` is named by what it calls, with its bound arguments
    (``PlantNode._on_pressure_command(0)``); a callable without a name by its type.
    """
    if isinstance(callback, functools.partial):
        arguments = ', '.join([*map(repr, callback.args),
                               *(f'{k}={v!r}' for k, v in callback.keywords.items())])
        return f'{callback_name(callback.func)}({arguments})'
    name = getattr(callback, '__qualname__', None) or getattr(callback, '__name__', None)
    return name if isinstance(name, str) else type(callback).__name__


def descriptor(description: str, minimum=None, maximum=None,
               integer=False) -> ParameterDescriptor:
    """A descriptor with the range rclpy enforces itself."""
    result = ParameterDescriptor(description=description)
    if minimum is not None and integer:
        result.integer_range = [IntegerRange(from_value=int(minimum),
                                             to_value=int(maximum), step=1)]
    elif minimum is not None:
        result.floating_point_range = [FloatingPointRange(
            from_value=float(minimum), to_value=float(maximum), step=0.0)]
    return result


def setting_descriptor(setting, prefix: str = '') -> ParameterDescriptor:
    """The descriptor of a node's setting; its range said, not enforced, where NaN is a value.

    rclpy's range check refuses NaN, which a setting such as ``command_stiffness``
    takes (the least co-contraction): the node's own check judges it.
    """
    if setting.nan:
        return descriptor(f'{prefix}{setting.description} (NaN, or in '
                          f'[{setting.minimum:g}, {setting.maximum:g}])')
    return descriptor(f'{prefix}{setting.description}', setting.minimum, setting.maximum)


def spec_descriptor(spec: ParameterSpec, prefix: str = '') -> ParameterDescriptor:
    """The descriptor of a model parameter: symbol, description, unit and range."""
    return descriptor(f'{prefix}{spec.symbol}: {spec.description} [{spec.unit}]',
                      spec.minimum, spec.maximum, spec.integer)


class ModelNode(LifecycleNode):
    """A managed node whose callbacks cannot end it, with a safe state and diagnostics.

    A subclass gives ``_diagnosis()`` (level, message: what its inputs and results
    say) and ``_diagnostic_values()`` (name, value pairs) and calls
    :meth:`start_diagnostics`; a failed callback is ERROR until one succeeds. For the
    lifecycle it gives ``_configure()`` (read and validate its parameters: ValueError
    with the reason) and, where it commands a valve, ``_send_safe()``,
    ``_command_inputs()`` and ``_forget_inputs()``; its guarded callbacks answer only
    while it is active.
    """

    #: Whether the node commands valves (and so has a safe command): the plant does not.
    COMMANDS = True

    def __init__(self, node_name: str, settings, **kwargs):
        super().__init__(node_name, **kwargs)
        self._active = False       # the one check on the per-message path
        self._configured = False
        self._configure_error = None    # why the last configure failed, until one succeeds
        self._autostarting = False
        # what a safe command would undo: None (nothing since the last one), 'activated'
        # (active, no command yet) or 'commanded'; only a command makes a stale input a cause
        self._since_safe = None
        self._safe_said = None     # the last safe command and its cause, until a command
        self._safe_count = 0       # safe commands sent since the start
        self._safe_publishers = ()      # those the last safe command went out on
        self._watchdog = None
        self._fault = None         # why the last callback failed, until one succeeds
        self._fault_shown = None   # True once the diagnostics showed _fault
        self._faults = 0           # callbacks that raised since the start
        self._said = {}            # cause -> monotonic time [s] it was last logged
        self._withheld = None      # why the last command was not sent, until one is
        self._withheld_for = None  # the stale input it was withheld for: fresh, it clears
        self._rejected = None      # the last target refused and why, until one is served
        for setting in settings:
            self.declare_parameter(setting.name, setting.default, setting_descriptor(setting))

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        """rclpy's, without its default QoS event handlers where none are given.

        rclpy gives every publisher and subscription two handlers (incompatible QoS,
        incompatible type) that only log; each is a waitable that the default executor
        adds to its wait set again for every message it takes: on the joint node's 24
        they were over half of a message's wait-set time. The peer of each topic (an
        rclpy or rclcpp node, ``ros2 topic echo`` or ``pub``) logs the same mismatch
        with its own default handlers.
        """
        return super().create_publisher(*args, event_callbacks=event_callbacks or (
            PublisherEventCallbacks(use_default_callbacks=False)), **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        """rclpy's, without its default QoS event handlers (:meth:`create_publisher`)."""
        return super().create_subscription(*args, event_callbacks=event_callbacks or (
            SubscriptionEventCallbacks(use_default_callbacks=False)), **kwargs)

    def guarded(self, callback, serves: bool = True, gated: bool = True):
        """``callback``, made unable to end the node.

        Any callable: a function, a bound method, a lambda, a :func:`functools.partial`.
        An exception (a defect: the core reports bad input as a status) is logged as an
        ERROR with its traceback (throttled per callback) and shown in the diagnostics
        until one of them has shown it and a callback has served again; nothing is
        published, and a service answers ``success: false`` with the reason (and NaN
        in its float fields), and the safe command is sent (:meth:`go_safe`).
        ``serves=False``: a callback (the diagnostics' own) whose success does not clear
        a fault. ``gated``: the callback answers only while the node is active (a
        service answers ``success: false``, a message is dropped); ``False`` for the
        diagnostics, which speak in every state.
        """
        name = callback_name(callback)

        def guarded(*args):
            if gated and not self._active:
                return _refused(args, f'{name}: the node is {self.lifecycle_state()}, '
                                'not active')
            try:
                result = callback(*args)
            except Exception as error:     # any defect: the node must outlive it
                reason = f'{name} failed: {type(error).__name__}: {error}'
                if self.context.ok():          # (shutting down, publishing fails, as it may)
                    self._fault, self._fault_shown = reason, False
                    self._faults += 1
                    self.say(LoggingSeverity.ERROR, ('fault', name),
                             f'{reason}\n{traceback.format_exc()}')
                    self._safe_after_fault(reason)
                return _refused(args, reason)
            if serves and self._fault_shown:   # a fault the diagnostics showed: served again
                self._fault = self._fault_shown = None
            return result
        guarded.__name__ = guarded.__qualname__ = name
        return guarded

    def start_diagnostics(self) -> None:
        """Publish the node's diagnosis on ``/diagnostics`` at 1 Hz."""
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, self.guarded(self._publish_diagnostics, serves=False,
                                            gated=False))

    def _publish_diagnostics(self) -> None:
        level, message = ((DiagnosticStatus.ERROR, self._fault) if self._fault is not None
                          else (DiagnosticStatus.ERROR, self._withheld)
                          if self._withheld is not None else self._lifecycle_diagnosis())
        level, message = self.with_rejection(level, message)
        status = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                  message=message, hardware_id='sfm_muscle')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            *self.lifecycle_values(), *self.fault_values())]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.now()
        self._diagnostics_pub.publish(array)
        self.fault_published()

    def fault_values(self):
        """``(name, value)`` pairs of the callbacks' faults, for the diagnostics."""
        return (('callback faults', self._faults),) if self._faults else ()

    def fault_published(self) -> None:
        """The diagnostics showed the fault: the next callback that serves clears it."""
        if self._fault is not None:
            self._fault_shown = True

    def stale(self, times, timeout: float):
        """``(WARN, why)`` for the first of ``times`` ({input: Time}) older than ``timeout`` [s].

        None where every input is fresh.
        """
        name = self.stale_input(times, timeout)
        return None if name is None else (
            DiagnosticStatus.WARN, f'{name} is stale (older than {timeout} s)')

    def long_ago(self):
        """A time older than any timeout on the node's clock: an input's, once forgotten.

        Its value stays (for the diagnostics and the messages that say why no command
        goes out), but it counts as stale until a fresh one arrives.
        """
        return Time(nanoseconds=0, clock_type=self.get_clock().clock_type)

    def stale_input(self, times, timeout: float, now: Time | None = None):
        """The first name of ``times`` ({input: Time or None}) older than ``timeout`` [s].

        None where every input given a time is fresh. ``now``: the clock's time the
        caller read already (one read per message), else read here.
        """
        # in nanoseconds: rclpy's Time subtraction builds a Duration, a third of the cost
        # of a 1 kHz command's check
        now_ns = (self.get_clock().now() if now is None else now).nanoseconds
        for name, stamp in times.items():
            if stamp is not None and (now_ns - stamp.nanoseconds) * 1e-9 > timeout:
                return name
        return None

    def withhold(self, why: str, stale: str | None = None) -> None:
        """No command sent, for ``why``: a throttled warning, and ERROR in the diagnostics.

        Until :meth:`sent` says a command went out again, or, for a command withheld for
        the ``stale`` input, until :meth:`fresh` says that input came again.
        """
        self._withheld, self._withheld_for = why, stale
        self.warn(why)

    def fresh(self, name: str) -> None:
        """The input ``name`` arrived: a command withheld for its staleness no longer is."""
        if self._withheld_for == name:
            self._withheld = self._withheld_for = None

    def reject(self, why: str) -> None:
        """A target refused for ``why`` (naming it): a warning, and WARN in the diagnostics.

        Until :meth:`sent` says a target was served.
        """
        self._rejected = why
        self.warn(why)

    def sent(self) -> None:
        """A command went out: what withhold, reject and the last safe command said is past."""
        self._withheld = self._withheld_for = self._rejected = None
        if self._since_safe != 'commanded':
            self._since_safe, self._safe_said = 'commanded', None

    def with_rejection(self, level, message: str):
        """``(level, message)`` with the last refused target: at least WARN, and its why."""
        if self._rejected is None:
            return level, message
        if level < DiagnosticStatus.WARN:
            return DiagnosticStatus.WARN, self._rejected
        return level, f'{message}; {self._rejected}'

    @staticmethod
    def stamp_or(stamp, arrival):
        """A message's stamp, or its ``arrival`` (an rclpy Time) where the sender left it 0."""
        return arrival.to_msg() if stamp.sec == 0 and stamp.nanosec == 0 else stamp

    def warn(self, text: str) -> None:
        """A warning, at most one per WARN_PERIOD [s] for the same cause.

        The cause is the text with its numbers left out: a stream of one bad value is one
        warning each period, and a second cause is said at once, not hidden behind the
        first (rclpy's throttle is per call site).
        """
        self.say(LoggingSeverity.WARN, _NUMBERS.sub('#', text), text)

    def say(self, severity: LoggingSeverity, cause, text: str) -> None:
        """Log ``text``, at most once per WARN_PERIOD [s] for the same ``cause``."""
        now = time.monotonic()
        if now - self._said.get(cause, -math.inf) >= WARN_PERIOD:
            if len(self._said) >= 1000:     # (hostile names are causes without end)
                self._said.clear()
            self._said[cause] = now
            # one call site per severity: rclpy refuses a call site whose severity changes
            logger = self.get_logger()
            if severity >= LoggingSeverity.ERROR:
                logger.error(text)
            elif severity >= LoggingSeverity.WARN:
                logger.warning(text)
            else:
                logger.info(text)

    def now(self):
        """The node clock's time, as a message."""
        return self.get_clock().now().to_msg()

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """Read and validate the parameters, build the model: ValueError with the reason."""

    def _cleanup(self) -> None:
        """Forget what configure built (the parameters stay as they are)."""

    def _activate(self) -> None:
        """What the node does as it becomes active, beyond answering its callbacks."""

    def _deactivate(self) -> None:
        """What the node does as it stops answering, beyond the safe command."""

    def _command_inputs(self):
        """``{input: Time or None}``: the inputs the node's commands are computed from."""
        return {}

    def _forget_inputs(self) -> None:
        """Drop the inputs' latest values: commands resume only on fresh ones."""

    def _send_safe(self, command: str, pressure: float):
        """Send the safe command ``command`` (``vent``, ``pressure``; not ``hold``).

        Returns ``(what, publishers)``: the command in words, and the publishers it went
        out on (waited on before a stopping node destroys them).
        """
        return 'nothing', ()

    def lifecycle_state(self) -> str:
        """The lifecycle state's label: ``unconfigured``, ``inactive``, ``active``, ..."""
        return self._state_machine.current_state[1]

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read and validate the parameters; FAILURE with the reason logged and diagnosed."""
        try:
            self._configure()
        except (ValueError, ParameterException) as error:
            self._configure_error = str(error)
            if not self._autostarting:      # (a start's FATAL line says it)
                self.get_logger().error(f'configure failed: {error}')
            return TransitionCallbackReturn.FAILURE
        self._configured, self._configure_error = True, None
        if self.COMMANDS:
            self._start_watchdog()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Answer the callbacks, from fresh inputs only."""
        self._forget_inputs()
        self._withheld = None
        self._activate()
        self._since_safe = 'activated'
        self._active = True
        self.get_logger().info('active')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Send the safe command, then nothing more."""
        self._active = False
        self._withheld = None      # (what an active node withheld: moot now)
        self._deactivate()
        self.go_safe('deactivate')
        self.get_logger().info('inactive')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured: configure reads the parameters again."""
        self._stop_watchdog()
        self._cleanup()
        self._configured = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Finalized: the safe command (where it was active), then nothing more."""
        self._active = False
        self._deactivate()
        self.go_safe(getattr(self, '_shutdown_cause', 'shutdown'))
        self._stop_watchdog()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: the safe command, and back to unconfigured."""
        self._active = False
        self.go_safe('an error in a lifecycle transition')
        self._stop_watchdog()
        self._configured = False
        return TransitionCallbackReturn.SUCCESS

    def autostart(self) -> str | None:
        """Configure and activate where ``autostart`` is true; the reason it failed, or None."""
        if not self.get_parameter('autostart').value:
            self.get_logger().info('unconfigured (autostart: false): waiting for a '
                                   'supervisor to configure and activate it')
            return None
        self._autostarting = True
        try:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                return self._configure_error or 'configure failed'
            if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                return 'activate failed'
        finally:
            self._autostarting = False
        return None

    def shut_down(self, cause: str) -> None:
        """The lifecycle's shutdown (the safe command) for ``cause``, waited on, before the end."""
        self._shutdown_cause = f'shutdown ({cause})'
        if self.lifecycle_state() in ('unconfigured', 'inactive', 'active'):
            self.trigger_shutdown()
        for publisher in self._safe_publishers:
            publisher.wait_for_all_acked(Duration(seconds=SAFE_FLUSH_TIMEOUT))

    def go_safe(self, cause: str, stale: bool = False) -> None:
        """Send the safe command once for ``cause``, and say it on ``/diagnostics``.

        Once: nothing is sent again until the node is activated again or sends a
        command. ``stale``: only after a command (a stale input is a cause only for the
        commands computed from it). The inputs are forgotten: commands resume on fresh
        ones.
        """
        if not self.COMMANDS or self._since_safe is None or (
                stale and self._since_safe != 'commanded'):
            return
        self._since_safe = None
        self._forget_inputs()
        command = self._settings['safe_command']
        what, self._safe_publishers = ('nothing (safe_command: hold)', ()) if (
            command == 'hold') else self._send_safe(command, self._settings['safe_pressure'])
        self._safe_count += 1
        self._safe_said = f'safe command {what} sent: {cause}'
        self.get_logger().warning(self._safe_said)
        self._diagnose_now()

    def _diagnose_now(self) -> None:
        """Publish the diagnostics now (a safe command is said at once)."""
        if self.context.ok() and hasattr(self, '_diagnostics_pub'):
            self._publish_diagnostics()

    def _safe_after_fault(self, reason: str) -> None:
        try:
            self.go_safe(f'fault: {reason}')
        except Exception as error:        # (the safe command's own failure: logged)
            self.say(LoggingSeverity.ERROR, ('safe', type(error)),
                     f'the safe command failed: {type(error).__name__}: {error}')

    def _start_watchdog(self) -> None:
        """The stale-input check, WATCHDOG_CHECKS times per input_timeout."""
        self._stop_watchdog()
        self._watchdog = self.create_timer(
            self._settings['input_timeout'] / WATCHDOG_CHECKS,
            self.guarded(self._check_inputs, serves=False))
        self._watchdog_timeout = self._settings['input_timeout']

    def _stop_watchdog(self) -> None:
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
            self._watchdog = None

    def _check_inputs(self) -> None:
        """The safe command once an input a sent command depends on is stale."""
        if self._since_safe != 'commanded':
            return
        timeout = self._settings['input_timeout']
        if timeout != self._watchdog_timeout:    # (a ros2 param set since: checked as often)
            self._start_watchdog()
        name = self.stale_input(self._command_inputs(), timeout)
        if name is not None:
            self.go_safe(f'{name} stale (older than {timeout} s)', stale=True)

    def _lifecycle_diagnosis(self):
        """(level, message): the state's where not active, else the node's own diagnosis."""
        if not self._configured:
            return DiagnosticStatus.WARN, f'{self.lifecycle_state()}' + (
                f': configure failed: {self._configure_error}' if self._configure_error
                else '')
        said = f'; {self._safe_said}' if self._safe_said else ''
        if not self._active:
            return DiagnosticStatus.OK, f'{self.lifecycle_state()}{said}'
        level, message = self._diagnosis()
        if said:
            level = max(level, DiagnosticStatus.WARN)
        return level, message + said

    def lifecycle_values(self):
        """``(name, value)`` pairs: the state, the safe commands, and the node's own."""
        safe = (('safe command', self._safe_said or ''),
                ('safe commands sent', self._safe_count)) if self.COMMANDS else ()
        return (('lifecycle state', self.lifecycle_state()), *safe,
                *(self._diagnostic_values() if self._configured else ()))


def _refused(args, reason: str):
    """What a refused callback returns: None, or a service's response saying ``reason``."""
    if len(args) != 2:
        return None
    response = args[1]             # a service's (request, response)
    response.success, response.message = False, reason
    for field, kind in response.get_fields_and_field_types().items():
        if kind == 'double':
            setattr(response, field, math.nan)
    return response


def run(node_class: Callable[[], Node], schema: FileSchema, args=None,
        executor_class=SingleThreadedExecutor) -> int:
    """Run a node until SIGINT or SIGTERM; 2 for arguments it cannot start with.

    ``executor_class`` spins it: rclpy's SingleThreadedExecutor, or (the group node, whose
    messages come at 1 kHz) rclpy's EventsExecutor, whose dispatch costs a fraction.
    """
    argv = sys.argv if args is None else args
    # a crash in the middleware's threads (a node under load once ended in SIGSEGV at
    # its stop, after its safe command, as other rclpy nodes are known to) leaves the
    # Python stacks of every thread on stderr, which the launch and the log keep
    faulthandler.enable(all_threads=True)
    logger = rclpy.logging.get_logger(schema.node_name)
    # SIGINT and SIGTERM wait until the node and its executor are made: a signal in
    # between shuts the context down under rclpy's constructors (an executor without
    # its fields, a traceback at exit). The executables block them before their first
    # import, so that no thread takes them; here for the rest, before rclpy.init.
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        startup.check_arguments(argv, schema)
        # the node takes SIGINT and SIGTERM itself (below), not rclpy: its handler raised
        # KeyboardInterrupt wherever the executor was, even half-way through a Task's
        # constructor under a 1 kHz stream, which then printed a traceback at exit
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except (startup.StartupError, RuntimeError) as error:   # rcl's own refusals too
        logger.fatal(f'cannot start: {error}')
        # a stop signal that came meanwhile is moot: it would end the FATAL exit in a
        # traceback; ignored while it is let through, then the handlers are as they were
        handlers = {number: signal.signal(number, signal.SIG_IGN) for number in _STOP_SIGNALS}
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
        for number, handler in handlers.items():
            signal.signal(number, handler)
        return 2
    node, executor, code = None, None, 0
    stop = []                      # the stop signals received: the loop ends on the first

    def request_stop(number, _frame):
        # only a flag and a wake-up: the executor finishes what it is doing, then ends
        stop.append(number)
        if wake is not None:
            wake()
    wake = None
    # the events executor takes no guard condition: its wait is bounded more tightly,
    # so that a stop signal, handled when it returns, ends the node as promptly
    events = not issubclass(executor_class, SingleThreadedExecutor) if isinstance(
        executor_class, type) else True
    period = 0.1 if events else 1.0
    try:
        try:
            node = node_class()
            reason = node.autostart()
            if reason is not None:
                raise startup.StartupError(reason)
            executor = executor_class()
            executor.add_node(node)
            wake = executor.wake if events else node.create_guard_condition(
                lambda: None).trigger
            # what start-up allocated never dies: keep it out of the collector's passes,
            # which otherwise show in the latency tail of a 1 kHz stream
            gc.freeze()
        finally:
            for number in _STOP_SIGNALS:
                signal.signal(number, request_stop)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=period)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        if isinstance(error, startup.StartupError) or (
                node is None and isinstance(error, (ValueError, ParameterException))):
            logger.fatal(f'cannot start: {error}')       # invalid parameters
            code = 2
        elif rclpy.ok():
            raise
        # else SIGTERM's shutdown raced the executor, which then raises RCLError: a
        # clean stop all the same
    finally:
        # the terminal and ros2 launch both send SIGINT: a second one must not land in
        # the clean-up
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node is not None and code == 0 and rclpy.ok():
            # the lifecycle's shutdown: the safe command, acknowledged, before the end
            try:
                node.shut_down(signal.Signals(stop[0]).name if stop else 'the end')
            except Exception as error:      # (never a traceback at the end)
                logger.error(f'the shutdown failed: {type(error).__name__}: {error}')
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def end_process(code: int) -> NoReturn:
    """End the process with exit status ``code``, past the C++ libraries' exit-time teardown.

    Called by the executables once :func:`run` has returned: by then the node's safe
    command is sent, the node destroyed and rclpy shut down (its log flushed). What is left
    for a normal exit is the interpreter's finalization and the static destructors of
    Fast DDS (its participant factory, its transports' threads), whose order now and then
    ended a node in SIGSEGV (exit -11) after a clean stop, with nothing on stderr (no
    Python frame was left for faulthandler to print); rmw_fastrtps issue 761 names
    ``quick_exit`` as the workaround. This is Python's: ``os._exit`` after the streams
    are flushed.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):     # a closed pipe (`| head`) or stream
            pass
    os._exit(code)
