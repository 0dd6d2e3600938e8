"""The plant: valves, chambers and a load in time, on the exact static model.

A :class:`Plant` is one muscle (or a joint's two) with its valve and its load. Its state
is a vector of

    pressure  p_i   the chambers' gauge pressures [Pa]
    regulated r_i   the regulators' output pressures, gauge [Pa] (regulators only)
    position  x     the muscle's length [m], or the joint's angle [rad]
    velocity  v     dx/dt [m/s] or [rad/s]
    drawn     a_i   the air each chamber has drawn from the supply [kg]

and its rates follow from the static model at each instant (:func:`sfm_core.chamber.
muscle_point`): the valve's ISO 6358-1 flow fills the chamber, the pressure's rate is
:func:`sfm_core.chamber.pressure_rate`'s polytropic balance, the muscle's pull moves the
load. Both integrators take these rates: :func:`simulate` with ``method='Radau'`` (scipy's
stiff solver, for offline runs) and ``method='fixed'`` (the classical Runge-Kutta
scheme at a fixed step, as the plant node steps it).

Stiffness. A stretched muscle's straight tube pulls through its fibres, dF/dl = N Ef Af
/ l0 (1.7e6 N/m for the prototype): a 2 kg load rings at 150 Hz on it, and a chamber
near its supply pressure responds in milliseconds. Radau is implicit and is given the
rates' Jacobian from the model's own slopes (dF/dl, dF/dp, dV/dp, dV/dl and the
valve's flow slope), so it takes the steps the motion needs, not the ones stability
would force. The fixed-step scheme is explicit: its step must resolve the fastest of
these (:meth:`Plant.step_limit` says the largest step: 0.72 ms for the prototype
holding 2 kg at 0 Pa, where its small chamber fills fast, 16 ms at 1 bar; 0.48 ms for
50 g). :class:`FixedStepper` splits each output interval into as many steps as keep it
within that bound.

Assumptions (beyond the paper's): the air's temperature is the plant's, in the chamber
and at the valve (the polytropic law stands for the heat exchanged); a slack muscle's
volume is the bridge of :mod:`sfm_core.chamber`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Sequence, Union

import numpy as np

from .chamber import (AIR_GAS_CONSTANT, AMBIENT_PRESSURE, DEFAULT_EXPONENT, ROOM_TEMPERATURE,
                      muscle_point)
from .joint import JointParameters
from .parameter_file import PLANT_NODE_SETTINGS, FileSchema, load_file, load_parameters
from .params import MuscleParameters
from .results import Status
from .valves import REFERENCE_DENSITY, Conductance, conductance, mass_flow

#: Standard gravity [m/s^2].
GRAVITY = 9.80665


def _check(name: str, value: float, unit: str, low: float = 0.0, strict: bool = True,
           high: float = math.inf) -> float:
    """``value`` as a float, or ValueError naming it, its value and its range."""
    ok = math.isfinite(value) and (value > low if strict else value >= low) and value <= high
    if not ok:
        bound = f'> {low:g}' if strict else f'>= {low:g}'
        if high < math.inf:
            bound += f' and <= {high:g}'
        raise ValueError(f'{name} = {value!r} {unit}: expected a finite number {bound}')
    return float(value)


# -- valves -------------------------------------------------------------------------

@dataclass(frozen=True)
class FlowValve:
    """A proportional flow valve (5/3 or 3/3): supply to chamber, or chamber to exhaust.

    Its command u in [-1, 1] opens the conductance to |u| C towards the supply (u > 0)
    or the exhaust at the ambient pressure (u < 0); :func:`sfm_core.valves.
    flow_valve_mass_flow`.

    Parameters
    ----------
    conductance : Conductance
        C, b, m of the fully open valve (ISO 6358-1).
    supply_pressure : float [Pa]
        The supply's gauge pressure, > 0.
    """

    conductance: Conductance
    supply_pressure: float = 6.0e5

    def __post_init__(self):
        _check('supply_pressure', self.supply_pressure, 'Pa')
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
        _check('time_constant', self.time_constant, 's')
        _check('supply_pressure', self.supply_pressure, 'Pa')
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
        _check('length', self.length, 'm')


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
        _check('mass', self.mass, 'kg')
        _check('damping', self.damping, 'N s/m', strict=False)
        _check('spring_stiffness', self.spring_stiffness, 'N/m', strict=False)
        _check('spring_length', self.spring_length, 'm', strict=False)

    def load_force(self, length: float) -> float:
        """The force the load pulls the muscle with at rest at ``length`` [N]."""
        return self.mass * GRAVITY - self.spring_stiffness * (length - self.spring_length)


@dataclass(frozen=True)
class JointLoad:
    """The antagonistic joint as a load: an inertia with damping and a load torque.

    I theta'' = r (F1 - F2) - c theta' + tau_load (positive in flexion, as the joint's
    torque).

    Parameters
    ----------
    joint : JointParameters
    inertia : float [kg m^2]
        I, > 0.
    damping : float [N m s/rad]
        c, >= 0.
    load_torque : float [N m]
        tau_load, finite.
    """

    joint: JointParameters
    inertia: float
    damping: float = 0.0
    load_torque: float = 0.0

    def __post_init__(self):
        if not isinstance(self.joint, JointParameters):
            raise ValueError('joint: expected JointParameters')
        _check('inertia', self.inertia, 'kg m^2')
        _check('damping', self.damping, 'N m s/rad', strict=False)
        _check('load_torque', self.load_torque, 'N m', low=-math.inf)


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
        The polytropic n in [1, 1.4] (:data:`sfm_core.chamber.DEFAULT_EXPONENT`).
    ambient : float [Pa]
        The atmosphere's absolute pressure, > 0 (the exhaust's, and what gauge is from).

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
    muscles: tuple = field(init=False, repr=False, compare=False)
    _layout: tuple = field(init=False, repr=False, compare=False)
    _command_range: tuple = field(init=False, repr=False, compare=False)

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
        _check('temperature', self.temperature, 'K')
        _check('exponent', self.exponent, '', low=1.0, strict=False, high=1.4)
        _check('ambient', self.ambient, 'Pa')
        object.__setattr__(self, 'muscles', muscles)
        object.__setattr__(self, '_layout', self._slices())
        object.__setattr__(self, '_command_range', self.valve.command_range())

    # -- the state vector's layout ----------------------------------------------------
    @property
    def chambers(self) -> int:
        """How many chambers the plant has: 1, or 2 for a joint."""
        return len(self.muscles)

    @property
    def regulated(self) -> bool:
        """Whether the valve is a regulator (whose output pressures are states)."""
        return isinstance(self.valve, Regulator)

    def _slices(self):
        k = self.chambers
        r = k if self.regulated else 0
        return slice(0, k), slice(k, k + r), k + r, k + r + 1, slice(k + r + 2, 2 * k + r + 2)

    @property
    def size(self) -> int:
        """The state vector's length."""
        return self._layout[4].stop

    def position(self, y: np.ndarray) -> float:
        """The load's position in the state ``y``: the length [m] or the angle [rad]."""
        return float(y[self._layout[2]])

    def velocity(self, y: np.ndarray) -> float:
        """The load's rate in the state ``y``: [m/s] or [rad/s]."""
        return float(y[self._layout[3]])

    def lengths(self, position: float) -> tuple[tuple, tuple]:
        """The muscles' lengths [m] at ``position`` and their slopes dl_i/dx."""
        if isinstance(self.load, JointLoad):
            joint = self.load.joint
            return joint.lengths(position), (-joint.pulley_radius, joint.pulley_radius)
        return (position,), (1.0,)

    def state(self, pressures: Sequence[float], position: float | None = None,
              velocity: float = 0.0) -> np.ndarray:
        """A state vector: gauge ``pressures`` [Pa] (one per chamber), at ``position``.

        The regulators' outputs start at the chambers' pressures, the air drawn at 0.
        ``position`` is the isometric length where the load fixes it, else required.
        """
        pressures = [float(p) for p in np.atleast_1d(pressures)]
        if len(pressures) != self.chambers:
            raise ValueError(f'pressures: expected {self.chambers} values, got {pressures}')
        if isinstance(self.load, Isometric):
            position = self.load.length
        if position is None or not math.isfinite(position):
            raise ValueError(f'position = {position!r}: expected a finite length or angle')
        regulated = pressures if self.regulated else []
        return np.array([*pressures, *regulated, position, float(velocity),
                         *[0.0] * self.chambers])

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
            values = tuple(float(v) for v in np.ravel(commands))
            if len(values) == 1:
                values *= chambers
            elif len(values) != chambers:
                raise ValueError(f'commands: expected {chambers}, got {len(values)}')
        low, high = self._command_range
        if chambers == 1 and low <= values[0] <= high:
            return values                  # the plain case, at every stage of a step
        held = []
        for index, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f'command {index} = {value!r}: expected a finite number')
            held.append(low if value < low else high if value > high else value)
        return tuple(held)

    def rates(self, y: np.ndarray, commands) -> Rates:
        """dy/dt at the state ``y`` under ``commands`` (valve commands u or set-points [Pa]).

        Raises
        ------
        LeftModel
            Where a muscle's state is beyond the model (the status says why).
        """
        commands = self.held(commands)
        values = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
        dy, points, lengths, flows = self._rates(values, commands)
        return Rates(np.array(dy), points, lengths, flows, commands)

    def _rates(self, values: list, commands: tuple) -> tuple[list, tuple, tuple, tuple]:
        """:meth:`rates` on a plain list of the state, with its commands held."""
        _, regulated, x_index, v_index, drawn = self._layout
        position, velocity = values[x_index], values[v_index]
        lengths, slopes = self.lengths(position)
        ambient, temperature, n = self.ambient, self.temperature, self.exponent
        gas = AIR_GAS_CONSTANT * temperature
        valve = self.valve
        is_regulator = regulated.start != regulated.stop
        dy = [0.0] * len(values)
        points, flows = [], []
        for i, (muscle, length, slope) in enumerate(zip(self.muscles, lengths, slopes)):
            p = values[i]
            point = muscle_point(muscle, p, length)
            if not math.isfinite(point.volume):
                raise LeftModel(point.status, i)
            absolute = p + ambient
            if is_regulator:
                output = values[regulated.start + i]
                flow = mass_flow(valve.conductance, output + ambient, absolute, temperature)
                dy[regulated.start + i] = (commands[i] - output) / valve.time_constant
                drawing = flow if flow > 0.0 else 0.0
            else:
                flow = _flow_valve(valve, commands[i], absolute, ambient, temperature)
                drawing = flow if commands[i] > 0.0 else 0.0
            dy[i] = n * (gas * flow - absolute * point.volume_per_length * slope * velocity) / (
                point.volume + n * absolute * point.volume_per_pressure)
            dy[drawn.start + i] = drawing
            points.append(point)
            flows.append(flow)
        load = self.load
        if isinstance(load, HangingMass):
            dy[x_index] = velocity
            dy[v_index] = GRAVITY - (points[0].pull + load.damping * velocity
                                     + load.spring_stiffness
                                     * (position - load.spring_length)) / load.mass
        elif isinstance(load, JointLoad):
            r = load.joint.pulley_radius
            dy[x_index] = velocity
            dy[v_index] = (r * (points[0].pull - points[1].pull) - load.damping * velocity
                           + load.load_torque) / load.inertia
        return dy, tuple(points), lengths, tuple(flows)

    def jacobian(self, y: np.ndarray, commands) -> np.ndarray:
        """d(dy/dt)/dy at ``y``: the model's own slopes, for the stiff solver.

        Exact in the load's rows; in the pressures' rows the flow's and the volume's
        first-order terms (the solver's Newton iteration needs no more).
        """
        base = self.rates(y, commands)
        commands = base.commands
        pressure, regulated, x_index, v_index, _ = self._layout
        _, slopes = self.lengths(float(y[x_index]))
        ambient, n = self.ambient, self.exponent
        gas = AIR_GAS_CONSTANT * self.temperature
        jac = np.zeros((len(y), len(y)))
        force_rows = []
        for i, point in enumerate(base.points):
            p = float(y[pressure][i])
            absolute = p + ambient
            capacity = point.volume + n * absolute * point.volume_per_pressure
            upstream = float(y[regulated][i]) if self.regulated else None
            per_chamber, per_output = self._flow_slopes(commands[i], absolute, upstream)
            jac[i, i] = n * gas * per_chamber / capacity
            if self.regulated:
                jac[i, regulated.start + i] = n * gas * per_output / capacity
                jac[regulated.start + i, regulated.start + i] = -1.0 / self.valve.time_constant
            jac[i, v_index] = -n * absolute * point.volume_per_length * slopes[i] / capacity
            force_rows.append((point.pull_per_pressure, point.pull_per_length))
        load = self.load
        if isinstance(load, HangingMass):
            jac[x_index, v_index] = 1.0
            jac[v_index, 0] = -force_rows[0][0] / load.mass
            jac[v_index, x_index] = -(force_rows[0][1] + load.spring_stiffness) / load.mass
            jac[v_index, v_index] = -load.damping / load.mass
        elif isinstance(load, JointLoad):
            r = load.joint.pulley_radius
            jac[x_index, v_index] = 1.0
            jac[v_index, 0] = r * force_rows[0][0] / load.inertia
            jac[v_index, 1] = -r * force_rows[1][0] / load.inertia
            # dl1/dtheta = -r, dl2/dtheta = +r
            jac[v_index, x_index] = -r * r * (force_rows[0][1] + force_rows[1][1]) / (
                load.inertia)
            jac[v_index, v_index] = -load.damping / load.inertia
        return jac

    def _flow_slopes(self, command, chamber, upstream):
        """dq/dP of the chamber and of the regulator's output, by central differences."""
        h = 1e-6 * chamber
        ambient, temperature = self.ambient, self.temperature
        if upstream is None:
            def flow(p):
                return _flow_valve(self.valve, command, p, ambient, temperature)
            return (flow(chamber + h) - flow(chamber - h)) / (2 * h), 0.0
        c = self.valve.conductance
        out = upstream + ambient
        return ((mass_flow(c, out, chamber + h, temperature)
                 - mass_flow(c, out, chamber - h, temperature)) / (2 * h),
                (mass_flow(c, out + h, chamber, temperature)
                 - mass_flow(c, out - h, chamber, temperature)) / (2 * h))

    def step_limit(self, y: np.ndarray, commands) -> float:
        """The largest step [s] the fixed-step scheme may take at ``y``.

        For each eigenvalue lambda of the Jacobian, 2.78 / |lambda|, the classical
        Runge-Kutta scheme's stability bound on the negative real axis (and near it on
        the imaginary), and 1.2 / |Re lambda|, within which a decay's stages do not
        overshoot its end (the last stage does past 1.3): a stable step beyond it sent a
        regulator's output, lagging 0.5 ms, below 0 Pa absolute at a stage, where the
        valve's flow has no value.
        """
        eigenvalues = np.linalg.eigvals(self.jacobian(y, commands))
        limits = [2.78 / abs(value) for value in eigenvalues if value != 0.0]
        limits += [1.2 / abs(value.real) for value in eigenvalues if value.real != 0.0]
        return min(limits, default=math.inf)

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

    def advance(self, y, command, time: float, step: float,
                start: Rates | None = None) -> tuple[np.ndarray, Rates]:
        """:meth:`step`, and the :class:`Rates` at its start (what the plant does there).

        ``start``: those rates, where the caller has them already.
        """
        held = self.held
        if callable(command):
            first, middle, last = (held(command(t)) for t in (time, time + 0.5 * step,
                                                              time + step))
        else:
            first = middle = last = held(command)
        # plain lists: on a state of a few numbers numpy's calls cost more than the sums
        y0 = y.tolist()
        half = 0.5 * step
        if start is None:
            k1, points, lengths, flows = self._rates(y0, first)
        else:
            k1, points, lengths, flows = (start.rates.tolist(), start.points, start.lengths,
                                          start.mass_flows)
        k2 = self._rates([a + half * b for a, b in zip(y0, k1)], middle)[0]
        k3 = self._rates([a + half * b for a, b in zip(y0, k2)], middle)[0]
        k4 = self._rates([a + step * b for a, b in zip(y0, k3)], last)[0]
        sixth = step / 6.0
        end = [a + sixth * (b1 + 2.0 * (b2 + b3) + b4)
               for a, b1, b2, b3, b4 in zip(y0, k1, k2, k3, k4)]
        return np.array(end), Rates(np.array(k1), points, lengths, flows, first)


