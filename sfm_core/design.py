"""The design tool: characteristics, design sweeps, optimisation and calibration.

Every function here is a set of forward or inverse solves from :mod:`sfm_core.solve`;
none has model code of its own. Results are named tuples of numpy arrays, SI units.
"""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import numpy as np
from scipy import optimize

from .mckibben import inflated_radius_ratio, mckibben_force
from .params import PARAMETER_SPECS, MuscleParameters
from .results import EQUILIBRIUM_STATUSES, Equilibrium, Status
from .solve import solve_force, threshold_pressure

Progress = Callable[[int, int], None]


def _pulling_force(record: Equilibrium) -> np.ndarray:
    """Force where an equilibrium holds (negative where the muscle would push), else NaN.

    Past the fibres' strain limit the values are still the exact equilibrium: they are
    drawn, as those past the rubber's are.
    """
    return np.where(np.isin(record.status, EQUILIBRIUM_STATUSES), record.force, np.nan)


# -- characteristics (paper Figs. 4 and 7) ---------------------------------------------

class Characteristic(NamedTuple):
    """Force over a grid of pressure x contraction.

    Attributes
    ----------
    pressure : ndarray [Pa], shape (P,)
    contraction : ndarray [1], shape (C,)
    force : ndarray [N], shape (P, C)
        NaN where no equilibrium holds.
    max_strain : ndarray [1], shape (P, C)
    max_radius : ndarray [m], shape (P, C)
        The barrel's widest radius (NaN where no equilibrium holds).
    status : ndarray of Status codes, shape (P, C)
    threshold_pressure : ndarray [Pa], shape (C,)
        Gauge pressure below which the muscle cannot pull, per contraction.
    """

    pressure: np.ndarray
    contraction: np.ndarray
    force: np.ndarray
    max_strain: np.ndarray
    max_radius: np.ndarray
    status: np.ndarray
    threshold_pressure: np.ndarray


def characteristic(params: MuscleParameters, pressures: Sequence[float],
                   contractions: Sequence[float]) -> Characteristic:
    """Force vs contraction at several pressures (Fig. 4), or vs pressure (Fig. 7).

    Parameters
    ----------
    params : MuscleParameters
    pressures : sequence of float [Pa]
        Gauge pressures.
    contractions : sequence of float [1]
        Contraction ratios (l0 - l) / l0.
    """
    pressures = np.asarray(pressures, dtype=float)
    contractions = np.asarray(contractions, dtype=float)
    lengths = params.initial_length * (1.0 - contractions)
    record = solve_force(params, pressures[:, None], lengths[None, :])
    return Characteristic(pressures, contractions, _pulling_force(record),
                          record.max_strain, record.max_radius, record.status,
                          threshold_pressure(params, lengths))


def mckibben_forces(pressure, contraction, inflated_radius, rest_radius, braid_angle,
                    correction=1.0):
    """A McKibben muscle's pull beside the straight-fibres muscle, in two views [N].

    ``(same rest radius, same inflated radius)``: a McKibben muscle of the same rest
    radius r0 flatters the straight-fibres muscle, whose barrel swells to several times
    r0; one whose braid swells at this contraction to the barrel's ``inflated_radius``
    takes the same room. NaN where no barrel radius is known.
    """
    same_rest = mckibben_force(pressure, contraction, rest_radius, braid_angle, correction)
    rest = inflated_radius / inflated_radius_ratio(contraction, braid_angle, correction)
    same_room = (mckibben_force(pressure, contraction, rest, braid_angle, correction)
                 if np.isfinite(rest) and rest > 0.0 else math.nan)
    return float(same_rest), float(same_room)


# -- design sweeps (paper Figs. 8-11) ---------------------------------------------------

class Sweep(NamedTuple):
    """Force and maximum strain over a design parameter, pressures and contractions.

    Attributes
    ----------
    parameter : str
        ``'initial_length'`` or ``'radius'`` (chamber and end-cap radius together).
    values : ndarray [m], shape (V,)
    pressure : ndarray [Pa], shape (P,)
    contraction : ndarray [1], shape (C,)
    force : ndarray [N], shape (V, P, C)
    max_strain : ndarray [1], shape (V, P, C)
    strain_limit : float [1]
        ``max_strain`` of the parameters, drawn on the strain plots.
    """

    parameter: str
    values: np.ndarray
    pressure: np.ndarray
    contraction: np.ndarray
    force: np.ndarray
    max_strain: np.ndarray
    strain_limit: float


