"""A whole arm simulated: every joint of a group file, each its own plant on its valves.

A group file (``config/arm.yaml``) names its joints and the two muscles of each. An
:class:`Arm` is one :class:`sfm_core.plant.Plant` a joint (the joint's two muscles on
their two valves, its inertia, damping and load torque), and :class:`ArmStepper` steps
them all over one tick, as the plant node steps one joint: each joint's fixed-step
scheme its own (:class:`sfm_core.plant.FixedStepper`), the joints independent of each
other (no joint carries another: each its own inertia and load).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, NamedTuple, Sequence

import numpy as np

from ..group import MuscleGroup, load_group
from ..parameter_file import (ARM_PLANT_NODE_ONLY_SETTINGS, ARM_PLANT_NODE_SETTINGS,
                              FileSchema)
from ..plant import (FixedStepper, FlowValve, JointLoad, LeftModel, Plant, Regulator,
                     conductance)
from ..plant.system import checked
from .command import JointDynamics, LoadTorque


@dataclass(frozen=True)
class ArmJoint:
    """One joint of the arm: its name, its muscles' names and its plant."""

    name: str
    flexor: str
    extensor: str
    plant: Plant

    def __post_init__(self):
        if not (isinstance(self.plant, Plant) and isinstance(self.plant.load, JointLoad)):
            raise ValueError(f'{self.name}: expected a Plant with a JointLoad')


@dataclass(frozen=True)
class Arm:
    """The arm's joints, in the group file's order; names unique."""

    joints: tuple

    def __post_init__(self):
        names = [joint.name for joint in self.joints]
        if not names or len(set(names)) != len(names):
            raise ValueError(f'joints {names}: expected at least one, each named once')

    @cached_property
    def names(self) -> tuple[str, ...]:
        """The joints' names, kept: the stepper asks for them every tick."""
        return tuple(joint.name for joint in self.joints)

    def joint(self, name: str) -> ArmJoint:
        """The joint called ``name``; ValueError naming the known ones otherwise."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise ValueError(f'joint {name!r}: unknown; the arm has {list(self.names)}')


def arm_from_group(group: MuscleGroup, valve: Regulator | FlowValve,
                   dynamics: JointDynamics | Mapping[str, JointDynamics]) -> Arm:
    """The arm of ``group``'s joints, each on ``valve`` (one per chamber), with its dynamics.

    ``dynamics``: one for every joint, or a mapping by joint name (its load torque,
    constant or a mass under gravity, is the plant's :class:`sfm_core.plant.JointLoad`).

    Raises
    ------
    ValueError
        For a group without joints, or a joint without dynamics.
    """
    if not group.joints:
        raise ValueError('group: expected at least one joint')
    joints = []
    for member in group.joints:
        own = dynamics if isinstance(dynamics, JointDynamics) else dynamics.get(member.name)
        if not isinstance(own, JointDynamics):
            raise ValueError(f'{member.name}: expected its JointDynamics')
        joints.append(ArmJoint(member.name, member.flexor, member.extensor,
                               Plant(valve, own.joint_load(member.joint))))
    return Arm(tuple(joints))


class ArmReading(NamedTuple):
    """The arm's joints as ``joint_states`` gives them, and its muscles' pressures.

    ``names``, ``positions`` [rad], ``velocities`` [rad/s] a joint each, in the arm's
    order; ``pressures`` [Pa] gauge by muscle name.
    """

    names: tuple
    positions: tuple
    velocities: tuple
    pressures: dict


class ArmStepper:
    """The arm's plants stepped together over one tick, each by its own fixed step.

    Parameters
    ----------
    arm : Arm
    interval : float [s]
        The tick, > 0.
    """

    def __init__(self, arm: Arm, interval: float):
        self.arm = arm
        self.interval = checked('interval', interval, 's')
        self._steppers = [FixedStepper(joint.plant, self.interval) for joint in arm.joints]
        # what every tick reads of each joint, looked up once: its stepper, its name,
        # where its angle and rate lie in its state, its muscles
        self._ticked = tuple((stepper, joint.name) for stepper, joint in
                             zip(self._steppers, arm.joints))
        self._sensed = tuple((joint.plant._layout[2], joint.plant._layout[3], joint.flexor,
                              joint.extensor) for joint in arm.joints)

    def at_rest(self, angles: Mapping[str, float] | None = None,
                pressures: Mapping[str, Sequence[float]] | None = None) -> list[np.ndarray]:
        """The joints' states at rest at their ``angles`` [rad] and ``pressures`` [Pa].

        Angle 0 and 0 Pa for a joint not named.
        """
        angles, pressures = angles or {}, pressures or {}
        return [joint.plant.state(list(pressures.get(joint.name, (0.0, 0.0))),
                                  float(angles.get(joint.name, 0.0)))
                for joint in self.arm.joints]

    def advance(self, states: Sequence[np.ndarray], commands: Mapping[str, Sequence[float]],
                time: float) -> list[np.ndarray]:
        """Every joint's state one tick after ``time`` [s], its ``commands`` held.

        ``commands``: the two valves' commands of each joint by name (set-points [Pa]
        for regulators, u for flow valves).

        Raises
        ------
        ValueError
            For a joint without commands, or states not one a joint.
        LeftModel
            Where a joint's state leaves the model (the first such joint's).
        """
        ticked = self._ticked
        if len(states) != len(ticked):
            raise ValueError(f'states: expected {len(ticked)}, got {len(states)}')
        if not all(name in commands for _, name in ticked):
            missing = [name for name in self.arm.names if name not in commands]
            raise ValueError(f'commands: none for {missing}')
        return [stepper.advance(state, list(commands[name]), time)[0]
                for (stepper, name), state in zip(ticked, states)]

    def reading(self, states: Sequence[np.ndarray]) -> ArmReading:
        """What the arm's sensors read at ``states``: angles, rates, pressures."""
        positions, velocities, pressures = [], [], {}
        for (x_index, v_index, flexor, extensor), state in zip(self._sensed, states):
            positions.append(float(state[x_index]))
            velocities.append(float(state[v_index]))
            pressures[flexor], pressures[extensor] = float(state[0]), float(state[1])
        return ArmReading(self.arm.names, tuple(positions), tuple(velocities), pressures)