def _flow_valve(valve: FlowValve, command: float, chamber: float, ambient: float,
                temperature: float) -> float:
    """The flow valve's mass flow into the chamber at an absolute ``chamber`` pressure."""
    c = valve.conductance
    if command > 0.0:
        return mass_flow(c._replace(sonic=c.sonic * command), valve.supply_pressure + ambient,
                         chamber, temperature)
    if command < 0.0:
        return -mass_flow(c._replace(sonic=-c.sonic * command), chamber, ambient, temperature)
    return 0.0


class TooStiff(LeftModel):
    """The fixed-step scheme's stable step is below :data:`MIN_STEP` here."""

    def __init__(self, limit: float):
        ArithmeticError.__init__(
            self, f'the fixed-step scheme would need steps of {STABILITY_MARGIN * limit:.3g} '
            f's to stay stable here, below {MIN_STEP:g} s: a stiffer load than it follows '
            'in real time (use Radau offline, or a heavier load)')
        self.status = Status.NOT_CONVERGED
        self.chamber = -1


#: The share of :meth:`Plant.step_limit` within which the fixed-step scheme steps.
STABILITY_MARGIN = 0.9
#: The least step the fixed-step scheme takes [s]: 1e4 steps a simulated second, about
#: half a core at ~45 us a step here, the most a plant node keeps up with in real time.
MIN_STEP = 1e-4
#: Intervals between checks of the stable step where no muscle changes its branch.
RECHECK_INTERVALS = 20