def _design(params: MuscleParameters, parameter: str, value: float) -> MuscleParameters:
    if parameter == 'initial_length':
        return params.replace(initial_length=value)
    if parameter == 'radius':
        return params.replace(chamber_radius=value, end_cap_radius=value)
    raise ValueError(f"sweep parameter {parameter!r}: expected 'initial_length' or 'radius'")


def sweep(params: MuscleParameters, parameter: str, values: Sequence[float],
          pressures: Sequence[float], contractions: Sequence[float],
          progress: Progress | None = None) -> Sweep:
    """Force and strain as ``parameter`` varies (Figs. 8, 9: length; 10, 11: radius).

    Parameters
    ----------
    params : MuscleParameters
        The other parameters. For ``'radius'`` both ri and r0 take each value, as in
        the paper (ri = r0).
    parameter : {'initial_length', 'radius'}
    values : sequence of float [m]
    pressures : sequence of float [Pa]
    contractions : sequence of float [1]
    progress : callable(done, total), optional
        Called after each value, for long sweeps.

    Raises
    ------
    ValueError
        For an unknown parameter or a value the parameter record refuses.
    """
    values = np.asarray(values, dtype=float)
    pressures = np.asarray(pressures, dtype=float)
    contractions = np.asarray(contractions, dtype=float)
    force = np.empty((values.size, pressures.size, contractions.size))
    strain = np.empty_like(force)
    for index, value in enumerate(values):
        muscle = _design(params, parameter, float(value))
        lengths = muscle.initial_length * (1.0 - contractions)
        record = solve_force(muscle, pressures[:, None], lengths[None, :])
        force[index], strain[index] = _pulling_force(record), record.max_strain
        if progress:
            progress(index + 1, values.size)
    return Sweep(parameter, values, pressures, contractions, force, strain,
                 params.max_strain)


# -- design optimisation ----------------------------------------------------------------

class Design(NamedTuple):
    """The outcome of :func:`optimise`.

    Attributes
    ----------
    feasible : bool
        True when the design meets the target force within the strain limit.
    params : MuscleParameters
        The best design found (ri = r0 = ``radius``).
    initial_length, radius : float [m]
    force : float [N]
        Its force at the design point (pressure, contraction).
    force_margin : float [1]
        force / target - 1 (negative: short of the target).
    max_strain : float [1]
        The largest hoop strain over the working range.
    strain_margin : float [1]
        1 - max_strain / params.max_strain (negative: over the limit).
    message : str
    """

    feasible: bool
    params: MuscleParameters
    initial_length: float
    radius: float
    force: float
    force_margin: float
    max_strain: float
    strain_margin: float
    message: str


def _working_strain(muscle: MuscleParameters, pressure: float, contraction: float) -> float:
    """The largest hoop strain over the working range of a design [1].

    Pressures up to ``pressure`` and contractions up to ``contraction``, on a grid:
    strain grows with both, so the corner usually rules. Infinite where any point of
    the range has no equilibrium.
    """
    pressures = np.linspace(0.25, 1.0, 4) * pressure
    lengths = muscle.initial_length * (1.0 - np.linspace(0.0, contraction, 5))
    record = solve_force(muscle, pressures[:, None], lengths[None, :])
    strain = np.where(np.isin(record.status, EQUILIBRIUM_STATUSES), record.max_strain, 0.0)
    if np.any(record.status == Status.NO_EQUILIBRIUM):
        return math.inf
    return float(np.max(strain))


def _evaluate_design(params, length, radius, pressure, contraction):
    muscle = _design(_design(params, 'initial_length', length), 'radius', radius)
    record = solve_force(muscle, pressure, length * (1.0 - contraction))
    force = record.force if record.status.has_equilibrium else -math.inf
    return muscle, force, _working_strain(muscle, pressure, contraction)


