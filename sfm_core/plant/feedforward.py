"""Feed-forward for flow valves: the command that makes a muscle pull a force trajectory.

For a target pull F(t) at the lengths l(t) it moves through, the static model gives the
pressure p(t) (the inverse solve), and the chamber's balance (:mod:`sfm_core.plant.chamber`)
the mass flow that moves it so:

    q = ((V + V_d + n P dV/dp) dp/dt / n + P dV/dl dl/dt) n / (R T n_q),

with the plant's dead volume V_d and the flow's exponent n_q (charging's where q > 0,
discharging's else; n the volume's, all one n by default), which the flow valve's
model inverts into the opening o it needs (:func:`sfm_core.plant.valves.
flow_valve_command`): saturated at +-1 where the valve, fully open, gives less. A
valve with a spool (its opening lags the command, do/dt = (u - o) / tau_s) is commanded
u = o + tau_s do/dt, the lag's exact inverse, do/dt by second-order differences of o:
saturated where that leaves [-1, 1]. A supply tube (``tube_length`` > 0) is taken
quasi-statically: its volume V_t at the chamber's pressure, isothermal, asks the valve
for V_t dp/dt / (R T) more, the valve's flow at the chamber's pressure. What it leaves
out: the tube's line, its friction's loss and its inertance (the valve sees the tube's
pressure, which leads the chamber's while it fills, and the line delays and rings:
no time shift compensates it here); at a sample where the opening changes side (the
flow turns), do/dt spans a kink.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from .chamber import AIR_GAS_CONSTANT, muscle_point
from .system import GRAVITY, FlowValve, HangingMass, Isometric, JointLoad, Plant
from ..results import Status
from ..solve import solve_pressure
from .valves import FlowCommand, flow_valve_command, mass_flow


class FeedForward(NamedTuple):
    """A flow valve's feed-forward along a trajectory, one entry per sample; SI units.

    Attributes
    ----------
    time : ndarray [s]
    force : ndarray [N]
        The target pull.
    length, length_rate : ndarray [m], [m/s]
        The lengths it moves through.
    pressure, pressure_rate : ndarray [Pa], [Pa/s]
        The gauge pressure that pulls the target there, and its rate.
    mass_flow : ndarray [kg/s]
        The valve's: into the chamber, and into its tube where it has one.
    command : ndarray [1]
        The valve's u in [-1, 1] (NaN where no pressure pulls the target).
    saturated : ndarray of bool
        Where the valve, fully open, gives less than the flow asked for (or its spool
        cannot open as fast as it is asked to).
    status : ndarray of int8
        The inverse solve's :class:`Status` (UNREACHABLE where no pressure gives it).
    opening : ndarray [1] or None
        The spool's opening the flow needs, in [-1, 1], where the valve has a spool
        (``command`` then leads it); None where it has none (the opening is the command).
    """

    time: np.ndarray
    force: np.ndarray
    length: np.ndarray
    length_rate: np.ndarray
    pressure: np.ndarray
    pressure_rate: np.ndarray
    mass_flow: np.ndarray
    command: np.ndarray
    saturated: np.ndarray
    status: np.ndarray
    opening: np.ndarray | None = None

    def initial_state(self, plant: Plant) -> np.ndarray:
        """The plant's state at the trajectory's start (its pressure, length and rate).

        A spool starts at the opening the trajectory's start needs.
        """
        openings = [self.opening[0]] if plant.spooled and self.opening is not None else None
        return plant.state([self.pressure[0]], self.length[0], self.length_rate[0],
                           openings)


def _trajectory(time, name: str, values) -> tuple[np.ndarray, np.ndarray]:
    """``time`` and the trajectory ``values`` of ``name`` as float arrays, checked.

    Raises
    ------
    ValueError
        For fewer than three times, times that do not increase, or values of another
        length.
    """
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if time.ndim != 1 or len(time) < 3 or not np.all(np.diff(time) > 0.0):
        raise ValueError('time: expected at least three increasing samples')
    if values.shape != time.shape:
        raise ValueError(f'{name}: expected {len(time)} samples, got {values.shape}')
    return time, values


def chamber_mass_flow(plant: Plant, pressure: float, pressure_rate: float, length: float,
                      length_rate: float = 0.0) -> float:
    """The mass flow [kg/s] into the plant's one chamber that moves it so.

    At the gauge ``pressure`` [Pa] rising at ``pressure_rate`` [Pa/s], the muscle at
    ``length`` [m] moving at ``length_rate`` [m/s]: q from the chamber's balance with
    the plant's dead volume, its tube's volume (the module's docstring: the tube's line
    left out) and the flow's own exponent. NaN where the state has no volume.
    """
    gas = AIR_GAS_CONSTANT * plant.temperature
    n, ambient = plant.exponent, plant.ambient
    tube = 0.25 * math.pi * plant.tube_bore ** 2 * plant.tube_length if plant.tubed else 0.0
    point = muscle_point(plant.muscle, pressure, length)
    absolute = pressure + ambient
    capacity = point.volume + plant.dead_volume + n * absolute * point.volume_per_pressure
    flow = (capacity * pressure_rate / n
            + absolute * point.volume_per_length * length_rate) / gas
    # the flow's own exponent, charging's or discharging's by its way (a factor exactly
    # 1 where it is the volume's n)
    charging, discharging = plant.flow_exponents
    flow *= n / (charging if flow > 0.0 else discharging)
    # the tube's air at the chamber's pressure, isothermal (its line left out)
    return flow + tube * pressure_rate / gas


def valve_command_at(plant: Plant, pressure: float, pressure_rate: float, length: float,
                     length_rate: float = 0.0) -> tuple[float, FlowCommand]:
    """The mass flow [kg/s] and the flow valve's opening that move the chamber so.

    At the gauge ``pressure`` [Pa] rising at ``pressure_rate`` [Pa/s], the muscle at
    ``length`` [m] moving at ``length_rate`` [m/s]: q from the chamber's balance
    (:func:`chamber_mass_flow`), the opening from the plant's :class:`FlowValve`
    (saturated at +-1; the command itself where it has no spool). NaN where the state
    has no volume.
    """
    flow = chamber_mass_flow(plant, pressure, pressure_rate, length, length_rate)
    ambient, valve = plant.ambient, plant.valve
    return flow, flow_valve_command(valve.conductance, flow, valve.supply_pressure + ambient,
                                    pressure + ambient, ambient, plant.temperature)


#: Bisections of the regulator's output that gives a flow: 2^-48 of the supply's span.
_OUTPUT_BISECTIONS = 48


def regulator_output_for(plant: Plant, flow: float, pressure: float) -> tuple[float, bool]:
    """The regulator's output [Pa, gauge] that feeds ``flow`` [kg/s] into the chamber.

    The inverse of the regulator's own flow (:class:`sfm_core.plant.Regulator`: its
    output feeds the chamber at the gauge ``pressure`` [Pa] through its conductance, a
    chamber above it vents back through it), by bisection of the output in
    [0, supply_pressure], on which the flow rises. Returns ``(output, saturated)``:
    where even the supply (or the atmosphere) gives less than ``flow``, the supply's
    pressure (or 0 Pa) and True. NaN for a flow or pressure that is not finite.

    Raises
    ------
    ValueError
        For a plant whose valve is not a regulator.
    """
    valve = plant.valve
    if not plant.regulated:
        raise ValueError('plant: expected a Regulator')
    if not (math.isfinite(flow) and math.isfinite(pressure)):
        return math.nan, False
    ambient, temperature = plant.ambient, plant.temperature
    chamber = pressure + ambient

    def delivered(output: float) -> float:
        upstream = output + ambient
        if upstream >= chamber:
            return mass_flow(valve.conductance, upstream, chamber, temperature)
        return -mass_flow(valve.conductance, chamber, upstream, temperature)
    low, high = 0.0, valve.supply_pressure
    if flow >= delivered(high):
        return high, flow > delivered(high)
    if flow <= delivered(low):
        return low, flow < delivered(low)
    for _ in range(_OUTPUT_BISECTIONS):
        middle = 0.5 * (low + high)
        if delivered(middle) < flow:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high), False


def spool_commands(valve: FlowValve, time: np.ndarray, opening: np.ndarray,
                   saturated: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The commands that open ``valve``'s spool through ``opening`` [1] over ``time`` [s].

    u = o + tau_s do/dt, the first-order lag's inverse (do/dt by second-order
    differences), held to [-1, 1]; ``saturated`` also where it is held. Returns
    ``(command, saturated, opening)``; the opening itself (and None) for a valve
    without a spool.
    """
    tau = valve.spool_time_constant
    if tau == 0.0:
        return opening, saturated, None
    known = np.isfinite(opening)
    command = np.full(opening.shape, math.nan)
    rate = np.gradient(np.where(known, opening, 0.0), time, edge_order=2)
    command[known] = opening[known] + tau * rate[known]
    held = known & (np.abs(np.where(known, command, 0.0)) > 1.0)
    command[held] = np.sign(command[held])
    return command, saturated | held, opening


