"""The plant: valves, chambers and a load in time, on the exact static model.

A :class:`Plant` is one muscle (or a joint's two) with its valve and its load. Its state
is a vector of

    pressure  p_i   the chambers' gauge pressures [Pa]
    regulated r_i   the regulators' output pressures, gauge [Pa] (regulators only)
    opening   o_i   a flow valve's spool openings [1] (a spool only: FlowValve's
                    spool_time_constant > 0)
    position  x     the muscle's length [m], or the joint's angle [rad]
    velocity  v     dx/dt [m/s] or [rad/s]
    drawn     a_i   the air each chamber has drawn from the supply [kg]
    air       m_i   each chamber's air mass [kg] (where the flow has exponents of its
                    own: charging_exponent or discharging_exponent given)
    tube      P_t_i each supply tube's gauge pressure [Pa] (a tube only: tube_length > 0)
    line      w_i   the mass flow [kg/s] from each tube into its chamber (a tube only)

and its rates follow from the static model at each instant (:func:`sfm_core.plant.chamber.
muscle_point`): the valve's ISO 6358-1 flow fills the chamber, the pressure's rate is
:func:`sfm_core.plant.chamber.pressure_rate`'s polytropic balance, the muscle's pull moves the
load. Both integrators of :mod:`sfm_core.plant.simulation` take these rates: ``method='Radau'``
(scipy's stiff solver, for offline runs) and ``method='fixed'`` (the classical
Runge-Kutta scheme at a fixed step, as the plant node steps it). The rates and the
Runge-Kutta steps are computed on floats by :mod:`sfm_core.plant.kernel` (compiled by
mypyc), from this record flattened once (:class:`sfm_core.plant.kernel.PlantSpec`); this
module validates the plant, holds the commands to the valve's range and says why a
state left the model.

Stiffness. A stretched muscle's straight tube pulls through its fibres, dF/dl = N Ef Af
/ l0 (1.7e6 N/m for the prototype): a 2 kg load rings at 150 Hz on it, and a chamber
near its supply pressure responds in milliseconds. Radau is implicit and is given the
rates' Jacobian from the model's own slopes (dF/dl, dF/dp, dV/dp, dV/dl and the
valve's flow slope), so it takes the steps the motion needs, not the ones stability
would force. The fixed-step scheme is explicit: its step must resolve the fastest of
these (:meth:`Plant.step_limit` says the largest step: 0.72 ms for the prototype
holding 2 kg at 0 Pa, where its small chamber fills fast, 16 ms at 1 bar; 0.48 ms for
50 g). :class:`sfm_core.plant.simulation.FixedStepper` splits each output interval into as
many steps as keep it within that bound.

Assumptions (beyond the paper's): the air's temperature is the plant's, in the chamber
and at the valve (the polytropic law stands for the heat exchanged); a slack muscle's
volume is the bridge of :mod:`sfm_core.plant.chamber`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Sequence, Union

import numpy as np

from .chamber import (AIR_GAS_CONSTANT, AMBIENT_PRESSURE, DEFAULT_EXPONENT, ROOM_TEMPERATURE,
                      MusclePoint)
from ..joint import JointParameters
from ..params import MuscleParameters
from .kernel import (PlantSpec, branch_code, chamber_point, flow_regime, plant_rates,
                     line_loss, line_loss_slope, polytropic_rate, rk4_branch_steps,
                     rk4_steps, valve_flow)
from ..results import STATUS_OF_CODE, Status
from .valves import Conductance, conductance

#: Standard gravity [m/s^2].
GRAVITY = 9.80665
#: The error a simulated second [m/s or rad/s] within which the fixed-step scheme's
#: accurate step follows the load's oscillation (:meth:`Plant.step_limits`).
OSCILLATION_TOLERANCE = 1e-6


def checked(name: str, value: float, unit: str, low: float = 0.0, strict: bool = True,
            high: float = math.inf) -> float:
    """``value`` as a float, or ValueError naming it, its value and its range."""
    ok = math.isfinite(value) and (value > low if strict else value >= low) and value <= high
    if not ok:
        bound = f'> {low:g}' if strict else f'>= {low:g}'
        if high < math.inf:
            bound += f' and <= {high:g}'
        raise ValueError(f'{name} = {value!r} {unit}: expected a finite number {bound}')
    return float(value)


def air_viscosity(temperature: float) -> float:
    """The air's dynamic viscosity mu [Pa s] at ``temperature`` [K], by Sutherland's law.

    mu = 1.716e-5 (T / 273.15)^1.5 (273.15 + 110.4) / (T + 110.4): 1.81e-5 Pa s at
    293.15 K.
    """
    return 1.716e-5 * (temperature / 273.15) ** 1.5 * (273.15 + 110.4) / (temperature + 110.4)


# -- valves -------------------------------------------------------------------------

@dataclass(frozen=True)
class FlowValve:
    """A proportional flow valve (5/3 or 3/3): supply to chamber, or chamber to exhaust.

    Its command u in [-1, 1] opens the conductance to |u| C towards the supply (u > 0)
    or the exhaust at the ambient pressure (u < 0); :func:`sfm_core.plant.valves.
    flow_valve_mass_flow`.

    Parameters
    ----------
    conductance : Conductance
        C, b, m of the fully open valve (ISO 6358-1).
    supply_pressure : float [Pa]
        The supply's gauge pressure, > 0.
    spool_time_constant : float [s]
        tau_s >= 0 of the spool: its opening o follows the command with a first-order
        lag, do/dt = (u - o) / tau_s, and the valve passes |o| C where it would pass
        |u| C (a proportional valve's spool takes milliseconds to move). 0, the default,
        is no spool: the valve opens as it is told, and the plant has no opening state.
    """

    conductance: Conductance
    supply_pressure: float = 6.0e5
    spool_time_constant: float = 0.0

    def __post_init__(self):
        checked('supply_pressure', self.supply_pressure, 'Pa')
        checked('spool_time_constant', self.spool_time_constant, 's', strict=False,
                high=100.0)
        conductance(*self.conductance)

    def command_range(self) -> tuple[float, float]:
        """The commands it takes: u in [-1, 1]."""
        return -1.0, 1.0


@dataclass(frozen=True)
class Regulator:
    """A relieving pressure regulator: its output follows a set-point with a first-order lag.

    Its output pressure r follows the set-point (gauge, held within [0, supply]) with
    the time constant tau, dr/dt = (set-point - r) / tau, and feeds the chamber through
    its own conductance; where the chamber is the higher, air flows back and is relieved
    to the atmosphere.

    Parameters
    ----------
    conductance : Conductance
        C, b, m between the regulator's output and the chamber (ISO 6358-1).
    time_constant : float [s]
        tau, > 0.
    supply_pressure : float [Pa]
        The supply's gauge pressure, > 0: the highest set-point it follows.
    """

    conductance: Conductance
    time_constant: float = 0.02
    supply_pressure: float = 6.0e5

    def __post_init__(self):
        checked('time_constant', self.time_constant, 's')
        checked('supply_pressure', self.supply_pressure, 'Pa')
        conductance(*self.conductance)

    def command_range(self) -> tuple[float, float]:
        """The set-points it follows [Pa]: [0, supply_pressure]."""
        return 0.0, self.supply_pressure


Valve = Union[FlowValve, Regulator]


# -- loads --------------------------------------------------------------------------

@dataclass(frozen=True)
class Isometric:
    """The muscle held at a fixed ``length`` [m] (> 0)."""

    length: float

    def __post_init__(self):
        checked('length', self.length, 'm')


@dataclass(frozen=True)
class HangingMass:
    """A mass on the muscle's free end under gravity, with an optional spring and damper.

    The muscle hangs from a fixed point; the mass pulls it longer, its pull lifts the
    mass: M l'' = M g - F - c l' - k (l - spring_length).

    Parameters
    ----------
    mass : float [kg]
        M, > 0.
    damping : float [N s/m]
        c, >= 0.
    spring_stiffness : float [N/m]
        k, >= 0: a spring beside the muscle that shortens it where l > spring_length.
    spring_length : float [m]
        The length at which the spring is relaxed, >= 0.
    """

    mass: float
    damping: float = 0.0
    spring_stiffness: float = 0.0
    spring_length: float = 0.0

    def __post_init__(self):
        checked('mass', self.mass, 'kg')
        checked('damping', self.damping, 'N s/m', strict=False)
        checked('spring_stiffness', self.spring_stiffness, 'N/m', strict=False)
        checked('spring_length', self.spring_length, 'm', strict=False)

    def load_force(self, length: float) -> float:
        """The force the load pulls the muscle with at rest at ``length`` [N]."""
        return self.mass * GRAVITY - self.spring_stiffness * (length - self.spring_length)


@dataclass(frozen=True)
class JointLoad:
    """The antagonistic joint as a load: an inertia with damping and a load torque.

    I theta'' = r (F1 - F2) - c theta' + tau_load (positive in flexion, as the joint's
    torque), tau_load = load_torque + m g d sin(theta + offset): a constant torque, and
    a mass ``load_mass`` whose centre is ``load_arm`` from the axis, under gravity (it
    pulls nothing at theta = -offset; offset pi / 2 is an arm level at theta = 0).

    Parameters
    ----------
    joint : JointParameters
    inertia : float [kg m^2]
        I, > 0.
    damping : float [N m s/rad]
        c, >= 0.
    load_torque : float [N m]
        The constant part of tau_load, finite.
    load_mass : float [kg]
        m, >= 0.
    load_arm : float [m]
        d, >= 0.
    load_offset : float [rad]
        offset, finite.
    """

    joint: JointParameters
    inertia: float
    damping: float = 0.0
    load_torque: float = 0.0
    load_mass: float = 0.0
    load_arm: float = 0.0
    load_offset: float = 0.0

    def __post_init__(self):
        if not isinstance(self.joint, JointParameters):
            raise ValueError('joint: expected JointParameters')
        checked('inertia', self.inertia, 'kg m^2')
        checked('damping', self.damping, 'N m s/rad', strict=False)
        checked('load_torque', self.load_torque, 'N m', low=-math.inf)
        checked('load_mass', self.load_mass, 'kg', strict=False)
        checked('load_arm', self.load_arm, 'm', strict=False)
        checked('load_offset', self.load_offset, 'rad', low=-math.inf)

    @property
    def gravity_torque(self) -> float:
        """The most the mass's weight turns the joint with, m g d [N m]."""
        return self.load_mass * GRAVITY * self.load_arm

    def torque(self, angle: float) -> float:
        """tau_load [N m] at ``angle`` [rad]."""
        return self.load_torque + self.gravity_torque * math.sin(angle + self.load_offset)


