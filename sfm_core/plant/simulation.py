"""The plant in time: the integrators, their command profiles and what a run gives.

:func:`simulate` runs a :class:`sfm_core.plant.Plant` under a command profile
(:func:`step_profile`, :func:`ramp_profile`, :func:`sine_profile`, :func:`table_profile`)
by scipy's stiff solvers (``method='Radau'``, offline, with the plant's own Jacobian) or
the classical Runge-Kutta scheme at a fixed step (``method='fixed'``, as the plant node
steps it: :class:`FixedStepper`), into a :class:`Trace`.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .chamber import AIR_GAS_CONSTANT
from .system import JointLoad, LeftModel, Plant, Rates, checked
from ..results import Status
from .valves import REFERENCE_DENSITY


class TooStiff(LeftModel):
    """The fixed-step scheme's stable step is below :data:`MIN_STEP` here."""

    def __init__(self, limit: float):
        ArithmeticError.__init__(
            self, f'the fixed-step scheme would need steps of {STABILITY_MARGIN * limit:.3g} '
            f's to stay stable here, below {MIN_STEP:g} s: a stiffer load than it follows '
            'in real time (use Radau offline, or a heavier load)')
        self.status = Status.NOT_CONVERGED
        self.chamber = -1


class Unstable(LeftModel):
    """The fixed-step scheme stepped beyond its stable step, and a recount did not help."""

    def __init__(self, step: float, limit: float):
        ArithmeticError.__init__(
            self, f'the fixed-step scheme left its stability: steps of {step:.3g} s where '
            f'the stable step is {limit:.3g} s, after a recount of the interval (use Radau)')
        self.status = Status.NOT_CONVERGED
        self.chamber = -1


#: The share of :meth:`Plant.step_limit` within which the fixed-step scheme steps.
STABILITY_MARGIN = 0.9
#: The least step the fixed-step scheme takes [s]: 1e4 steps a simulated second, 15 % of
#: a core at ~15 us a step as mypyc builds the plant's kernel, 80 % as plain Python (a
#: colcon build): the most a plant node keeps up with in real time there.
MIN_STEP = 1e-4
#: Intervals between checks of the stable step where no muscle changes its branch.
RECHECK_INTERVALS = 20
#: Steps within one interval between checks of the stable step: an interval of many
#: steps (an output rate below 1 kHz) is checked within itself too.
RECHECK_STEPS = 20
#: The longest step the fixed-step scheme takes [s], whatever the output rate: the
#: step at which its accuracy is measured (docs/plant.md: the default count at 1 kHz).
MAX_STEP = 1e-3
#: The least step the fixed-step scheme takes for accuracy's sake alone [s]
#: (:meth:`Plant.step_limits`' accurate step; stability's floor is ``MIN_STEP``).
ACCURATE_FLOOR = 2.5e-5
#: The most seams the stiff solver stops at, on average a sample: past them (a state
#: chattering on a seam) it steps through the rest.
MAX_STIFF_SEAMS = 4
#: How closely the fixed-step scheme locates a seam of the rates in time [s].
SEAM_TOLERANCE = 1e-9
#: The most seams it locates in one output interval of up to ``MAX_STEP`` (as many
#: times more in a longer one: 50 g bouncing on its fibres' edge crosses it 10-20 times
#: in the 25 ms of a 40 Hz interval): past them (a state chattering on a seam) it steps
#: the rest through at the step of the stiffer side.
MAX_SEAMS = 16