def load_lengths(load: HangingMass, time: np.ndarray, force: np.ndarray,
                 initial_length: float | None = None):
    """The lengths [m] and rates [m/s] a hanging mass moves through under a pull F(t).

    M l'' = M g - F - c l' - k (l - spring_length), from rest at ``initial_length``
    (where the load balances F(0) by default: its spring, or nothing to hold it).

    Raises
    ------
    ValueError
        Where the load has no spring and no initial length is given (a mass at rest
        under a pull other than its weight has no length of rest).
    """
    from scipy.integrate import solve_ivp
    if initial_length is None:
        if load.spring_stiffness == 0.0:
            raise ValueError('initial_length: a load without a spring has no length of '
                             'rest under a pull other than its weight; give one')
        initial_length = load.spring_length + (load.mass * GRAVITY - force[0]) / (
            load.spring_stiffness)

    def rates(t, y):
        pull = np.interp(t, time, force)
        return [y[1], GRAVITY - (pull + load.damping * y[1] + load.spring_stiffness * (
            y[0] - load.spring_length)) / load.mass]
    motion = solve_ivp(rates, (time[0], time[-1]), [initial_length, 0.0], t_eval=time,
                       rtol=1e-11, atol=[1e-13, 1e-11], method='DOP853',
                       max_step=float(np.min(np.diff(time))))
    return motion.y[0], motion.y[1]