class FixedStepper:
    """The fixed-step scheme over output intervals, each in as many steps as keep it stable.

    An explicit step is stable only within :meth:`Plant.step_limit`, and that moves with
    the state: a light load on the straight tube's fibres rings fast (50 g on the
    prototype: a stable step of 0.48 ms). Each interval is split into the fewest equal
    classical Runge-Kutta steps within ``STABILITY_MARGIN`` of the bound at its start,
    checked again every ``RECHECK_INTERVALS`` intervals and wherever a muscle changes
    branch (its status, or the straight tube against the barrel). ``steps`` fixes the
    number instead.

    Parameters
    ----------
    plant : Plant
    interval : float [s]
        The output interval, > 0.
    steps : int, optional
        Runge-Kutta steps per interval, >= 1: fixed, not checked.
    """

    def __init__(self, plant: Plant, interval: float, steps: int | None = None):
        self.plant = plant
        self.interval = _check('interval', interval, 's')
        if steps is not None and not (isinstance(steps, int) and steps >= 1):
            raise ValueError(f'steps = {steps!r}: expected a whole number >= 1')
        self.fixed = steps
        self.steps = steps or 1
        self._branches = None
        self._since = 0

    def advance(self, y: np.ndarray, command, time: float) -> tuple[np.ndarray, Rates]:
        """The state one interval after ``time`` [s], and the :class:`Rates` at its start.

        Raises
        ------
        LeftModel
            Where a stage's state is beyond the model; :class:`TooStiff` where a stable
            step would be below ``MIN_STEP``.
        """
        plant = self.plant
        start = plant.rates(y, command(time) if callable(command) else command)
        if self.fixed is None:
            branches = tuple((p.status, p.volume_per_pressure == 0.0) for p in start.points)
            if branches != self._branches or self._since >= RECHECK_INTERVALS:
                self.steps = self.stable_steps(y, start.commands)
                self._branches, self._since = branches, 0
            self._since += 1
        step = self.interval / self.steps
        y, _ = plant.advance(y, command, time, step, start)
        for sub in range(1, self.steps):
            y = plant.step(y, command, time + sub * step, step)
        return y, start

    def stable_steps(self, y: np.ndarray, commands) -> int:
        """The fewest equal steps of an interval from ``y`` within the stable bound.

        Raises
        ------
        TooStiff
            Where that step would be below ``MIN_STEP``.
        """
        limit = self.plant.step_limit(y, commands)
        if STABILITY_MARGIN * limit < MIN_STEP:
            raise TooStiff(limit)
        return max(1, math.ceil(self.interval / (STABILITY_MARGIN * limit)))


