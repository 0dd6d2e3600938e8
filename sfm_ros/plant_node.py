"""The ``plant_node``: a simulated muscle on its valve and load, as a rig's sensors see it.

Relative names, so that the namespace places it beside the muscle node (``/muscle``):

    subscriptions  pressure_command (sensor_msgs/FluidPressure; valve: regulator),
                   valve_command (std_msgs/Float64, u in [-1, 1]; valve: flow)
    publications   pressure (sensor_msgs/FluidPressure, as pressure_reference says:
                   absolute by default), length (std_msgs/Float64, m), measured_force
                   (std_msgs/Float64, N: a load cell's, with load_cell_noise), /diagnostics

and for a joint (``load: joint``) the same for each muscle under ``flexor/`` and
``extensor/`` (the joint node's names: ``flexor/pressure_command``, ``flexor/pressure``,
...), with ``joint_states`` (sensor_msgs/JointState: ``joint_name``'s angle [rad] and
rate [rad/s]) in place of ``length``.

At ``publish_rate`` (1 kHz by default) it steps the plant (:class:`sfm_core.plant.Plant`)
over 1 / publish_rate under the latest command (held between commands), by as many
fixed Runge-Kutta steps as keep the scheme stable (:class:`sfm_core.plant.simulation.FixedStepper`:
one for the prototype's loads, more for a light load on the fibres), and publishes the
state, stamped. Its parameters are the core's
:data:`~sfm_core.parameter_file.PLANT_NODE_SETTINGS` (the file's schema of ``sfm
simulate`` too), with descriptors, checked at start-up and on every change; a change
builds a new plant and starts it again from rest at ``initial_pressure``.

A command that is not finite is refused (the last one is held); a set-point outside
[0, supply_pressure] or a valve command outside [-1, 1] is held to its range. Where
the state leaves the model (the status in the diagnostics says why: a wall past a half
circle, fibres past their limit), the plant stops where it was and keeps publishing
that last state: never a value that is not finite.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_core.parameter_file import (PLANT_NODE_ONLY_SETTINGS, PLANT_NODE_SETTINGS,
                                     check_settings)
from sfm_core.plant import LeftModel
from sfm_core.plant.settings import (PLANT_FILE, initial_state, plant_from_settings,
                                     started_plant)
from sfm_core.plant.simulation import FixedStepper

from . import conversions
from .node_support import COMMAND_QOS, OUTPUT_QOS, end_process, run
from .simulated import SimulatedNode

NODE_NAME = PLANT_FILE.node_name
#: The node's parameters: the plant's settings and its own (autostart, the watchdog).
NODE_SETTINGS = (*PLANT_NODE_SETTINGS, *PLANT_NODE_ONLY_SETTINGS)
#: The settings that are the node's, not the plant's.
_NODE_ONLY = frozenset({'pressure_reference', 'input_timeout',
                        *(setting.name for setting in PLANT_NODE_ONLY_SETTINGS)})


class PlantNode(SimulatedNode):
    """The plant in time: commands in, sensor messages out at a fixed rate."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, NODE_SETTINGS, **kwargs)

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """The plant from the settings, at rest, and its topics (the load's)."""
        self._settings = self._read_settings()
        check_settings(self._settings, NODE_SETTINGS)
        self._plant = plant_from_settings(self._plant_settings(self._settings))
        self._restart()
        # the topics of each chamber: the muscle's, or the joint's two under their names
        self._prefixes = ('flexor/', 'extensor/') if self._plant.chambers == 2 else ('',)
        self._pressure_pubs = [self.create_publisher(FluidPressure, f'{prefix}pressure',
                                                     OUTPUT_QOS) for prefix in self._prefixes]
        self._entities += self._pressure_pubs
        if self._plant.chambers == 2:
            self._joint_pub = self.create_publisher(JointState, 'joint_states', OUTPUT_QOS)
            self._entities.append(self._joint_pub)
        else:
            self._length_pub = self.create_publisher(Float64, 'length', OUTPUT_QOS)
            self._force_pub = self.create_publisher(Float64, 'measured_force', OUTPUT_QOS)
            self._entities.append(self._length_pub)
            self._entities.append(self._force_pub)
        guarded = self.guarded
        for chamber, prefix in enumerate(self._prefixes):
            self._entities.append(self.create_subscription(
                FluidPressure, f'{prefix}pressure_command',
                guarded(functools.partial(self._on_pressure_command, chamber)), COMMAND_QOS))
            self._entities.append(self.create_subscription(
                Float64, f'{prefix}valve_command',
                guarded(functools.partial(self._on_valve_command, chamber)), COMMAND_QOS))
        self._start_clock()
        self.get_logger().info(
            f'simulating the muscle (l0 = {self._plant.muscles[0].initial_length} m'
            f'{", two in a joint" if self._plant.chambers == 2 else ""}) on a '
            f'{self._settings["valve"]} valve, load {self._settings["load"]}, at '
            f'{self._settings["publish_rate"]:g} Hz')

    @staticmethod
    def _plant_settings(settings):
        return {k: v for k, v in settings.items() if k not in _NODE_ONLY}

    def _restart(self):
        """The plant at rest at the initial pressure, its commands holding it there."""
        self._state, self._commands = initial_state(self._plant,
                                                    self._plant_settings(self._settings))
        self._restart_clock()
        self._stepper = FixedStepper(self._plant, 1.0 / self._settings['publish_rate'])
        self._left = None          # the LeftModel error where the state left the model
        # the load cell's noise, seeded: a recording of the same run is the same recording
        self._noise = np.random.default_rng(0)

    def _check_change(self, settings) -> None:
        plant = started_plant(self._plant_settings(settings))
        if plant.chambers != self._plant.chambers:
            raise ValueError('load: a joint and a single muscle have other topics; '
                             'start the node again with the other load')

    def _rebuild(self) -> None:
        self._plant = plant_from_settings(self._plant_settings(self._settings))
        self._restart()

    # -- commands ----------------------------------------------------------------------

    def _on_pressure_command(self, chamber: int, message: FluidPressure) -> None:
        if not self._plant.regulated:
            self.warn('pressure_command ignored: the valve is a flow valve (valve_command)')
            return
        reading = conversions.gauge_pressure(message.fluid_pressure,
                                             self._settings['pressure_reference'],
                                             self._settings['ambient_pressure'])
        if reading.error:
            self.warn(f'pressure_command refused: {reading.error}')
            return
        self._commands[chamber] = self._held(
            reading.value, f'{self._prefixes[chamber]}pressure_command', 'Pa')
        self._command_time, self._timed_out = self._time, False

    def _on_valve_command(self, chamber: int, message: Float64) -> None:
        if self._plant.regulated:
            self.warn('valve_command ignored: the valve is a regulator (pressure_command)')
            return
        if not math.isfinite(message.data):
            self.warn(f'valve_command {message.data!r} refused: not finite')
            return
        self._commands[chamber] = self._held(
            message.data, f'{self._prefixes[chamber]}valve_command', '')
        self._command_time, self._timed_out = self._time, False

    def _held(self, value: float, name: str, unit: str) -> float:
        held = self._plant.held(value)[0]
        if held != value:
            low, high = self._plant.valve.command_range()
            self.warn(f'{name} {value:g} {unit} held to the valve\'s range [{low:g}, '
                      f'{high:g}]: {held:g}')
        return held

    # -- the clock ---------------------------------------------------------------------

    def _tick(self) -> None:
        if self._watchdog_due():
            self._watchdog_expired(self._settings['command_timeout'])
        if self._left is None:
            try:
                self._state, _ = self._stepper.advance(self._state, tuple(self._commands),
                                                       self._time)
                self._time += self._stepper.interval
            except LeftModel as error:
                self._left = error
                self.get_logger().error(f'the plant left the model at t = {self._time:.6g}'
                                        f' s: {error}; it holds its last state')
        stamp = self.now()
        reference, ambient = (self._settings['pressure_reference'],
                              self._settings['ambient_pressure'])
        for chamber, publisher in enumerate(self._pressure_pubs):
            # never below ambient from rounding: a chamber at rest at 0 Pa is stepped to
            # within 1e-10 Pa either side of it, which a sensor's reader would refuse
            publisher.publish(conversions.pressure_message(
                max(float(self._state[chamber]), 0.0), reference, ambient, stamp))
        position = self._plant.position(self._state)
        if self._plant.chambers == 2:
            message = JointState(name=[self._settings['joint_name']], position=[position],
                                 velocity=[self._plant.velocity(self._state)])
            message.header.stamp = stamp
            self._joint_pub.publish(message)
        else:
            self._length_pub.publish(Float64(data=self._plant.lengths(position)[0][0]))
            pull = self._plant.rates(self._state, tuple(self._commands)).points[0].pull
            noise = self._settings['load_cell_noise'] * float(self._noise.standard_normal())
            self._force_pub.publish(Float64(data=float(pull) * (1.0 + noise)))

    def _watchdog_expired(self, timeout: float) -> None:
        """No command for ``timeout`` [s] of the plant's time: the valve's own safe state."""
        self._timed_out = True
        action = self._settings['command_timeout_action']
        regulated = self._plant.regulated
        if action == 'vent':
            # a regulator's set-point 0 Pa gauge, a flow valve fully open to exhaust
            self._commands = [0.0 if regulated else -1.0] * len(self._commands)
        elif not regulated:
            self._commands = [0.0] * len(self._commands)    # closed: the air is held
        what = (('set-point 0 Pa gauge' if regulated else 'u = -1') if action == 'vent'
                else ('set-point held' if regulated else 'u = 0, closed'))
        self._watchdog_said = (f'watchdog: no command for {timeout:g} s (t = '
                               f'{self._time:.3f} s): the valve {action}s ({what}) until '
                               'the next command')
        self.get_logger().warning(self._watchdog_said)
        self._diagnose_now()

    # -- diagnostics -------------------------------------------------------------------

    def _diagnostic_values(self):
        position = self._plant.position(self._state)
        return (('time [s]', self._time), ('real-time factor', self._real_time_factor),
                *((f'{prefix}pressure [Pa]', float(self._state[chamber]))
                  for chamber, prefix in enumerate(self._prefixes)),
                ('angle [rad]', position) if self._plant.chambers == 2
                else ('length [m]', self._plant.lengths(position)[0][0]),
                ('commands', self._commands))

    def _diagnosis(self):
        self._measure_pace()
        if self._left is not None:
            return DiagnosticStatus.ERROR, f'stopped: {self._left}'
        if self._timed_out:
            return DiagnosticStatus.WARN, self._watchdog_said
        behind = self._behind()
        if behind is not None:
            return DiagnosticStatus.WARN, behind
        return DiagnosticStatus.OK, (f'simulating, t = {self._time:.3f} s, real-time '
                                     f'factor {self._real_time_factor:.3g}')


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 for arguments it cannot start with."""
    return run(PlantNode, PLANT_FILE, args)


if __name__ == '__main__':
    end_process(main())
