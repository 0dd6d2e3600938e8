"""The ``group_node``: a robot's muscles and joints served by one node, by name.

Relative names, so that the namespace places it (``/arm/forces`` ...):

    subscriptions  pressures (sfm_muscle/MuscleValues, Pa as pressure_reference says:
                   absolute by default), lengths (sfm_muscle/MuscleValues, m),
                   joint_states (sensor_msgs/JointState: the joints' angles, rad),
                   force_targets (sfm_muscle/MuscleValues, N),
                   joint_targets (sfm_muscle/JointTargets: torque, stiffness),
                   joint_commands_topic (sensor_msgs/JointState: ros2_control's
                   JointStateTopicSystem's commands, a position or an effort by joint),
                   joint_trajectory (trajectory_msgs/JointTrajectory: interpolated at
                   trajectory_rate into the same position commands)
    publications   forces (sfm_muscle/MuscleValues, N),
                   pressure_commands (sfm_muscle/MuscleValues, Pa in pressure_reference),
                   torques, stiffnesses (sfm_muscle/MuscleValues by joint: N m, N m/rad),
                   joint_states_topic (sensor_msgs/JointState: the joints' measured
                   angles and rates, the model's torques, for JointStateTopicSystem),
                   /diagnostics (one status per muscle and joint)

A message updates the entries it names; the others keep their last values (and go stale
after ``input_timeout``). The muscles a message updates are solved in one core call
(:mod:`sfm_core.group`, the single-muscle solves' numbers) and published in one message,
stamped with the input's stamp. An entry with no usable value (an unknown name, a name
without a value, a value that is not finite or out of range, no equilibrium) gets no
output value; its status on ``/diagnostics`` says why, and every other entry is served.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from sfm_core.group import GROUP_FILE, JOINT_MEMBERS, group_from_flat, group_inverse, \
    group_pulls
from sfm_core.joint import JOINT_SPECS, joint_forward, joint_inverse, least_co_contraction
from sfm_core.parameter_file import GROUP_NODE_SETTINGS, JOINT_COMMAND_SETTINGS, \
    ROS_PARAMETERS, check_settings
from sfm_core.params import PARAMETER_SPECS
from sfm_core.results import Status
from sfm_muscle.msg import JointTargets, MuscleValues

from . import conversions
from .node_support import (ARRAY_COMMAND_QOS, ARRAY_QOS, COMMAND_QOS, CONTRACT_COMMAND_QOS,
                           OUTPUT_QOS, ModelNode, descriptor, end_process, run,
                           setting_descriptor, spec_descriptor)

NODE_NAME = GROUP_FILE.node_name
_PULLS = (Status.OK, Status.STRAIN_LIMIT)
#: What a muscle's diagnostic says for each status (its code from the kernel).
_REASONS = {int(s): f'{s.label}: {s.meaning}' for s in Status}
_INVALID_INPUT = int(Status.INVALID_INPUT)


class GroupNode(ModelNode):
    """Forces, pressure commands, torques and stiffnesses of a group, by name."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, GROUP_NODE_SETTINGS, **kwargs)
        for name in ('muscles', 'joints'):
            self.declare_parameter(name, Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description=f'the group\'s {name} by name (read only: a new list is a '
                'new file)', read_only=True))
        muscles = self._names('muscles', required=True)
        joints = self._names('joints')
        for muscle in muscles:
            for spec in PARAMETER_SPECS:
                self.declare_parameter(f'{muscle}.{spec.name}', Parameter.Type.INTEGER
                                       if spec.integer else Parameter.Type.DOUBLE,
                                       spec_descriptor(spec, f'{muscle}: '))
        for joint in joints:
            for spec in JOINT_SPECS:
                self.declare_parameter(f'{joint}.{spec.name}', Parameter.Type.DOUBLE,
                                       spec_descriptor(spec, f'{joint}: '))
            for member in JOINT_MEMBERS:
                self.declare_parameter(f'{joint}.{member}', Parameter.Type.STRING,
                                       descriptor(f'{joint}: its {member} muscle'))
            for setting in JOINT_COMMAND_SETTINGS:
                self.declare_parameter(f'{joint}.{setting.name}', float(setting.default),
                                       setting_descriptor(setting, f'{joint}: '))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._forces_out, self._commands_out, self._torques_out, self._stiffnesses_out = (
            _Outgoing(self.create_publisher(MuscleValues, topic, OUTPUT_QOS))
            for topic in ('forces', 'pressure_commands', 'torques', 'stiffnesses'))
        guarded = self.guarded
        self.create_subscription(MuscleValues, 'pressures', guarded(self._on_pressures),
                                 ARRAY_QOS)
        self.create_subscription(MuscleValues, 'lengths', guarded(self._on_lengths),
                                 ARRAY_QOS)
        self.create_subscription(JointState, 'joint_states', guarded(self._on_joint_states),
                                 ARRAY_QOS)
        self.create_subscription(MuscleValues, 'force_targets',
                                 guarded(self._on_force_targets), ARRAY_COMMAND_QOS)
        self.create_subscription(JointTargets, 'joint_targets',
                                 guarded(self._on_joint_targets), ARRAY_COMMAND_QOS)
        # ros2_control's topic contract, each way with JointStateTopicSystem's own QoS
        self.create_subscription(JointState, self.get_parameter('joint_commands_topic').value,
                                 guarded(self._on_joint_commands), CONTRACT_COMMAND_QOS)
        self._states_out = self.create_publisher(
            JointState, self.get_parameter('joint_states_topic').value,
            qos_profile_sensor_data)
        # its one message, filled anew for each update (as _Outgoing's): a new JointState
        # was ~15 us of an update's ~160, and the arm plant's every tick is two updates
        self._states_message = JointState(check_fields=False)
        self._paths = {}                 # joint name -> the JointPath it follows
        self._trajectory_why = None      # the last trajectory's unknown names, said
        self.create_subscription(JointTrajectory, 'joint_trajectory',
                                 guarded(self._on_trajectory), COMMAND_QOS)
        # ticking only while a path is followed: a stream of other commands at 1 kHz
        # pays nothing for it
        self._path_timer = self.create_timer(
            1.0 / self.get_parameter('trajectory_rate').value, guarded(self._follow_paths))
        self._path_timer.cancel()
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, guarded(self._publish_group_diagnostics, serves=False,
                                       gated=False))

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """The group and the settings from the parameters, refused with the reason."""
        self._read_settings()
        check_settings(self._settings, GROUP_NODE_SETTINGS)
        self._group = group_from_flat(self._values())
        count = len(self._group)
        self._index_joints()
        self._names_seen = (None, None)     # the last message's names and their lookup
        self._names_list = list(self._group.names)
        self._whole = list(range(count))    # the indices of a message of the whole group
        self._reset_inputs()
        self.get_logger().info(f'serving {count} muscles and {len(self._group.joints)} '
                               f'joints: {", ".join(self._group.names)}')

    def _index_joints(self) -> None:
        """The group's joints by muscle and by name, looked up once a group is built."""
        self._joint_of = {}
        for joint in self._group.joints:
            self._joint_of[joint.flexor] = self._joint_of[joint.extensor] = joint
        self._joint_named = {joint.name: joint for joint in self._group.joints}

    def _forget_inputs(self) -> None:
        # the inputs known count as stale: no command until a fresh length and angle;
        # no trajectory is followed on from where it was left
        self._paths = {}
        for times in (self._pressure_time, self._length_time):
            times[:] = [None if t is None else self.long_ago() for t in times]
        self._angle = dict.fromkeys(self._angle, math.nan)

    def _reset_inputs(self) -> None:
        """No input known yet: each muscle and joint waits for its first."""
        count = len(self._group)
        self._paths = {}
        self._pressure = [math.nan] * count          # gauge [Pa]
        self._length = [math.nan] * count            # [m]
        self._pressure_time = [None] * count
        self._length_time = [None] * count
        self._why = ['waiting for pressure and length'] * count   # each muscle's status
        self._force = [math.nan] * count
        self._pressure_notes = {}    # index -> how a reading below ambient was read
        self._target_why = {}        # muscle or joint name -> its last target refused, why
        self._stale_why = {}         # name -> a target withheld for a stale input, until fresh
        self._angles = [math.nan] * count            # the last wall angles [rad]
        self._angle = {joint.name: math.nan for joint in self._group.joints}
        self._velocity = {joint.name: math.nan for joint in self._group.joints}
        self._joint_why = {joint.name: 'waiting for its angle and pressures'
                           for joint in self._group.joints}

    def _command_inputs(self):
        # every muscle's length: the group's safe command is the whole group's
        names = self._group.names
        return {f'{name} length': time for name, time in zip(names, self._length_time)}

    def _send_safe(self, command: str, pressure: float):
        """Every muscle of the group vented, or at the safe pressure, in one message."""
        gauge = 0.0 if command == 'vent' else pressure
        value = gauge + self._settings['ambient_pressure'] if (
            self._settings['pressure_reference'] == 'absolute') else gauge
        self._commands_out.publish(self.now(), list(self._group.names),
                                   [value] * len(self._group))
        return (f'pressure_commands {gauge:g} Pa gauge to all {len(self._group)} '
                f'muscles ({command})', (self._commands_out.publisher,))

    # -- parameters --------------------------------------------------------------------

    def _names(self, name: str, required: bool = False) -> list[str]:
        try:
            return list(self.get_parameter(name).value)
        except ParameterUninitializedException:
            if required:
                raise ValueError(f'{name}: not set; the group node needs a parameter file '
                                 'that lists them (config/arm.yaml)') from None
            return []

    def _values(self, changes=None) -> dict:
        values = {}
        for name, parameter in self.get_parameters_by_prefix('').items():
            if parameter.type_ != Parameter.Type.NOT_SET:
                values[name] = parameter.value
        for key in ('muscles', 'joints'):
            if key in values:
                values[key] = list(values[key])
        values.update(changes or {})
        settings = {s.name for s in GROUP_NODE_SETTINGS}
        return {k: v for k, v in values.items() if k not in settings
                and k not in ROS_PARAMETERS and not k.startswith('qos_overrides')}

    def _read_settings(self):
        self._settings = {s.name: self.get_parameter(s.name).value
                          for s in GROUP_NODE_SETTINGS}

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Accept a change only if the whole group it makes is valid, else say why.

        Unconfigured, any change of the declared types: configure judges the whole set.
        """
        if not self._configured:
            return SetParametersResult(successful=True)
        changes = {p.name: p.value for p in parameters}
        try:
            check_settings(changes, GROUP_NODE_SETTINGS)
            group_from_flat(self._values(changes))
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        if not self._configured:
            return
        self._group = group_from_flat(self._values())
        self._index_joints()
        self._read_settings()
        self.get_logger().info('parameters set: ' + ', '.join(
            f'{p.name} = {p.value}' for p in parameters))

    # -- reading a message ---------------------------------------------------------------

    def _entries(self, names, values, topic: str):
        """``(indices, values)`` of a message's entries that name a muscle; the rest said.

        The names' lookup is kept while messages carry the same names (a stream does).
        """
        if names != self._names_seen[0]:
            lookup = self._group.index
            found = [lookup.get(name, -1) for name in names]
            # the whole group in its order (a stream's case) is one object: stored at once
            self._names_seen = (list(names), self._whole if found == self._whole else found)
        found = self._names_seen[1]
        if len(names) != len(values):
            self.warn(f'{topic}: {len(names)} names and {len(values)} values: only the '
                      'first of each pair are read')
            for index in found[len(values):]:
                if index >= 0:
                    self._why[index] = f'{topic}: a name without a value'
            found = found[:len(values)]
            values = values[:len(found)]
        if -1 in found:
            unknown = [name for name, index in zip(names, found) if index < 0]
            self.warn(f'{topic}: unknown muscle(s) {", ".join(map(repr, unknown[:5]))}: '
                      f'ignored (the group: {", ".join(self._group.names)})')
            pairs = [(i, v) for i, v in zip(found, values) if i >= 0]
            return [i for i, _ in pairs], [v for _, v in pairs]
        return found, list(values)

    def _now(self):
        return self.get_clock().now()

    def _on_pressures(self, message: MuscleValues) -> None:
        arrival = self._now()
        ambient = (self._settings['ambient_pressure']
                   if self._settings['pressure_reference'] == 'absolute' else 0.0)
        indices, readings = self._entries(message.name, message.value, 'pressures')
        gauges = [reading - ambient for reading in readings]
        total = sum(gauges)
        if total == total and total < math.inf and min(gauges, default=0.0) >= 0.0:
            # the stream's case, every entry valid (a NaN or an inf makes the sum so)
            self._store(indices, gauges, self._pressure, self._pressure_time, arrival)
            updated = indices
            if self._pressure_notes:
                for index in indices:
                    self._pressure_notes.pop(index, None)
        else:                                      # each entry judged as the nodes judge
            reference = self._settings['pressure_reference']
            ambient = self._settings['ambient_pressure']
            tolerance = self._settings['ambient_tolerance']
            updated = []
            for index, value in zip(indices, readings):
                reading = conversions.gauge_pressure(value, reference, ambient, tolerance)
                self._pressure_notes.pop(index, None)
                if reading.error:
                    self._why[index] = reading.error
                    self._pressure[index] = math.nan
                    continue
                if reading.note:
                    self._pressure_notes[index] = reading.note
                self._pressure[index], self._pressure_time[index] = reading.value, arrival
                updated.append(index)
        self._update(updated, self.stamp_or(message.header.stamp, arrival))

    def _on_lengths(self, message: MuscleValues) -> None:
        arrival = self._now()
        indices, readings = self._entries(message.name, message.value, 'lengths')
        total = sum(readings)
        if total < math.inf and min(readings, default=1.0) > 0.0:   # (NaN fails both)
            self._store(indices, readings, self._length, self._length_time, arrival)
            updated = indices
        else:                                      # each entry judged as the nodes judge
            updated = []
            for index, value in zip(indices, readings):
                reading = conversions.measured_length(value)
                if reading.error:
                    self._why[index] = reading.error
                    self._length[index] = math.nan
                    continue
                self._length[index], self._length_time[index] = value, arrival
                updated.append(index)
        if self._stale_why:
            self._freshened(updated)
        self._update(updated, self.stamp_or(message.header.stamp, arrival))

    def _store(self, indices, values, into, times, arrival) -> None:
        """Valid ``values`` of the muscles at ``indices`` into ``into``, stamped ``arrival``."""
        if indices is self._whole:                 # the whole group, in its order
            into[:] = values
            times[:] = [arrival] * len(values)
            return
        for index, value in zip(indices, values):
            into[index], times[index] = value, arrival

    def _on_joint_states(self, message: JointState) -> None:
        arrival = self._now()
        index = self._group.index
        updated = []
        for joint in self._group.joints:
            if joint.name not in message.name:
                continue
            position = message.name.index(joint.name)
            angle = (message.position[position] if position < len(message.position)
                     else math.nan)
            if not (math.isfinite(angle) and joint.joint.min_angle <= angle
                    <= joint.joint.max_angle):
                self._joint_why[joint.name] = (
                    f'angle {angle!r} rad outside [{joint.joint.min_angle:g}, '
                    f'{joint.joint.max_angle:g}]')
                self._angle[joint.name] = math.nan
                continue
            self._angle[joint.name] = angle
            self._velocity[joint.name] = (float(message.velocity[position]) if position
                                          < len(message.velocity) else math.nan)
            for member, length in zip((joint.flexor, joint.extensor),
                                      joint.joint.lengths(angle)):
                i = index[member]
                self._length[i], self._length_time[i] = length, arrival
                updated.append(i)
            self._stale_why.pop(joint.name, None)
        if self._stale_why:
            self._freshened(updated)
        self._update(updated, self.stamp_or(message.header.stamp, arrival))

    def _freshened(self, indices) -> None:
        """Fresh lengths of the muscles at ``indices``: no target is withheld for them."""
        for index in indices:
            self._stale_why.pop(self._group.names[index], None)

    # -- one solve per message ------------------------------------------------------------

    def _update(self, indices, stamp) -> None:
        """Solve the updated muscles whose other input is known; publish what they give."""
        if not indices:
            return
        # a muscle still without its other input is INVALID_INPUT to the kernel (a NaN),
        # as no valid entry is: it keeps its status and gets no value
        pulls, statuses = group_pulls(self._group, self._pressure, self._length, indices,
                                      self._angles)
        group_names, why, force = self._group.names, self._why, self._force
        total = sum(pulls)
        if total == total:                         # the stream's case: all served
            if indices is self._whole:
                force[:], why[:] = pulls, [None] * len(pulls)
                names = self._names_list
            else:
                for i, pull in zip(indices, pulls):
                    force[i], why[i] = pull, None
                names = [group_names[i] for i in indices]
            forces, ready = pulls, indices
        else:
            names, forces, ready = [], [], []
            for i, pull, status in zip(indices, pulls, statuses):
                if status == _INVALID_INPUT:
                    continue
                ready.append(i)
                force[i] = pull
                if pull == pull:
                    why[i] = None
                    names.append(group_names[i])
                    forces.append(pull)
                else:
                    why[i] = _REASONS[status]
        if names:
            self._forces_out.publish(stamp, names, forces)
        if self._joint_of:
            self._update_joints(ready, stamp)

    def _update_joints(self, indices, stamp) -> None:
        joints = {self._joint_of[self._group.names[i]].name: self._joint_of[
            self._group.names[i]] for i in indices if self._group.names[i] in self._joint_of}
        names, torques, stiffnesses, angles = [], [], [], []
        index = self._group.index
        for joint in joints.values():
            angle = self._angle[joint.name]
            p1, p2 = (self._pressure[index[m]] for m in (joint.flexor, joint.extensor))
            if math.isnan(angle) or math.isnan(p1) or math.isnan(p2):
                continue
            state = joint_forward(joint.joint, angle, p1, p2)
            if state.status not in _PULLS:
                self._joint_why[joint.name] = f'{state.status.label}: {state.status.meaning}'
                continue
            self._joint_why[joint.name] = None
            names.append(joint.name)
            torques.append(state.torque)
            stiffnesses.append(state.stiffness)
            angles.append(angle)
        if names:
            self._torques_out.publish(stamp, names, torques)
            self._stiffnesses_out.publish(stamp, names, stiffnesses)
            states = self._states_message
            states.name, states.position, states.effort = names, angles, torques
            states.velocity = [self._velocity[name] for name in names]
            states.header.stamp = stamp
            self._states_out.publish(states)

    # -- commands -------------------------------------------------------------------------

    def _fresh_length(self, index: int, now) -> bool:
        time = self._length_time[index]
        # (the nanoseconds' difference is the Duration's that now - time would make)
        return time is not None and (now.nanoseconds - time.nanoseconds) * 1e-9 <= \
            self._settings['input_timeout']

    def _on_force_targets(self, message: MuscleValues) -> None:
        now = self._now()
        wanted, vented = [], []
        for index, value in zip(*self._entries(message.name, message.value,
                                               'force_targets')):
            if value == 0.0:           # no pull wanted: vent (0 Pa gauge), at any length
                vented.append(index)
                continue
            if not self._fresh_length(index, now):
                self._stale_why[self._group.names[index]] = (
                    f'force_targets {value!r} N: no command, no fresh length')
                continue
            wanted.append((index, value))
        records = group_inverse(self._group, [i for i, _ in wanted],
                                [v for _, v in wanted], [self._length[i] for i, _ in wanted],
                                self._settings['max_pressure'])
        names = [self._group.names[index] for index in vented]
        pressures = [0.0] * len(vented)
        bound = self._settings['max_pressure']
        for (index, value), record in zip(wanted, records):
            if not record.status.has_equilibrium or record.status is Status.FIBRE_LIMIT:
                bounded = (f' at {self._length[index]:g} m needs more than max_pressure '
                           f'{bound:g} Pa' if record.status is Status.UNREACHABLE else '')
                self._target_why[self._group.names[index]] = (
                    f'force_targets {value!r} N refused: {record.status.label}: '
                    f'{record.status.meaning}{bounded}')
                continue
            names.append(self._group.names[index])
            pressures.append(record.pressure)
        for name in names:
            self._target_why.pop(name, None)
            self._stale_why.pop(name, None)
        self._send(names, pressures, self.stamp_or(message.header.stamp, now))

    def _on_joint_targets(self, message: JointTargets) -> None:
        now = self._now()
        by_name = self._joint_named
        count = min(len(message.name), len(message.torque), len(message.stiffness))
        if count < len(message.name):
            self.warn(f'joint_targets: {len(message.name)} names, {len(message.torque)} '
                      f'torques, {len(message.stiffness)} stiffnesses: the first {count} read')
        names, pressures = [], []
        for name, torque, stiffness in zip(message.name, message.torque, message.stiffness):
            self._paths.pop(name, None)
            joint = by_name.get(name)
            if joint is None:
                self.warn(f'joint_targets: unknown joint {name!r}: ignored')
                continue
            angle = self._angle[name]
            members = [self._group.index[m] for m in (joint.flexor, joint.extensor)]
            if math.isnan(angle) or not all(self._fresh_length(i, now) for i in members):
                self._stale_why[name] = (f'joint_targets ({torque!r} N m, {stiffness!r} '
                                         'N m/rad): no command, no fresh angle')
                continue
            # a NaN stiffness: the least co-contraction (JointTargets.msg), as the joint node
            state = (least_co_contraction(joint.joint, angle, torque)
                     if math.isnan(stiffness) else
                     joint_inverse(joint.joint, angle, torque, stiffness))
            if state.status not in _PULLS:
                nearest = (f' (max_pressure {joint.joint.max_pressure:g} Pa); nearest '
                           f'reachable: {state.reachable_torque:g} N m'
                           if state.status is Status.UNREACHABLE else '')
                self._target_why[name] = (
                    f'joint_targets ({torque!r} N m, {stiffness!r} N m/rad) refused: '
                    f'{state.status.label}: {state.status.meaning}{nearest}')
                continue
            self._target_why.pop(name, None)
            self._stale_why.pop(name, None)
            names += [joint.flexor, joint.extensor]
            pressures += [state.flexor_pressure, state.extensor_pressure]
        self._send(names, pressures, self.stamp_or(message.header.stamp, now))

    def _on_joint_commands(self, message: JointState) -> None:
        """ros2_control's commands: each joint's position or effort, its pressures sent."""
        now = self._now()
        topic = self.get_parameter('joint_commands_topic').value
        for name in message.name:     # a command of its own ends a joint's trajectory
            self._paths.pop(name, None)
        self._serve(conversions.joint_requests(message.name, message.position,
                                               message.velocity, message.effort, topic),
                    topic, now, self.stamp_or(message.header.stamp, now))

    def _on_trajectory(self, message: JointTrajectory) -> None:
        """A trajectory: the joints it names follow it, the rest of their old one dropped.

        The joints it does not name keep the paths they follow.
        """
        now = self._now()
        stamp = message.header.stamp
        start = (now.nanoseconds if stamp.sec == 0 and stamp.nanosec == 0
                 else stamp.sec * 10 ** 9 + stamp.nanosec) * 1e-9
        by_name = {joint.name: joint.joint for joint in self._group.joints}
        paths, refused, unknown = conversions.trajectory_paths(
            message.joint_names, message.points, start, by_name, self._angle,
            self._velocity)
        for name, why in refused.items():
            self._target_why[name] = f'joint_trajectory refused: {why}'
            self._paths.pop(name, None)
        for name in paths:
            self._target_why.pop(name, None)
        self._paths.update(paths)
        if self._paths and self._path_timer.is_canceled():
            self._path_timer.reset()
        # said until the next trajectory: the paths' commands would clear a rejection
        self._trajectory_why = (f'joint_trajectory: unknown joint(s) '
                                f'{", ".join(map(repr, unknown[:5]))} refused (the '
                                f'group\'s: {", ".join(by_name)})') if unknown else None

    def _follow_paths(self) -> None:
        """Each path's point at this tick, as a position command (with its rate)."""
        if not self._paths:
            self._path_timer.cancel()
            return
        now = self._now()
        time = now.nanoseconds * 1e-9
        requests = []
        for name, path in list(self._paths.items()):
            sample = path.sample(time)
            requests.append(conversions.JointRequest(name, sample.position, sample.velocity,
                                                     None, None))
            if sample.done:                  # the last point sent: its pressures hold it
                del self._paths[name]
        self._serve(requests, 'joint_trajectory', now, now.to_msg())

    def _serve(self, requests, topic: str, now, stamp) -> None:
        """The joints' requests as pressure commands, in one message; refusals said."""
        by_name = self._joint_named
        names, pressures, unknown = [], [], []
        for request in requests:
            joint = by_name.get(request.name)
            if joint is None:
                unknown.append(request.name)
                continue
            if request.error:
                self._target_why[request.name] = f'refused: {request.error}'
                continue
            angle = self._angle[request.name]
            members = [self._group.index[m] for m in (joint.flexor, joint.extensor)]
            if math.isnan(angle) or not all(self._fresh_length(i, now) for i in members):
                self._stale_why[request.name] = (f'{topic}: no command for '
                                                 f'{request.name!r}, no fresh angle')
                continue
            command, refusal = conversions.joint_command(
                joint.joint, request, angle, joint.command_stiffness, joint.load_torque,
                joint.joint_damping)
            if refusal:
                self._target_why[request.name] = f'refused: {refusal}'
                continue
            self._stale_why.pop(request.name, None)
            self._target_why.pop(request.name, None)
            if command.reason:               # the nearest reachable one, sent and said
                self._target_why[request.name] = f'{topic}: commanded {command.reason}'
            names += [joint.flexor, joint.extensor]
            pressures += [command.flexor_pressure, command.extensor_pressure]
        self._send(names, pressures, stamp)
        if unknown:      # said after the commands went out, which would clear it
            self.reject(f'{topic}: unknown joint(s) {", ".join(map(repr, unknown[:5]))} '
                        f'refused (the group\'s: {", ".join(by_name)})')

    def _send(self, names, gauges, stamp) -> None:
        if not names:
            return
        absolute = self._settings['pressure_reference'] == 'absolute'
        ambient = self._settings['ambient_pressure']
        self._commands_out.publish(
            stamp, names, [p + ambient for p in gauges] if absolute else gauges)
        self.sent()

    # -- diagnostics -------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        # (the safe command is said at once: ModelNode._diagnose_now)
        self._publish_group_diagnostics()

    def _publish_group_diagnostics(self) -> None:
        now = self._now()
        array = DiagnosticArray()
        array.header.stamp = now.to_msg()
        prefix = self.get_fully_qualified_name()
        # the node's own status: a callback's fault, else its state and safe commands
        level, message = self.with_rejection(*(
            (DiagnosticStatus.ERROR, self._fault) if self._fault is not None
            else self._lifecycle_diagnosis()))
        if self._trajectory_why:
            level, message = max(level, DiagnosticStatus.WARN), (
                f'{message}; {self._trajectory_why}')
        status = DiagnosticStatus(level=level, name=prefix, message=message,
                                  hardware_id='sfm_muscle')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            *self.lifecycle_values(), *self.fault_values())]
        array.status.append(status)
        if not self._configured:
            self._diagnostics_pub.publish(array)
            return
        timeout = self._settings['input_timeout']
        for i, name in enumerate(self._group.names):
            level, message = DiagnosticStatus.OK, 'ok'
            stale = [what for what, time in (('pressure', self._pressure_time[i]),
                                             ('length', self._length_time[i]))
                     if time is not None and (now - time).nanoseconds * 1e-9 > timeout]
            if self._why[i] is not None:
                level, message = DiagnosticStatus.ERROR, self._why[i]
                if self._pressure_time[i] is None or self._length_time[i] is None:
                    level = DiagnosticStatus.WARN
            elif stale:
                level, message = DiagnosticStatus.WARN, f'{", ".join(stale)} stale'
            elif i in self._pressure_notes:
                message = f'ok; {self._pressure_notes[i]}'
            level, message = self._with_target(name, level, message)
            status = DiagnosticStatus(level=level, name=f'{prefix}/{name}', message=message,
                                      hardware_id='sfm_muscle')
            status.values = [KeyValue(key='force [N]', value=str(self._force[i])),
                             KeyValue(key='pressure [Pa]', value=str(self._pressure[i])),
                             KeyValue(key='length [m]', value=str(self._length[i]))]
            array.status.append(status)
        for name, why in self._joint_why.items():
            level, message = self._with_target(
                name, DiagnosticStatus.OK if why is None else DiagnosticStatus.WARN,
                why or 'ok')
            array.status.append(DiagnosticStatus(level=level, name=f'{prefix}/{name}',
                                                 message=message, hardware_id='sfm_muscle'))
        self._diagnostics_pub.publish(array)
        self.fault_published()

    def _with_target(self, name: str, level, message: str):
        """A status with the last target of ``name`` refused: at least WARN, and why."""
        why = self._target_why.get(name) or self._stale_why.get(name)
        if why is None:
            return level, message
        if level < DiagnosticStatus.WARN:
            return DiagnosticStatus.WARN, why
        return level, f'{message}; {why}'

    def _diagnosis(self):
        return DiagnosticStatus.OK, (f'serving {len(self._group)} muscles and '
                                     f'{len(self._group.joints)} joints (each its own '
                                     'status)')

    def _diagnostic_values(self):
        return ()


class _Outgoing:
    """A publisher of MuscleValues with one message of its own, filled anew for each.

    publish() serializes the message before it returns, so the one message serves every
    publish: a new one (its header, its stamp, its array) was a quarter of a 64-muscle
    message's time in the node. Its names and values come from the group and the core:
    rosidl's per-element checks (a tenth of that time) would find nothing.
    """

    def __init__(self, publisher):
        self.publisher = self._publisher = publisher
        self._message = MuscleValues(check_fields=False)

    def publish(self, stamp, names: list, values: list) -> None:
        """``values`` by ``names``, stamped ``stamp`` (a builtin_interfaces Time)."""
        message = self._message
        message.header.stamp = stamp
        message.name = names
        message.value = values
        self._publisher.publish(message)


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 for arguments it cannot start with."""
    return run(GroupNode, GROUP_FILE, args, EventsExecutor)


if __name__ == '__main__':
    end_process(main())