# -- what a run gives ----------------------------------------------------------------

@dataclass(frozen=True)
class Trace:
    """A simulation's time series, one row per output sample; SI units.

    Attributes
    ----------
    time : ndarray [s]
    command : ndarray, (samples, chambers)
        The valve's command u [1], or the regulator's set-point [Pa], as held.
    pressure : ndarray [Pa], (samples, chambers)
        The chambers' gauge pressures.
    force : ndarray [N], (samples, chambers)
        Each muscle's pull (0 where it does not pull).
    length : ndarray [m], (samples, chambers)
    position, velocity : ndarray
        The load's length [m] and rate [m/s], or the joint's angle [rad] and rate [rad/s].
    mass_flow : ndarray [kg/s], (samples, chambers)
        Into each chamber.
    air_used : ndarray [normal litres], (samples,)
        The air drawn from the supply since the start, at ISO 8778's reference density.
    status : ndarray of int8, (samples, chambers)
        Each muscle's :class:`Status` (SLACK where it hangs slack).
    ended : Status
        OK where the run reached its end, else the status with which it left the model
        (the trace then stops at the last sample before).
    message : str
        Why it ended where it did.
    """

    time: np.ndarray
    command: np.ndarray
    pressure: np.ndarray
    force: np.ndarray
    length: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    mass_flow: np.ndarray
    air_used: np.ndarray
    status: np.ndarray
    ended: Status = Status.OK
    message: str = 'reached the end'

    def columns(self, names: Sequence[str] = ('flexor', 'extensor')) -> dict[str, np.ndarray]:
        """The series as named columns with units (``pressure_Pa``, ...), for CSV files."""
        chambers = self.pressure.shape[1]
        prefixes = [''] if chambers == 1 else [f'{n}_' for n in names[:chambers]]
        columns = {'time_s': self.time}
        for name, unit in (('command', ''), ('pressure', 'Pa'), ('force', 'N'),
                           ('length', 'm'), ('mass_flow', 'kg_per_s')):
            for i, prefix in enumerate(prefixes):
                suffix = f'_{unit}' if unit else ''
                columns[f'{prefix}{name}{suffix}'] = getattr(self, name)[:, i]
        if chambers == 2:
            columns['angle_rad'] = self.position
        columns['air_used_normal_litres'] = self.air_used
        return columns


