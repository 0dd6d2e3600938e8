"""The ``arm_plant_node``: every joint of a group file simulated, as the arm's sensors see it.

Relative names, so that the namespace places it beside the group node (``/arm``):

    subscriptions  pressure_commands (sfm_muscle/MuscleValues: regulator set-points by
                   muscle name, Pa as pressure_reference says: absolute by default; the
                   group node's output)
    publications   pressures (sfm_muscle/MuscleValues: every muscle's chamber pressure,
                   Pa in pressure_reference), joint_states (sensor_msgs/JointState: every
                   joint's angle [rad] and rate [rad/s], the group file's order),
                   /diagnostics

the topics the group node reads and writes. Every joint of ``group_file``
(config/arm.yaml: three joints) is its own :class:`sfm_core.plant.Plant`, its two
muscles on two regulators, moving by ``inertia``, ``joint_damping`` and ``load_torque``
(:func:`sfm_core.control.arm.arm_from_settings`). At ``publish_rate`` (1 kHz by default)
the node steps them all over 1 / publish_rate under the latest set-points (held between
commands; :class:`sfm_core.control.ArmStepper`, each joint by its own fixed steps) and
publishes the state, stamped. Its parameters are the core's
:data:`~sfm_core.parameter_file.ARM_PLANT_NODE_SETTINGS`, with descriptors, checked at
start-up and on every change; a change builds the arm again, at rest.

A command is judged per muscle: an unknown name, a value that is not finite or a
reading below ambient is refused (that muscle holds its last set-point, said in a
warning and on /diagnostics) and every other muscle of the message is served; a
set-point above the supply is held to it. The command watchdog (``command_timeout``,
``command_timeout_action``) is the plant node's, over every valve at once. Where a
joint's state leaves the model the whole arm stops where it was and keeps publishing
that last state (the status says which joint and why).
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from sfm_core.control.arm import (ARM_PLANT_FILE, Arm, ArmStepper, arm_initial_states,
                                  started_arm)
from sfm_core.parameter_file import (ARM_PLANT_NODE_ONLY_SETTINGS, ARM_PLANT_NODE_SETTINGS,
                                     check_settings)
from sfm_core.plant import LeftModel
from sfm_muscle.msg import MuscleValues

from . import conversions
from .node_support import ARRAY_COMMAND_QOS, OUTPUT_QOS, end_process, run
from .simulated import SimulatedNode

NODE_NAME = ARM_PLANT_FILE.node_name
#: The node's parameters: the arm's settings and its own (autostart, the watchdog).
NODE_SETTINGS = (*ARM_PLANT_NODE_SETTINGS, *ARM_PLANT_NODE_ONLY_SETTINGS)
#: The settings that are the node's, not the arm's.
_NODE_ONLY = frozenset(setting.name for setting in ARM_PLANT_NODE_ONLY_SETTINGS)


class ArmPlantNode(SimulatedNode):
    """The arm in time: set-points by muscle name in, every joint's sensors out."""

    SIMULATED = 'the arm'

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, NODE_SETTINGS, **kwargs)

    # -- the lifecycle -----------------------------------------------------------------

    def _configure(self) -> None:
        """The arm from the settings, at rest, and its topics."""
        self._settings = self._read_settings()
        check_settings(self._settings, NODE_SETTINGS)
        self._rebuild()
        self._pressures_pub = self.create_publisher(MuscleValues, 'pressures', OUTPUT_QOS)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', OUTPUT_QOS)
        self._entities += [self._pressures_pub, self._joint_pub, self.create_subscription(
            MuscleValues, 'pressure_commands', self.guarded(self._on_pressure_commands),
            ARRAY_COMMAND_QOS)]
        self._start_clock()
        self.get_logger().info(
            f'simulating the arm: {len(self._arm.joints)} joints '
            f'({", ".join(self._arm.names)}), {len(self._muscles)} muscles on regulators, '
            f'at {self._settings["publish_rate"]:g} Hz')

    # -- parameters --------------------------------------------------------------------

    def _arm_settings(self, settings):
        return {k: v for k, v in settings.items() if k not in _NODE_ONLY}

    def _rebuild(self) -> None:
        """The arm of the settings, its muscles' lookup, and the arm at rest."""
        self._arm = started_arm(self._arm_settings(self._settings))
        # muscle name -> (joint name, chamber): a command's entry lands on its valve
        self._valve_of = {}
        for joint in self._arm.joints:
            self._valve_of[joint.flexor] = (joint.name, 0)
            self._valve_of[joint.extensor] = (joint.name, 1)
        self._muscles = list(self._valve_of)
        self._joint_names = list(self._arm.names)
        # one message of each kind, filled anew every tick: publish() serializes it
        # before it returns, and its names and values are the arm's own (rosidl's
        # per-field checks would find nothing, at 1 kHz)
        self._pressures_message = MuscleValues(check_fields=False)
        self._pressures_message.name = self._muscles
        self._joints_message = JointState(check_fields=False)
        self._joints_message.name = self._joint_names
        self._restart()

    def _restart(self) -> None:
        """Every joint at rest at the initial angle and pressure, its set-points there."""
        self._stepper = ArmStepper(self._arm, 1.0 / self._settings['publish_rate'])
        self._states = arm_initial_states(self._stepper, self._arm_settings(self._settings))
        pressure = self._settings['initial_pressure']
        self._commands = {name: [pressure, pressure] for name in self._arm.names}
        self._restart_clock()
        self._left = None          # (joint, LeftModel) where the arm left the model
        self._refused = {}         # muscle (or name) -> why its last command was refused
        self._watchdog_said = ''

    def _check_change(self, settings) -> None:
        arm = started_arm(self._arm_settings(settings))
        if arm.names != self._arm.names or [
                (j.flexor, j.extensor) for j in arm.joints] != [
                (j.flexor, j.extensor) for j in self._arm.joints]:
            raise ValueError('group_file: other joints or muscles are other topics\' '
                             'names; start the node again with the other file')

    # -- commands ----------------------------------------------------------------------

    def _on_pressure_commands(self, message: MuscleValues) -> None:
        names, values = message.name, message.value
        if len(names) != len(values):
            self.warn(f'pressure_commands: {len(names)} names and {len(values)} values: '
                      'only the first of each pair are read')
        reference = self._settings['pressure_reference']
        ambient = self._settings['ambient_pressure']
        high = self._settings['supply_pressure']
        if len(names) == len(values) and self._served_at_once(names, values, reference,
                                                              ambient, high):
            return
        served = unknown = False
        for name, value in zip(names, values):
            valve = self._valve_of.get(name)
            if valve is None:
                self._refuse(name, f'pressure_commands: unknown muscle {name!r}: ignored '
                             f'(the arm: {", ".join(self._muscles)})')
                unknown = True
                continue
            reading = conversions.gauge_pressure(value, reference, ambient)
            if reading.error:
                self._refuse(name, f'pressure_commands {name} refused: {reading.error}; '
                             'its last set-point held')
                continue
            gauge = min(reading.value, high)
            if gauge != reading.value:
                self.warn(f'pressure_commands {name} {reading.value:g} Pa gauge held to '
                          f'the supply: {high:g} Pa')
            joint, chamber = valve
            self._commands[joint][chamber] = gauge
            self._refused.pop(name, None)
            served = True
        if not unknown:            # a message of known names only: the unknown ones are past
            for name in [n for n in self._refused if n not in self._valve_of]:
                del self._refused[name]
        if served:
            self._command_time, self._timed_out = self._time, False

    def _served_at_once(self, names, values, reference, ambient, high) -> bool:
        """Serve the stream's case at once, as the loop would; False for any other.

        The stream's case: every muscle known, every gauge within [0, supply] (finite,
        not below ambient: nothing held, nothing refused, nothing said). Any other
        message is left untouched for the loop, which judges it entry by entry.
        """
        valve_of = self._valve_of
        offset = ambient if reference == 'absolute' else 0.0
        entries = []
        for name, value in zip(names, values):
            valve = valve_of.get(name)
            gauge = value - offset
            if valve is None or not 0.0 <= gauge <= high:
                return False
            entries.append((valve, gauge))
        if not entries:
            return False
        commands = self._commands
        for (joint, chamber), gauge in entries:
            commands[joint][chamber] = gauge
        if self._refused:                  # served now: their refusals are past
            for name in list(self._refused):
                if name in names or name not in valve_of:
                    del self._refused[name]
        self._command_time, self._timed_out = self._time, False
        return True

    def _refuse(self, name: str, why: str) -> None:
        if len(self._refused) < 100:       # (hostile names are refusals without end)
            self._refused[name] = why
        self.warn(why)

    # -- the clock ---------------------------------------------------------------------

    def _tick(self) -> None:
        if self._watchdog_due():
            self._watchdog_expired(self._settings['command_timeout'])
        if self._left is None:
            try:
                self._states = self._stepper.advance(self._states, self._commands,
                                                     self._time)
                self._time += self._stepper.interval
            except LeftModel as error:
                self._left = (self._leaving_joint(), error)
                self.get_logger().error(
                    f'the arm left the model at t = {self._time:.6g} s ({self._left[0]}): '
                    f'{error}; it holds its last state')
        stamp = self.now()
        reading = self._stepper.reading(self._states)
        offset = (self._settings['ambient_pressure']
                  if self._settings['pressure_reference'] == 'absolute' else 0.0)
        pressures, gauges = self._pressures_message, reading.pressures
        # never below ambient from rounding (a chamber at rest at 0 Pa is stepped to
        # within 1e-10 Pa either side of it, which the group node would refuse)
        pressures.value = [max(gauges[name], 0.0) + offset for name in self._muscles]
        pressures.header.stamp = stamp
        self._pressures_pub.publish(pressures)
        joints = self._joints_message
        joints.position, joints.velocity = list(reading.positions), list(reading.velocities)
        joints.header.stamp = stamp
        self._joint_pub.publish(joints)

    def _leaving_joint(self) -> str:
        """The first joint whose own step leaves the model (the one ArmStepper raised for)."""
        for joint, state in zip(self._arm.joints, self._states):
            try:
                ArmStepper(Arm((joint,)), self._stepper.interval).advance(
                    [state], {joint.name: self._commands[joint.name]}, self._time)
            except LeftModel:
                return joint.name
        return 'a joint'

    def _watchdog_expired(self, timeout: float) -> None:
        """No command for ``timeout`` [s] of the arm's time: every valve's own safe state."""
        self._timed_out = True
        action = self._settings['command_timeout_action']
        if action == 'vent':
            self._commands = {name: [0.0, 0.0] for name in self._commands}
        what = 'set-point 0 Pa gauge' if action == 'vent' else 'set-point held'
        self._watchdog_said = (f'watchdog: no command for {timeout:g} s (t = '
                               f'{self._time:.3f} s): every valve {action}s ({what}) until '
                               'the next command')
        self.get_logger().warning(self._watchdog_said)
        self._diagnose_now()

    # -- diagnostics -------------------------------------------------------------------

    def _diagnostic_values(self):
        reading = self._stepper.reading(self._states)
        return (('time [s]', self._time), ('real-time factor', self._real_time_factor),
                *((f'{name} angle [rad]', angle)
                  for name, angle in zip(reading.names, reading.positions)),
                *((f'{name} pressure [Pa]', reading.pressures[name]) for name in self._muscles),
                ('commands', self._commands))

    def _diagnosis(self):
        self._measure_pace()
        if self._left is not None:
            return DiagnosticStatus.ERROR, f'stopped: {self._left[0]}: {self._left[1]}'
        refused = '; '.join(list(self._refused.values())[:3])
        if self._timed_out:
            return DiagnosticStatus.WARN, self._watchdog_said
        behind = self._behind()
        if behind is not None:
            return DiagnosticStatus.WARN, behind + (f'; {refused}' if refused else '')
        if refused:
            return DiagnosticStatus.WARN, refused
        return DiagnosticStatus.OK, (f'simulating {len(self._arm.joints)} joints, t = '
                                     f'{self._time:.3f} s, real-time factor '
                                     f'{self._real_time_factor:.3g}')


def main(args=None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 for arguments it cannot start with.

    On rclpy's default executor: on the EventsExecutor, once in a CI run, the process
    hung at its exit after SIGINT (Fast DDS's participant factory torn down at exit,
    spinning in DomainParticipant::set_listener), which stalled the README's arm tour.
    """
    return run(ArmPlantNode, ARM_PLANT_FILE, args)


if __name__ == '__main__':
    end_process(main())
