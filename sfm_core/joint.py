"""The antagonistic joint: a flexor and an extensor muscle on one pulley.

A muscle only pulls, so a joint is driven by a pair on a pulley (or lever) of radius r.
At the joint angle theta [rad] (positive in flexion) the muscles' lengths are

    l1 = L1 - r theta   (flexor),    l2 = L2 + r theta   (extensor),

and the joint feels the torque and the stiffness

    tau = r (F1 - F2)                 [N m], positive in flexion,
    K = -dtau/dtheta = r^2 (k1 + k2)  [N m/rad], k_i = dF_i/dl_i at constant pressure.

Co-contraction (both pressures up) raises K at the same tau: that is what the inverse
solves use. A muscle that cannot pull at its length and pressure (slack, or below its
threshold pressure) goes slack: it adds neither force nor stiffness. A muscle stretched
past its rest length l0 pulls at 0 Pa already, through its taut fibres (the straight
tube, N Ef Af (l / l0 - 1), with the stiffness N Ef Af / l0): near the ends of a range
that stretches one, that passive pull sets the joint's torque and stiffness, and the
least a muscle can pull is its pull at 0 Pa, not 0 N.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from .equilibrium import curve_point, fibre_strain, shape_functions
from .parameter_file import JOINT_NODE_SETTINGS, FileSchema, load_file
from .params import PARAMETER_SPECS, MuscleParameters, ParameterSpec, check_value, spec_types
from .results import Equilibrium, Status, as_float, scalar_floats
from .joint_kernel import series_strain_angle, wall_angle_newton
from .solve import equilibrium_at, solve_force, solve_pressure, stiffness

#: Iterations of the co-contraction search before it gives up (NOT_CONVERGED).
MAX_ITERATIONS = 100
#: Intervals the co-contraction range is sampled in: the stiffness need not rise
#: monotonically along it.
_SAMPLES = 16
_TOLERANCE = 1e-12
_HALF_PI = 0.5 * math.pi


#: The joint's own parameters, beside its two muscles' (``flexor.*``, ``extensor.*``).
JOINT_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec('pulley_radius', 'r', 'm', 'lever arm of both muscles on the joint',
                  1e-5, 10.0),
    ParameterSpec('flexor_length', 'L1', 'm', "the flexor's length at angle 0", 1e-5, 100.0),
    ParameterSpec('extensor_length', 'L2', 'm', "the extensor's length at angle 0",
                  1e-5, 100.0),
    ParameterSpec('min_angle', 'theta_min', 'rad', "the joint's range, lower end (extension)",
                  -math.pi, math.pi),
    ParameterSpec('max_angle', 'theta_max', 'rad', "the joint's range, upper end (flexion)",
                  -math.pi, math.pi),
    ParameterSpec('max_pressure', 'p_max', 'Pa',
                  'highest gauge pressure the supply gives either muscle', 1.0, 1e8),
)
JOINT_FIELDS = tuple(spec.name for spec in JOINT_SPECS)
#: The two muscles' names, as the parameter files nest them.
MUSCLES = ('flexor', 'extensor')
#: The ROS 2 types of a joint file's parameters, the muscles' as ``flexor.name``.
JOINT_TYPES = {**spec_types(JOINT_SPECS),
               **{name: kind for muscle in MUSCLES
                  for name, kind in spec_types(PARAMETER_SPECS, f'{muscle}.').items()}}


@dataclasses.dataclass(frozen=True)
class JointParameters:
    """An antagonistic pair on a pulley; SI units, validated on construction.

    Parameters
    ----------
    pulley_radius : float [m]
        r, the lever arm of both muscles.
    flexor, extensor : MuscleParameters
        The two muscles.
    flexor_length, extensor_length : float [m]
        L1, L2: their lengths at angle 0.
    min_angle, max_angle : float [rad]
        The joint's range; both muscles keep a positive length over it.
    max_pressure : float [Pa]
        The highest gauge pressure the supply gives either muscle.

    Raises
    ------
    ValueError
        For a value outside its range in :data:`JOINT_SPECS`, an empty angle range, or
        a range over which a muscle's length would reach 0.
    """

    pulley_radius: float
    flexor: MuscleParameters
    extensor: MuscleParameters
    flexor_length: float
    extensor_length: float
    min_angle: float
    max_angle: float
    max_pressure: float

    def __post_init__(self) -> None:
        for spec in JOINT_SPECS:
            object.__setattr__(self, spec.name, check_value(spec, getattr(self, spec.name)))
        for name in ('flexor', 'extensor'):
            if not isinstance(getattr(self, name), MuscleParameters):
                raise ValueError(f'{name}: expected MuscleParameters')
        if not self.min_angle < self.max_angle:
            raise ValueError(f'angle range [{self.min_angle!r}, {self.max_angle!r}] rad: '
                             'expected min_angle < max_angle')
        for angle in (self.min_angle, self.max_angle):
            lengths = self.lengths(angle)
            if min(lengths) <= 0.0:
                raise ValueError(f'at {angle} rad the muscles would be {lengths[0]:g} and '
                                 f'{lengths[1]:g} m long: expected both > 0')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'JointParameters':
        """A joint from the names of :data:`JOINT_SPECS` and two mappings of muscle names.

        ``values['flexor']`` and ``values['extensor']`` hold each muscle's parameters
        by the muscle schema's names (as in ``config/joint.yaml``).

        Raises
        ------
        ValueError
            For a missing or unknown name, or an invalid value (the message names it).
        """
        expected = set(JOINT_FIELDS) | set(MUSCLES)
        if set(values) != expected:
            raise ValueError(f'joint parameters: missing {sorted(expected - set(values))}, '
                             f'unknown {sorted(set(values) - expected)}')
        muscles = {}
        for name in MUSCLES:
            if not isinstance(values[name], Mapping):
                raise ValueError(f'{name}: expected a mapping of muscle parameters')
            try:
                muscles[name] = MuscleParameters.from_mapping(values[name])
            except ValueError as error:
                raise ValueError(f'{name}: {error}') from None
        return cls(**{name: values[name] for name in JOINT_FIELDS}, **muscles)

    def as_dict(self) -> dict[str, Any]:
        """The joint as :meth:`from_mapping` takes it (muscles as nested dicts)."""
        values = {name: getattr(self, name) for name in JOINT_FIELDS}
        values.update({name: getattr(self, name).as_dict() for name in MUSCLES})
        return values

    def lengths(self, angle: float) -> tuple[float, float]:
        """``(l1, l2)``, the flexor's and the extensor's lengths at ``angle`` [m]."""
        return (self.flexor_length - self.pulley_radius * angle,
                self.extensor_length + self.pulley_radius * angle)


def joint_from_flat(values: Mapping[str, Any]) -> JointParameters:
    """The joint from ROS parameter names (``pulley_radius``, ``flexor.fibre_area`` ...).

    Raises
    ------
    ValueError
        For an invalid value or set, as :class:`JointParameters` says.
    """
    nested: dict[str, Any] = {name: values[name] for name in JOINT_FIELDS}
    for muscle in MUSCLES:
        nested[muscle] = {spec.name: values[f'{muscle}.{spec.name}']
                          for spec in PARAMETER_SPECS}
    return JointParameters.from_mapping(nested)


#: The joint node's file (``/**/joint_node: ros__parameters:``): config/joint.yaml.
JOINT_FILE = FileSchema('joint_node', JOINT_TYPES, JOINT_NODE_SETTINGS, joint_from_flat)


def load_joint(path: str | Path | None = None) -> JointParameters:
    """A joint from a ROS 2 parameter file (``/**/joint_node: ros__parameters:``).

    The muscles are the nested mappings ``flexor`` and ``extensor``, with the names of
    the muscle schema; the prototype joint (``config/joint.yaml``) when ``path`` is
    omitted. Judged by the joint node's own rule (:mod:`sfm_core.parameter_file`).

    Raises
    ------
    ValueError
        If the file cannot be read, lacks or misnames a parameter, or holds an invalid
        value (the message names the file and the field).
    """
    if path is None:
        from .params import prototype_file
        path = prototype_file().with_name('joint.yaml')
    return load_file(path, JOINT_FILE)


class JointState(NamedTuple):
    """The joint at an angle and two pressures, and what a solve aimed at.

    Attributes
    ----------
    angle : float [rad]
    torque : float [N m]
        tau = r (F1 - F2), positive in flexion. NaN, as the stiffness, where the
        status is neither OK nor STRAIN_LIMIT.
    stiffness : float [N m/rad]
        K = r^2 (k1 + k2).
    flexor_pressure, extensor_pressure : float [Pa]
        Gauge pressures (NaN where a solve found none).
    flexor, extensor : Equilibrium
        Each muscle's equilibrium (NaN values and the joint's status where a solve found
        no pressures, or the angle is invalid).
    reachable_torque, reachable_stiffness : float [N m], [N m/rad]
        For an inverse solve, the reachable target nearest the one asked for (the target
        itself where it is reachable).
    status : Status
        OK, or the first muscle status that makes the joint's state unusable
        (INVALID_INPUT, NO_EQUILIBRIUM, FIBRE_LIMIT, ...), STRAIN_LIMIT, or, for an
        inverse solve, UNREACHABLE.
    """

    angle: float
    torque: float
    stiffness: float
    flexor_pressure: float
    extensor_pressure: float
    flexor: Equilibrium
    extensor: Equilibrium
    reachable_torque: float
    reachable_stiffness: float
    status: Status


def _over_arrays(solve):
    """``solve`` (of floats) over broadcast arrays of its arguments after the joint.

    The joint's solves compose several muscle solves and branch on their statuses, so
    arrays are served point by point: a JointState of arrays comes back, its records
    Equilibrium of arrays, its statuses int8 arrays (as the core's array solves).
    TypeError for arguments that are not numbers.
    """
    @functools.wraps(solve)
    def over_arrays(joint, *values, **options):
        scalars = scalar_floats(*values)
        if scalars is not None:
            return solve(joint, *scalars, **options)
        arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values))
        shape = arrays[0].shape
        states = [solve(joint, *point, **options)
                  for point in zip(*(a.ravel().tolist() for a in arrays))]

        def stacked(column, kind=float):
            return np.array(column, dtype=kind).reshape(shape)

        fields = list(zip(*states))
        for index, name in enumerate(JointState._fields):
            if name in ('flexor', 'extensor'):
                *numbers, status = zip(*fields[index])
                fields[index] = Equilibrium(*map(stacked, numbers), stacked(status, np.int8))
            else:
                fields[index] = stacked(fields[index], np.int8 if name == 'status' else float)
        return JointState(*fields)
    return over_arrays


class _Muscle(NamedTuple):
    force: float           # the pull it adds [N]: 0 where it goes slack
    stiffness: float       # dF/dl it adds [N/m]
    record: Equilibrium


def _pull(params: MuscleParameters, record: Equilibrium) -> _Muscle:
    if record.status.pulls:
        return _Muscle(record.force, stiffness(params, record).force_per_length, record)
    return _Muscle(0.0, 0.0, record)


def _muscle_at_force(params: MuscleParameters, force: float, length: float, bound: float):
    """The muscle pulling ``force`` [N] at ``length`` with the least pressure.

    0 Pa for its pull at 0 Pa, to 1e-12 (0 N, or a stretched muscle's passive pull,
    which a co-contraction's arithmetic knows only to rounding: an inverse solve of a
    hair more would find the pressure past the dip of its pull where it comes back).
    """
    unpressurised = _pull(params, solve_force(params, 0.0, length))
    if abs(max(force, 0.0) - unpressurised.force) <= 1e-12 * unpressurised.force:
        return 0.0, unpressurised
    record = solve_pressure(params, max(force, 0.0), length, bound)
    return record.pressure, _pull(params, record)


def _state(joint, angle, p1, p2, m1, m2, target=None) -> JointState:
    r = joint.pulley_radius
    status = Status.OK
    for muscle in (m1, m2):
        code = muscle.record.status
        if not code.pull_known:
            status = code
            break
        if code is Status.STRAIN_LIMIT:
            status = code
    torque, stiff = r * (m1.force - m2.force), r * r * (m1.stiffness + m2.stiffness)
    if status not in (Status.OK, Status.STRAIN_LIMIT):
        torque = stiff = math.nan       # as the core's records: no values without a state
    reachable = target if target is not None else (torque, stiff)
    return JointState(angle, torque, stiff, p1, p2, m1.record, m2.record, *reachable, status)


@_over_arrays
def joint_forward(joint: JointParameters, angle, flexor_pressure,
                  extensor_pressure) -> JointState:
    """Torque and stiffness at an angle [rad] and two gauge pressures [Pa] (or arrays)."""
    l1, l2 = joint.lengths(angle)
    m1 = _pull(joint.flexor, solve_force(joint.flexor, flexor_pressure, l1))
    m2 = _pull(joint.extensor, solve_force(joint.extensor, extensor_pressure, l2))
    state = _state(joint, angle, flexor_pressure, extensor_pressure, m1, m2)
    if not (math.isfinite(angle) and joint.min_angle <= angle <= joint.max_angle):
        return state._replace(torque=math.nan, stiffness=math.nan, reachable_torque=math.nan,
                              reachable_stiffness=math.nan, status=Status.INVALID_INPUT)
    return state


@_over_arrays
def joint_inverse(joint: JointParameters, angle, torque, stiffness_target) -> JointState:
    """The two pressures that give ``torque`` [N m] and ``stiffness_target`` [N m/rad].

    At ``angle`` [rad]; each argument a float or an array (broadcast together).

    Along the co-contraction of the torque (the flexor's pull F1, the extensor's
    F1 - tau / r) the stiffness, where both muscles pull, rises at mid-range and falls
    near the range's ends (a stretched muscle stiffens less as its pressure grows); so
    one co-contraction gives the target, but for a shallow dip of a few percent near
    the ends, where two can (the one found is then the one Newton reaches from its
    start). Newton on both muscles' wall angles finds it; where it does not settle
    with both pulling (one slack, at the least co-contraction; or a start too far),
    the co-contraction range is sampled (each muscle's pressure by its inverse solve)
    and the first sampled interval that brackets the target is searched by a
    bracketed secant iteration. A stretched muscle's passive pull counts: at 0 Pa it
    pulls through its fibres, and its pressure lowers that pull up to p* (the straight
    tube) before it raises it. Where the target is outside what pressures in
    [0, max_pressure] give, the state is UNREACHABLE with NaN pressures and the
    nearest reachable (torque, stiffness), a state the inverse reaches.
    """
    if not all(math.isfinite(v) for v in (angle, torque, stiffness_target)) or not (
            joint.min_angle <= angle <= joint.max_angle):
        return _unusable(joint, angle, Status.INVALID_INPUT)
    state = _newton(joint, angle, torque, stiffness_target)
    if state is not None:
        return state
    # the least co-contraction (the antagonist at 0 Pa: slack, or pulling what its
    # stretched fibres hold) may be the target itself: both muscles slack, for one
    least = least_co_contraction(joint, angle, torque)
    torque_floor, stiffness_floor = _resolution(joint, angle)
    if least.status.pulls and _close(least.torque, torque, torque, torque_floor) and _close(
            least.stiffness, stiffness_target, stiffness_target, stiffness_floor):
        return least
    span = _torque_span(joint, angle)
    if isinstance(span, Status):
        # no pressures give a state here (a muscle beyond its fibres' reach, or with no
        # equilibrium at the bound): nothing is reachable, and that is the reason
        return _unusable(joint, angle, span)
    low_torque, high_torque = span
    # a hair inside the span: at its very ends one pull is a muscle's strongest, which an
    # inverse solve may round past
    inset = 1e-10 * (high_torque - low_torque)
    reachable_torque = min(max(torque, low_torque + inset), high_torque - inset)
    samples = _samples(joint, angle, reachable_torque, _SAMPLES)
    if not samples:
        return _unreachable(joint, angle, reachable_torque, math.nan)
    stiffnesses = [sample[3].stiffness for sample in samples]
    reachable_stiffness = min(max(stiffness_target, min(stiffnesses)), max(stiffnesses))
    nearest = min((sample[3] for sample in samples),
                  key=lambda state: abs(state.stiffness - stiffness_target))
    if not _close(reachable_torque, torque, high_torque - low_torque):
        # beyond the torque span: the nearest is a state at its end (the stiffness there
        # may jump where the antagonist starts to pull, so not a clamp of the samples')
        return _unreachable(joint, angle, nearest.torque, nearest.stiffness)
    # (a target on the region's edge is reached to rounding: the edge is computed)
    if not _close(reachable_stiffness, stiffness_target, max(stiffnesses)):
        return _unreachable(joint, angle, reachable_torque, reachable_stiffness)
    for left, right in zip(samples, samples[1:]):
        below = left[3].stiffness - stiffness_target, right[3].stiffness - stiffness_target
        if below[0] * below[1] <= 0.0:
            state = _co_contraction_search(joint, angle, torque, stiffness_target,
                                           (left, right), stiffness_floor)
            if state.status is not Status.UNREACHABLE:
                return state
            # the target fell in a jump where a muscle starts to pull: a wider
            # co-contraction may still reach it
            nearest = min((nearest, state),
                          key=lambda s: abs(s.reachable_stiffness - stiffness_target))
    if nearest.status is not Status.UNREACHABLE and _close(
            nearest.stiffness, stiffness_target, stiffness_target):
        return nearest        # the target is a sample, to rounding
    return _unreachable(joint, angle, torque, nearest.reachable_stiffness)


def _samples(joint, angle, torque, count):
    """States along the co-contraction of ``torque`` in ``count`` intervals, ends included.

    With the co-contractions where a stretched muscle is unpressurised or at p* beside
    them.

    ``(flexor pull, p1, p2, JointState)`` each, those with a stiffness only (a pull a
    stretched muscle cannot lower itself to has none).
    """
    least, most = _co_contraction_range(joint, angle, torque)
    pulls = [least[0] + (most[0] - least[0]) * k / count for k in range(1, count)]
    # where a stretched muscle is unpressurised and where its tube opens (p*), its
    # stiffness turns over a sliver of pulls the grid would step across: samples too
    r = joint.pulley_radius
    for params, length, offset in zip((joint.flexor, joint.extensor), joint.lengths(angle),
                                      (0.0, torque / r)):
        if length > params.initial_length:
            for pressure in (0.0, min(params.inflation_pressure, joint.max_pressure)):
                pull = _pull(params, solve_force(params, pressure, length)).force + offset
                if least[0] < pull < most[0]:
                    pulls.append(pull)
    inner = [_at_flexor_force(joint, angle, torque, pull) for pull in sorted(pulls)]
    return [s for s in (least, *inner, most) if math.isfinite(s[3].stiffness)]


class ReachableRegion(NamedTuple):
    """The (torque, stiffness) targets pressures in [0, max_pressure] give at an angle."""

    angle: float                  # [rad]
    torque: np.ndarray            # torques across the reachable span [N m]
    min_stiffness: np.ndarray     # the least stiffness at each [N m/rad]
    max_stiffness: np.ndarray     # the most [N m/rad]


def reachable_region(joint: JointParameters, angle: float, count: int = 21,
                     samples: int = 64) -> ReachableRegion:
    """The reachable (torque, stiffness) region at ``angle`` [rad], for the design tool.

    ``count`` torques across the span from the extensor's strongest pull to the
    flexor's (each at the highest pressure its fibres allow); at each, the least and the
    most stiffness of ``samples`` co-contractions (so a narrow peak between two samples
    can be missed: the inverse solve is exact, this is a picture of the region).

    Raises
    ------
    ValueError
        For an angle outside the joint's range or counts below 2.
    """
    angle = as_float(angle)
    if not (math.isfinite(angle) and joint.min_angle <= angle <= joint.max_angle):
        raise ValueError(f'angle {angle!r} rad: expected one in [{joint.min_angle:g}, '
                         f'{joint.max_angle:g}]')
    if count < 2 or samples < 2:
        raise ValueError(f'count = {count}, samples = {samples}: expected both >= 2')
    span = _torque_span(joint, angle)
    if isinstance(span, Status):
        empty = np.array([])
        return ReachableRegion(angle, empty, empty, empty)
    # the span's ends a hair inside: at the ends themselves one pull is the strongest
    torques = np.linspace(*span, count) * (1.0 - 1e-9)
    low, high = [], []
    for torque in torques:
        stiffnesses = [s[3].stiffness for s in _samples(joint, angle, float(torque), samples)]
        low.append(min(stiffnesses, default=math.nan))
        high.append(max(stiffnesses, default=math.nan))
    return ReachableRegion(angle, torques, np.array(low), np.array(high))


def _close(value, target, scale, floor=0.0) -> bool:
    """``value`` is ``target`` to 1e-9 of ``scale``, or to ``floor`` (a resolution)."""
    return abs(value - target) <= max(1e-9 * abs(scale), floor)


def _resolution(joint, angle):
    """``(torque [N m], stiffness [N m/rad])`` to which double precision knows a state.

    A muscle's pull is N Ef Af times its fibres' strain, which rounding knows to a few
    eps: for very stiff fibres that is more than 1e-9 of the pull.
    """
    pulls = [4.0 * sys.float_info.epsilon * m.fibre_count * m.fibre_stiffness
             for m in (joint.flexor, joint.extensor)]
    r = joint.pulley_radius
    per_length = sum(f / length for f, length in zip(pulls, joint.lengths(angle)))
    return r * sum(pulls), r * r * per_length


def _unreachable(joint, angle, torque, stiff) -> JointState:
    state = _unusable(joint, angle, Status.UNREACHABLE)
    return state._replace(reachable_torque=torque, reachable_stiffness=stiff)


@_over_arrays
def least_co_contraction(joint: JointParameters, angle, torque,
                         min_pressure=0.0) -> JointState:
    """The torque with the least co-contraction: one muscle at ``min_pressure``.

    Both muscles at ``min_pressure`` [Pa] give the torque tau0 = r (F1 - F2) (each pull
    0 where the muscle cannot pull there, its fibres' passive pull where it is
    stretched). For a torque above tau0 the extensor stays at ``min_pressure`` and the
    flexor gets the least pressure that makes up the torque; below it, the other way
    round (at a range's end a stretched flexor's passive pull may exceed the torque
    asked for: the extensor then pulls against it). UNREACHABLE, with the nearest
    reachable torque, where that would need more than ``max_pressure``.
    """
    if not (all(math.isfinite(v) for v in (angle, torque, min_pressure))
            and joint.min_angle <= angle <= joint.max_angle
            and 0.0 <= min_pressure <= joint.max_pressure):
        return _unusable(joint, angle, Status.INVALID_INPUT)
    l1, l2 = joint.lengths(angle)
    r = joint.pulley_radius
    held = (_pull(joint.flexor, solve_force(joint.flexor, min_pressure, l1)),
            _pull(joint.extensor, solve_force(joint.extensor, min_pressure, l2)))
    if not all(muscle.record.status.pull_known for muscle in held):
        return _unusable(joint, angle, next(m.record.status for m in held
                                            if not m.record.status.pull_known))
    flexing = torque >= r * (held[0].force - held[1].force)
    raised = 0 if flexing else 1                 # the muscle that makes up the torque
    against = held[1 - raised]
    params, length = ((joint.flexor, l1), (joint.extensor, l2))[raised]
    needed = against.force + (torque if flexing else -torque) / r
    if needed <= held[raised].force:
        pressure, pulling = min_pressure, held[raised]     # tau0 itself: both held
    else:
        pressure, pulling = _muscle_at_force(params, needed, length, joint.max_pressure)
    if not math.isfinite(pressure):
        strongest = _pull(params, solve_force(
            params, _strongest_pressure(params, length, joint.max_pressure), length))
        nearest = r * (strongest.force - against.force)
        state = _unusable(joint, angle, Status.UNREACHABLE)
        return state._replace(reachable_torque=nearest if flexing else -nearest)
    if flexing:
        return _state(joint, angle, pressure, min_pressure, pulling, against)
    return _state(joint, angle, min_pressure, pressure, against, pulling)


def _unusable(joint, angle, status) -> JointState:
    nan = math.nan
    # both muscles' records: NaN values, and the joint's status (the reason for them)
    record = solve_force(joint.flexor, nan, nan)._replace(status=status)
    return JointState(angle, nan, nan, nan, nan, record, record, nan, nan, status)


def _strongest_pressure(params: MuscleParameters, length: float, bound: float) -> float:
    """The highest pressure up to ``bound`` [Pa] at which the fibres stay in their limit.

    The fibre strain rises with phi, and phi with the pressure on the physical branch:
    the limit is one angle, whose pressure is the equilibrium curve's there.
    """
    if solve_force(params, bound, length).status is not Status.FIBRE_LIMIT:
        return bound
    c = params.constants
    phi = _strain_angle(c, length, c.max_fibre_strain)
    # a hair below the limit, so that the record there is not FIBRE_LIMIT by rounding
    return min(bound, curve_point(c, length, phi, False).pressure * (1.0 - 1e-12))


def _strain_angle(c, length: float, strain: float) -> float:
    """The wall angle [rad] (in [0, pi / 2]) at which the fibre strain is ``strain`` [1].

    The strain (l / l0) b - 1, b = phi / sin phi, rises with phi; b is convex, so Newton
    from the series root (l / l0) (1 + phi^2 / 6) - 1 = strain, which lies right of
    the root, falls to it. 0 where even the straight tube's fibres are strained more.
    """
    phi = series_strain_angle(c, length, strain)
    for _ in range(MAX_ITERATIONS):
        if phi <= 0.0:
            return 0.0
        a, _, b_minus_1, _, _, _, _ = shape_functions(phi)
        step = (fibre_strain(c, length, b_minus_1) - strain) / (length / c.initial_length * a)
        phi = min(phi - step, _HALF_PI)
        if abs(step) <= _TOLERANCE * phi:
            break
    return max(phi, 0.0)


def _pull_spans(joint, angle):
    """Each muscle's ``(least, most)`` pull [N] over the pressures it is given.

    The least is 0 where the muscle is not stretched, and :func:`_weakest_pressure`'s
    pull where it is; the most its pull at the highest usable pressure (0 for a muscle
    slack up to it) or at 0 Pa, whichever is more. Where a muscle's pull is not known
    there (no equilibrium, fibres beyond their reach), that muscle's status instead.
    """
    spans = []
    for params, length in zip((joint.flexor, joint.extensor), joint.lengths(angle)):
        pulls = [_pull(params, solve_force(params, pressure, length)) for pressure in (
            _weakest_pressure(params, length, joint.max_pressure), 0.0,
            _strongest_pressure(params, length, joint.max_pressure))]
        for pull in pulls:
            if not pull.record.status.pull_known:
                return pull.record.status
        # (a stretched muscle's passive pull, at 0 Pa, may be more than at the bound)
        spans.append((pulls[0].force, max(pulls[1].force, pulls[2].force)))
    return spans


def _weakest_pressure(params: MuscleParameters, length: float, bound: float) -> float:
    """The pressure in [0, ``bound``] [Pa] at which a muscle pulls least at ``length``.

    0 for a muscle that is not stretched (it pulls nothing there). A stretched one pulls
    through its straight tube N Ef Af (l / l0 - 1) - p pi r0^2, less as p rises to p*;
    past p* its barrel opens and the pull dips on a little further (the caps' pressure
    load grows faster than the fibres' tension) before it rises: its least is at the
    dip's bottom, the first angle where the equilibrium curve's force turns up.
    """
    c = params.constants
    if not length > c.initial_length:
        return 0.0
    if bound <= c.inflation_pressure:
        return bound
    point = curve_point(c, length, 0.0)
    if not point.force_slope < 0.0:
        return c.inflation_pressure
    # bracket the bottom: angles doubling until the force turns up (or the pressure
    # passes the bound), then bisection on the sign of dF/dphi
    lo, hi = 0.0, 1e-6
    while hi < _HALF_PI:
        point = curve_point(c, length, hi)
        if not (point.force_slope < 0.0 and point.pressure_slope > 0.0
                and point.pressure < bound):
            break
        lo, hi = hi, min(2.0 * hi, _HALF_PI)
    for _ in range(MAX_ITERATIONS):
        middle = 0.5 * (lo + hi)
        if not lo < middle < hi:
            break
        point = curve_point(c, length, middle)
        if point.force_slope < 0.0 and point.pressure_slope > 0.0 and point.pressure < bound:
            lo = middle
        else:
            hi = middle
    return min(curve_point(c, length, lo, False).pressure, bound)


def torque_range(joint: JointParameters, angle: float) -> tuple[float, float]:
    """``(lowest, highest)`` torque [N m] that pressures in [0, max_pressure] give at ``angle``.

    The extensor's most pull against the flexor's least, and the other way round (a
    stretched muscle's least is its passive pull's dip, not 0 N). ``(nan, nan)`` for an
    angle [rad] outside the joint's range or not finite, and where no pressures give a
    state there (a muscle beyond its fibres' reach).
    """
    angle = float(angle)
    if not (math.isfinite(angle) and joint.min_angle <= angle <= joint.max_angle):
        return math.nan, math.nan
    span = _torque_span(joint, angle)
    return (math.nan, math.nan) if isinstance(span, Status) else span


def _torque_span(joint, angle):
    """``(lowest, highest)`` torque [N m] pressures in [0, bound] give at ``angle``.

    The extensor's most pull against the flexor's least, and the other way round; or the
    Status of a muscle whose pull is not known there (:func:`_pull_spans`).
    """
    spans = _pull_spans(joint, angle)
    if isinstance(spans, Status):
        return spans
    (least1, most1), (least2, most2) = spans
    r = joint.pulley_radius
    return r * (least1 - most2), r * (most1 - least2)


def _at_flexor_force(joint, angle, torque, pull):
    """``(pull, p1, p2, state)`` with the flexor pulling ``pull`` [N] for ``torque``."""
    l1, l2 = joint.lengths(angle)
    p1, m1 = _muscle_at_force(joint.flexor, pull, l1, joint.max_pressure)
    p2, m2 = _muscle_at_force(joint.extensor, pull - torque / joint.pulley_radius, l2,
                              joint.max_pressure)
    return pull, p1, p2, _state(joint, angle, p1, p2, m1, m2)


def _co_contraction_range(joint, angle, torque):
    """The least and the most co-contraction that give ``torque`` (two such tuples).

    As the flexor's pull F1, with the extensor's F1 - torque / r: both within the pulls
    their pressures give (:func:`_pull_spans`).
    """
    (least1, most1), (least2, most2) = _pull_spans(joint, angle)
    r = joint.pulley_radius
    least = max(least1, least2 + torque / r)
    most = min(most1, most2 + torque / r)
    # the bound's own pulls, exactly: an inverse solve at them could round past it
    return (_at_flexor_force(joint, angle, torque, least),
            _at_flexor_force(joint, angle, torque, max(least, most * (1.0 - 1e-12))))


def _co_contraction_search(joint, angle, torque, target, ends, floor):
    """The flexor pull between ``ends`` whose stiffness is ``target`` (Illinois).

    ``floor``: the stiffness resolution of :func:`_resolution`.

    The stiffness jumps where the antagonist starts to pull (slack at 0 N, its
    threshold stiffness just above): a target in that gap is unreachable, and the
    nearer side of the gap is the nearest reachable one.
    """
    (a, *_, state_a), (b, *_, state_b) = ends
    fa, fb = state_a.stiffness - target, state_b.stiffness - target
    for state, value in ((state_a, fa), (state_b, fb)):
        if _close(value, 0.0, target, floor):
            return state
    state, width = state_b, abs(b - a)
    for _ in range(MAX_ITERATIONS):
        x = b - fb * (b - a) / (fb - fa)
        if not (a < x < b or b < x < a):
            x = 0.5 * (a + b)
        _, _, _, state = _at_flexor_force(joint, angle, torque, x)
        fx = state.stiffness - target
        if _close(fx, 0.0, target, floor):
            return state
        # (relative to the interval: the least co-contraction may be a pull of 0)
        if abs(b - a) <= _TOLERANCE * width:
            return _unreachable(joint, angle, torque, state.stiffness)
        if (fx > 0.0) == (fb > 0.0):
            fa *= 0.5                 # Illinois: the stale end's weight halves
        else:
            a, fa = b, fb
        b, fb = x, fx
    return state._replace(status=Status.NOT_CONVERGED)


def _newton(joint, angle, torque, target):
    """The state for (``torque``, ``target``) by Newton on the muscles' wall angles, or None.

    :func:`sfm_core.joint_kernel.wall_angle_newton` on the joint's lengths at ``angle``.
    None where it does not settle with both muscles pulling on their physical branches
    within the pressure bound: the sampled search decides then.
    """
    r = joint.pulley_radius
    lengths = joint.lengths(angle)
    point = wall_angle_newton(joint.flexor.constants, lengths[0], joint.extensor.constants,
                              lengths[1], torque / r, target / (r * r))
    if point is None:
        return None
    return _newton_state(joint, angle, lengths, point)


def _newton_state(joint, angle, lengths, point):
    """The converged :class:`~sfm_core.joint_kernel.NewtonPoint` as a JointState.

    At the muscles' ``lengths`` [m] at ``angle``; None where it is not the answer.
    """
    muscles = (joint.flexor, joint.extensor)
    points = (point.flexor_point, point.extensor_point)
    for params, q in zip(muscles, points):
        if not (q.force > 0.0 and q.pressure_slope > 0.0
                and params.constants.inflation_pressure < q.pressure <= joint.max_pressure):
            return None
    pulls = []
    for params, length, phi, k_i in zip(muscles, lengths,
                                        (point.flexor_angle, point.extensor_angle),
                                        (point.flexor_stiffness, point.extensor_stiffness)):
        record = equilibrium_at(params, length, phi)
        if not record.status.pulls:
            return None
        pulls.append(_Muscle(record.force, k_i, record))
    return _state(joint, angle, points[0].pressure, points[1].pressure, *pulls)