def _trace(plant: Plant, times, states, command, ended=Status.OK,
           message='reached the end', known=()) -> Trace:
    """The outputs of ``states`` (one row each) at ``times`` (``known``: their first Rates)."""
    k = plant.chambers
    rows = {name: np.empty((len(times), k)) for name in
            ('command', 'pressure', 'force', 'length', 'mass_flow')}
    status = np.zeros((len(times), k), dtype=np.int8)
    _, _, x_index, v_index, drawn = plant._layout
    for row, (t, y) in enumerate(zip(times, states)):
        rates = known[row] if row < len(known) else plant.rates(y, command(t))
        rows['command'][row] = rates.commands
        rows['pressure'][row] = y[:k]
        rows['force'][row] = [p.pull for p in rates.points]
        rows['length'][row] = rates.lengths
        rows['mass_flow'][row] = rates.mass_flows
        status[row] = [int(p.status) for p in rates.points]
    states = np.asarray(states).reshape(len(times), plant.size)
    air = states[:, drawn].sum(axis=1) / REFERENCE_DENSITY * 1e3
    return Trace(np.asarray(times, dtype=float), rows['command'], rows['pressure'],
                 rows['force'], rows['length'], states[:, x_index].copy(),
                 states[:, v_index].copy(), rows['mass_flow'], air, status, ended, message)


