"""The ``joint_node``: an antagonistic pair of muscles on a pulley, served to ROS 2.

Relative names, so that the namespace places it (``/elbow/torque`` ...):

    subscriptions  joint_states (sensor_msgs/JointState; the entry ``joint_name``, rad),
                   flexor/pressure, extensor/pressure (sensor_msgs/FluidPressure),
                   target (sfm_muscle/JointTarget: torque [N m], stiffness [N m/rad]),
                   joint_commands_topic (sensor_msgs/JointState: ros2_control's
                   JointStateTopicSystem's commands; the entry ``joint_name``)
    publications   torque (std_msgs/Float64, N m), stiffness (std_msgs/Float64, N m/rad),
                   flexor/pressure_command, extensor/pressure_command
                   (sensor_msgs/FluidPressure),
                   joint_states_topic (sensor_msgs/JointState: the measured angle and
                   rate, the model's torque, for JointStateTopicSystem), /diagnostics
    services       joint_pressures (sfm_muscle/JointPressures)

The joint's parameters (:data:`sfm_core.joint.JOINT_SPECS`) and each muscle's, nested
as ``flexor.*`` and ``extensor.*``, are ROS parameters with descriptors; a change is
validated as a whole by the core (:class:`sfm_core.joint.JointParameters`) and applied
at once, or refused with the reason. Messages in, one core call, messages out.
"""

from __future__ import annotations

import functools
import math

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_core import PARAMETER_SPECS, Status
from sfm_core.joint import (JOINT_FILE, JOINT_SPECS, MUSCLES, JointParameters,
                            joint_forward, joint_from_flat, joint_inverse,
                            least_co_contraction, load_joint)
from sfm_core.parameter_file import JOINT_NODE_SETTINGS, check_settings
from sfm_core.results import input_error
from sfm_muscle.msg import JointTarget
from sfm_muscle.srv import JointPressures

from . import conversions
from .conversions import Reading
from .node_support import (COMMAND_QOS, CONTRACT_COMMAND_QOS, OUTPUT_QOS, SENSOR_QOS,
                           ModelNode, end_process, run, spec_descriptor)

NODE_NAME = JOINT_FILE.node_name
NODE_SETTINGS = JOINT_NODE_SETTINGS


