"""The one place where ROS messages become core calls and results become messages.

Pressures: sensor_msgs/FluidPressure defines ``fluid_pressure`` as absolute [Pa]; the
model works in gauge pressure. With ``pressure_reference = 'absolute'`` (the default)
gauge = reading - ambient_pressure; with ``'gauge'`` the reading is taken as gauge
already (drivers that publish gauge in that message). Commands go out in the same
reference as the input.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import FluidPressure

from sfm_core import Equilibrium, Status
from sfm_core.control import (JointDynamics, LoadTorque, effort_command, joint_path,
                              position_command, trajectory_command)
from sfm_core.joint import JointParameters
from sfm_core.results import input_error
from sfm_muscle.msg import MuscleState


class Reading(NamedTuple):
    """A converted input: its value in the model's terms, and why it is unusable, if so."""

    value: float            # gauge pressure [Pa] or length [m], as received
    error: str | None       # None when the value is usable
    note: str | None = None  # how a usable value was read, where not as received


def gauge_pressure(reading: float, reference: str, ambient: float,
                   tolerance: float = 0.0) -> Reading:
    """Gauge pressure [Pa] from a FluidPressure reading [Pa] in ``reference``.

    A reading at most ``tolerance`` [Pa] below ambient (a sensor's offset or noise, or
    rounding) reads as 0 Pa gauge, with a note that says so; further below, it is
    refused.
    """
    gauge = reading - ambient if reference == 'absolute' else reading
    if not math.isfinite(reading):
        return Reading(gauge, f'pressure {reading} Pa is not finite')
    if gauge < 0.0:
        below = (f'{_exact(reading)} Pa is {-gauge:.6g} Pa below ambient {ambient:g} Pa'
                 if reference == 'absolute'
                 else f'gauge pressure {_exact(reading)} Pa is negative (below ambient)')
        if gauge >= -tolerance:
            return Reading(0.0, None, f'pressure {below}: read as 0 Pa gauge (within '
                                      f'ambient_tolerance {tolerance:g} Pa)')
        tolerated = f', beyond ambient_tolerance {tolerance:g} Pa' if tolerance else ''
        return Reading(gauge, f'pressure {below}{tolerated}')
    return Reading(gauge, None)


def _exact(value: float) -> str:
    """``value`` short where that is exact, else in full (101324.99999999997, not 101325)."""
    short = f'{value:g}'
    return short if float(short) == value else repr(value)


def measured_length(value: float) -> Reading:
    """A measured length [m], usable when finite and positive."""
    return Reading(value, input_error('length', value))


def requested_length(value: float, latest: Reading | None) -> Reading:
    """A service's length: 0 or non-finite means the latest measured length."""
    if math.isfinite(value) and value != 0.0:
        return measured_length(value)
    if latest is None:
        return Reading(math.nan, 'no length given and none measured yet on "length"')
    return latest


def pressure_message(gauge: float, reference: str, ambient: float,
                     stamp: Time, message: FluidPressure | None = None) -> FluidPressure:
    """A FluidPressure command [Pa] in ``reference`` for a gauge pressure [Pa].

    ``message``: one to fill (a node's own, kept for its 1 kHz commands: publishing
    copies it out, so it can be filled again for the next), else a new one.
    """
    if message is None:
        message = FluidPressure()
    message.header.stamp = stamp
    message.fluid_pressure = gauge + ambient if reference == 'absolute' else gauge
    message.variance = 0.0
    return message


def state_message(record: Equilibrium, stamp: Time, frame_id: str = '') -> MuscleState:
    """A MuscleState from a scalar result record."""
    message = MuscleState()
    message.header.stamp = stamp
    message.header.frame_id = frame_id
    for name in ('pressure', 'length', 'contraction', 'force', 'fibre_tension',
                 'fibre_length', 'phi', 'curvature_radius', 'max_radius', 'max_strain',
                 'fibre_strain', 'volume'):
        setattr(message, name, float(getattr(record, name)))
    status = Status(int(record.status))
    message.status = int(status)
    message.status_label = status.label
    message.branch = record.branch
    return message


