"""The ``muscle_node``: the straight-fibres muscle model served to ROS 2.

Relative names, so that the namespace places it (``/muscle/force`` ...):

    subscriptions  pressure (sensor_msgs/FluidPressure), length (std_msgs/Float64, m),
                   force_target (std_msgs/Float64, N),
                   force_trajectory (sfm_muscle/ForceTarget; valve: flow)
    publications   force (std_msgs/Float64, N), state (sfm_muscle/MuscleState),
                   pressure_command (sensor_msgs/FluidPressure),
                   valve_command (std_msgs/Float64, u in [-1, 1]; valve: flow),
                   /diagnostics
    services       inverse_pressure (sfm_muscle/InversePressure),
                   predict_force (sfm_muscle/PredictForce)

Every model parameter of sfm_core is a ROS parameter with a descriptor (unit, range);
a change is validated as a whole by the core and applied atomically, or refused with
the reason. Messages in, one core call, messages out: the model is sfm_core's.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_core import (PARAMETER_SPECS, MuscleParameters, Status, load_parameters, solve_force,
                      solve_pressure)
from sfm_core.plant.feedforward import valve_command_at
from sfm_core.parameter_file import MUSCLE_FILE, MUSCLE_NODE_SETTINGS, check_settings
from sfm_core.params import SPECS_BY_NAME
from sfm_core.plant import FlowValve, Isometric, Plant
from sfm_core.plant.valves import conductance
from sfm_core.results import input_error
from sfm_muscle.msg import ForceTarget, MuscleState
from sfm_muscle.srv import InversePressure, PredictForce

from . import conversions
from .conversions import Reading
from .node_support import (COMMAND_QOS, OUTPUT_QOS, SENSOR_QOS, ModelNode, end_process,
                           run, spec_descriptor)

NODE_NAME = MUSCLE_FILE.node_name
NODE_SETTINGS = MUSCLE_NODE_SETTINGS


class MuscleNode(ModelNode):
    """Force from pressure and length; pressure for a target force."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, NODE_SETTINGS, **kwargs)
        prototype = load_parameters()
        for spec in PARAMETER_SPECS:
            self.declare_parameter(spec.name, getattr(prototype, spec.name),
                                   spec_descriptor(spec))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._force_pub = self.create_publisher(Float64, 'force', OUTPUT_QOS)
        self._state_pub = self.create_publisher(MuscleState, 'state', OUTPUT_QOS)
        self._command_pub = self.create_publisher(FluidPressure, 'pressure_command',
                                                  OUTPUT_QOS)
        self._command = FluidPressure()     # filled for each force_target's command
        self._valve_pub = self.create_publisher(Float64, 'valve_command', OUTPUT_QOS)
        guarded = self.guarded
        self.create_subscription(FluidPressure, 'pressure', guarded(self._on_pressure),
                                 SENSOR_QOS)
        self.create_subscription(Float64, 'length', guarded(self._on_length), SENSOR_QOS)
        self.create_subscription(Float64, 'force_target', guarded(self._on_force_target),
                                 COMMAND_QOS)
        self.create_subscription(ForceTarget, 'force_trajectory',
                                 guarded(self._on_force_trajectory), COMMAND_QOS)
        self.create_service(InversePressure, 'inverse_pressure',
                            guarded(self._inverse_pressure))
        self.create_service(PredictForce, 'predict_force', guarded(self._predict_force))
        self.start_diagnostics()

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """The muscle and the settings from the parameters, refused with the reason."""
        self._read_settings()
        check_settings(self._settings, NODE_SETTINGS)
        _check_safe_command(self._settings)
        self._muscle = self._muscle_from_parameters()
        self._valve_plant = self._make_valve_plant(self._muscle, self._settings)
        self._last = None          # (record, stamp) of the latest update, for diagnostics
        self._input_error = None   # why the latest update's inputs were unusable, if so
        self._pressure: Reading | None = None
        self._length: Reading | None = None
        self._pressure_time = self._length_time = None
        self._forget_inputs()
        self.get_logger().info(
            f'serving the muscle model (l0 = {self._muscle.initial_length} m, '
            f'pressure reference: {self._setting("pressure_reference")})')

    def _forget_inputs(self) -> None:
        # the inputs known count as stale: no command until a fresh length
        if self._length_time is not None:
            self._length_time = self.long_ago()
        if self._pressure_time is not None:
            self._pressure_time = self.long_ago()
        self._previous_target = None    # (stamp [s], pressure [Pa]) of the trajectory's last
        self._previous_length = None    # (arrival [s], length [m]) before the latest one

    def _command_inputs(self):
        return {'length': self._length_time}

    def _send_safe(self, command: str, pressure: float):
        """Vent or the safe pressure on the command topic of the node's valve."""
        if self._valve_plant is not None:      # a flow valve: u = -1 empties the chamber
            self._valve_pub.publish(Float64(data=-1.0))
            return 'valve_command u = -1 (vent)', (self._valve_pub,)
        gauge = 0.0 if command == 'vent' else pressure
        self._command_pub.publish(conversions.pressure_message(
            gauge, self._setting('pressure_reference'), self._setting('ambient_pressure'),
            self.now()))
        return f'pressure_command {gauge:g} Pa gauge ({command})', (self._command_pub,)

    # -- parameters --------------------------------------------------------------------

    def _setting(self, name):
        # read once per change (see _apply_parameters), not once per message
        return self._settings[name]

    def _read_settings(self):
        self._settings = {s.name: self.get_parameter(s.name).value for s in NODE_SETTINGS}

    def _muscle_from_parameters(self) -> MuscleParameters:
        return MuscleParameters.from_mapping(
            {spec.name: self.get_parameter(spec.name).value for spec in PARAMETER_SPECS})

    @staticmethod
    def _make_valve_plant(muscle: MuscleParameters, settings) -> Plant | None:
        """The flow valve and air the feed-forward computes with, or None (a regulator)."""
        if settings['valve'] != 'flow':
            return None
        valve = FlowValve(conductance(settings['valve_conductance'],
                                      settings['valve_critical_ratio'],
                                      settings['valve_subsonic_index']),
                          settings['supply_pressure'])
        return Plant(valve, Isometric(muscle.initial_length), muscle,
                     settings['temperature'], settings['polytropic_exponent'],
                     settings['ambient_pressure'])

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """Accept a change only if the whole resulting parameter set is valid.

        Unconfigured, any change of the declared types: configure judges the whole set.
        """
        if not self._configured:
            return SetParametersResult(successful=True)
        changes = {p.name: p.value for p in parameters}
        model = {k: v for k, v in changes.items() if k in SPECS_BY_NAME}
        try:
            check_settings(changes, NODE_SETTINGS)
            muscle = self._muscle.replace(**model) if model else self._muscle
            settings = {**self._settings, **changes}
            _check_safe_command(settings)
            self._make_valve_plant(muscle, settings)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        if not self._configured:
            return
        self._muscle = self._muscle_from_parameters()
        self._read_settings()
        self._valve_plant = self._make_valve_plant(self._muscle, self._settings)
        self.get_logger().info('parameters set: ' + ', '.join(
            f'{p.name} = {p.value}' for p in parameters))

    # -- topics ------------------------------------------------------------------------

    def _on_pressure(self, message: FluidPressure) -> None:
        self._pressure = conversions.gauge_pressure(
            message.fluid_pressure, self._setting('pressure_reference'),
            self._setting('ambient_pressure'), self._setting('ambient_tolerance'))
        self._pressure_time = self.get_clock().now()
        self._update(self.stamp_or(message.header.stamp, self._pressure_time))

    def _on_length(self, message: Float64) -> None:
        if self._length is not None and self._length.error is None:
            self._previous_length = (self._length_time.nanoseconds * 1e-9,
                                     self._length.value)
        self._length = conversions.measured_length(message.data)
        self._length_time = self.get_clock().now()
        if self._length.error is None:
            self.fresh('length')
        self._update(self._length_time.to_msg())

    def _update(self, stamp) -> None:
        """Both inputs known: solve, publish the state and, where it is defined, the force."""
        if self._pressure is None or self._length is None:
            return
        error = self._pressure.error or self._length.error
        self._input_error = error
        if error:
            self.warn(error)
            record = conversions.invalid_record(self._pressure.value, self._length.value)
        else:
            record = solve_force(self._muscle, self._pressure.value, self._length.value)
            force = conversions.published_force(record)
            if force is None:
                self.warn(f'{record.status.label}: {record.status.meaning} '
                          f'(p = {record.pressure:g} Pa, l = {record.length:g} m)')
            else:
                # the force first: it is what a control loop waits for
                self._force_pub.publish(Float64(data=force))
        self._last = record, stamp
        # a MuscleState costs more to build than the solve: only for those who listen
        if self._state_pub.get_subscription_count():
            self._state_pub.publish(conversions.state_message(record, stamp))

    def _target_record(self, force: float, topic: str, output: str, now):
        """The inverse solve of a target at the latest length, or None (said why).

        Never from a stale length at ``now`` (the clock's Time as the target came): the
        command is withheld, and the diagnostics say so.
        """
        timeout = self._setting('input_timeout')
        if self.stale_input({'length': self._length_time}, timeout, now):
            self.withhold(f'{topic} {force} N: no {output}, the length is stale (older '
                          f'than {timeout} s)', stale='length')
            return None
        record, error = self._solve_inverse(force, math.nan)
        if error:
            self.reject(f'{topic} {force} N refused: {error}')
            return None
        return record

    def _on_force_target(self, message: Float64) -> None:
        now = self.get_clock().now()        # one read: the staleness and the stamp
        if message.data == 0.0:
            # no pull wanted: vent (0 Pa gauge) at any length, where the inverse solve
            # gives the opening pressure (no_pull), which holds the chamber filled
            pressure = 0.0
        else:
            record = self._target_record(message.data, 'force_target', 'pressure_command',
                                         now)
            if record is None:
                return
            pressure = record.pressure
        settings = self._settings
        self._command_pub.publish(conversions.pressure_message(
            pressure, settings['pressure_reference'], settings['ambient_pressure'],
            now.to_msg(), self._command))
        self.sent()

    def _on_force_trajectory(self, message: ForceTarget) -> None:
        """A stamped target: the flow valve's command from it and its rate since the last."""
        if self._valve_plant is None:
            self.withhold('force_trajectory: no valve_command, the valve is a regulator '
                          '(valve: flow configures a flow valve; force_target serves '
                          'a regulator)')
            return
        record = self._target_record(message.force, 'force_trajectory', 'valve_command',
                                     self.get_clock().now())
        if record is None:
            return
        stamp = message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec
        previous, self._previous_target = self._previous_target, (stamp, record.pressure)
        # the target's rate since the last one; none for the first, or a stamp that does
        # not move forward (a target that jumps is a step: the valve saturates for it)
        rate = 0.0 if previous is None or stamp <= previous[0] else (
            record.pressure - previous[1]) / (stamp - previous[0])
        length_rate = 0.0
        if self._previous_length is not None:
            since = self._length_time.nanoseconds * 1e-9 - self._previous_length[0]
            if since > 0.0:
                length_rate = (self._length.value - self._previous_length[1]) / since
        _, command = valve_command_at(self._valve_plant, record.pressure, rate,
                                      record.length, length_rate)
        if not math.isfinite(command.command):
            self.reject(f'force_trajectory {message.force} N refused: no valve command there')
            return
        if command.saturated:
            self.warn(f'force_trajectory {message.force} N: the valve saturates '
                      f'(u = {command.command:g})')
        self._valve_pub.publish(Float64(data=command.command))
        self.sent()

    # -- services ----------------------------------------------------------------------

    def _solve_inverse(self, force: float, length: float):
        """The inverse solve behind the service and the stream: ``(record, error)``.

        A refused input gives an INVALID_INPUT record and an error that names it.
        """
        length = conversions.requested_length(length, self._length)
        error = length.error or input_error('force', force)
        if error:
            target = '' if length.error else 'target '
            return conversions.invalid_record(math.nan, length.value), f'{target}{error}'
        bound = self._setting('max_pressure')
        record = solve_pressure(self._muscle, force, length.value, bound)
        if record.status is Status.UNREACHABLE:
            # the target and the bound, and what the bound gives: the nearest reachable
            most = conversions.published_force(solve_force(self._muscle, bound,
                                                           length.value))
            nearest = '' if most is None else f'; at most {most:.6g} N there'
            return record, (f'unreachable: {force:g} N at {length.value:g} m needs more '
                            f'than max_pressure {bound:g} Pa{nearest}')
        if not record.status.has_equilibrium or record.status is Status.FIBRE_LIMIT:
            return record, f'{record.status.label}: {record.status.meaning}'
        return record, None

    def _inverse_pressure(self, request, response):
        record, error = self._solve_inverse(request.force, request.length)
        response.success = error is None
        response.pressure = record.pressure if error is None else math.nan
        response.message = error or record.status.label
        response.state = conversions.state_message(record, self.now())
        return response

    def _predict_force(self, request, response):
        length = conversions.requested_length(request.length, self._length)
        pressure = conversions.gauge_pressure(request.pressure, 'gauge', 0.0)
        error = pressure.error or length.error
        if error:
            response.success, response.message, response.force = False, error, math.nan
            response.state = conversions.state_message(conversions.invalid_record(
                pressure.value, length.value), self.now())
            return response
        record = solve_force(self._muscle, pressure.value, length.value)
        force = conversions.published_force(record)
        response.success = force is not None
        response.force = math.nan if force is None else force
        response.message = f'{record.status.label}: {record.status.meaning}'
        response.state = conversions.state_message(record, self.now())
        return response

    # -- diagnostics -------------------------------------------------------------------

    def _diagnostic_values(self):
        if self._last is None:
            return ()
        record = self._last[0]
        note = self._pressure.note if self._pressure is not None else None
        return (('pressure [Pa]', record.pressure), ('length [m]', record.length),
                ('force [N]', record.force), ('max_strain [1]', record.max_strain),
                ('status', Status(int(record.status)).label),
                *((('pressure read as ambient', note),) if note else ()))

    def _diagnosis(self):
        if self._last is None:
            return DiagnosticStatus.WARN, 'waiting for pressure and length'
        stale = self.stale({'pressure': self._pressure_time, 'length': self._length_time},
                           self._setting('input_timeout'))
        if stale:
            return stale
        status = Status(int(self._last[0].status))
        if self._input_error:
            return conversions.diagnostic_level(status), f'{status.label}: {self._input_error}'
        note = self._pressure.note if self._pressure is not None else None
        return conversions.diagnostic_level(status), f'{status.label}: {status.meaning}' + (
            f'; {note}' if note else '')


def _check_safe_command(settings) -> None:
    """Refuse a safe command the valve cannot take: a set-point for a flow valve."""
    if settings['valve'] == 'flow' and settings['safe_command'] == 'pressure':
        raise ValueError("safe_command = 'pressure': a flow valve holds no set-point "
                         "(valve: flow takes 'vent' or 'hold')")


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 for arguments it cannot start with."""
    return run(MuscleNode, MUSCLE_FILE, args)


if __name__ == '__main__':
    end_process(main())
