"""Valves by ISO 6358-1: the mass flow through a sonic conductance, and a flow valve.

ISO 6358-1:2013 describes a pneumatic component by its sonic conductance C
[m^3/(s Pa)], its critical pressure ratio b and its subsonic index m (0.5 where it is
not measured). With the upstream and downstream absolute pressures p1 > p2 and the
upstream temperature T1, the mass flow is

    choked      (p2 / p1 <= b):  q = C rho0 p1 sqrt(T0 / T1)
    subsonic    (p2 / p1 >  b):  q = C rho0 p1 sqrt(T0 / T1) (1 - ((p2/p1 - b) / (1 - b))^2)^m

with the standard reference atmosphere of ISO 8778 (rho0 = 1.185 kg/m^3 at
T0 = 293.15 K). Air flows from the higher pressure to the lower: the flow from 1 to 2
is negative where p2 > p1, and 0 at equal pressures.
"""

from __future__ import annotations

import math
from typing import NamedTuple

#: The density of the standard reference atmosphere, ISO 8778 [kg/m^3].
REFERENCE_DENSITY = 1.185
#: Its temperature [K].
REFERENCE_TEMPERATURE = 293.15


class Conductance(NamedTuple):
    """A component's flow characteristic by ISO 6358-1, validated by :func:`conductance`.

    Attributes
    ----------
    sonic : float [m^3/(s Pa)]
        C, the sonic conductance.
    critical_ratio : float [1]
        b, the critical pressure ratio, in [0, 1).
    subsonic_index : float [1]
        m, the subsonic index (0.5 by default).
    """

    sonic: float
    critical_ratio: float
    subsonic_index: float = 0.5


def conductance(sonic: float, critical_ratio: float, subsonic_index: float = 0.5):
    """A :class:`Conductance`, checked.

    Raises
    ------
    ValueError
        For C not finite and > 0, b outside [0, 1), or m not finite and > 0.
    """
    if not (math.isfinite(sonic) and sonic > 0.0):
        raise ValueError(f'sonic conductance C = {sonic!r} m^3/(s Pa): expected a finite '
                         'number > 0')
    if not 0.0 <= critical_ratio < 1.0:
        raise ValueError(f'critical pressure ratio b = {critical_ratio!r}: expected one in '
                         '[0, 1)')
    if not (math.isfinite(subsonic_index) and subsonic_index > 0.0):
        raise ValueError(f'subsonic index m = {subsonic_index!r}: expected a finite '
                         'number > 0')
    return Conductance(float(sonic), float(critical_ratio), float(subsonic_index))


def mass_flow(valve: Conductance, upstream: float, downstream: float,
              temperature: float = REFERENCE_TEMPERATURE) -> float:
    """The mass flow [kg/s] from ``upstream`` to ``downstream`` (absolute pressures [Pa]).

    By ISO 6358-1 (the module's docstring): negative where the downstream pressure is the
    higher (the flow runs back), 0 at equal pressures. ``temperature`` [K] is the air's
    on the side it comes from. NaN for pressures that are not finite and >= 0.
    """
    if not (math.isfinite(upstream) and math.isfinite(downstream) and upstream >= 0.0
            and downstream >= 0.0 and temperature > 0.0):
        return math.nan
    if downstream > upstream:
        return -mass_flow(valve, downstream, upstream, temperature)
    if upstream == 0.0:
        return 0.0
    choked = valve.sonic * REFERENCE_DENSITY * upstream * math.sqrt(
        REFERENCE_TEMPERATURE / temperature)
    ratio = downstream / upstream
    b = valve.critical_ratio
    if ratio <= b:
        return choked
    share = (ratio - b) / (1.0 - b)
    return choked * max(1.0 - share * share, 0.0) ** valve.subsonic_index


def flow_valve_mass_flow(valve: Conductance, command: float, supply: float, chamber: float,
                         exhaust: float, temperature: float = REFERENCE_TEMPERATURE) -> float:
    """The mass flow [kg/s] into the chamber of a proportional flow valve (a 3/3 or 5/3).

    ``command`` u in [-1, 1]: for u > 0 the supply feeds the chamber through |u| C, for
    u < 0 the chamber vents to the exhaust through |u| C, at 0 the valve is closed.
    Pressures absolute [Pa]. NaN for a command outside [-1, 1] or not finite.
    """
    if not -1.0 <= command <= 1.0:
        return math.nan
    opened = valve._replace(sonic=valve.sonic * abs(command))
    if command > 0.0:
        return mass_flow(opened, supply, chamber, temperature)
    if command < 0.0:
        return -mass_flow(opened, chamber, exhaust, temperature)
    return 0.0