def flow_feedforward(plant: Plant, time: Sequence[float], force: Sequence[float],
                     length: Sequence[float] | None = None,
                     max_pressure: float | None = None) -> FeedForward:
    """The flow valve's command for a target pull F(t) [N] of the plant's muscle.

    Parameters
    ----------
    plant : Plant
        One muscle with a :class:`FlowValve`: isometric, or a hanging mass (whose
        lengths :func:`load_lengths` gives, from the load at rest under F(0)).
    time : sequence of float [s]
        Increasing.
    force : sequence of float [N]
        The target pull at each time, >= 0.
    length : sequence of float [m], optional
        The lengths it moves through, where neither load says.
    max_pressure : float [Pa], optional
        The bound of the inverse solve (the supply's pressure by default).

    Raises
    ------
    ValueError
        For a plant that is not one muscle with a flow valve, times that do not
        increase, or arrays of other lengths.
    """
    if not isinstance(plant.valve, FlowValve) or plant.chambers != 1:
        raise ValueError('plant: expected one muscle with a FlowValve')
    time, force = _trajectory(time, 'force', force)
    if length is not None:
        lengths = np.broadcast_to(np.asarray(length, dtype=float), time.shape).copy()
        length_rate = np.gradient(lengths, time, edge_order=2)
    elif isinstance(plant.load, Isometric):
        lengths, length_rate = np.full(time.shape, plant.load.length), np.zeros(time.shape)
    elif isinstance(plant.load, HangingMass):
        lengths, length_rate = load_lengths(plant.load, time, force)
    else:
        raise ValueError('length: expected the lengths for this load')
    valve = plant.valve
    bound = valve.supply_pressure if max_pressure is None else max_pressure
    record = solve_pressure(plant.muscle, force, lengths, bound)
    pressure = np.asarray(record.pressure, dtype=float)
    pressure_rate = np.gradient(pressure, time, edge_order=2)
    count = len(time)
    flow, command = np.full(count, math.nan), np.full(count, math.nan)
    saturated = np.zeros(count, dtype=bool)
    for i in range(count):
        if math.isfinite(pressure_rate[i]):
            flow[i], (command[i], saturated[i]) = valve_command_at(
                plant, float(pressure[i]), float(pressure_rate[i]), float(lengths[i]),
                float(length_rate[i]))
    command, saturated, opening = spool_commands(valve, time, command, saturated)
    status = np.asarray(record.status, dtype=np.int8)
    status = np.where(np.isfinite(command) | (status != Status.OK), status,
                      np.int8(Status.UNREACHABLE)).astype(np.int8)
    return FeedForward(time, force, lengths, length_rate, pressure, pressure_rate, flow,
                       command, saturated, status, opening)


