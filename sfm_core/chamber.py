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
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .equilibrium import curve_point, shape_functions, SMALL_ANGLE
from .params import MuscleParameters
from .results import Equilibrium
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
    phi and l (:func:`sfm_core.equilibrium.state`), and the equilibrium curve fixes phi:
    dphi/dp = 1 / (dp/dphi), dphi/dl = -(dp/dl) / (dp/dphi). NaN where the record holds
    no equilibrium.
    """
    c = params.constants
    phi, length, pressure = float(record.phi), float(record.length), float(record.pressure)
    r0 = c.end_cap_radius
    if not record.status.has_equilibrium or not math.isfinite(phi):
        return VolumeSlopes(math.nan, math.nan)
    if phi == 0.0:
        return VolumeSlopes(0.0, math.pi * r0 * r0)      # the straight tube's cylinder
    a, d, _, _, d_slope, sin_phi, cos_phi = shape_functions(phi)
    h = _h(phi, d_slope)
    h_slope = 0.5 * _d_curvature(phi, d, d_slope, sin_phi, cos_phi)
    volume_per_length = math.pi * (r0 * r0 + length * r0 * d + 0.75 * length ** 2 * h)
    volume_per_phi = math.pi * length ** 2 * (0.5 * r0 * d_slope + 0.25 * length * h_slope)
    # the curve's pressure in phi and l, as sfm_core.equilibrium.force_sensitivities
    point = curve_point(c, length, phi, False)
    pushed = 0.25 * length * d + r0
    pressure_per_length = (c.quarter_membrane * a + c.fibre_sum * sin_phi / length ** 2
                           - pressure * 0.25 * d) / pushed
    phi_per_pressure = 1.0 / point.pressure_slope
    return VolumeSlopes(volume_per_phi * phi_per_pressure,
                        volume_per_length - volume_per_phi * pressure_per_length
                        * phi_per_pressure)


def _h(phi: float, d_slope: float) -> float:
    """The volume's h = (d' - 2/3) / 2 (its own series at small phi, as in state)."""
    if phi < SMALL_ANGLE:
        x = phi * phi
        return x * (2 / 15 + x * (2 / 63 + x * (4 / 675 + x * (2 / 2079 + x * (
            2764 / 19348875 + x * 4 / 200475)))))
    return 0.5 * d_slope - 1.0 / 3.0


def _d_curvature(phi: float, d: float, d_slope: float, sin_phi: float,
                 cos_phi: float) -> float:
    """The curvature d'' = 2 (d - sin phi cos phi d') / sin^2 phi (a series at small phi)."""
    if phi < SMALL_ANGLE:
        x = phi * phi
        # the derivative of d' = 2/3 + 4/15 x + 4/63 x^2 + ... term by term
        return phi * (8 / 15 + x * (16 / 63 + x * (48 / 675 + x * (32 / 2079 + x * (
            55280 / 19348875 + x * 96 / 200475)))))
    return 2.0 * (d - sin_phi * cos_phi * d_slope) / (sin_phi * sin_phi)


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