def invalid_record(pressure: float, length: float) -> Equilibrium:
    """The result record of inputs the model cannot use (status INVALID_INPUT)."""
    nan = math.nan
    return Equilibrium(nan, pressure, length, nan, nan, nan, nan, nan, nan, nan, nan, nan,
                       Status.INVALID_INPUT)


def published_force(record: Equilibrium) -> float | None:
    """The value for the ``force`` topic: :meth:`Equilibrium.pull`, None where it is NaN.

    SLACK and NO_PULL are valid inputs at which the muscle exerts no pull (0 N); no
    value is published where no equilibrium exists, the input is invalid or the fibres
    would break (FIBRE_LIMIT).
    """
    force = record.pull()
    return None if math.isnan(force) else force


def diagnostic_level(status: Status) -> bytes:
    """The diagnostics level of a result's status: ERROR where nothing is published."""
    if status in (Status.INVALID_INPUT, Status.NO_EQUILIBRIUM, Status.NOT_CONVERGED,
                  Status.FIBRE_LIMIT):
        return DiagnosticStatus.ERROR
    if status in (Status.STRAIN_LIMIT, Status.UNREACHABLE):
        return DiagnosticStatus.WARN
    return DiagnosticStatus.OK


def joint_angle(names, positions, joint_name: str) -> Reading | None:
    """The angle [rad] of ``joint_name`` in a JointState's lists; None if it is not there."""
    try:
        index = list(names).index(joint_name)
    except ValueError:
        return None
    if index >= len(positions):
        return Reading(math.nan, f'joint_states lists {joint_name!r} without a position')
    angle = float(positions[index])
    if not math.isfinite(angle):
        return Reading(angle, f'angle of {joint_name!r} = {angle} rad is not finite')
    return Reading(angle, None)


def joint_velocity(names, velocities, joint_name: str) -> float:
    """The rate [rad/s] of ``joint_name`` in a JointState's lists; NaN where none is given."""
    try:
        index = list(names).index(joint_name)
    except ValueError:
        return math.nan
    return float(velocities[index]) if index < len(velocities) else math.nan


class JointRequest(NamedTuple):
    """One joint's entry of a sensor_msgs/JointState command (ros2_control's contract).

    ``position`` [rad], ``velocity`` [rad/s], ``effort`` [N m] are None where the message
    gives none for this joint; ``error`` says why the entry is refused (None: usable).
    """

    name: str
    position: float | None
    velocity: float | None
    effort: float | None
    error: str | None


def joint_requests(names, positions, velocities, efforts, topic: str) -> list[JointRequest]:
    """Each name's entry of a JointState command, in the message's order.

    JointState gives each array one value per name, or none (an interface the joint has
    not). An array of another length is read by index: the names past its end are
    refused with the reason, as are a position or an effort that is not finite, an
    infinite velocity (a NaN one is none: a controller's unset command) and a name with
    neither a position nor an effort.
    """
    arrays = {'position': list(positions), 'velocity': list(velocities),
              'effort': list(efforts)}
    count = len(names)
    requests = []
    for index, name in enumerate(names):
        given, error = {}, None
        for what, values in arrays.items():
            if index < len(values):
                given[what] = float(values[index])
            elif values:
                error = error or (f'{topic}: {len(values)} {what} values for {count} '
                                  f'names: none for {name!r}')
        position, effort = given.get('position'), given.get('effort')
        if error is None:
            if position is not None and not math.isfinite(position):
                error = f'{topic}: position of {name!r} = {position} rad is not finite'
            elif given.get('velocity', 0.0) in (math.inf, -math.inf):
                # (a NaN rate is no rate: a controller's unset velocity command)
                error = (f'{topic}: velocity of {name!r} = {given["velocity"]} rad/s '
                         'is not finite')
            elif position is None and effort is None:
                error = f'{topic}: {name!r} without a position or an effort'
            elif position is None and not math.isfinite(effort):
                error = f'{topic}: effort of {name!r} = {effort} N m is not finite'
        requests.append(JointRequest(name, position, given.get('velocity'), effort, error))
    return requests