def optimise(params: MuscleParameters, target_force: float, contraction: float,
             pressure: float, length_bounds=(0.02, 0.5), radius_bounds=(0.002, 0.05),
             grid: int = 15, progress: Progress | None = None) -> Design:
    """The smallest muscle (initial length, radius ri = r0) that meets a target force.

    Minimises the chamber's volume pi r^2 l0 subject to a pull of at least
    ``target_force`` at (``pressure``, ``contraction``) and a hoop strain within
    ``params.max_strain`` over the working range (pressures up to ``pressure``,
    contractions up to ``contraction``): a grid search for the smallest feasible cell,
    then SLSQP from it. Where no design in the bounds meets the target, the one that
    pulls hardest within the strain limit is returned, with ``feasible`` False.

    Parameters
    ----------
    params : MuscleParameters
        Materials and fibres; length and radius are the unknowns.
    target_force : float [N]
    contraction : float [1]
    pressure : float [Pa]
        Supply pressure (gauge).
    length_bounds, radius_bounds : (float, float) [m]
    grid : int
        Points per axis of the initial grid search.
    progress : callable(done, total), optional

    Raises
    ------
    ValueError
        For bounds that are not increasing and positive, or a bad target or point.
    """
    for name, (low, high) in (('length_bounds', length_bounds),
                              ('radius_bounds', radius_bounds)):
        if not 0.0 < low < high:
            raise ValueError(f'{name} = ({low}, {high}): expected 0 < low < high [m]')
    if not (math.isfinite(target_force) and target_force > 0.0):
        raise ValueError(f'target_force = {target_force}: expected a finite force > 0 N')
    if not (math.isfinite(pressure) and pressure > 0.0 and 0.0 <= contraction < 1.0):
        raise ValueError(f'pressure = {pressure} Pa, contraction = {contraction}: expected '
                         'p > 0 and 0 <= contraction < 1')
    limit = params.max_strain
    lengths = np.geomspace(*length_bounds, grid)
    radii = np.geomspace(*radius_bounds, grid)
    best_feasible = best_force = None
    for i, length in enumerate(lengths):
        for radius in radii:
            _, force, strain = _evaluate_design(params, length, radius, pressure,
                                                contraction)
            volume = radius * radius * length
            if strain <= limit and force >= target_force and (
                    best_feasible is None or volume < best_feasible[0]):
                best_feasible = (volume, length, radius)
            if strain <= limit and (best_force is None or force > best_force[0]):
                best_force = (force, length, radius)
        if progress:
            progress(i + 1, grid)
    if best_feasible is not None:
        length, radius = _refine_smallest(params, best_feasible[1], best_feasible[2],
                                          target_force, pressure, contraction,
                                          length_bounds, radius_bounds)
    elif best_force is not None:
        _, length, radius = best_force
    else:
        length, radius = lengths[0], radii[0]
    muscle, force, strain = _evaluate_design(params, length, radius, pressure, contraction)
    feasible = strain <= limit * (1.0 + 1e-9) and force >= target_force * (1.0 - 1e-9)
    if feasible:
        # on an active constraint the margin is 0 to rounding: print it as 0, not -0
        force_room = max(force / target_force - 1.0, 0.0)
        strain_room = max(1.0 - strain / limit, 0.0)
        message = (f'meets {target_force:g} N with {100 * force_room:.2f} % force margin '
                   f'and {100 * strain_room:.2f} % strain margin')
    elif best_force is None:
        message = ('no design within the bounds keeps the strain within max_strain '
                   f'({limit:g}) over the working range')
    else:
        message = (f'no design within the bounds meets {target_force:g} N: the strongest '
                   f'pulls {force:.4g} N within the strain limit')
    return Design(bool(feasible), muscle, float(length), float(radius), float(force),
                  float(force / target_force - 1.0), float(strain),
                  float(1.0 - strain / limit), message)