class JointNode(ModelNode):
    """Torque and stiffness from the angle and two pressures; pressures for a target."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, NODE_SETTINGS, **kwargs)
        prototype = load_joint().as_dict()
        for spec in JOINT_SPECS:
            self.declare_parameter(spec.name, prototype[spec.name], spec_descriptor(spec))
        for muscle in MUSCLES:
            for spec in PARAMETER_SPECS:
                self.declare_parameter(f'{muscle}.{spec.name}', prototype[muscle][spec.name],
                                       spec_descriptor(spec, f'{muscle}: '))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._torque_pub = self.create_publisher(Float64, 'torque', OUTPUT_QOS)
        self._stiffness_pub = self.create_publisher(Float64, 'stiffness', OUTPUT_QOS)
        self._command_pubs = {m: self.create_publisher(FluidPressure, f'{m}/pressure_command',
                                                       OUTPUT_QOS) for m in MUSCLES}
        # filled for each target's commands (publishing copies them out)
        self._commands = {m: FluidPressure() for m in MUSCLES}
        guarded = self.guarded
        self.create_subscription(JointState, 'joint_states', guarded(self._on_joint_states),
                                 SENSOR_QOS)
        for muscle in MUSCLES:
            self.create_subscription(FluidPressure, f'{muscle}/pressure', guarded(
                functools.partial(self._on_pressure, muscle)), SENSOR_QOS)
        self.create_subscription(JointTarget, 'target', guarded(self._on_target),
                                 COMMAND_QOS)
        self.create_service(JointPressures, 'joint_pressures', guarded(self._joint_pressures))
        # ros2_control's topic contract, each way with JointStateTopicSystem's own QoS
        self.create_subscription(JointState, self.get_parameter('joint_commands_topic').value,
                                 guarded(self._on_joint_commands), CONTRACT_COMMAND_QOS)
        self._state_pub = self.create_publisher(
            JointState, self.get_parameter('joint_states_topic').value,
            qos_profile_sensor_data)
        self.start_diagnostics()

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """The joint and the settings from the parameters, refused with the reason."""
        settings = {s.name: self.get_parameter(s.name).value for s in NODE_SETTINGS}
        check_settings(settings, NODE_SETTINGS)
        self._read_parameters()
        self._last = None          # the latest JointState of sfm_core, for diagnostics
        self._angle: Reading | None = None
        self._velocity = math.nan  # the measured rate [rad/s], where joint_states gives it
        self._pressures: dict[str, Reading] = {}
        self._times = {}           # input name -> time of its latest message
        self.get_logger().info(
            f'serving the joint {self._settings["joint_name"]!r} (r = '
            f'{self._joint.pulley_radius} m, pressure reference: '
            f'{self._settings["pressure_reference"]})')

    def _forget_inputs(self) -> None:
        # the inputs known count as stale: no command until a fresh angle
        self._times = dict.fromkeys(self._times, self.long_ago())

    def _command_inputs(self):
        return {'angle': self._times.get('angle')}

    def _send_safe(self, command: str, pressure: float):
        """Both muscles vented, or both at the safe pressure."""
        gauge = 0.0 if command == 'vent' else pressure
        stamp = self.now()
        for publisher in self._command_pubs.values():
            publisher.publish(conversions.pressure_message(
                gauge, self._settings['pressure_reference'],
                self._settings['ambient_pressure'], stamp))
        return (f'flexor and extensor pressure_command {gauge:g} Pa gauge ({command})',
                tuple(self._command_pubs.values()))

    # -- parameters --------------------------------------------------------------------

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Accept a change only if the whole resulting parameter set is valid.

        Unconfigured, any change of the declared types: configure judges the whole set.
        """
        if not self._configured:
            return SetParametersResult(successful=True)
        values = {name: self.get_parameter(name).value for name in JOINT_FILE.required}
        values.update({p.name: p.value for p in parameters})
        try:
            check_settings(values, NODE_SETTINGS)
            joint_from_flat(values)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        if not self._configured:
            return
        self._read_parameters()
        self.get_logger().info('parameters set: ' + ', '.join(
            f'{p.name} = {p.value}' for p in parameters))

    def _read_parameters(self) -> None:
        self._joint = joint_from_flat(
            {name: self.get_parameter(name).value for name in JOINT_FILE.required})
        self._settings = {s.name: self.get_parameter(s.name).value for s in NODE_SETTINGS}

    # -- topics ------------------------------------------------------------------------

    def _on_joint_states(self, message: JointState) -> None:
        angle = conversions.joint_angle(message.name, message.position,
                                        self._settings['joint_name'])
        if angle is None:
            return                     # a message of other joints
        self._angle = angle
        self._velocity = conversions.joint_velocity(message.name, message.velocity,
                                                    self._settings['joint_name'])
        if angle.error is None:
            self.fresh('angle')
        self._input_arrived('angle')

    def _on_pressure(self, muscle: str, message: FluidPressure) -> None:
        self._pressures[muscle] = conversions.gauge_pressure(
            message.fluid_pressure, self._settings['pressure_reference'],
            self._settings['ambient_pressure'], self._settings['ambient_tolerance'])
        self._input_arrived(f'{muscle}/pressure')

    def _input_arrived(self, name: str) -> None:
        """With all three inputs known: torque and stiffness, where they are defined."""
        now = self._times[name] = self.get_clock().now()
        if self._angle is None or len(self._pressures) < len(MUSCLES):
            return
        readings = (self._angle, *(self._pressures[m] for m in MUSCLES))
        error = next((r.error for r in readings if r.error), None)
        if error:
            self.warn(error)
            self._last = None, error
            return
        state = joint_forward(self._joint, *(r.value for r in readings))
        self._last = state, None
        if state.status in (Status.OK, Status.STRAIN_LIMIT):
            self._torque_pub.publish(Float64(data=state.torque))
            self._stiffness_pub.publish(Float64(data=state.stiffness))
            # the contract's state only for a subscriber (JointStateTopicSystem): built
            # and published, it was a third of a pressure's callback with nobody there
            if self._state_pub.get_subscription_count():
                joint_state = JointState(name=[self._settings['joint_name']],
                                         position=[state.angle], velocity=[self._velocity],
                                         effort=[state.torque])
                joint_state.header.stamp = now.to_msg()
                self._state_pub.publish(joint_state)
        else:
            self.warn(f'{_explain(self._joint, state)} (angle {state.angle:g} rad, '
                      f'pressures {state.flexor_pressure:g}, {state.extensor_pressure:g} Pa)')

    def _on_target(self, message: JointTarget) -> None:
        now = self.get_clock().now()        # one read: the staleness and the stamp
        # the commands are computed at the latest angle: never from a stale one
        timeout = self._settings['input_timeout']
        if self.stale_input({'angle': self._times.get('angle')}, timeout, now):
            target = f'target ({message.torque} N m, {message.stiffness} N m/rad)'
            self.withhold(f'{target}: no pressure commands, the angle of '
                          f'{self._settings["joint_name"]!r} on joint_states is stale '
                          f'(older than {timeout} s)', stale='angle')
            return
        state, error = self._solve(math.nan, message.torque, message.stiffness)
        if error:
            self.reject(f'target ({message.torque} N m, {message.stiffness} N m/rad) '
                        f'refused: {error}')
            return
        self._publish_commands((state.flexor_pressure, state.extensor_pressure),
                               self.stamp_or(message.header.stamp, now))
        self.sent()

    def _publish_commands(self, pressures, stamp) -> None:
        """The flexor's and the extensor's pressure commands [Pa gauge], stamped ``stamp``."""
        settings = self._settings
        reference, ambient = settings['pressure_reference'], settings['ambient_pressure']
        for muscle, pressure in zip(MUSCLES, pressures):
            self._command_pubs[muscle].publish(conversions.pressure_message(
                pressure, reference, ambient, stamp, self._commands[muscle]))

    def _on_joint_commands(self, message: JointState) -> None:
        """ros2_control's commands: this joint's position or effort, its pressures sent.

        The other joints a message names are other nodes' (the plugin sends them all).
        """
        settings = self._settings
        name, topic = settings['joint_name'], settings['joint_commands_topic']
        request = next((r for r in conversions.joint_requests(
            message.name, message.position, message.velocity, message.effort, topic)
            if r.name == name), None)
        if request is None:
            return
        if request.error:
            self.reject(f'refused: {request.error}')
            return
        timeout = settings['input_timeout']
        now = self.get_clock().now()        # one read: the staleness and the stamp
        if self.stale_input({'angle': self._times.get('angle')}, timeout, now):
            self.withhold(f'{topic}: no pressure commands, the angle of {name!r} on '
                          f'joint_states is stale (older than {timeout} s)', stale='angle')
            return
        if self._angle is None or self._angle.error:
            self.reject(f'{topic}: refused: ' + (self._angle.error if self._angle else
                        'no angle measured yet on joint_states'))
            return
        command, refusal = conversions.joint_command(
            self._joint, request, self._angle.value, settings['command_stiffness'],
            settings['load_torque'], settings['joint_damping'])
        if refusal:
            self.reject(f'refused: {refusal}')
            return
        self._publish_commands(command.pressures, self.stamp_or(message.header.stamp, now))
        self.sent()
        if command.reason:                   # the nearest reachable one, sent and said
            self.reject(f'{topic}: commanded {command.reason}')

    # -- services ----------------------------------------------------------------------

    def _solve(self, angle: float, torque: float, stiffness: float):
        """The inverse behind the service and the stream: ``(JointState, error)``.

        An input it refuses gives no state and an error that names it.
        """
        error = input_error('torque', torque) or (
            None if math.isnan(stiffness) else input_error('stiffness', stiffness))
        if error:
            return None, f'target {error} (NaN: the least co-contraction)' if (
                error.startswith('stiffness')) else f'target {error}'
        if not math.isfinite(angle):
            if self._angle is None:
                return None, 'no angle given and none measured yet on joint_states'
            if self._angle.error:
                return None, self._angle.error
            angle = self._angle.value
        if math.isnan(stiffness):
            state = least_co_contraction(self._joint, angle, torque)
        else:
            state = joint_inverse(self._joint, angle, torque, stiffness)
        if state.status not in (Status.OK, Status.STRAIN_LIMIT):
            return state, _explain(self._joint, state)
        return state, None

    def _joint_pressures(self, request, response):
        state, error = self._solve(request.angle, request.torque, request.stiffness)
        response.success = error is None
        response.message = error or state.status.label
        response.status = 'invalid_input' if state is None else state.status.label
        fields = ('flexor_pressure', 'extensor_pressure', 'reachable_torque',
                  'reachable_stiffness')
        for name in fields:
            setattr(response, name, math.nan if state is None else float(getattr(state, name)))
        return response

    # -- diagnostics -------------------------------------------------------------------

    def _diagnostic_values(self):
        state = self._last[0] if self._last is not None else None
        if state is None:
            return ()
        return (('angle [rad]', state.angle), ('torque [N m]', state.torque),
                ('stiffness [N m/rad]', state.stiffness),
                ('flexor pressure [Pa]', state.flexor_pressure),
                ('extensor pressure [Pa]', state.extensor_pressure),
                ('status', state.status.label))

    def _diagnosis(self):
        if self._last is None:
            return DiagnosticStatus.WARN, 'waiting for joint_states and both pressures'
        state, error = self._last
        if error:
            return DiagnosticStatus.ERROR, error
        stale = self.stale(self._times, self._settings['input_timeout'])
        if stale:
            return stale
        notes = [f'{muscle}: {self._pressures[muscle].note}' for muscle in MUSCLES
                 if self._pressures[muscle].note]
        return conversions.diagnostic_level(state.status), '; '.join(
            [_explain(self._joint, state), *notes])


def _explain(joint: JointParameters, state) -> str:
    """The status of a joint state in words, with the muscle it comes from."""
    status = state.status
    text = f'{status.label}: {status.meaning}'
    if status is Status.UNREACHABLE:
        nearest = [f'{state.reachable_torque:g} N m']
        if math.isfinite(state.reachable_stiffness):
            nearest.append(f'{state.reachable_stiffness:g} N m/rad')
        return (f'{text} (max_pressure {joint.max_pressure:g} Pa); nearest reachable: '
                f'{", ".join(nearest)}')
    if status is Status.INVALID_INPUT:
        if not joint.min_angle <= state.angle <= joint.max_angle:
            text += (f'; angle {state.angle:g} rad is outside [{joint.min_angle:g}, '
                     f'{joint.max_angle:g}]')
        return text
    # the muscle whose equilibrium sets the joint's status
    for muscle, record in zip(MUSCLES, (state.flexor, state.extensor)):
        if record.status is status and status is not Status.OK:
            return f'{text} ({muscle})'
    return text


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 for arguments it cannot start with."""
    return run(JointNode, JOINT_FILE, args)


if __name__ == '__main__':
    end_process(main())
