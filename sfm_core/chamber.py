"""The chamber in time: its air, its exact volume and how that volume moves.

The chamber holds the air mass m = P V / (R T), with P the absolute pressure and
V(p, l) the model's exact volume at the gauge pressure p and the length l (the solid of
revolution of the wall's arc, or the straight tube's cylinder). A valve's mass flow q
changes it; the air's state follows a polytropic law P V^n = const for a closed
chamber, n between 1 (isothermal: the wall keeps the air at its temperature) and 1.4
(adiabatic: no heat exchanged in the time of a stroke). With the volume's own rate
dV/dt = dV/dp dp/dt + dV/dl dl/dt the pressure's rate is

    dp/dt = n (R T q - P dV/dl dl/dt) / (V + n P dV/dp),

the balance of Richer and Hurmuzlu (2000) with one exponent for filling and venting.
The default exponent is 1.2: a muscle's thin rubber wall and small volume exchange heat
fast enough that measured fills lie between the two ends, nearer isothermal for slow
strokes; the isothermal n = 1 conserves the air exactly, d(P V / (R T))/dt = q.

A slack muscle (l < l0 below the pressure that tightens its fibres) has no equilibrium
in the model, yet its chamber holds air. :func:`muscle_point` bridges it: the
cylinder pi r0^2 l up to the inflation pressure p* (below it the tube hugs its caps),
then a volume linear in the pressure up to the barrel whose fibres just tighten (T = 0,
fibre length l0) at the pressure where the model's curve reaches it. The bridge is
continuous with the model on both sides and pulls nothing; it is the plant's
assumption, not the paper's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .equilibrium import curve_point, state, volume_sensitivities
from .kernel import chamber_kernel
from .params import MuscleParameters
from .results import STATUS_OF_CODE, Equilibrium, Status
from .solve import solve_force

#: The specific gas constant of dry air [J/(kg K)].
AIR_GAS_CONSTANT = 287.058
#: The temperature of the air the model assumes where none is given [K] (20 degrees C).
ROOM_TEMPERATURE = 293.15
#: The ambient (atmospheric) pressure where none is given [Pa].
AMBIENT_PRESSURE = 101325.0
#: The default polytropic exponent (see the module's docstring).
DEFAULT_EXPONENT = 1.2


class VolumeSlopes(NamedTuple):
    """How the chamber's volume moves at an equilibrium.

    Attributes
    ----------
    per_pressure : float [m^3/Pa]
        dV/dp at constant length: 0 on the straight branch.
    per_length : float [m^2]
        dV/dl at constant pressure: pi r0^2 on the straight branch.
    """

    per_pressure: float
    per_length: float


def volume_slopes(params: MuscleParameters, record: Equilibrium) -> VolumeSlopes:
    """dV/dp and dV/dl at a scalar equilibrium, exactly, by the implicit function theorem.

    On the bulged branch V = pi l (r0^2 + l (r0 d / 2 + l h / 4)) in the wall's angle
    phi and l (:func:`sfm_core.equilibrium.state`), and the equilibrium curve fixes phi
    (:func:`sfm_core.equilibrium.volume_sensitivities`). NaN where the record holds no
    equilibrium.
    """
    phi = float(record.phi)
    if not record.status.has_equilibrium or not math.isfinite(phi):
        return VolumeSlopes(math.nan, math.nan)
    if phi == 0.0:                 # the straight tube's cylinder
        r0 = params.end_cap_radius
        return VolumeSlopes(0.0, math.pi * r0 * r0)
    return VolumeSlopes(*volume_sensitivities(params.constants, float(record.pressure),
                                              float(record.length), phi))


def air_mass(params: MuscleParameters, pressure: float, length: float,
             temperature: float = ROOM_TEMPERATURE,
             ambient: float = AMBIENT_PRESSURE) -> float:
    """The chamber's air mass m = P V / (R T) [kg] at a gauge pressure [Pa] and length [m].

    P = pressure + ambient is absolute; V the model's volume there. NaN where no
    equilibrium holds (the volume is not known).
    """
    record = solve_force(params, pressure, length)
    return (pressure + ambient) * float(record.volume) / (AIR_GAS_CONSTANT * temperature)


def pressure_rate(params: MuscleParameters, record: Equilibrium, mass_flow: float,
                  length_rate: float = 0.0, temperature: float = ROOM_TEMPERATURE,
                  exponent: float = DEFAULT_EXPONENT,
                  ambient: float = AMBIENT_PRESSURE) -> float:
    """dp/dt [Pa/s] of the chamber at ``record`` under a mass flow in [kg/s].

    ``length_rate`` dl/dt [m/s]; ``temperature`` [K] of the air; ``exponent`` n of the
    polytropic law (1 isothermal, 1.4 adiabatic); ``ambient`` [Pa]. NaN where the record
    holds no equilibrium.

    Raises
    ------
    ValueError
        For an exponent outside [1, 1.4] or a temperature that is not above 0 K.
    """
    if not 1.0 <= exponent <= 1.4:
        raise ValueError(f'exponent = {exponent!r}: expected the polytropic n in [1, 1.4]')
    if not temperature > 0.0:
        raise ValueError(f'temperature = {temperature!r} K: expected one above 0 K')
    slopes = volume_slopes(params, record)
    volume = float(record.volume)
    absolute = float(record.pressure) + ambient
    return exponent * (AIR_GAS_CONSTANT * temperature * mass_flow
                       - absolute * slopes.per_length * length_rate) / (
        volume + exponent * absolute * slopes.per_pressure)


class MusclePoint(NamedTuple):
    """What the plant needs of a muscle at a gauge pressure and a length.

    Attributes
    ----------
    pull : float [N]
        The force on the load: F where the muscle pulls, 0 where it cannot.
    pull_per_length, pull_per_pressure : float [N/m], [m^2]
        Its slopes (0 where it does not pull).
    volume : float [m^3]
        The chamber's volume (the slack bridge's where the muscle is slack).
    volume_per_pressure, volume_per_length : float [m^3/Pa], [m^2]
        Its slopes.
    status : Status
        The model's status there (SLACK for the bridge).
    """

    pull: float
    pull_per_length: float
    pull_per_pressure: float
    volume: float
    volume_per_pressure: float
    volume_per_length: float
    status: Status


def muscle_point(params: MuscleParameters, pressure: float, length: float) -> MusclePoint:
    """The muscle's pull, volume and their slopes at ``pressure`` [Pa] and ``length`` [m].

    On the model where it holds an equilibrium (:func:`sfm_core.kernel.chamber_kernel`);
    on the slack bridge (the module's docstring) where the muscle is slack. NaN values
    where the state is beyond the model (NO_EQUILIBRIUM, FIBRE_LIMIT past the fibres'
    reach, invalid input): the status says which.
    """
    pressure, length = float(pressure), float(length)
    values = chamber_kernel(params.constants, pressure, length)
    status = STATUS_OF_CODE[values[0]]
    if status is Status.SLACK and values[4] != values[4]:       # NaN: shorter than l0
        volume, per_pressure = _slack_volume(params, pressure, length)
        h = 1e-7 * length
        if h == 0.0:       # a subnormal length, 1e-7 of which rounds to 0: the caps' tube
            per_length = math.pi * params.end_cap_radius ** 2
        else:
            per_length = (_slack_volume(params, pressure, length + h)[0]
                          - _slack_volume(params, pressure, length - h)[0]) / (2.0 * h)
        return MusclePoint(0.0, 0.0, 0.0, volume, per_pressure, per_length, status)
    return tuple.__new__(MusclePoint, values[1:] + (status,))


def taut_angle(params: MuscleParameters, length: float) -> float:
    """The wall's half-angle phi [rad] at which fibres of length l0 just tighten at ``length``.

    The root of l phi / sin(phi) = l0 (eqs. 7, 8 with lf = l0), for 0 < length < l0;
    by Newton's iteration from the series phi^2 / 6 = l0 / l - 1. pi / 2 where the
    fibres are longer than the half circle's arc, l0 >= pi l / 2: they cannot tighten
    in the model's domain, whose last barrel then ends the slack bridge.
    """
    ratio = params.initial_length / length
    if ratio >= 0.5 * math.pi:
        return 0.5 * math.pi
    phi = min(math.sqrt(6.0 * (ratio - 1.0)), 0.5 * math.pi)
    for _ in range(50):
        sin_phi, cos_phi = math.sin(phi), math.cos(phi)
        value = phi - ratio * sin_phi
        step = value / (1.0 - ratio * cos_phi)
        phi -= step
        if abs(step) <= 1e-15 * phi:
            break
    return phi


def _slack_volume(params: MuscleParameters, pressure: float, length: float):
    """The slack bridge's volume [m^3] and its dV/dp [m^3/Pa] (see the module)."""
    c = params.constants
    cylinder = math.pi * c.end_cap_radius ** 2 * length
    start = c.inflation_pressure
    if pressure <= start or length >= c.initial_length:
        return cylinder, 0.0
    phi = taut_angle(params, length)
    taut_pressure = curve_point(c, length, phi, False).pressure
    taut_volume = state(c, taut_pressure, length, phi).volume
    if taut_pressure <= start:
        return taut_volume, 0.0
    per_pressure = (taut_volume - cylinder) / (taut_pressure - start)
    if pressure >= taut_pressure:
        return taut_volume, 0.0
    return cylinder + per_pressure * (pressure - start), per_pressure