def _refine_smallest(params, length, radius, target_force, pressure, contraction,
                     length_bounds, radius_bounds):
    """SLSQP from a feasible grid cell towards the smallest feasible volume."""
    scale = np.array([length, radius])
    limit = params.max_strain

    def evaluate(x):
        return _evaluate_design(params, *(x * scale), pressure, contraction)

    def volume(x):
        return x[0] * x[1] * x[1]

    constraints = [{'type': 'ineq', 'fun': lambda x: evaluate(x)[1] / target_force - 1.0},
                   {'type': 'ineq', 'fun': lambda x: 1.0 - evaluate(x)[2] / limit}]
    bounds = [(length_bounds[0] / length, length_bounds[1] / length),
              (radius_bounds[0] / radius, radius_bounds[1] / radius)]
    result = optimize.minimize(volume, np.ones(2), method='SLSQP', bounds=bounds,
                               constraints=constraints,
                               options={'ftol': 1e-12, 'maxiter': 200})
    _, force, strain = evaluate(result.x)
    # SLSQP ends on the active constraints, to rounding: accept 1e-9 relative there
    if (force >= target_force * (1.0 - 1e-9) and strain <= limit * (1.0 + 1e-9)
            and volume(result.x) < 1.0):
        return tuple(result.x * scale)
    return length, radius


# -- calibration --------------------------------------------------------------------------

class Measurements(NamedTuple):
    """Measured rows: gauge pressure [Pa], length [m], force [N] (1-d arrays)."""

    pressure: np.ndarray
    length: np.ndarray
    force: np.ndarray


#: Bounds of a measured row, beyond which it is no measurement of a muscle.
_MAX_PRESSURE = 1e8            # [Pa], 1000 bar
_MAX_FORCE = 1e9               # [N]
_MAX_STRETCH = 10.0            # lengths up to this many initial lengths


def read_measurements(path: str | Path, initial_length: float) -> Measurements:
    """Read a CSV of measurements with a header row.

    Columns: ``pressure`` [Pa, gauge], ``force`` [N], and either ``length`` [m] or
    ``contraction`` [1] (converted with ``initial_length``). Extra columns are ignored.

    Raises
    ------
    ValueError
        Naming the row and column at fault: a missing, duplicated or ambiguous column
        (both length and contraction), an empty or non-numeric cell, a value that is
        not finite, a pressure not in (0, 1e8] Pa, a length not in (0, 10 l0], a
        contraction not in [0, 1), a force beyond 1e9 N, fewer than three rows.
    """
    path = Path(path)
    try:
        with path.open(newline='') as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f'cannot read {path}: {error}') from None
    if not rows:
        raise ValueError(f'{path}: empty file, expected a header row')
    header = [name.strip().lower() for name in rows[0]]
    for name in ('pressure', 'length', 'contraction', 'force'):
        places = [str(i + 1) for i, column in enumerate(header) if column == name]
        if len(places) > 1:
            raise ValueError(f'{path}: row 1: column {name!r} appears {len(places)} times '
                             f'(columns {", ".join(places)})')
    if 'length' in header and 'contraction' in header:
        raise ValueError(f'{path}: row 1: both length (column {header.index("length") + 1})'
                         f' and contraction (column {header.index("contraction") + 1}); '
                         'give one of them')
    geometry = 'length' if 'length' in header else 'contraction'
    for name in ('pressure', geometry, 'force'):
        if name not in header:
            raise ValueError(f'{path}: row 1: missing column {name!r} (header: {rows[0]}); '
                             'expected pressure, force and length or contraction')
    columns = {name: header.index(name) for name in ('pressure', geometry, 'force')}
    rules = {
        'pressure': (lambda v: 0.0 < v <= _MAX_PRESSURE, f'expected (0, {_MAX_PRESSURE:g}] Pa'),
        'length': (lambda v: 0.0 < v <= _MAX_STRETCH * initial_length,
                   f'expected (0, {_MAX_STRETCH * initial_length:g}] m'),
        'contraction': (lambda v: 0.0 <= v < 1.0, 'expected [0, 1)'),
        'force': (lambda v: abs(v) <= _MAX_FORCE, f'expected at most {_MAX_FORCE:g} N'),
    }
    values = {name: [] for name in columns}
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        for name, index in columns.items():
            cell = row[index].strip() if index < len(row) else ''
            where = f'{path}: row {number}, column {index + 1} ({name})'
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f'{where}: {cell!r} is not a number') from None
            if not math.isfinite(value):
                raise ValueError(f'{where}: {cell!r} is not finite')
            valid, expected = rules[name]
            if not valid(value):
                raise ValueError(f'{where}: {cell} is out of range, {expected}')
            values[name].append(value)
    if len(values['force']) < 3:
        raise ValueError(f'{path}: {len(values["force"])} data rows; need at least 3')
    length = np.array(values[geometry])
    if geometry == 'contraction':
        length = initial_length * (1.0 - length)
    return Measurements(np.array(values['pressure']), length, np.array(values['force']))