class JointFeedForward(NamedTuple):
    """A joint's flow valve feed-forward: the target, and each muscle's feed-forward.

    Attributes
    ----------
    time, angle, torque, stiffness : ndarray [s], [rad], [N m], [N m/rad]
        The target: the angle it moves through, the muscles' torque and the stiffness.
    flexor, extensor : FeedForward
        Each muscle's pressure, mass flow and valve command (``force`` its pull).
    status : ndarray of int8
        The joint inverse's :class:`Status` (UNREACHABLE where no pressures give it).
    """

    time: np.ndarray
    angle: np.ndarray
    torque: np.ndarray
    stiffness: np.ndarray
    flexor: FeedForward
    extensor: FeedForward
    status: np.ndarray

    def initial_state(self, plant: Plant) -> np.ndarray:
        """The joint plant's state at the trajectory's start."""
        rate = float(np.gradient(self.angle, self.time, edge_order=2)[0])
        openings = None
        if plant.spooled and self.flexor.opening is not None:
            openings = [self.flexor.opening[0], self.extensor.opening[0]]
        return plant.state([self.flexor.pressure[0], self.extensor.pressure[0]],
                           float(self.angle[0]), rate, openings)


def joint_torque(load: JointLoad, time: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """The muscles' torque [N m] that moves the joint load through ``angle`` [rad] in time.

    I theta'' + c theta' - tau_load(theta), the load's own equation, with the rates by
    second order differences.
    """
    rate = np.gradient(angle, time, edge_order=2)
    return (load.inertia * np.gradient(rate, time, edge_order=2) + load.damping * rate
            - load.load_torque - load.gravity_torque * np.sin(angle + load.load_offset))


def joint_flow_feedforward(plant: Plant, time: Sequence[float], angle: Sequence[float],
                           stiffness: Sequence[float], torque: Sequence[float] | None = None
                           ) -> JointFeedForward:
    """Both flow valves' commands that move a joint through ``angle`` [rad] over ``time``.

    At the joint ``stiffness`` [N m/rad] (NaN: the least co-contraction) and the muscles'
    ``torque`` [N m] (by default :func:`joint_torque`: what the load's inertia, damping
    and torque ask). The joint inverse (:func:`sfm_core.joint.joint_inverse`) gives the
    two pressures at each sample; each muscle's flow and command follow as
    :func:`valve_command_at` gives them, at its length and length's rate.

    Raises
    ------
    ValueError
        For a plant that is not a joint on flow valves, or arrays of other lengths.
    """
    from ..joint import joint_inverse
    if not isinstance(plant.valve, FlowValve) or not isinstance(plant.load, JointLoad):
        raise ValueError('plant: expected a JointLoad with a FlowValve')
    time, angle = _trajectory(time, 'angle', angle)
    stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), time.shape)
    joint = plant.load.joint
    torque = (joint_torque(plant.load, time, angle) if torque is None
              else np.broadcast_to(np.asarray(torque, dtype=float), time.shape))
    state = joint_inverse(joint, angle, torque, stiffness)
    lengths = joint.lengths(angle)
    muscles = []
    for muscle, pressure, length, record in zip(
            (joint.flexor, joint.extensor), (state.flexor_pressure, state.extensor_pressure),
            lengths, (state.flexor, state.extensor)):
        single = Plant(plant.valve, Isometric(muscle.initial_length), muscle,
                       plant.temperature, plant.exponent, plant.ambient, plant.dead_volume,
                       plant.charging_exponent, plant.discharging_exponent,
                       plant.tube_length, plant.tube_bore)
        pressure = np.asarray(pressure, dtype=float)
        length = np.asarray(length, dtype=float)
        pressure_rate = np.gradient(pressure, time, edge_order=2)
        length_rate = np.gradient(length, time, edge_order=2)
        flow, command = np.full(len(time), math.nan), np.full(len(time), math.nan)
        saturated = np.zeros(len(time), dtype=bool)
        for i in range(len(time)):
            if math.isfinite(pressure_rate[i]):
                flow[i], (command[i], saturated[i]) = valve_command_at(
                    single, float(pressure[i]), float(pressure_rate[i]), float(length[i]),
                    float(length_rate[i]))
        command, saturated, opening = spool_commands(plant.valve, time, command, saturated)
        muscles.append(FeedForward(time, np.asarray(record.force, dtype=float), length,
                                   length_rate, pressure, pressure_rate, flow, command,
                                   saturated, np.asarray(state.status, dtype=np.int8),
                                   opening))
    return JointFeedForward(time, angle, np.asarray(torque, dtype=float),
                            np.asarray(stiffness, dtype=float), *muscles,
                            np.asarray(state.status, dtype=np.int8))