# -- the arm plant node's settings: the arm they make, where it starts -------------------

#: The arm plant node's own parameters (how it starts, its watchdog): no arm's settings.
_NODE_ONLY = frozenset(setting.name for setting in ARM_PLANT_NODE_ONLY_SETTINGS)


def _arm_settings(values: Mapping) -> dict:
    """``values`` over the arm plant node's defaults; ValueError naming a wrong one.

    The node's own parameters are left out; a setting out of its range is refused with
    its range (:meth:`sfm_core.parameter_file.Setting.error`).
    """
    settings = {setting.name: setting.default for setting in ARM_PLANT_NODE_SETTINGS}
    values = {name: value for name, value in values.items() if name not in _NODE_ONLY}
    unknown = set(values) - set(settings)
    if unknown:
        raise ValueError(f'unknown arm plant settings {sorted(unknown)}; declared: '
                         f'{", ".join(settings)}')
    settings.update(values)
    for setting in ARM_PLANT_NODE_SETTINGS:
        error = setting.error(settings[setting.name])
        if error:
            raise ValueError(error)
    return settings


def arm_from_settings(values: Mapping) -> Arm:
    """The arm of the arm plant node's settings (:data:`ARM_PLANT_NODE_SETTINGS`).

    Every joint of ``group_file`` (config/arm.yaml for '') on two regulators of the
    valve settings, each moving by ``inertia``, ``joint_damping`` and ``load_torque``,
    its air at ``temperature``, ``polytropic_exponent`` and ``ambient_pressure``.
    Defaults stand for the settings ``values`` does not hold.

    Raises
    ------
    ValueError
        For a setting out of its range, or a group file that cannot be loaded (the
        message names the file and the key).
    """
    settings = _arm_settings(values)
    group = load_group(settings['group_file'] or None)
    if not group.joints:
        raise ValueError(f'group_file {settings["group_file"]!r}: expected at least one '
                         'joint (the arm plant simulates joints)')
    valve = Regulator(conductance(settings['valve_conductance'],
                                  settings['valve_critical_ratio'],
                                  settings['valve_subsonic_index']),
                      settings['regulator_time_constant'], settings['supply_pressure'])
    dynamics = JointDynamics(settings['inertia'], settings['joint_damping'],
                             LoadTorque(settings['load_torque']))
    return Arm(tuple(ArmJoint(member.name, member.flexor, member.extensor,
                              Plant(valve, dynamics.joint_load(member.joint), None,
                                    settings['temperature'],
                                    settings['polytropic_exponent'],
                                    settings['ambient_pressure']))
                     for member in group.joints))


def arm_initial_states(stepper: ArmStepper, values: Mapping) -> list[np.ndarray]:
    """Every joint at rest at ``initial_angle``, both chambers at ``initial_pressure``.

    Raises
    ------
    ValueError
        For a setting out of its range, or a start outside the model.
    """
    settings = _arm_settings(values)
    pressure = settings['initial_pressure']
    names = stepper.arm.names
    return stepper.at_rest(dict.fromkeys(names, settings['initial_angle']),
                           dict.fromkeys(names, (pressure, pressure)))


def started_arm(values: Mapping) -> Arm:
    """:func:`arm_from_settings`, where the node can start it and step it at its rate.

    Raises
    ------
    ValueError
        For a setting out of its range, an initial angle outside a joint's range, a
        start beyond the model, or a joint too stiff for the fixed step of
        ``publish_rate`` (the message names the joint).
    """
    arm = arm_from_settings(values)
    settings = _arm_settings(values)
    angle = settings['initial_angle']
    for joint in arm.joints:
        # (an angle the group node would refuse to read: no command would follow it)
        low, high = joint.plant.load.joint.min_angle, joint.plant.load.joint.max_angle
        if not low <= angle <= high:
            raise ValueError(f'{joint.name}: initial_angle = {angle!r} rad outside its '
                             f'range [{low:g}, {high:g}]')
    stepper = ArmStepper(arm, 1.0 / settings['publish_rate'])
    pressure = settings['initial_pressure']
    for joint, state in zip(arm.joints, arm_initial_states(stepper, values)):
        try:
            FixedStepper(joint.plant, stepper.interval).stable_steps(
                state, [pressure, pressure])
        except LeftModel as error:
            raise ValueError(f'{joint.name} at the start: {error}') from None
    return arm


#: The arm plant node's file (``/**/arm_plant_node: ros__parameters:``).
ARM_PLANT_FILE = FileSchema('arm_plant_node', {},
                            (*ARM_PLANT_NODE_SETTINGS, *ARM_PLANT_NODE_ONLY_SETTINGS),
                            started_arm)