# -- command profiles ----------------------------------------------------------------

class Profile:
    """A command over time: ``profile(t)`` gives one value per chamber (or one for all).

    ``breaks`` are the instants where it is not smooth, at which the stiff solver
    restarts (a step's edge is not a point it should step across).
    """

    def __init__(self, function: Callable[[float], Sequence[float] | float],
                 breaks: Sequence[float] = ()):
        self.function = function
        self.breaks = tuple(sorted(float(b) for b in breaks))

    def __call__(self, t: float):
        """The command(s) at ``t`` [s]."""
        return self.function(t)


def step_profile(before, after, at: float = 0.0) -> Profile:
    """``before`` until ``at`` [s], ``after`` from then on."""
    return Profile(lambda t: after if t >= at else before, (at,))


def ramp_profile(start, end, begin: float, finish: float) -> Profile:
    """``start`` until ``begin`` [s], linear to ``end`` at ``finish``, then ``end``."""
    if not finish > begin:
        raise ValueError(f'ramp from {begin!r} s to {finish!r} s: expected finish > begin')
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)

    def value(t):
        share = min(max((t - begin) / (finish - begin), 0.0), 1.0)
        return start + share * (end - start)
    return Profile(value, (begin, finish))


def sine_profile(mean, amplitude, frequency: float, phase: float = 0.0) -> Profile:
    """The sine ``mean + amplitude sin(2 pi frequency t + phase)``; ``frequency`` [Hz]."""
    mean, amplitude = np.asarray(mean, dtype=float), np.asarray(amplitude, dtype=float)
    return Profile(lambda t: mean + amplitude * math.sin(2.0 * math.pi * frequency * t
                                                         + phase))


def table_profile(times: Sequence[float], values) -> Profile:
    """Linear between samples (``values`` one row per time, a column per chamber).

    Raises
    ------
    ValueError
        For times not increasing, or values that are not finite.
    """
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if times.ndim != 1 or len(times) < 2 or not np.all(np.diff(times) > 0.0):
        raise ValueError('times: expected at least two, increasing')
    if len(values) != len(times) or not np.all(np.isfinite(values)):
        bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
        raise ValueError(f'values: expected one finite row per time (row {bad[:1]} is not)')
    columns = values.T

    def value(t):
        return np.array([np.interp(t, times, column) for column in columns])
    return Profile(value)


# -- simulation -----------------------------------------------------------------------