class FixedStepper:
    """The fixed-step scheme over output intervals, each in as many steps as keep it stable.

    An explicit step is stable only within :meth:`Plant.step_limit`, and that moves with
    the state: a light load on the straight tube's fibres rings fast (50 g on the
    prototype: a stable step of 0.48 ms). Each interval is split into the fewest equal
    classical Runge-Kutta steps within ``STABILITY_MARGIN`` of the bound, within
    the accurate step where the load rings (:meth:`Plant.step_limits`, not below
    ``ACCURATE_FLOOR``) and of at most ``MAX_STEP``, counted again every
    ``RECHECK_INTERVALS`` intervals, every ``RECHECK_STEPS`` steps within an interval of
    more (a low output rate: a vent to 0 Pa stiffens the chamber tenfold in 0.1 s), at
    every break of the command profile and at every seam of the rates. Where the
    plant's stiffness follows its commands (:attr:`Plant.stiffness_follows_commands`: a
    flow valve's openings), an interval whose openings moved from those of the last
    count (a new held command, a step, a ramp, a function) is counted at its start and
    checked at its end as at a recheck.

    A seam is where a chamber changes its branch (:meth:`Plant.branches`: the fibres
    that tighten or go slack, p crossing p*, the slack bridge's ends, the straight
    tube meeting the barrel, the valve's flow turning laminar or a flow valve's
    command its sign): there the rates have a kink or a jump, which a
    Runge-Kutta step across it follows to first order only, and the far side may be
    far stiffer (a slack muscle falling onto its fibres). No step is taken across one:
    the step whose stages would cross is cut where the crossing lies, found by
    bisection to ``SEAM_TOLERANCE``, and the rest of the interval is counted again on
    the far side. A profile's break inside an interval splits it too, and the steps
    that end at a break see the command's left limit (a step at 50 ms is the next
    interval's, not the last stage's of the one before).

    The count is checked at the interval's end where a recheck is due, and at the end
    of each ``RECHECK_STEPS`` steps within one: where the step taken was beyond the
    stable bound there, the interval (those steps) is stepped again with the smaller
    count, and where that too ends beyond it the run left stability
    (:class:`Unstable`), never silently.

    Parameters
    ----------
    plant : Plant
    interval : float [s]
        The output interval, > 0.
    steps : int, optional
        Runge-Kutta steps per interval, >= 1: fixed, not checked (the pieces an
        interval's seams and breaks cut it into take as many steps of at most that
        length as they need).
    """

    def __init__(self, plant: Plant, interval: float, steps: int | None = None):
        self.plant = plant
        self.interval = checked('interval', interval, 's')
        if steps is not None and not (isinstance(steps, int) and steps >= 1):
            raise ValueError(f'steps = {steps!r}: expected a whole number >= 1')
        self.fixed = steps
        #: the steps an interval takes at the last count
        self.steps = steps or 1
        #: the longest step the scheme takes [s], from the last count
        self.bound = self.interval / self.steps
        #: how many seams the last interval crossed
        self.seams = 0
        self._branches = None
        self._since = 0
        self._run = 0                 # steps within this interval since the last count
        self._most_seams = MAX_SEAMS * max(1, math.ceil(self.interval / MAX_STEP - 1e-9))
        self._end = None              # the last interval's end: (state, commands, Rates)
        self._counted: tuple = ()     # the commands the last count was made at
        # a flow valve's stiffness follows its openings (Plant.stiffness_follows_commands):
        # where they moved from those of the last count (the node's next command, a
        # step, a ramp, a function), the count is made again at the start and checked
        # at the end
        self._follows = steps is None and plant.stiffness_follows_commands
        #: a profile's break this close to an interval's edge [s] is on it
        self._edge = 1e-9 * self.interval
        #: each chamber's last wall angle, from which its next solve starts
        self.angles = [math.nan] * plant.chambers

    def advance(self, y: np.ndarray, command, time: float) -> tuple[np.ndarray, Rates]:
        """The state one interval after ``time`` [s], and the :class:`Rates` at its start.

        ``command``: a :class:`Profile` or a function of time (evaluated at each
        stage, with a :class:`Profile`'s breaks as seams), or commands held over the
        interval (the node's zero-order hold).

        Raises
        ------
        LeftModel
            Where a stage's state is beyond the model; :class:`TooStiff` where a stable
            step would be below ``MIN_STEP``; :class:`Unstable` where the scheme left
            its stability.
        """
        plant = self.plant
        values = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
        commands = plant.held(command(self._past_edge(command, time)) if callable(command)
                              else command)
        resumed = self._end is not None and self._end[0] == values
        if resumed and self._end[1] == commands:
            start, branches = self._end[2], self._end[3]     # where the last one ended
        else:
            start = plant._rates(values, commands, self.angles)
            branches = plant.branches(values, start)
        if self.fixed is None and (branches != self._branches
                                   or self._since >= RECHECK_INTERVALS
                                   or (self._end is not None and not resumed)
                                   or (self._follows and self._moved(commands))):
            self._count(values, start, branches)
        self._since += 1
        end, rates, reached = self._interval(values, start, branches, command, time)
        if self.fixed is None and (self._since >= RECHECK_INTERVALS
                                   or (self._follows and self._moved(rates.commands))):
            limits = plant.step_limits(np.array(end), rates.commands)
            if self.bound > limits[0]:
                # the state (or a flow valve's openings) grew stiffer within the stretch
                # since the last count: this interval again, at the count of its end
                self._count(end, rates, reached, limits)
                end, rates, reached = self._interval(values, start, branches, command, time)
                limits = plant.step_limits(np.array(end), rates.commands)
                if self.bound > limits[0]:
                    raise Unstable(self.bound, limits[0])
            self._count(end, rates, reached, limits)
        self._end = (end, rates.commands, rates, reached)
        return np.array(end), start

    def _past_edge(self, command, time: float) -> float:
        """``time`` [s], or a profile's break just after it, within the edge's tolerance.

        :meth:`_pieces` takes such a break as on the interval's edge: the interval
        starts on the command from it (a step at ``9 * 0.001`` s is one at 9 ms).
        """
        breaks = getattr(command, 'breaks', ())
        index = bisect.bisect_right(breaks, time + self._edge)
        return breaks[index - 1] if index and breaks[index - 1] > time else time

    def _moved(self, commands: tuple) -> bool:
        """Whether ``commands`` (openings, u in [-1, 1]) are not the last count's."""
        return any(abs(new - old) > 1e-9 for new, old in zip(commands, self._counted))

    def _count(self, values: list, rates: Rates, branches: list,
               limits: tuple | None = None):
        """Count the steps again at ``values`` (``limits``: its step limits, where known)."""
        if limits is None:
            limits = self.plant.step_limits(np.array(values), rates.commands)
        limit, accurate = limits
        if STABILITY_MARGIN * limit < MIN_STEP:
            raise TooStiff(limit)
        bound = min(self.interval, MAX_STEP, STABILITY_MARGIN * limit,
                    max(accurate, ACCURATE_FLOOR))
        self.steps = max(1, math.ceil(self.interval / bound))
        self.bound = bound
        self._branches, self._since, self._run = branches, 0, 0
        self._counted = rates.commands

    def _pieces(self, command, time: float) -> list:
        """The interval's pieces between the profile's breaks: ``(end, left limit)`` [s]."""
        end = time + self.interval
        breaks = getattr(command, 'breaks', ())
        if len(breaks) == 0:              # held commands (the node's): one piece
            return [(end, math.nextafter(end, -math.inf))]
        tolerance = self._edge
        # (sorted: a table's breaks may be thousands, one at each of its times)
        breaks = breaks[bisect.bisect_right(breaks, time + tolerance):
                        bisect.bisect_left(breaks, end + tolerance)]
        ends = [b for b in breaks if b < end - tolerance] + [end]
        last = min([end] + [b for b in breaks if b >= end - tolerance])
        return [(e, math.nextafter(last if e == end else e, -math.inf)) for e in ends]

    def _interval(self, values: list, start: Rates, branches: list, command, time: float):
        """Step one interval from ``values`` (its ``start`` rates and ``branches``).

        Returns the state, its rates and its branches.
        """
        plant, angles = self.plant, self.angles
        state, rates, t = values, start, time
        self.seams = 0
        self._run = 0
        retried = False
        for index, (end, inside) in enumerate(self._pieces(command, time)):
            if index > 0:
                # a break: the rest runs on the command from here on, counted again
                rates = plant._rates(state, plant.held(command(t)), angles)
                branches = plant.branches(state, rates)
                if self.fixed is None:
                    self._count(state, rates, branches)
            while True:
                span = end - t
                steps = max(1, math.ceil(span / self.bound * (1.0 - 1e-12)))
                step = span / steps
                if self.seams >= self._most_seams:
                    state = plant.advance(np.array(state), _left_limited(command, inside),
                                          t, step, rates, steps, angles)[0].tolist()
                    rates = plant._rates(state, self._held(command, inside, end), angles)
                    branches = plant.branches(state, rates)
                    break
                # a long interval (a low output rate) is checked within itself every
                # RECHECK_STEPS steps: a vent stiffens its chamber tenfold in 0.1 s
                run = steps if self.fixed is not None else min(
                    steps, max(1, RECHECK_STEPS - self._run))
                stages = self._commands(command, inside, t, step, run)
                before = (t, state, rates, branches)
                state, rates, done, seam = plant.branch_steps(state, rates, branches, stages,
                                                              step, angles)
                self._run += done
                if not seam and run == steps:
                    break
                if not seam:
                    t = t + run * step
                    limits = plant.step_limits(np.array(state), rates.commands)
                    if self.bound > limits[0]:
                        if retried:
                            raise Unstable(self.bound, limits[0])
                        # it grew stiffer within these steps: them again, at the count
                        # of their end
                        self._count(state, rates, branches, limits)
                        t, state, rates, branches = before
                        retried = True
                        continue
                    retried = False
                    self._count(state, rates, branches, limits)
                    continue
                t, state, rates = self._cross(state, rates, branches, command, inside,
                                              t + done * step, step)
                branches = plant.branches(state, rates)
                self.seams += 1
                retried = False               # a new count, on the far side
                if self.fixed is None:
                    self._count(state, rates, branches)
            t = end
        return state, rates, branches

    def _cross(self, state: list, rates: Rates, branches: list, command, inside: float,
               t: float, step: float):
        """From ``state`` at ``t`` across the seam within the next ``step`` [s].

        Bisection of the step's share that keeps its stages on ``branches``, to
        ``SEAM_TOLERANCE``; a step to its near end, and one across. Returns the time,
        the state and the rates beyond the seam.
        """
        plant, angles = self.plant, self.angles
        low, high = 0.0, 1.0
        near = (state, rates)
        while (high - low) * step > SEAM_TOLERANCE:
            share = 0.5 * (low + high)
            trial = plant.branch_steps(state, rates, branches, self._commands(
                command, inside, t, share * step, 1), share * step, angles)
            if trial[3]:
                high = share
            else:
                low, near = share, trial[:2]
        begin = t + low * step
        across = (high - low) * step
        state = plant.advance(np.array(near[0]), _left_limited(command, inside), begin,
                              across, near[1], 1, angles)[0].tolist()
        time = begin + across
        return time, state, plant._rates(state, self._held(command, inside, time), angles)

    def _held(self, command, inside: float, time: float) -> tuple:
        """The commands at ``time`` [s] within a piece that ends before ``inside``."""
        plant = self.plant
        return plant.held(command(min(time, inside)) if callable(command) else command)

    def _commands(self, command, inside: float, time: float, step: float,
                  steps: int) -> list:
        """The commands at each half step of ``steps`` steps from ``time`` [s]."""
        if not callable(command):
            return [list(self.plant.held(command))] * (2 * steps + 1)
        return [list(self._held(command, inside, time + 0.5 * k * step))
                for k in range(2 * steps + 1)]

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