Load = Union[Isometric, HangingMass, JointLoad]


class LeftModel(ArithmeticError):
    """The state left the model: a muscle with no equilibrium, or fibres past their limit."""

    def __init__(self, status: Status, chamber: int):
        super().__init__(f'chamber {chamber}: {status.label} ({status.meaning})')
        self.status = status
        self.chamber = chamber


class Rates(NamedTuple):
    """The plant's rates at a state, and what it is doing there."""

    rates: np.ndarray                  # dy/dt
    points: tuple                      # the chambers' MusclePoint
    lengths: tuple                     # the muscles' lengths [m]
    mass_flows: tuple                  # into each chamber [kg/s]
    commands: tuple                    # the commands held to the valve's range


# -- the plant ----------------------------------------------------------------------

@dataclass(frozen=True)
class Plant:
    """A muscle (or a joint's pair) with its valve and its load; SI units throughout.

    Parameters
    ----------
    valve : FlowValve or Regulator
        One of each per chamber, alike.
    load : Isometric, HangingMass or JointLoad
    muscle : MuscleParameters
        The muscle, for an isometric or a hanging-mass load (a joint brings its own two).
    temperature : float [K]
        The air's, > 0.
    exponent : float [1]
        The polytropic n in [1, 1.4] (:data:`sfm_core.plant.chamber.DEFAULT_EXPONENT`):
        of the flow and of the volume's change, or of the volume's change alone where
        the flow has exponents of its own.
    ambient : float [Pa]
        The atmosphere's absolute pressure, > 0 (the exhaust's, and what gauge is from).
    dead_volume : float [m^3]
        V_d >= 0, each chamber's: the fittings and end caps between the valve and the
        muscle, rigid and at the chamber's pressure. It holds air (m = P (V + V_d) /
        (R T)) and slows the pressure's rate, and pulls nothing. 0, the default, is the
        muscle's own volume alone.
    charging_exponent, discharging_exponent : float [1] or None
        The flow's own exponents in [1, 1.4], into the chamber (q > 0) and out of it
        (Richer and Hurmuzlu's coefficients, about 1.4 and 1.0 against the volume's
        1.2): dp/dt = (n_q R T q - n P dV/dl dl/dt) / (V + V_d + n P dV/dp). With either
        given, P (V + V_d) / (R T) is not the air mass, which becomes a state of its own,
        dm/dt = q (from P (V + V_d) / (R T) at the start: the air at the plant's
        temperature). None, the default, is ``exponent``'s, and no air-mass state.
    tube_length : float [m]
        L in [0, 100] of each chamber's supply tube from its valve: a lumped line
        (:mod:`sfm_core.plant.kernel`), the tube's volume pi d^2 L / 4 a chamber of its
        own, isothermal at its own pressure, which the valve fills, and the tube's air
        flowing on into the muscle by its inertance (A / L) against Hagen-Poiseuille's
        and Blasius's friction. Its pressure and that flow are states. 0, the default,
        is no tube: the valve at the muscle.
    tube_bore : float [m]
        d in (0, 0.05] of the tube (4 mm, the default, a common pneumatic tube's);
        read where ``tube_length`` > 0.

    Raises
    ------
    ValueError
        For a value out of its range (the message names it), a joint load with a muscle
        given, or another load without one.
    """

    valve: Valve
    load: Load
    muscle: MuscleParameters | None = None
    temperature: float = ROOM_TEMPERATURE
    exponent: float = DEFAULT_EXPONENT
    ambient: float = AMBIENT_PRESSURE
    dead_volume: float = 0.0
    charging_exponent: float | None = None
    discharging_exponent: float | None = None
    tube_length: float = 0.0
    tube_bore: float = 4e-3
    muscles: tuple = field(init=False, repr=False, compare=False)
    _layout: tuple = field(init=False, repr=False, compare=False)
    _command_range: tuple = field(init=False, repr=False, compare=False)
    _spec: PlantSpec = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.valve, (FlowValve, Regulator)):
            raise ValueError('valve: expected a FlowValve or a Regulator')
        if isinstance(self.load, JointLoad):
            if self.muscle is not None:
                raise ValueError('muscle: a joint load brings its own two muscles')
            muscles = (self.load.joint.flexor, self.load.joint.extensor)
        elif isinstance(self.load, (Isometric, HangingMass)):
            if not isinstance(self.muscle, MuscleParameters):
                raise ValueError('muscle: expected MuscleParameters for this load')
            muscles = (self.muscle,)
        else:
            raise ValueError('load: expected Isometric, HangingMass or JointLoad')
        checked('temperature', self.temperature, 'K')
        checked('exponent', self.exponent, '', low=1.0, strict=False, high=1.4)
        checked('ambient', self.ambient, 'Pa')
        checked('dead_volume', self.dead_volume, 'm^3', strict=False, high=1.0)
        for name in ('charging_exponent', 'discharging_exponent'):
            if getattr(self, name) is not None:
                checked(name, getattr(self, name), '', low=1.0, strict=False, high=1.4)
        checked('tube_length', self.tube_length, 'm', strict=False, high=100.0)
        checked('tube_bore', self.tube_bore, 'm', high=0.05)
        object.__setattr__(self, 'muscles', muscles)
        object.__setattr__(self, '_command_range', self.valve.command_range())
        object.__setattr__(self, '_spec', self._flattened())
        object.__setattr__(self, '_layout', self._slices())

    def _flattened(self) -> PlantSpec:
        """This plant as the compiled rates take it (:class:`sfm_core.plant.kernel.PlantSpec`)."""
        load, valve = self.load, self.valve
        if isinstance(load, JointLoad):
            joint = load.joint
            geometry = ((joint.flexor_length, joint.extensor_length),
                        (-joint.pulley_radius, joint.pulley_radius))
            motion = (True, load.inertia, load.damping, 0.0, 0.0, load.load_torque)
            gravity = (load.gravity_torque, load.load_offset)
        elif isinstance(load, HangingMass):
            geometry = ((0.0,), (1.0,))
            motion = (True, load.mass, load.damping, load.spring_stiffness,
                      load.spring_length, load.mass * GRAVITY)
        else:
            geometry = ((0.0,), (1.0,))
            motion = (False, 1.0, 0.0, 0.0, 0.0, 0.0)
        time_constant = valve.time_constant if self.regulated else math.nan
        spool = 0.0 if self.regulated else valve.spool_time_constant
        if not isinstance(load, JointLoad):
            gravity = (0.0, 0.0)
        return PlantSpec(tuple(m.constants for m in self.muscles), *geometry, *motion,
                         self.regulated, *valve.conductance,
                         valve.supply_pressure + self.ambient, time_constant, self.ambient,
                         self.temperature, self.exponent, *gravity, self.dead_volume, spool,
                         self.charging_exponent or 0.0, self.discharging_exponent or 0.0,
                         self.tube_length, self.tube_bore, air_viscosity(self.temperature))

    # -- the state vector's layout ----------------------------------------------------
    @property
    def chambers(self) -> int:
        """How many chambers the plant has: 1, or 2 for a joint."""
        return len(self.muscles)

    @property
    def regulated(self) -> bool:
        """Whether the valve is a regulator (whose output pressures are states)."""
        return isinstance(self.valve, Regulator)

    @property
    def spooled(self) -> bool:
        """Whether the valve is a flow valve with a spool (whose openings are states)."""
        return self._spec.spooled

    @property
    def stiffness_follows_commands(self) -> bool:
        """Whether the step limits at a state depend on the commands held there.

        A flow valve without a spool opens to |u| C as it is told: its command scales
        the slope of the flow the chamber fills through, and with it the chamber's
        stiffness (at a chamber within the laminar band of its supply, u = 1 steps 20
        times stiffer than u = 0.05). A regulator's set-point and a spool's command
        enter only their own lag's rate, linearly: the Jacobian is the same for every
        command.
        """
        return not (self.regulated or self.spooled)

    @property
    def tracks_air(self) -> bool:
        """Whether the chambers' air masses are states (the flow's exponents given)."""
        return self._spec.tracks_air

    @property
    def flow_exponents(self) -> tuple[float, float]:
        """The flow's exponents, charging and discharging (``exponent`` where not given)."""
        return self._spec.charging, self._spec.discharging

    @property
    def air_slice(self) -> slice:
        """Where the chambers' air masses [kg] lie in the state (empty where not tracked)."""
        return slice(self._spec.air_index, self._spec.tube_index)

    @property
    def tubed(self) -> bool:
        """Whether each chamber has a supply tube (whose pressures and flows are states)."""
        return self._spec.tubed

    @property
    def tube_slice(self) -> slice:
        """Where the tubes' gauge pressures [Pa] lie in the state (empty without tubes)."""
        start = self._spec.tube_index
        return slice(start, start + (self.chambers if self.tubed else 0))

    @property
    def line_slice(self) -> slice:
        """Where the tubes' mass flows [kg/s] into the chambers lie (empty without tubes)."""
        return slice(self.tube_slice.stop, self._spec.size)

    def _slices(self):
        """The state's parts as the compiled rates lay them out (:class:`PlantSpec`)."""
        k, x = self.chambers, self._spec.position_index
        return slice(0, k), slice(k, x), x, x + 1, slice(x + 2, self._spec.air_index)

    @property
    def size(self) -> int:
        """The state vector's length."""
        return self._spec.size

    def position(self, y: np.ndarray) -> float:
        """The load's position in the state ``y``: the length [m] or the angle [rad]."""
        return float(y[self._layout[2]])

    def velocity(self, y: np.ndarray) -> float:
        """The load's rate in the state ``y``: [m/s] or [rad/s]."""
        return float(y[self._layout[3]])

    def lengths(self, position: float) -> tuple[tuple, tuple]:
        """The muscles' lengths [m] at ``position`` and their slopes dl_i/dx."""
        spec = self._spec
        return (tuple(offset + slope * position
                      for offset, slope in zip(spec.offsets, spec.slopes)), spec.slopes)

    def state(self, pressures: Sequence[float], position: float | None = None,
              velocity: float = 0.0, openings: Sequence[float] | None = None) -> np.ndarray:
        """A state vector: gauge ``pressures`` [Pa] (one per chamber), at ``position``.

        The regulators' outputs start at the chambers' pressures, a spool's opening at
        ``openings`` (closed, 0, by default), the air drawn at 0, a tracked air mass at
        P (V + V_d) / (R T) (NaN beyond the model), a supply tube at its chamber's
        pressure with no flow. ``position`` is the isometric length where the load fixes
        it, else required.
        """
        pressures = [float(p) for p in np.atleast_1d(pressures)]
        if len(pressures) != self.chambers:
            raise ValueError(f'pressures: expected {self.chambers} values, got {pressures}')
        if isinstance(self.load, Isometric):
            position = self.load.length
        if position is None or not math.isfinite(position):
            raise ValueError(f'position = {position!r}: expected a finite length or angle')
        regulated = pressures if self.regulated else []
        if self.spooled:
            regulated = ([0.0] * self.chambers if openings is None
                         else [float(o) for o in np.atleast_1d(openings)])
            if len(regulated) != self.chambers:
                raise ValueError(f'openings: expected {self.chambers} values, got '
                                 f'{regulated}')
        air = []
        if self.tracks_air:
            # the air at the start: at the plant's temperature, P (V + V_d) / (R T)
            lengths = self.lengths(float(position))[0]
            air = [(p + self.ambient) * (chamber_point(m.constants, p, length, math.nan)[4]
                                         + self.dead_volume)
                   / (AIR_GAS_CONSTANT * self.temperature)
                   for p, length, m in zip(pressures, lengths, self.muscles)]
        tube = [*pressures, *[0.0] * self.chambers] if self.tubed else []
        return np.array([*pressures, *regulated, position, float(velocity),
                         *[0.0] * self.chambers, *air, *tube])

    def at_rest(self, pressures: Sequence[float]) -> np.ndarray:
        """The state at rest under the load at these gauge ``pressures`` [Pa].

        The isometric length; the length where the muscle holds the hanging mass (and
        spring); the angle where the joint's torque balances the load torque.

        Raises
        ------
        ValueError
            Where no position within the model balances the load at these pressures.
        """
        from scipy.optimize import brentq
        pressures = list(np.atleast_1d(np.asarray(pressures, dtype=float)))
        if isinstance(self.load, Isometric):
            return self.state(pressures)

        def imbalance(x):
            try:
                return self.rates(self.state(pressures, x), self._hold(pressures)).rates[
                    self._layout[3]]
            except LeftModel:
                return math.nan
        low, high = self._position_range()
        # the load's balance falls with the position where the model holds: the bracket
        # is the first change of sign on a grid from the top (a short muscle may hold no
        # equilibrium at a high pressure, a joint's end may be past its fibres' limit)
        grid = np.linspace(high, low, 401)
        values = [imbalance(x) for x in grid]
        for (x1, f1), (x0, f0) in zip(zip(grid, values), zip(grid[1:], values[1:])):
            if f0 >= 0.0 >= f1:
                position = x0 if f0 == 0.0 else brentq(imbalance, x0, x1, xtol=1e-15,
                                                       rtol=1e-15, maxiter=400)
                return self.state(pressures, position)
        raise ValueError(f'no position in [{low:g}, {high:g}] balances the load at '
                         f'{[float(p) for p in pressures]} Pa')

    def _hold(self, pressures):
        """Commands that hold these pressures at rest: regulator set-points, or closed."""
        return tuple(pressures) if self.regulated else (0.0,) * self.chambers

    def _position_range(self):
        """Where :meth:`at_rest` looks: the joint's range, or up to the fibres' reach."""
        if isinstance(self.load, JointLoad):
            return self.load.joint.min_angle, self.load.joint.max_angle
        muscle = self.muscles[0]
        return 1e-3 * muscle.initial_length, muscle.initial_length * (
            1.0 + muscle.max_fibre_strain) * (1 - 1e-12)

    # -- the rates --------------------------------------------------------------------
    def held(self, commands) -> tuple:
        """``commands`` (one per chamber, or one for all) held to the valve's range.

        Raises
        ------
        ValueError
            For a command that is not finite, or a number of them that is not the
            chambers'.
        """
        chambers = len(self.muscles)
        if isinstance(commands, (int, float)):
            values = (float(commands),) * chambers
        else:
            if type(commands) in (list, tuple) and all(type(v) is float for v in commands):
                # a profile's commands, at every stage of every step: numpy's ravel of
                # a list is a third of this method's time
                values = tuple(commands)
            else:
                try:
                    values = tuple(float(v) for v in np.ravel(commands))
                except (TypeError, ValueError) as error:     # None, 'open', [[1], 2]
                    raise ValueError(f'commands = {commands!r}: expected numbers, one per '
                                     'chamber or one for all') from error
            if len(values) == 1:
                values *= chambers
            elif len(values) != chambers:
                raise ValueError(f'commands: expected {chambers}, got {len(values)}')
        low, high = self._command_range
        for value in values:
            if not low <= value <= high:         # (a NaN too)
                break
        else:
            return values                  # the plain case, at every stage of a step
        held = []
        for index, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f'command {index} = {value!r}: expected a finite number')
            held.append(low if value < low else high if value > high else value)
        return tuple(held)

    def rates(self, y: np.ndarray, commands, angles: list | None = None) -> Rates:
        """dy/dt at the state ``y`` under ``commands`` (valve commands u or set-points [Pa]).

        ``angles``: the chambers' last wall angles (a list, NaN for none), a warm start
        for the model's solve, updated in place (:func:`sfm_core.plant.kernel.
        chamber_point`); where not given, each solve is the full search.

        Raises
        ------
        LeftModel
            Where a muscle's state is beyond the model (the status says why).
        """
        values = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
        return self._rates(values, self.held(commands), angles)

    def _warm(self, angles: list | None) -> list:
        """``angles`` checked (a list, one per chamber), or NaN for each: no warm start."""
        if angles is None:
            return [math.nan] * self.chambers
        if not (isinstance(angles, list) and len(angles) == self.chambers):
            raise ValueError(f'angles = {angles!r}: expected a list of {self.chambers} '
                             'wall angles [rad] (NaN for none)')
        return angles

    def _rates(self, values: list, commands: tuple, angles: list | None) -> Rates:
        """:meth:`rates` on a plain list of the state, with its commands held."""
        found: list = []
        angles = self._warm(angles)
        dy, failed, code = plant_rates(self._spec, values, list(commands), angles, found)
        if failed >= 0:
            raise LeftModel(STATUS_OF_CODE[code], failed)
        return self._record(values, commands, dy, found)

    def _record(self, values: list, commands: tuple, dy: list, found: list) -> Rates:
        """The :class:`Rates` of the kernel's ``dy`` and chamber points at ``values``."""
        points = tuple([tuple.__new__(MusclePoint, (*point[1:7], STATUS_OF_CODE[point[0]]))
                        for point in found])
        spec, position = self._spec, values[self._layout[2]]
        lengths = tuple([offset + slope * position
                         for offset, slope in zip(spec.offsets, spec.slopes)])
        return tuple.__new__(Rates, (np.array(dy), points, lengths,
                                     tuple([point[7] for point in found]), commands))

    def branches(self, y: Sequence[float], rates: Rates) -> list:
        """Each chamber's smooth piece of the rates at the state ``y`` (its ``rates``).

        Its :func:`sfm_core.plant.kernel.branch_code`: the status, whether dV/dp is 0,
        the valve's flow regime; the rates have a kink or a jump where one changes.
        """
        k, ambient, spec = self.chambers, self.ambient, self._spec
        regulated, spooled = self.regulated, spec.spooled
        codes = []
        for i, (point, command) in enumerate(zip(rates.points, rates.commands)):
            output = y[k + i] + ambient if regulated else math.nan
            if spooled:
                command = y[k + i]          # the valve passes the spool's opening
            fed = y[spec.tube_index + i] if self.tubed else y[i]   # the valve's downstream
            regime = flow_regime(spec, command, fed + ambient, output)
            codes.append(branch_code((int(point.status), *point[:6], 0.0), regime))
        return codes

    def branch_steps(self, y: list, start: Rates, branches: list, commands: list,
                     step: float, angles: list) -> tuple[list, Rates, int, bool]:
        """Runge-Kutta steps of ``step`` [s] from ``y`` as long as they keep its branches.

        ``start``: the :class:`Rates` at ``y``, ``branches`` its chambers'
        (:meth:`branches`); ``commands``: the commands at each half
        step (2 per step + 1), held. Returns ``(y, rates, done, seam)``: the state after
        ``done`` whole steps, each of whose stages lay on ``branches``, and its rates;
        ``seam`` where step ``done`` would cross to another (``y`` is then its start).

        Raises
        ------
        LeftModel
            Where a stage's state is beyond the model.
        """
        found: list = []
        end, dy, done, failed, code = rk4_branch_steps(
            self._spec, y, start.rates.tolist(), commands, step, angles, branches, found)
        if failed >= 0:
            raise LeftModel(STATUS_OF_CODE[code], failed)
        if done == 0:
            return end, start, 0, failed == -2
        return (end, self._record(end, tuple(commands[2 * done]), dy, found), done,
                failed == -2)

    def jacobian(self, y: np.ndarray, commands) -> np.ndarray:
        """d(dy/dt)/dy at ``y``: the model's own slopes, for the stiff solver.

        Exact in the load's rows; in the pressures' rows the flow's and the volume's
        first-order terms (the solver's Newton iteration needs no more).
        """
        return self._jacobian(y, self.rates(y, commands))

    def _jacobian(self, y: np.ndarray, base: Rates) -> np.ndarray:
        """:meth:`jacobian` at ``y``, whose :class:`Rates` are ``base`` (the full search's)."""
        commands = base.commands
        pressure, regulated, x_index, v_index, _ = self._layout
        spec, n = self._spec, self.exponent
        gas = AIR_GAS_CONSTANT * self.temperature
        jac = np.zeros((len(y), len(y)))
        for i, point in enumerate(base.points):
            absolute = float(y[pressure][i]) + self.ambient
            upstream = float(y[regulated][i]) if self.regulated else None
            command = float(y[regulated][i]) if self.spooled else commands[i]
            # the valve's flow at its downstream side: the tube's, where there is one
            fed = float(y[spec.tube_index + i]) + self.ambient if spec.tubed else absolute
            per_fed, per_output = self._flow_slopes(command, fed, upstream)
            if spec.tubed:
                per_chamber = self._tube_rows(jac, y, i, absolute, fed, per_fed, per_output)
                per_output = 0.0                   # the valve fills the tube, not the chamber
            else:
                per_chamber = per_fed
            if spec.tracks_air:
                jac[spec.air_index + i, i] = per_chamber
                if self.regulated or self.spooled:
                    jac[spec.air_index + i, regulated.start + i] = per_output
            # the flow's heat by its way's exponent (exactly 1 where it is the volume's)
            ratio = (spec.charging if base.mass_flows[i] > 0.0 else spec.discharging) / n
            per_chamber, per_output = per_chamber * ratio, per_output * ratio
            # the pressure's rate is linear in the flow and in dl/dt (= slope_i v): its
            # slopes are its values at a unit of each
            chamber = (absolute, point.volume + spec.dead_volume, point.volume_per_pressure,
                       point.volume_per_length)
            if spec.tubed:
                # the chamber is filled by the tube's flow, a state: its column
                line = spec.tube_index + self.chambers + i
                if spec.tracks_air:
                    jac[spec.air_index + i, line] = 1.0
                jac[i, line] = polytropic_rate(n, gas, ratio, *chamber, 0.0)
            jac[i, i] = polytropic_rate(n, gas, per_chamber, *chamber, 0.0)
            if self.regulated or self.spooled:
                lag = (self.valve.time_constant if self.regulated
                       else self.valve.spool_time_constant)
                jac[i, regulated.start + i] = polytropic_rate(n, gas, per_output, *chamber, 0.0)
                jac[regulated.start + i, regulated.start + i] = -1.0 / lag
            jac[i, v_index] = polytropic_rate(n, gas, 0.0, *chamber, spec.slopes[i])
            if not np.all(np.isfinite(jac[i])):
                # a chamber of a volume too small for its slopes (1e-310 m long)
                raise LeftModel(Status.INVALID_INPUT, i)
        if spec.moving:
            # the load's law of :mod:`sfm_core.plant.kernel`: I v' = bias - sum_i slope_i
            # F_i(p_i, offset_i + slope_i x) - c v - k (x - x_k)
            jac[x_index, v_index] = 1.0
            per_position = spec.stiffness
            for i, (point, slope) in enumerate(zip(base.points, spec.slopes)):
                jac[v_index, i] = -slope * point.pull_per_pressure / spec.inertia
                per_position += slope * slope * point.pull_per_length
            # a gravity load's torque m g d sin(x + offset) turns with the position
            per_position -= spec.gravity_torque * math.cos(
                float(y[x_index]) + spec.gravity_offset)
            jac[v_index, x_index] = -per_position / spec.inertia
            jac[v_index, v_index] = -spec.damping / spec.inertia
        return jac

    def _tube_rows(self, jac, y, i: int, absolute: float, fed: float, per_fed: float,
                   per_output: float) -> float:
        """Chamber ``i``'s tube's rows of the Jacobian; the chamber's flow's dq/dP (0).

        The tube's pressure rate R T (q - w) / V_t, the valve's flow q at the tube's
        pressure (``per_fed``, and ``per_output`` of the regulator's output or the
        spool's opening); the line's (A / L) (P_t - P - loss(w)), the loss in 1 / rho
        with rho in P_t + P.
        """
        spec, k = self._spec, self.chambers
        gas = AIR_GAS_CONSTANT * self.temperature
        tube, line = spec.tube_index + i, spec.tube_index + k + i
        jac[tube, tube] = gas * per_fed / spec.tube_volume
        if self.regulated or self.spooled:
            jac[tube, k + i] = gas * per_output / spec.tube_volume
        jac[tube, line] = -gas / spec.tube_volume
        flow = float(y[line])
        density = (fed + absolute) / (2.0 * gas)
        # the loss is 1 / rho of the flow's, rho in P_t + P: d loss / dP = -loss / (P_t + P)
        per_pressure = -line_loss(spec.laminar, spec.turbulent, flow, density) / (
            fed + absolute)
        jac[line, tube] = spec.inertance * (1.0 - per_pressure)
        jac[line, i] = spec.inertance * (-1.0 - per_pressure)
        jac[line, line] = -spec.inertance * line_loss_slope(spec.laminar, spec.turbulent,
                                                            flow, density)
        return 0.0

    def _flow_slopes(self, command, chamber, upstream):
        """dq/dP of the chamber, and dq/dP of the regulator's output or dq/do of a spool.

        By central differences in the pressures; a flow valve's flow is linear in its
        opening on each side of 0 (the side the opening lies on, the supply's at 0).
        """
        h = 1e-6 * chamber
        spec = self._spec
        if upstream is None:
            per_opening = 0.0
            if spec.spooled:
                per_opening = (valve_flow(spec, -1.0, chamber, math.nan) * -1.0
                               if command < 0.0 else valve_flow(spec, 1.0, chamber, math.nan))
            return (valve_flow(spec, command, chamber + h, math.nan)
                    - valve_flow(spec, command, chamber - h, math.nan)) / (2 * h), per_opening
        out = upstream + self.ambient
        return ((valve_flow(spec, command, chamber + h, out)
                 - valve_flow(spec, command, chamber - h, out)) / (2 * h),
                (valve_flow(spec, command, chamber, out + h)
                 - valve_flow(spec, command, chamber, out - h)) / (2 * h))

    def step_limit(self, y: np.ndarray, commands) -> float:
        """The largest step [s] the fixed-step scheme may take at ``y``.

        For each eigenvalue lambda of the Jacobian, 2.78 / |lambda|, the classical
        Runge-Kutta scheme's stability bound on the negative real axis (and near it on
        the imaginary), and 1.2 / |Re lambda|, within which a decay's stages do not
        overshoot its end (the last stage does past 1.3): a stable step beyond it sent a
        regulator's output, lagging 0.5 ms, below 0 Pa absolute at a stage, where the
        valve's flow has no value.
        """
        return self.step_limits(y, commands)[0]

    def step_limits(self, y: np.ndarray, commands) -> tuple[float, float]:
        """The largest stable step [s] at ``y`` (:meth:`step_limit`), and the accurate one.

        The accurate step follows the load's oscillation, where the Jacobian's
        eigenvalues say one is underdamped (|Im lambda| > |Re lambda|, the largest
        |lambda| = w), to ``OSCILLATION_TOLERANCE`` a simulated second: the classical
        Runge-Kutta scheme's phase error on an amplitude A is A (w h)^5 / 120 a step,
        so h = (120 tol / (A w))^(1/4) / w, with A = sqrt((a / w^2)^2 + (v / w)^2)
        from the load's rate v and acceleration a at ``y``. At rest it asks for
        nothing; 50 g falling 2 mm onto the prototype's fibres (A = 34 um, w = 5.8e3
        rad/s) for 27 us, where 0.9 of the stable step, 0.43 ms, damped its bounces
        away: it came to rest on them, 2 mm from where it bounces to.
        """
        base = self.rates(y, commands)
        # (the Jacobian's own rates are these: the same full search at the same state and
        # commands; the eigenvalues as Python complex numbers, whose abs is the same
        # hypot as numpy's, at a tenth of a numpy scalar's cost)
        eigenvalues = np.linalg.eigvals(self._jacobian(y, base)).tolist()
        limits = [2.78 / abs(value) for value in eigenvalues if value != 0.0]
        limits += [1.2 / abs(value.real) for value in eigenvalues if value.real != 0.0]
        ringing = [abs(value) for value in eigenvalues if abs(value.imag) > abs(value.real)]
        accurate = math.inf
        if ringing and self._spec.moving:
            w = max(ringing)
            v_index = self._layout[3]
            amplitude = math.hypot(base.rates[v_index] / (w * w), float(y[v_index]) / w)
            if amplitude > 0.0:
                accurate = (120.0 * OSCILLATION_TOLERANCE / (amplitude * w)) ** 0.25 / w
        return min(limits, default=math.inf), accurate

    def step(self, y: np.ndarray, command: Callable[[float], Sequence[float]] | Sequence[float],
             time: float, step: float) -> np.ndarray:
        """The state after one classical Runge-Kutta step of ``step`` [s] from ``time``.

        ``command`` a function of time (evaluated at each stage) or commands held over
        the step (the node's zero-order hold).

        Raises
        ------
        LeftModel
            Where a stage's state is beyond the model.
        """
        return self.advance(y, command, time, step)[0]

    def advance(self, y, command, time: float, step: float, start: Rates | None = None,
                steps: int = 1, angles: list | None = None) -> tuple[np.ndarray, Rates]:
        """``steps`` of :meth:`step` in a row, and the :class:`Rates` at their start.

        ``start``: those rates, where the caller has them already; ``angles``: the warm
        start of :meth:`rates`, carried through the stages.

        Raises
        ------
        LeftModel
            Where a stage's state is beyond the model.
        ValueError
            For ``steps`` not a whole number >= 1, or ``angles`` not one per chamber.
        """
        held = self.held
        if not (isinstance(steps, int) and steps >= 1):
            raise ValueError(f'steps = {steps!r}: expected a whole number >= 1')
        angles = self._warm(angles)
        if start is None:
            start = self._rates(y.tolist(), held(command(time) if callable(command)
                                                 else command), angles)
        # the commands at each half step: a function's at its stages' times, else held
        if callable(command):
            half = 0.5 * step
            commands = [list(start.commands)]
            for sub in range(steps):
                begin = time + sub * step
                commands += [list(held(command(begin + half))),
                             list(held(command(time + (sub + 1) * step)))]
        else:
            commands = [list(start.commands)] * (2 * steps + 1)
        end, failed, code = rk4_steps(self._spec, y.tolist(), start.rates.tolist(), commands,
                                      step, angles)
        if failed >= 0:
            raise LeftModel(STATUS_OF_CODE[code], failed)
        return np.array(end), start