def joint_command(joint: JointParameters, request: JointRequest, angle: float,
                  stiffness: float, load_torque: float, damping: float):
    """``(JointCommand, refusal)`` of a usable request at the measured ``angle`` [rad].

    A position is the equilibrium point (:func:`sfm_core.control.position_command`)
    against ``load_torque`` [N m] at ``stiffness`` [N m/rad] (NaN: the least
    co-contraction); with a velocity [rad/s] that is not 0, the trajectory's point at
    it (:func:`sfm_core.control.trajectory_command`: the feed-forward c theta' of
    ``damping`` [N m s/rad]). An effort [N m] alone is the torque at ``angle``
    (:func:`sfm_core.control.effort_command`). A position outside [min_angle,
    max_angle] is refused (None, why); so is a command with no pressures (its reason).
    """
    position = request.position
    if position is not None:
        if not joint.min_angle <= position <= joint.max_angle:
            return None, (f'position of {request.name!r} = {position!r} rad outside '
                          f'[{joint.min_angle:g}, {joint.max_angle:g}]')
        velocity = request.velocity
        if velocity is not None and math.isfinite(velocity) and velocity != 0.0:
            # the rate's feed-forward only: no acceleration, so no inertia, is asked
            dynamics = JointDynamics(1.0, damping, LoadTorque(load_torque))
            command = trajectory_command(joint, dynamics, position, velocity, 0.0, stiffness)
        else:
            command = position_command(joint, LoadTorque(load_torque), position, stiffness)
    else:
        command = effort_command(joint, angle, request.effort, stiffness)
    if not command.status.pulls or math.isnan(command.flexor_pressure):
        return None, (f'{request.name!r}: no pressures: {command.status.label}: '
                      f'{command.reason or command.status.meaning}')
    return command, None


def trajectory_paths(joint_names, points, start: float, joints: dict, angles: dict,
                     rates: dict):
    """``(paths, refused, unknown)`` of a trajectory_msgs/JointTrajectory's joints.

    ``points`` are its JointTrajectoryPoints, ``start`` [s] its start on the node's
    clock; ``joints`` the known joints' models by name, ``angles`` and ``rates`` their
    measured angles [rad] and rates [rad/s] (NaN: none), where each path starts
    (:func:`sfm_core.control.joint_path`). ``paths``: name -> JointPath; ``refused``:
    name -> why (a point without its position, arrays of another length than the
    names, a position outside [min_angle, max_angle], the path's own refusal);
    ``unknown``: the names no joint has.
    """
    count = len(joint_names)
    offsets = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in points]
    paths, refused, unknown = {}, {}, []
    for index, name in enumerate(joint_names):
        joint = joints.get(name)
        if joint is None:
            unknown.append(name)
            continue
        columns, why = {}, None
        for field in ('positions', 'velocities', 'accelerations'):
            lengths = {len(getattr(p, field)) for p in points}
            if field != 'positions' and lengths == {0}:
                columns[field] = ()
                continue
            if lengths != {count}:
                why = (f'points[].{field}: {sorted(lengths)} values for {count} names '
                       f'(expected {count}{"" if field == "positions" else " or none"})')
                break
            columns[field] = [float(getattr(p, field)[index]) for p in points]
        if why is None:
            outside = [v for v in columns['positions'] if math.isfinite(v)
                       and not joint.min_angle <= v <= joint.max_angle]
            if outside:
                why = (f'position {outside[0]!r} rad outside [{joint.min_angle:g}, '
                       f'{joint.max_angle:g}]')
        if why is None:
            try:
                paths[name] = joint_path(start, offsets, columns['positions'],
                                         columns['velocities'], columns['accelerations'],
                                         angles.get(name, math.nan),
                                         rates.get(name, math.nan))
            except ValueError as error:
                why = str(error)
        if why is not None:
            refused[name] = why
    return paths, refused, unknown
