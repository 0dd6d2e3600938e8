"""The joint's loop closed: a PID on the angle's error adds a torque to the feed-forward.

The feed-forward (:mod:`sfm_core.control.command`) holds the reference's angle by the
pressures that balance the model's load there, at the joint's stiffness: where the
muscles or the load differ from the model (E s, Ef Af off the file, a load torque nobody
told), the joint rests off its reference, by the torque error over the stiffness. The
feedback adds

    tau_fb = kp (b theta_ref - theta) + ki integral(e dt) + kd (theta'_ref - theta'),
    e = theta_ref - theta,

to the torque the pressures are solved for, at the reference's angle and stiffness: a
two-degree-of-freedom PID. The setpoint weight b in [0, 1] (1 by default) takes the
reference's share out of the proportional term, so that where the feed-forward carries a
step of the reference the feedback need not kick on it; the derivative acts on the
reference's rate as given, never on a difference of its angle, so a step does not kick
it either (on a step it is on the measurement alone). It is off by default
(:attr:`FeedbackGains.enabled`). Anti-windup: where the joint inverse can not give the
feed-forward's and the feedback's torque at that angle and stiffness (it commands the
nearest reachable torque instead), the integral holds still while the error would drive
it further that way (conditional integration): the integral never asks for a torque the
joint cannot give.

A step of the reference has no rates, so its feed-forward would ask no motion: the
pressures of the new angle, which the regulators then reach only as fast as their
outputs fill and vent the chambers near equal pressures. Two options make the
feed-forward a motion's: the reference's shaping (:func:`shaped_reference`, a
critically damped prefilter whose rates and acceleration the feed-forward's inertia and
damping take, and which a trajectory passes unchanged), and the regulators' model
(:attr:`PositionController.valves`, :func:`regulator_setpoints`): the set-points that
bring each chamber the air its pressure's rise and its muscle's change of volume need,
through the regulator's conductance and lag, not only the pressures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from ..joint import JointParameters
from ..params import ParameterSpec, check_value
from ..plant.feedforward import chamber_mass_flow, regulator_output_for
from ..plant.system import Isometric, JointLoad, Plant, checked
from .command import JointCommand, JointDynamics, effort_command, trajectory_command

#: The feedback's gains, as a node declares them (ranges inclusive).
FEEDBACK_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec('proportional_gain', 'kp', 'N m/rad',
                  "torque per radian of the angle's error", 0.0, 1e5),
    ParameterSpec('integral_gain', 'ki', 'N m/(rad s)',
                  "torque per radian second of the angle's error, integrated", 0.0, 1e7),
    ParameterSpec('derivative_gain', 'kd', 'N m s/rad',
                  "torque per radian a second of the angle's rate's error", 0.0, 1e3),
    ParameterSpec('setpoint_weight', 'b', '1',
                  "share of the reference's angle in the proportional term (1: the "
                  'error; 0: the measured angle alone, no kick on a step)', 0.0, 1.0),
)


@dataclass(frozen=True)
class FeedbackGains:
    """The PID's gains, validated against :data:`FEEDBACK_SPECS`; off by default.

    Parameters
    ----------
    proportional_gain : float [N m/rad]
        kp.
    integral_gain : float [N m/(rad s)]
        ki.
    derivative_gain : float [N m s/rad]
        kd.
    enabled : bool
        Whether the feedback adds its torque (False: the feed-forward alone).
    setpoint_weight : float [1]
        b, the reference's share in the proportional term, in [0, 1]: 1 (the default)
        the error, kp (theta_ref - theta); 0 the measured angle alone, -kp theta. The
        integral always acts on the whole error, so the joint still comes to rest at the
        reference.

    Raises
    ------
    ValueError
        For a gain out of its range (the message names it), or ``enabled`` not a bool.
    """

    proportional_gain: float = 0.0
    integral_gain: float = 0.0
    derivative_gain: float = 0.0
    enabled: bool = False
    setpoint_weight: float = 1.0

    def __post_init__(self):
        for spec in FEEDBACK_SPECS:
            object.__setattr__(self, spec.name, check_value(spec, getattr(self, spec.name)))
        if not isinstance(self.enabled, bool):
            raise ValueError(f'enabled = {self.enabled!r}: expected True or False')


@dataclass(frozen=True)
class PositionController:
    """A joint's position controller: its model, its feed-forward and its feedback.

    Parameters
    ----------
    joint : JointParameters
        The model the pressures are solved on.
    dynamics : JointDynamics
        The law of motion the feed-forward's torque follows (inertia, damping, load).
    gains : FeedbackGains
        The feedback (off by default).
    stiffness : float [N m/rad]
        K*, the muscles' stiffness a reference asks for where it names none; NaN: the
        least co-contraction.
    feed_forward : bool
        Whether the reference is commanded: the pressures that hold its angle against
        the load at the stiffness, with its motion's torque. False: the feedback's
        torque alone, at the measured angle (an effort command).
    lead : float [s]
        How far ahead along the reference the feed-forward is solved (theta + lead
        theta' + lead^2 theta'' / 2): a regulator's time constant makes up for its lag.
        >= 0, < 1.
    valves : Plant or None
        The model of the joint on its regulators the feed-forward drives (a
        :class:`~sfm_core.plant.JointLoad` on regulators:
        their conductance, lag and supply, the chambers' temperature, exponents and
        dead volume): the set-points then bring the chambers the air the reference's
        pressures need (:func:`regulator_setpoints`), not only the pressures. None (the
        default): the set-points are the pressures.
    shaping : float [s]
        T, the time constant of the reference's shaping (:func:`shaped_reference`):
        the feed-forward and the feedback follow a critically damped approach to the
        reference, which a step reaches in a few T with its rates and acceleration,
        and a reference whose rates are its angle's follows exactly. With the
        feed-forward only (feedback alone follows the reference as given). 0 (the
        default): the reference as given. >= 0, < 1.

    Raises
    ------
    ValueError
        For a record of the wrong kind, a stiffness < 0 or infinite, a lead or a
        shaping out of range, valves that are not a joint on regulators (the message
        names it).
    """

    joint: JointParameters
    dynamics: JointDynamics
    gains: FeedbackGains = FeedbackGains()
    stiffness: float = math.nan
    feed_forward: bool = True
    lead: float = 0.0
    valves: Plant | None = None
    shaping: float = 0.0
    _chambers: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        for name, kind in (('joint', JointParameters), ('dynamics', JointDynamics),
                           ('gains', FeedbackGains)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f'{name}: expected {kind.__name__}')
        if not math.isnan(self.stiffness):
            checked('stiffness', self.stiffness, 'N m/rad', strict=False)
        checked('lead', self.lead, 's', strict=False, high=1.0 - 1e-12)
        if not isinstance(self.feed_forward, bool):
            raise ValueError(f'feed_forward = {self.feed_forward!r}: expected True or False')
        checked('shaping', self.shaping, 's', strict=False, high=1.0 - 1e-12)
        valves = self.valves
        if valves is not None:
            if not (isinstance(valves, Plant) and isinstance(valves.load, JointLoad)
                    and valves.regulated):
                raise ValueError(f'valves = {valves!r}: expected a Plant of a JointLoad on '
                                 'regulators')
            # each chamber alone, the flow's balance is one muscle's (as the plant's)
            object.__setattr__(self, '_chambers', tuple(
                Plant(valves.valve, Isometric(muscle.initial_length), muscle,
                      valves.temperature, valves.exponent, valves.ambient,
                      valves.dead_volume, valves.charging_exponent,
                      valves.discharging_exponent)
                for muscle in (self.joint.flexor, self.joint.extensor)))


class Reference(NamedTuple):
    """Where the joint should be: a trajectory's point, or a position (rates 0).

    ``angle`` [rad], ``velocity`` [rad/s], ``acceleration`` [rad/s^2], ``stiffness``
    [N m/rad] (NaN: the controller's own).
    """

    angle: float
    velocity: float = 0.0
    acceleration: float = 0.0
    stiffness: float = math.nan


class FeedbackState(NamedTuple):
    """What the feedback carries from one step to the next.

    ``integral`` [N m]: ki times the error's integral, the torque it adds (so that a
    change of ki does not make it jump); ``saturated``: whether the last step's torque
    was out of reach (its nearest reachable was commanded); ``shaped_angle`` [rad] and
    ``shaped_velocity`` [rad/s]: the shaped reference at the next step (NaN: not yet
    started, the next step starts it at its reference).
    """

    integral: float = 0.0
    saturated: bool = False
    shaped_angle: float = math.nan
    shaped_velocity: float = 0.0


class ControlStep(NamedTuple):
    """One step of :func:`control_step`.

    The command (the pressures the reference asks), the feedback's torque [N m], the
    state to carry, the regulators' ``setpoints`` [Pa] (the command's pressures, or
    with :attr:`PositionController.valves` what brings the chambers there) and the
    ``reference`` the step followed (the shaped one, where it is shaped).
    """

    command: JointCommand
    feedback_torque: float
    state: FeedbackState
    setpoints: tuple[float, float] = (math.nan, math.nan)
    reference: 'Reference | None' = None


def shaped_reference(shaping: float, state: FeedbackState, reference: Reference,
                     interval: float) -> tuple[Reference, float, float]:
    """The shaped reference now, and its angle [rad] and rate [rad/s] ``interval`` on.

    The reference's prefilter of a two-degree-of-freedom loop: theta_s follows the
    reference r by

        theta_s'' = r'' + 2 (r' - theta_s') / T + (r - theta_s) / T^2,

    critically damped with the time constant T = ``shaping`` [s]: a step of r is
    approached in a few T with finite rates (its acceleration the feed-forward's
    inertia asks, its rate its damping and its flow), where r itself has none; a
    reference whose rates are its angle's (a trajectory) is followed as it is, its
    error dying away by the same law. Started at the reference (``state``'s shaped
    angle NaN). Stepped by the semi-implicit Euler rule over ``interval`` [s].
    """
    angle, velocity = state.shaped_angle, state.shaped_velocity
    if not math.isfinite(angle):
        angle, velocity = reference.angle, reference.velocity
    acceleration = (reference.acceleration + 2.0 * (reference.velocity - velocity) / shaping
                    + (reference.angle - angle) / (shaping * shaping))
    shaped = Reference(angle, velocity, acceleration, reference.stiffness)
    following = velocity + acceleration * interval
    return shaped, angle + following * interval, following


def control_step(controller: PositionController, state: FeedbackState, reference: Reference,
                 angle: float, velocity: float, interval: float) -> ControlStep:
    """The pressures for ``reference`` given the measured ``angle`` and ``velocity``.

    ``angle`` [rad] and ``velocity`` [rad/s] measured, ``interval`` [s] since the last
    step (the integral's step, > 0). The feed-forward's torque at the reference (or
    none, :attr:`PositionController.feed_forward`) plus the feedback's, solved at the
    reference's angle and stiffness; the integral held where that torque is out of
    reach and the error would drive it further.

    Raises
    ------
    ValueError
        For an interval that is not finite and > 0.
    """
    checked('interval', interval, 's')
    gains = controller.gains
    shaped_angle, shaped_velocity = math.nan, 0.0
    if controller.shaping > 0.0 and controller.feed_forward and all(
            math.isfinite(v) for v in reference[:3]):
        reference, shaped_angle, shaped_velocity = shaped_reference(
            controller.shaping, state, reference, interval)
    stiffness = (controller.stiffness if math.isnan(reference.stiffness)
                 else reference.stiffness)
    error = reference.angle - angle
    integral = state.integral
    feedback = 0.0
    if gains.enabled and math.isfinite(error) and math.isfinite(velocity):
        step = gains.integral_gain * error * interval
        integral += step
        weighted = gains.setpoint_weight * reference.angle - angle
        feedback = (gains.proportional_gain * weighted + integral
                    + gains.derivative_gain * (reference.velocity - velocity))
    else:
        step = 0.0
    command = _feed_forward(controller, reference, stiffness, feedback, angle)
    excess = command.requested_torque - command.torque
    saturated = math.isfinite(excess) and abs(excess) > 1e-9 * max(
        abs(command.requested_torque), 1.0)
    if saturated and step * excess > 0.0:
        # the torque is out of reach that way: integrating on would wind it up
        integral = state.integral
    setpoints = command.pressures
    if controller.valves is not None and controller.feed_forward:
        setpoints = regulator_setpoints(controller, reference, stiffness, feedback, angle,
                                        command)
    return ControlStep(command, feedback, FeedbackState(integral, saturated, shaped_angle,
                                                        shaped_velocity),
                       setpoints, reference)


#: The step [s] of the differences that give the pressures' and the outputs' rates.
_RATE_STEP = 1e-3


def regulator_setpoints(controller: PositionController, reference: Reference,
                        stiffness: float, feedback: float, measured: float,
                        command: JointCommand) -> tuple[float, float]:
    """The regulators' set-points [Pa] that bring the chambers the reference's pressures.

    The reference's point (``reference``, its rate and acceleration held over the next
    2 ms: theta + theta' h + theta'' h^2 / 2) is solved as the feed-forward solves it,
    with the feedback's torque ``feedback`` [N m] at ``stiffness`` [N m/rad], at h = 0,
    1 and 2 ms. Each chamber's pressure p(h) and its muscle's length l(h), by their
    differences their rates, give the air it needs (the chamber's balance,
    :func:`sfm_core.plant.feedforward.chamber_mass_flow`), which the regulator's
    output r feeds through its conductance
    (:func:`sfm_core.plant.feedforward.regulator_output_for`); the set-point u =
    r + tau r' is the regulator's first-order lag inverted, held to [0, supply]. Where a
    pressure is NaN (the command has none), the command's pressures.
    """
    tau = controller.valves.valve.time_constant
    supply = controller.valves.valve.supply_pressure
    h = _RATE_STEP
    points = [command] + [_feed_forward(controller, Reference(
        reference.angle + reference.velocity * t + 0.5 * reference.acceleration * t * t,
        reference.velocity + reference.acceleration * t, reference.acceleration,
        reference.stiffness), stiffness, feedback, measured) for t in (h, 2.0 * h)]
    setpoints = []
    for index, chamber in enumerate(controller._chambers):
        pressures = [point.pressures[index] for point in points]
        if not all(math.isfinite(p) for p in pressures):
            return command.pressures
        lengths = [controller.joint.lengths(point.angle)[index] for point in points]
        outputs = []
        for k in (0, 1):
            flow = chamber_mass_flow(chamber, pressures[k],
                                     (pressures[k + 1] - pressures[k]) / h, lengths[k],
                                     (lengths[k + 1] - lengths[k]) / h)
            outputs.append(regulator_output_for(chamber, flow, pressures[k])[0])
        if not all(math.isfinite(r) for r in outputs):
            return command.pressures
        setpoints.append(min(max(outputs[0] + tau * (outputs[1] - outputs[0]) / h, 0.0),
                             supply))
    return setpoints[0], setpoints[1]


def _feed_forward(controller: PositionController, reference: Reference, stiffness: float,
                  feedback: float, measured: float) -> JointCommand:
    """The command for the reference (or none) plus ``feedback`` [N m].

    Without the feed-forward, the feedback's torque is solved at the ``measured`` angle
    [rad] (an effort command): nothing of the model's reference is commanded.
    """
    joint = controller.joint
    if not controller.feed_forward:
        return effort_command(joint, measured, feedback, stiffness)
    lead = controller.lead
    angle = reference.angle + lead * reference.velocity + 0.5 * lead * lead * (
        reference.acceleration)
    return trajectory_command(joint, controller.dynamics, angle,
                              reference.velocity + lead * reference.acceleration,
                              reference.acceleration, stiffness, feedback)