class FitError(ValueError):
    """A calibration that ended at a degenerate answer (the CLI's exit code 3)."""


#: How the errors of measured forces scale: with the force (a load cell's error is
#: mostly a share of its reading: the default), or the same on every row.
WEIGHTINGS = ('relative', 'absolute')
#: The Cauchy loss's scale, in the rows' normalised residuals: 5 % of the force (or
#: of the median force); rows further off count less and less.
_LOSS_SCALE = 0.05


class Fit(NamedTuple):
    """The outcome of :func:`calibrate`.

    Attributes
    ----------
    params : MuscleParameters
        The calibrated parameters (geometry as given; E and Af rescaled).
    rubber_stiffness, fibre_stiffness : float [N/m], [N]
        The fitted products E s and Ef Af.
    rubber_stiffness_std, fibre_stiffness_std : float
        Their standard errors (see :func:`calibrate`).
    correlation : float [1]
        The correlation of the two estimates.
    residuals : ndarray [N]
        Model minus measured force, per row.
    rms : float [N]
        Root mean square of the residuals.
    rows : int
        Rows fitted.
    outliers : int
        Rows beyond 3 robust standard deviations, left out of the standard errors.
    weighting : str
        One of :data:`WEIGHTINGS`.
    """

    params: MuscleParameters
    rubber_stiffness: float
    fibre_stiffness: float
    rubber_stiffness_std: float
    fibre_stiffness_std: float
    correlation: float
    residuals: np.ndarray
    rms: float
    rows: int
    outliers: int
    weighting: str


def _with_products(params: MuscleParameters, rubber: float, fibre: float):
    """Parameters with E s = ``rubber`` and Ef Af = ``fibre``, s and Ef kept."""
    return params.replace(rubber_youngs_modulus=rubber / params.wall_thickness,
                          fibre_area=fibre / params.fibre_youngs_modulus)


