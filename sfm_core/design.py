"""The design tool: characteristics, design sweeps, optimisation and calibration.

Every function here is a set of forward or inverse solves from :mod:`sfm_core.solve`;
none has model code of its own. Results are named tuples of numpy arrays, SI units.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import numpy as np
from scipy import optimize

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
    status : ndarray of Status codes, shape (P, C)
    threshold_pressure : ndarray [Pa], shape (C,)
        Gauge pressure below which the muscle cannot pull, per contraction.
    """

    pressure: np.ndarray
    contraction: np.ndarray
    force: np.ndarray
    max_strain: np.ndarray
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
                          record.max_strain, record.status,
                          threshold_pressure(params, lengths))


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


def read_measurements(path: str | Path, initial_length: float) -> Measurements:
    """Read a CSV of measurements with a header row.

    Columns: ``pressure`` [Pa, gauge], ``force`` [N], and either ``length`` [m] or
    ``contraction`` [1] (converted with ``initial_length``). Extra columns are ignored.

    Raises
    ------
    ValueError
        Naming the row and column at fault: a missing column, an empty or non-numeric
        cell, a non-finite value, a length <= 0, fewer than three rows.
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
    geometry = 'length' if 'length' in header else 'contraction'
    for name in ('pressure', geometry, 'force'):
        if name not in header:
            raise ValueError(f'{path}: row 1: missing column {name!r} (header: {rows[0]}); '
                             'expected pressure, force and length or contraction')
    columns = {name: header.index(name) for name in ('pressure', geometry, 'force')}
    values = {name: [] for name in columns}
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        for name, index in columns.items():
            cell = row[index].strip() if index < len(row) else ''
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f'{path}: row {number}, column {index + 1} ({name}): '
                                 f'{cell!r} is not a number') from None
            if not math.isfinite(value):
                raise ValueError(f'{path}: row {number}, column {index + 1} ({name}): '
                                 f'{cell!r} is not finite')
            values[name].append(value)
    if len(values['force']) < 3:
        raise ValueError(f'{path}: {len(values["force"])} data rows; need at least 3')
    length = np.array(values[geometry])
    if geometry == 'contraction':
        length = initial_length * (1.0 - length)
    bad = np.flatnonzero(length <= 0.0)
    if bad.size:
        raise ValueError(f'{path}: row {bad[0] + 2}, column {columns[geometry] + 1} '
                         f'({geometry}): gives a length <= 0 m')
    return Measurements(np.array(values['pressure']), length, np.array(values['force']))


class Fit(NamedTuple):
    """The outcome of :func:`calibrate`.

    Attributes
    ----------
    params : MuscleParameters
        The calibrated parameters (geometry as given; E and Af rescaled).
    rubber_stiffness, fibre_stiffness : float [N/m], [N]
        The fitted products E s and Ef Af.
    rubber_stiffness_std, fibre_stiffness_std : float
        Their standard errors, from the Jacobian at the solution.
    residuals : ndarray [N]
        Model minus measured force, per row.
    rms : float [N]
    """

    params: MuscleParameters
    rubber_stiffness: float
    fibre_stiffness: float
    rubber_stiffness_std: float
    fibre_stiffness_std: float
    residuals: np.ndarray
    rms: float


def _with_products(params: MuscleParameters, rubber: float, fibre: float):
    """Parameters with E s = ``rubber`` and Ef Af = ``fibre``, s and Ef kept."""
    return params.replace(rubber_youngs_modulus=rubber / params.wall_thickness,
                          fibre_area=fibre / params.fibre_youngs_modulus)


def calibrate(params: MuscleParameters, data: Measurements) -> Fit:
    """Fit E s and Ef Af (all the data can identify) to measured forces, robustly.

    The model depends on E and s only through E s, and on Ef and Af only through
    Ef Af; geometry (l0, ri, r0, N) stays as given. The fit is a nonlinear least squares
    in the logarithms of the two products (so they stay positive) with a soft-L1 loss,
    which keeps a few outliers from dominating. Where the model gives no pull at a
    measured point its force counts as 0.

    Raises
    ------
    ValueError
        If the data hold fewer than three rows.
    """
    if data.force.size < 3:
        raise ValueError(f'{data.force.size} measurements; need at least 3')
    start = np.log([params.rubber_youngs_modulus * params.wall_thickness,
                    params.fibre_stiffness])
    # the products may range as far as the parameter record lets E and Af range
    specs = {spec.name: spec for spec in PARAMETER_SPECS}
    low = np.log([specs['rubber_youngs_modulus'].minimum * params.wall_thickness,
                  specs['fibre_area'].minimum * params.fibre_youngs_modulus])
    high = np.log([specs['rubber_youngs_modulus'].maximum * params.wall_thickness,
                   specs['fibre_area'].maximum * params.fibre_youngs_modulus])
    scale = max(float(np.median(np.abs(data.force))), 1e-6)

    def model(log_products):
        muscle = _with_products(params, *np.exp(log_products))
        record = solve_force(muscle, data.pressure, data.length)
        # the strain limits do not change what the muscle pulls: only the model's limits
        return np.fmax(_pulling_force(record), 0.0)

    def residual(log_products):
        return (model(log_products) - data.force) / scale

    result = optimize.least_squares(residual, np.clip(start, low, high), bounds=(low, high),
                                    loss='soft_l1', f_scale=0.05, diff_step=1e-7,
                                    max_nfev=400)
    rubber, fibre = np.exp(result.x)
    fitted = model(result.x)
    residuals = fitted - data.force
    # standard errors from the plain (not loss-weighted) Jacobian of the forces
    step = 1e-6
    jacobian = np.column_stack([
        (model(result.x + step * np.eye(2)[k]) - fitted) / step for k in range(2)])
    variance = float(np.sum(residuals ** 2) / max(data.force.size - 2, 1))
    try:
        std_log = np.sqrt(np.diag(np.linalg.inv(jacobian.T @ jacobian) * variance))
    except np.linalg.LinAlgError:
        std_log = np.array([math.inf, math.inf])
    return Fit(_with_products(params, rubber, fibre), float(rubber), float(fibre),
               float(rubber * std_log[0]), float(fibre * std_log[1]), residuals,
               float(np.sqrt(np.mean(residuals ** 2))))