def simulate(plant: Plant, command: Profile | Callable, duration: float,
             initial: np.ndarray | None = None, rate: float = 1000.0, method: str = 'Radau',
             step: float | None = None, rtol: float = 1e-9) -> Trace:
    """Run the plant under ``command`` for ``duration`` [s], sampled at ``rate`` [Hz].

    Parameters
    ----------
    plant : Plant
    command : Profile or callable
        The commands over time (:func:`step_profile`, ...), held to the valve's range.
    duration : float [s]
        > 0.
    initial : ndarray, optional
        The starting state (:meth:`Plant.state`, :meth:`Plant.at_rest`); at rest at 0 Pa
        by default.
    rate : float [Hz]
        The output samples' rate, > 0.
    method : {'Radau', 'BDF', 'fixed'}
        scipy's stiff solvers, or the fixed-step Runge-Kutta scheme.
    step : float [s], optional
        The fixed scheme's step; the output interval must be a whole number of steps.
        By default as many steps to an interval as keep the scheme stable
        (:class:`FixedStepper`).
    rtol : float
        The stiff solver's relative tolerance.

    Returns
    -------
    Trace
        Up to ``duration``, or to where the state left the model (``ended`` says why).

    Raises
    ------
    ValueError
        For a duration, rate, step or method out of range, or a command that is not
        finite (the message names it).
    """
    _check('duration', duration, 's')
    _check('rate', rate, 'Hz')
    profile = command if isinstance(command, Profile) else Profile(command)
    if initial is None:
        initial = plant.at_rest([0.0] * plant.chambers)
    y0 = np.array(initial, dtype=float)
    if y0.shape != (plant.size,) or not np.all(np.isfinite(y0)):
        raise ValueError(f'initial: expected {plant.size} finite values, got {initial!r}')
    count = int(math.floor(duration * rate + 1e-9)) + 1
    times = np.arange(count) / rate
    for t in times[:: max(1, count // 50)]:
        plant.held(profile(t))           # a command that is not finite is refused here
    if method == 'fixed':
        return _fixed(plant, profile, y0, times, rate, step)
    if method not in ('Radau', 'BDF'):
        raise ValueError(f"method = {method!r}: expected 'Radau', 'BDF' or 'fixed'")
    return _stiff(plant, profile, y0, times, method, rtol)


def _fixed(plant, profile, y0, times, rate, step):
    interval = 1.0 / rate
    steps = None
    if step is not None:
        steps = round(interval / _check('step', step, 's'))
        if steps < 1 or abs(steps * step - interval) > 1e-9 * interval:
            raise ValueError(f'step = {step!r} s: expected the output interval '
                             f'{interval:g} s divided by a whole number')
    stepper = FixedStepper(plant, interval, steps)
    states, known = [y0], []
    y = y0
    for index in range(1, len(times)):
        try:
            y, start = stepper.advance(y, profile, float(times[index - 1]))
        except LeftModel as error:
            return _trace(plant, times[:index], states, profile, error.status, str(error),
                          known)
        known.append(start)
        states.append(y)
    return _trace(plant, times, states, profile, known=known)


def _stiff(plant, profile, y0, times, method, rtol):
    from scipy.integrate import solve_ivp
    end = float(times[-1])
    edges = [0.0, *[b for b in profile.breaks if 0.0 < b < end], end]
    scale = _scales(plant, y0)
    states, y = [], y0
    for start, stop in zip(edges[:-1], edges[1:]):
        last = stop == end
        samples = times[(times >= start) & ((times <= stop) if last else (times < stop))]
        wanted = np.union1d(samples, [stop])
        # a segment's commands are its own up to its end: a step at `stop` is the next's
        inside = np.nextafter(stop, -math.inf)
        left = {}

        def rates(t, y, inside=inside):
            try:
                return plant.rates(y, profile(min(t, inside))).rates
            except LeftModel as error:
                left.setdefault('error', error)
                return np.full(len(y), np.nan)

        def jacobian(t, y, inside=inside):
            try:
                return plant.jacobian(y, profile(min(t, inside)))
            except LeftModel:
                return np.zeros((len(y), len(y)))
        result = solve_ivp(rates, (start, stop), y, method=method, t_eval=wanted,
                           jac=jacobian, rtol=rtol, atol=rtol * scale)
        keep = np.isin(result.t, samples)
        states.extend(result.y.T[keep])
        if result.status != 0:
            error = left.get('error')
            return _trace(plant, times[:len(states)], states, profile,
                          error.status if error else Status.NOT_CONVERGED,
                          str(error) if error else result.message)
        y = result.y[:, -1]
    return _trace(plant, times[:len(states)], states, profile)


def _scales(plant, y0):
    """The states' absolute scales for the solver's tolerance."""
    pressure, regulated, x_index, v_index, drawn = plant._layout
    scale = np.ones(plant.size)
    scale[pressure] = scale[regulated] = 1e5
    if isinstance(plant.load, JointLoad):
        scale[x_index], scale[v_index] = 1.0, 10.0
    else:
        scale[x_index], scale[v_index] = plant.muscles[0].initial_length, 1.0
    reference = plant.muscles[0]
    scale[drawn] = 1e5 * math.pi * reference.end_cap_radius ** 2 * reference.initial_length / (
        AIR_GAS_CONSTANT * plant.temperature)
    return scale


# -- the plant's parameters ------------------------------------------------------------

def _settings(values) -> dict:
    """``values`` over the plant node's defaults; ValueError naming an unknown one."""
    settings = {setting.name: setting.default for setting in PLANT_NODE_SETTINGS}
    unknown = set(values) - set(settings)
    if unknown:
        raise ValueError(f'unknown plant settings {sorted(unknown)}; declared: '
                         f'{", ".join(settings)}')
    settings.update(values)
    return settings


def plant_from_settings(values) -> Plant:
    """The plant of the plant node's settings (:data:`PLANT_NODE_SETTINGS`).

    Their defaults stand for those ``values`` does not hold.

    Raises
    ------
    ValueError
        For a setting out of its range, or a muscle file that cannot be loaded (the
        message names it).
    """
    settings = _settings(values)
    for setting in PLANT_NODE_SETTINGS:
        error = setting.error(settings[setting.name])
        if error:
            raise ValueError(error)
    flow = conductance(settings['valve_conductance'], settings['valve_critical_ratio'],
                       settings['valve_subsonic_index'])
    valve: Valve = (Regulator(flow, settings['regulator_time_constant'],
                              settings['supply_pressure'])
                    if settings['valve'] == 'regulator'
                    else FlowValve(flow, settings['supply_pressure']))
    muscle = None
    if settings['load'] == 'joint':
        from .joint import load_joint
        load: Load = JointLoad(load_joint(settings['joint_file'] or None),
                               settings['inertia'], settings['joint_damping'],
                               settings['load_torque'])
    else:
        muscle = load_parameters(settings['muscle_file'] or None)
        load = (Isometric(settings['length']) if settings['load'] == 'isometric'
                else HangingMass(settings['mass'], settings['damping'],
                                 settings['spring_stiffness'], settings['spring_length']))
    return Plant(valve, load, muscle, settings['temperature'],
                 settings['polytropic_exponent'], settings['ambient_pressure'])


def initial_state(plant: Plant, values) -> tuple[np.ndarray, list[float]]:
    """The plant's state at the start its settings ``values`` give, and its commands there.

    Each chamber at ``initial_pressure``, held there by its regulator (a flow valve
    closed); a joint at its ``initial_angle`` at rest, a muscle where its load rests
    (:meth:`Plant.at_rest`).

    Raises
    ------
    ValueError
        For an unknown setting, or where no position within the model balances the
        load at that pressure.
    """
    settings = _settings(values)
    pressure = settings['initial_pressure']
    pressures = [pressure] * plant.chambers
    commands = [pressure if plant.regulated else 0.0] * plant.chambers
    if plant.chambers == 2:
        return plant.state(pressures, settings['initial_angle']), commands
    return plant.at_rest(pressures), commands


def started_plant(values) -> Plant:
    """:func:`plant_from_settings`, where the plant node can start it as it steps it.

    At its :func:`initial_state` the model holds, and :class:`FixedStepper` can follow it
    at ``publish_rate``: the plant node's start-up check, and its file's.

    Raises
    ------
    ValueError
        For a setting out of its range, a start beyond the model, or a load too stiff
        for the fixed step (the message says which).
    """
    plant = plant_from_settings(values)
    state, commands = initial_state(plant, values)
    try:
        FixedStepper(plant, 1.0 / _settings(values)['publish_rate']).stable_steps(
            state, commands)
    except LeftModel as error:
        raise ValueError(f'at the start: {error}') from None
    return plant


#: The plant node's file (``/**/plant_node: ros__parameters:``): config/plant.yaml.
PLANT_FILE = FileSchema('plant_node', {}, PLANT_NODE_SETTINGS, started_plant)


def load_plant(path=None) -> Plant:
    """The plant of a ROS 2 parameter file (``/**/plant_node``; config/plant.yaml default).

    Raises
    ------
    ValueError
        For a file refused by the rule of :mod:`sfm_core.parameter_file`.
    """
    if path is None:
        from .params import prototype_file
        path = prototype_file().with_name('plant.yaml')
    return load_file(path, PLANT_FILE)