def calibrate(params: MuscleParameters, data: Measurements,
              weighting: str = 'relative') -> Fit:
    """Fit E s and Ef Af (all the data can identify) to measured forces, robustly.

    The model depends on E and s only through E s, and on Ef and Af only through
    Ef Af; geometry (l0, ri, r0, N) stays as given. The fit is a nonlinear least squares
    in the logarithms of the two products (so they stay positive) of the residuals
    normalised by each row's expected error: a share of the modelled force with
    ``weighting='relative'`` (noise that grows with the force, as a load cell's does;
    at least 5 % of the median force), the median force with ``'absolute'``. A Cauchy
    loss (scale 5 %), whose pull falls off for rows far from the model, keeps outliers
    from moving the estimates. The standard errors come from the
    Jacobian and the residuals of the rows within 3 robust standard deviations (1.4826
    times the median absolute deviation of the normalised residuals); the rows beyond
    are counted as outliers and inflate them no more than they move the estimates.
    Where the model gives no pull at a measured point its force counts as 0.

    Raises
    ------
    FitError
        If the fit ends at a degenerate answer: the model pulls at no row, a product
        at its bound, or a Jacobian too close to singular to give errors.
    ValueError
        If the data hold fewer than three rows, or the weighting is unknown.
    """
    if data.force.size < 3:
        raise ValueError(f'{data.force.size} measurements; need at least 3')
    if weighting not in WEIGHTINGS:
        raise ValueError(f'weighting = {weighting!r}: expected one of {", ".join(WEIGHTINGS)}')
    scale = float(np.median(np.abs(data.force)))
    if not scale > 0.0:
        raise FitError('the median measured force is 0 N: nothing to calibrate on')
    start = np.log([params.rubber_youngs_modulus * params.wall_thickness,
                    params.fibre_stiffness])
    # the products may range as far as the parameter record lets E and Af range
    specs = {spec.name: spec for spec in PARAMETER_SPECS}
    low = np.log([specs['rubber_youngs_modulus'].minimum * params.wall_thickness,
                  specs['fibre_area'].minimum * params.fibre_youngs_modulus])
    high = np.log([specs['rubber_youngs_modulus'].maximum * params.wall_thickness,
                   specs['fibre_area'].maximum * params.fibre_youngs_modulus])

    def model(log_products):
        muscle = _with_products(params, *np.exp(log_products))
        record = solve_force(muscle, data.pressure, data.length)
        # the strain limits do not change what the muscle pulls: only the model's limits
        return np.fmax(_pulling_force(record), 0.0)

    def residual(log_products):
        forces = model(log_products)
        # each row's expected error: a share of the force the model expects there (not of
        # the measured one, which an outlier of 0 N would make infinitely precise)
        error = (np.maximum(forces, 0.05 * scale) if weighting == 'relative' else scale)
        return (forces - data.force) / error

    with warnings.catch_warnings(), np.errstate(all='ignore'):
        warnings.simplefilter('ignore')
        result = optimize.least_squares(residual, np.clip(start, low, high),
                                        bounds=(low, high), loss='cauchy',
                                        f_scale=_LOSS_SCALE, diff_step=1e-7, max_nfev=400)
        fitted = model(result.x)
        normalised = residual(result.x)
        step = 1e-6
        jacobian = np.column_stack([(residual(result.x + step * np.eye(2)[k]) - normalised)
                                    / step for k in range(2)])
    names = ('E s', 'Ef Af')
    if not np.any(fitted > 0.0):
        raise FitError(f'the fit ends at E s = {np.exp(result.x[0]):.4g} N/m, Ef Af = '
                       f'{np.exp(result.x[1]):.4g} N, where the model pulls at no measured '
                       'row: the data do not look like this muscle')
    for k, name in enumerate(names):
        if min(result.x[k] - low[k], high[k] - result.x[k]) < 1e-6:
            raise FitError(f'{name} ends at its bound {np.exp(result.x[k]):.4g}: the data '
                           'do not determine it')
    # the errors from the rows the robust fit keeps: within 3 robust standard deviations
    # (from the median absolute residual), so that outliers do not inflate them
    spread = 1.4826 * float(np.median(np.abs(normalised - np.median(normalised))))
    # (no row is an outlier by less than 1e-6 of its force: exact data have no spread)
    kept = np.abs(normalised) <= max(3.0 * spread, 1e-6)
    information = jacobian[kept].T @ jacobian[kept]
    if kept.sum() < 3 or not (np.all(np.isfinite(information))
                              and np.linalg.cond(information) < 1e12):
        raise FitError('the Jacobian at the fit is singular: the data cannot tell E s '
                       'from Ef Af (measure over more pressures and lengths)')
    variance = float(np.sum(normalised[kept] ** 2) / (kept.sum() - 2))
    covariance = np.linalg.inv(information) * variance
    std_log = np.sqrt(np.diag(covariance))
    rubber, fibre = np.exp(result.x)
    residuals = fitted - data.force
    return Fit(_with_products(params, rubber, fibre), float(rubber), float(fibre),
               float(rubber * std_log[0]), float(fibre * std_log[1]),
               float(covariance[0, 1] / (std_log[0] * std_log[1])), residuals,
               float(np.sqrt(np.mean(residuals ** 2))), int(data.force.size),
               int(np.sum(~kept)), weighting)


# -- air ----------------------------------------------------------------------------------

#: Normal pressure of free air [Pa], the reference of normal litres.
NORMAL_PRESSURE = 101325.0


def stroke_air(start: Equilibrium, end: Equilibrium,
               ambient_pressure: float = NORMAL_PRESSURE) -> float:
    """Free air a stroke from ``start`` to ``end`` takes from the supply [normal litres].

    At constant temperature the air in the chamber is (p + p_a) V / p_n normal cubic
    metres (p gauge [Pa], p_a the ambient pressure, p_n normal pressure): the stroke
    takes the difference (negative: it lets air out). NaN where either state has no
    volume.
    """
    def air(state):
        return (state.pressure + ambient_pressure) * state.volume / NORMAL_PRESSURE

    return float(1000.0 * (air(end) - air(start)))