def _left_limited(command, inside: float):
    """``command``, a function of time, held at its value at ``inside`` after it."""
    if not callable(command):
        return command
    return lambda t: command(min(t, inside))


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
    air_mass : ndarray [kg], (samples, chambers), or None
        Each chamber's air mass, where the plant tracks it (:attr:`Plant.tracks_air`).
    tube_pressure : ndarray [Pa], (samples, chambers), or None
        Each supply tube's gauge pressure, where the plant has tubes (:attr:`Plant.tubed`).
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
    air_mass: np.ndarray | None = None
    tube_pressure: np.ndarray | None = None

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
    mass = states[:, plant.air_slice].copy() if plant.tracks_air else None
    tube = states[:, plant.tube_slice].copy() if plant.tubed else None
    return Trace(np.asarray(times, dtype=float), rows['command'], rows['pressure'],
                 rows['force'], rows['length'], states[:, x_index].copy(),
                 states[:, v_index].copy(), rows['mass_flow'], air, status, ended, message,
                 mass, tube)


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

    Each time is a break (the slope changes there): both integrators step to it
    exactly, as to a step's edge, where one between two output samples was stepped
    across (a 2 bar ramp of 0.1 ms at 50.2 ms: 196 Pa off the stiff solution).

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
    return Profile(value, times)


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
        For a duration, rate, step or method out of range, a command that is not
        finite, or an initial state beyond the model (the message names it).
    """
    checked('duration', duration, 's')
    checked('rate', rate, 'Hz')
    profile = command if isinstance(command, Profile) else Profile(command)
    if initial is None:
        initial = plant.at_rest([0.0] * plant.chambers)
    y0 = np.array(initial, dtype=float)
    if y0.shape != (plant.size,) or not np.all(np.isfinite(y0)):
        raise ValueError(f'initial: expected {plant.size} finite values, got {initial!r}')
    try:
        plant.rates(y0, profile(0.0))
    except LeftModel as error:
        raise ValueError(f'initial: a state beyond the model, {error}') from None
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
        steps = round(interval / checked('step', step, 's'))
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
    seams = 0
    for start, stop in zip(edges[:-1], edges[1:]):
        last = stop == end
        samples = times[(times >= start) & ((times <= stop) if last else (times < stop))]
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

        def branches(t, y, inside=inside):
            try:
                return plant.branches(y, plant.rates(y, profile(min(t, inside))))
            except LeftModel:
                return None
        t = start
        close = 0            # seams in a row found within SEAM_TOLERANCE of the restart
        while True:
            # each seam of the rates (a chamber's branch that changes) ends the solve,
            # located to the dense output's precision, and the next starts from there
            wanted = np.union1d(samples[samples > t] if t > start else samples, [stop])
            event, until = None, stop
            if close >= 2:
                # a state that slides along a seam (or chatters on it): to the next
                # sample without stopping at seams
                until = float(wanted[0]) if wanted[0] > t else stop
                wanted, close = wanted[wanted <= until], 0
            elif seams < MAX_STIFF_SEAMS * len(times):
                here = branches(t, y)

                def crossing(t, y, here=here):
                    codes = branches(t, y)
                    return 1.0 if codes is None or codes == here else -1.0
                crossing.terminal = True
                event = crossing
            try:
                result = solve_ivp(rates, (t, until), y, method=method, t_eval=wanted,
                                   jac=jacobian, rtol=rtol, atol=rtol * scale,
                                   events=event, dense_output=event is not None)
                if result.status == 1:
                    # the state at the seam not from the dense output, whose polynomial
                    # spans the kink (1.4e-6 of a fill's air lost at p*), but solved
                    # again from the last step before it, which ends there
                    t_seam = float(result.t_events[0][0])
                    steps = result.sol.ts
                    t_last = float(steps[steps < t_seam].max(initial=t))
                    last = result.sol(t_last) if t_last > t else y
                    again = solve_ivp(rates, (t_last, t_seam), last, method=method,
                                      jac=jacobian, rtol=rtol, atol=rtol * scale)
                    if again.status != 0:
                        result.status, result.message = again.status, again.message
                    else:
                        seam_state = again.y[:, -1]
            except (ValueError, np.linalg.LinAlgError) as failure:
                # scipy's own refusal of a Jacobian or a step that overflowed: where the
                # run got to stands, with why it stopped
                error = left.get('error')
                return _trace(plant, times[:len(states)], states, profile,
                              error.status if error else Status.NOT_CONVERGED,
                              str(error) if error else f'{method} failed: {failure}')
            keep = np.isin(result.t, samples)
            # (scipy gives a list, not an array, where no sample came before the seam)
            states.extend(np.reshape(result.y, (len(y), len(result.t))).T[keep])
            if result.status == 1:
                close = close + 1 if t_seam - t < SEAM_TOLERANCE else 0
                t, y = t_seam, seam_state
                seams += 1
                continue
            if result.status == 0 and until < stop:
                t, y = until, result.y[:, -1]
                continue
            if result.status != 0:
                error = left.get('error')
                return _trace(plant, times[:len(states)], states, profile,
                              error.status if error else Status.NOT_CONVERGED,
                              str(error) if error else result.message)
            y = result.y[:, -1]
            break
    return _trace(plant, times[:len(states)], states, profile)


def _scales(plant, y0):
    """The states' absolute scales for the solver's tolerance."""
    pressure, regulated, x_index, v_index, drawn = plant._layout
    scale = np.ones(plant.size)
    scale[pressure] = 1e5
    scale[regulated] = 1.0 if plant.spooled else 1e5     # a spool's opening, or a pressure
    if isinstance(plant.load, JointLoad):
        scale[x_index], scale[v_index] = 1.0, 10.0
    else:
        scale[x_index], scale[v_index] = plant.muscles[0].initial_length, 1.0
    reference = plant.muscles[0]
    scale[drawn] = scale[plant.air_slice] = (
        1e5 * math.pi * reference.end_cap_radius ** 2 * reference.initial_length / (
            AIR_GAS_CONSTANT * plant.temperature))
    # a tube's pressure as a chamber's; its flow as that air in 10 ms
    scale[plant.tube_slice] = 1e5
    scale[plant.line_slice] = 100.0 * scale[drawn][0]
    return scale
