"""The plant's rates and its Runge-Kutta step, written once on floats.

Typed Python over :mod:`math`, compiled by mypyc with the solver kernel (setup.py) or
run as it is: a simulated second at 1 kHz is thousands of evaluations of the rates of
a state of a few numbers, where Python's calls around the model cost more than the
model. :class:`sfm_core.plant.Plant` states the physics and validates its parts; it
flattens them into a :class:`PlantSpec`, and every rate of the plant, the stiff
solver's and the fixed-step scheme's, is :func:`plant_rates` of it.

For each chamber i, with its muscle's length l_i = offset_i + slope_i x at the load's
position x:

* the muscle's pull, volume and their slopes at (p_i, l_i) (:func:`chamber_point`:
  the model where it holds an equilibrium, the slack bridge of :mod:`sfm_core.plant.chamber`
  where the muscle is slack and shorter than l0);
* the valve's ISO 6358-1 mass flow q_i (:func:`iso_mass_flow`): from the supply through
  |u| C or to the exhaust (a flow valve), or from the regulator's output r_i, whose rate
  is (set-point - r_i) / tau;
* the pressure's polytropic rate (:func:`polytropic_rate`),
  dp/dt = (n_q R T q - n P dV/dl dl/dt) / (V + V_d + n P dV/dp), V_d a rigid dead
  volume (fittings, end caps) at the chamber's pressure, n the volume change's
  exponent, n_q the flow's: charging's where q > 0, discharging's else (Richer and
  Hurmuzlu's three coefficients; all n by default), and dm/dt = q where the air mass m
  is a state;
* a flow valve's spool, where it has one: its opening o_i follows the command with a
  first-order lag, do/dt = (u - o) / tau_s, and the valve passes o where it would pass u;
* a supply tube, where it has one (:func:`line_loss`): the valve fills the tube's volume
  V_t = pi d^2 L / 4, isothermal at its own pressure P_t, dP_t/dt = R T (q - w) / V_t,
  and the tube's air w_i [kg/s], a state, flows on into the chamber, its inertance
  pushed by the difference of the two pressures less the friction's loss,
  dw/dt = (A / L) (P_t - P - loss(w)): the chamber is filled by w, not by q.

The load, where it moves, obeys M x'' = bias - sum_i slope_i F_i - c x' - k (x - x_k):
a hanging mass (bias M g, slope 1) or the joint (bias the load torque, slopes -r, +r,
and a gravity load's m g d sin(x + offset) added to the bias).
"""

from __future__ import annotations

import math
from typing import Final

from ..equilibrium import (curve_point, force_sensitivities, state_terms,
                           straight_sensitivities, volume_sensitivities)
from ..kernel import (_INVALID_INPUT, _NAN, _NO_PULL, _OK, _SLACK, _STRAIN_LIMIT,
                      _near_a_limit, _precheck, _taut_status, forward_kernel, warm_angle)
from ..params import ModelConstants

#: The density of the standard reference atmosphere, ISO 8778 [kg/m^3].
REFERENCE_DENSITY: Final = 1.185
#: Its temperature [K].
REFERENCE_TEMPERATURE: Final = 293.15
#: The pressure ratio above which the flow is laminar (:mod:`sfm_core.plant.valves`).
LAMINAR_RATIO: Final = 0.999
#: The specific gas constant of dry air [J/(kg K)].
AIR_GAS_CONSTANT: Final = 287.058
_HALF_PI: Final = 0.5 * math.pi
#: The laminar friction factor's constant, f = 64 / Re (Hagen-Poiseuille).
LAMINAR_FRICTION: Final = 64.0
#: Blasius's turbulent friction factor for a smooth tube, f = 0.3164 Re^-0.25.
BLASIUS_FRICTION: Final = 0.3164
#: A muscle point's values (:func:`chamber_point`).
Point = tuple[int, float, float, float, float, float, float, float]


# -- the chamber: the model's pull and volume, or the slack bridge ------------------

def chamber_point(c: ModelConstants, pressure: float, length: float, guess: float) -> Point:
    """What a chamber in time needs of the muscle at a gauge pressure [Pa] and length [m].

    ``(status, pull [N], dpull/dl [N/m], dpull/dp [m^2], V [m^3], dV/dp [m^3/Pa],
    dV/dl [m^2], phi [rad])``. The pull is F with its slopes where the muscle pulls (OK,
    STRAIN_LIMIT), 0 with none where it does not (NO_PULL, SLACK). The volume is the
    model's with its slopes: on the straight tube (phi = 0) the cylinder pi r0^2 l,
    which the fibres or the caps hold at its length whatever the pressure; the slack
    bridge's (:func:`slack_volume`) for a slack muscle shorter than l0. NaN values
    beyond the model (the status says why).

    ``guess``: the wall angle of a nearby state (the last solve's), or NaN. The angle is
    then searched from it (:func:`sfm_core.kernel.warm_angle`, to the full search's
    accuracy), where that proves the root and the state lies away from a status's
    limit; by the full search (:func:`sfm_core.kernel.forward_kernel`) otherwise.
    """
    phi = _NAN
    status = _INVALID_INPUT
    force = volume = _NAN
    if guess == guess and -math.inf < pressure < math.inf and _precheck(c, length) == _OK:
        phi = warm_angle(c, pressure, length, guess)
        if phi == phi:
            fields = state_terms(c, pressure, length, phi)      # State's order
            force, volume = fields[3], fields[7]
            status = _taut_status(c, phi, fields[0], fields[2], force, fields[5], fields[6])
            if not (status == _OK or status == _STRAIN_LIMIT or status == _NO_PULL) or (
                    _near_a_limit(c, pressure, fields[2], force, fields[4], fields[5],
                                  fields[6])):
                phi = _NAN     # the full search decides these
    if phi != phi:
        values, status = forward_kernel(c, pressure, length)
        force, phi, volume = values[0], values[4], values[11]
    pulls = status == _OK or status == _STRAIN_LIMIT
    if not (pulls or status == _NO_PULL or status == _SLACK):
        return status, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN
    cap_area = math.pi * c.end_cap_radius * c.end_cap_radius
    if status == _SLACK:
        if length >= c.initial_length:     # (a record of a pressure not finite is invalid)
            return status, 0.0, 0.0, 0.0, cap_area * length, 0.0, cap_area, phi  # on its caps
        bridge = slack_volume(c, pressure, length)
        return status, 0.0, 0.0, 0.0, bridge[0], bridge[1], bridge[2], _NAN
    if phi == 0.0:
        force_per_length, force_per_pressure = straight_sensitivities(c)
        volume_per_pressure, volume_per_length = 0.0, cap_area
    else:
        force_per_length, force_per_pressure = force_sensitivities(c, pressure, length, phi)
        volume_per_pressure, volume_per_length = volume_sensitivities(c, pressure, length,
                                                                      phi)
    if not pulls:
        force, force_per_length, force_per_pressure = 0.0, 0.0, 0.0
    return (status, force, force_per_length, force_per_pressure, volume,
            volume_per_pressure, volume_per_length, phi)


def taut_angle(c: ModelConstants, length: float) -> float:
    """The wall's half-angle phi [rad] at which fibres of length l0 just tighten at ``length``.

    The root of l phi / sin(phi) = l0 (eqs. 7, 8 with lf = l0), for 0 < length < l0;
    by Newton's iteration from the series phi^2 / 6 = l0 / l - 1. pi / 2 where the
    fibres are longer than the half circle's arc, l0 >= pi l / 2: they cannot tighten
    in the model's domain, whose last barrel then ends the slack bridge.
    """
    ratio = c.initial_length / length
    if ratio >= _HALF_PI:
        return _HALF_PI
    phi = min(math.sqrt(6.0 * (ratio - 1.0)), _HALF_PI)
    for _ in range(50):
        step = (phi - ratio * math.sin(phi)) / (1.0 - ratio * math.cos(phi))
        phi -= step
        if abs(step) <= 1e-15 * phi:
            break
    return phi


def slack_volume(c: ModelConstants, pressure: float,
                 length: float) -> tuple[float, float, float]:
    """The slack bridge's volume [m^3], dV/dp [m^3/Pa], dV/dl [m^2] (:mod:`.chamber`).

    The cylinder pi r0^2 l up to the inflation pressure p*, then linear in the pressure
    up to the barrel whose fibres just tighten (:func:`taut_angle`), at the pressure the
    model's curve gives that barrel; that barrel's from there on.

    On the bridge V = pi r0^2 l + s(l) (p - p*), s(l) its dV/dp, so dV/dl = pi r0^2 +
    s'(l) (p - p*), s' by central differences in the length alone (one-sided within
    the difference's step of l0, where the bridge ends). A difference of the volume
    itself straddled the bridge's end within a step of the fibres that tighten, where
    the plant's integrators start again after crossing it, and took the barrel's
    volume, constant in l, on one side: dV/dl 6x too large there, and a fixed step
    off the stiff solution by 7.7 Pa each time 50 g bounced off its fibres.
    """
    cap_area = math.pi * c.end_cap_radius * c.end_cap_radius
    cylinder = cap_area * length
    start = c.inflation_pressure
    if pressure <= start or length >= c.initial_length:
        return cylinder, 0.0, cap_area
    taut_pressure, taut_volume = _taut_barrel(c, length)
    bridged = start < taut_pressure and pressure < taut_pressure
    h = 1e-7 * length
    below = length - h
    above = length + h if length + h < c.initial_length else length
    if h == 0.0 or below == above:
        # a subnormal length, 1e-7 of which rounds to 0: the caps' tube
        per_length = cap_area
    elif bridged:
        per_length = cap_area + (_bridge_slope(c, above) - _bridge_slope(c, below)) / (
            above - below) * (pressure - start)
    else:
        per_length = (_taut_barrel(c, above)[1] - _taut_barrel(c, below)[1]) / (above - below)
    if not bridged:
        return taut_volume, 0.0, per_length
    per_pressure = (taut_volume - cylinder) / (taut_pressure - start)
    return cylinder + per_pressure * (pressure - start), per_pressure, per_length


def _taut_barrel(c: ModelConstants, length: float) -> tuple[float, float]:
    """The pressure [Pa] and volume [m^3] of the barrel whose fibres just tighten at ``length``."""
    phi = taut_angle(c, length)
    taut_pressure = curve_point(c, length, phi, False).pressure
    return taut_pressure, state_terms(c, taut_pressure, length, phi)[7]


def _bridge_slope(c: ModelConstants, length: float) -> float:
    """The slack bridge's dV/dp [m^3/Pa] at ``length`` [m], where it has one."""
    taut_pressure, taut_volume = _taut_barrel(c, length)
    cylinder = math.pi * c.end_cap_radius * c.end_cap_radius * length
    return (taut_volume - cylinder) / (taut_pressure - c.inflation_pressure)


# -- the air: the valve's flow and the pressure's rate -------------------------------

def iso_mass_flow(sonic: float, critical_ratio: float, subsonic_index: float,
                  upstream: float, downstream: float, temperature: float) -> float:
    """The ISO 6358-1 mass flow [kg/s] from ``upstream`` to ``downstream`` [Pa, absolute].

    Through the sonic conductance C [m^3/(s Pa)], critical ratio b and subsonic index m,
    ``temperature`` [K] the air's on the side it comes from (:mod:`sfm_core.plant.valves`):
    negative where the downstream pressure is the higher, 0 at equal pressures, laminar
    within 0.1 % of them. NaN for pressures that are not finite and >= 0.
    """
    if not (0.0 <= upstream < math.inf and 0.0 <= downstream < math.inf
            and temperature > 0.0):
        return _NAN
    sign = 1.0
    if downstream > upstream:
        upstream, downstream, sign = downstream, upstream, -1.0
    if upstream == 0.0:
        return 0.0
    choked = sonic * REFERENCE_DENSITY * upstream * math.sqrt(
        REFERENCE_TEMPERATURE / temperature)
    ratio = downstream / upstream
    if ratio > LAMINAR_RATIO:
        # the formula's flow at the laminar ratio, falling linearly to 0 at equal pressures
        return sign * choked * _subsonic_share(critical_ratio, subsonic_index,
                                               LAMINAR_RATIO) * (1.0 - ratio) / (
            1.0 - LAMINAR_RATIO)
    return sign * choked * _subsonic_share(critical_ratio, subsonic_index, ratio)


def _subsonic_share(critical_ratio: float, subsonic_index: float, ratio: float) -> float:
    """The share of the choked flow at a pressure ratio p2 / p1 in [0, 1]."""
    if ratio <= critical_ratio:
        return 1.0
    share = (ratio - critical_ratio) / (1.0 - critical_ratio)
    return max(1.0 - share * share, 0.0) ** subsonic_index


def polytropic_rate(exponent: float, gas: float, mass_flow: float, absolute: float,
                    volume: float, volume_per_pressure: float, volume_per_length: float,
                    length_rate: float) -> float:
    """dp/dt [Pa/s] of a chamber: n (R T q - P dV/dl dl/dt) / (V + n P dV/dp).

    ``gas`` = R T [J/kg], ``mass_flow`` q [kg/s] in, ``absolute`` P [Pa], ``volume`` V
    [m^3] and its slopes [m^3/Pa], [m^2], ``length_rate`` dl/dt [m/s]. NaN where the
    capacity V + n P dV/dp is not above 0 (no volume to fill).
    """
    capacity = volume + exponent * absolute * volume_per_pressure
    if not capacity > 0.0:
        return _NAN
    return exponent * (gas * mass_flow - absolute * volume_per_length * length_rate) / capacity


def line_loss(laminar: float, turbulent: float, flow: float, density: float) -> float:
    """The friction's pressure loss [Pa] of a mass flow [kg/s] along the supply tube.

    Hagen-Poiseuille's laminar loss a |w| / rho and Blasius's turbulent one
    b |w|^1.75 / rho, blended as the 4-norm of the two, (a^4 + b^4 |w|^3)^(1/4) w / rho:
    smooth in w (no seam at the transition, near Re = 1190 where the two meet, for the
    integrators to stop at), 19 % above the larger there and within 0.01 % of it below
    Re 88 and above Re 1.6e4. ``laminar`` a = 32 mu L / (A d^2), ``turbulent`` b
    = 0.3164 (A mu / d)^(1/4) L / (2 d A^2) [SI], ``density`` rho the air's mean in the
    tube [kg/m^3].
    """
    size = flow if flow >= 0.0 else -flow
    laminar2 = laminar * laminar
    turbulent2 = turbulent * turbulent
    return flow * math.sqrt(math.sqrt(laminar2 * laminar2 + turbulent2 * turbulent2
                                      * size * size * size)) / density


def line_loss_slope(laminar: float, turbulent: float, flow: float, density: float) -> float:
    """The slope d loss / dw [Pa s/kg] of :func:`line_loss` at the flow ``flow`` [kg/s]."""
    size = flow if flow >= 0.0 else -flow
    fourth = laminar ** 4 + turbulent ** 4 * size * size * size
    return (fourth + 0.75 * turbulent ** 4 * size * size * size) / (
        fourth ** 0.75 * density)


# -- the plant ------------------------------------------------------------------------

class PlantSpec:
    """A plant flattened to floats, as :class:`sfm_core.plant.Plant` builds it (validated).

    The state's layout: the chambers' gauge pressures, the regulators' outputs (where
    ``regulated``) or the flow valves' spool openings (where ``spooled``), the load's
    position and velocity, the air each chamber drew, and its air mass (where
    ``tracks_air``), then, where it has a supply tube (``tube_length`` > 0), each
    tube's gauge pressure and its air's mass flow into the chamber. ``dead_volume``,
    ``spool_time_constant``, the two flow exponents and ``tube_length`` 0 are the plant
    without them, to the bit.
    Not to be changed once built.
    """

    def __init__(self, constants: tuple[ModelConstants, ...], offsets: tuple[float, ...],
                 slopes: tuple[float, ...], moving: bool, inertia: float, damping: float,
                 stiffness: float, rest_position: float, bias: float, regulated: bool,
                 sonic: float, critical_ratio: float, subsonic_index: float,
                 supply: float, time_constant: float, ambient: float, temperature: float,
                 exponent: float, gravity_torque: float = 0.0,
                 gravity_offset: float = 0.0, dead_volume: float = 0.0,
                 spool_time_constant: float = 0.0, charging_exponent: float = 0.0,
                 discharging_exponent: float = 0.0, tube_length: float = 0.0,
                 tube_bore: float = 0.0, viscosity: float = 0.0) -> None:
        self.constants = constants          # each muscle's ModelConstants
        self.offsets = offsets              # l_i = offset_i + slope_i x  [m]
        self.slopes = slopes                # dl_i/dx  [1] or [m/rad]
        self.moving = moving                # False: the isometric muscle
        self.inertia = inertia              # M [kg] or I [kg m^2]
        self.damping = damping              # c [N s/m] or [N m s/rad]
        self.stiffness = stiffness          # k [N/m] of a spring beside the muscle
        self.rest_position = rest_position  # x_k [m], where it is relaxed
        self.bias = bias                    # M g [N] or the load torque [N m]
        self.regulated = regulated          # regulators (else flow valves)
        self.sonic = sonic                  # C [m^3/(s Pa)] of the open valve
        self.critical_ratio = critical_ratio
        self.subsonic_index = subsonic_index
        self.supply = supply                # the supply, absolute [Pa]
        self.time_constant = time_constant  # the regulator's tau [s]
        self.ambient = ambient              # the exhaust, absolute [Pa]
        self.temperature = temperature      # T [K]
        self.exponent = exponent            # the polytropic n
        self.gravity_torque = gravity_torque  # m g d [N m] of a joint's gravity load
        self.gravity_offset = gravity_offset  # its offset [rad]: m g d sin(x + offset)
        self.dead_volume = dead_volume      # V_d [m^3] of fittings and caps, each chamber's
        self.spool_time_constant = spool_time_constant  # a flow valve's spool [s]; 0: none
        #: a flow valve whose opening lags its command: the openings are states
        self.spooled = (not regulated) and spool_time_constant > 0.0
        # the flow's exponents, charging and discharging (``exponent`` the volume's);
        # 0 is ``exponent``'s, and where either is given the air mass is a state
        self.charging = charging_exponent if charging_exponent > 0.0 else exponent
        self.discharging = discharging_exponent if discharging_exponent > 0.0 else exponent
        self.tracks_air = charging_exponent > 0.0 or discharging_exponent > 0.0
        chambers = len(constants)
        self.chambers = chambers
        self.position_index = chambers * (2 if regulated or self.spooled else 1)
        self.air_index = self.position_index + 2 + chambers
        #: a supply tube between valve and chamber: its pressures and flows are states
        self.tubed = tube_length > 0.0
        area = 0.25 * math.pi * tube_bore * tube_bore
        self.tube_volume = area * tube_length          # V_t [m^3]
        self.inertance = area / tube_length if self.tubed else 0.0  # A / L [m]
        # the friction's coefficients of :func:`line_loss` (mu the air's viscosity)
        self.laminar = (32.0 * viscosity * tube_length / (area * tube_bore * tube_bore)
                        if self.tubed else 0.0)
        self.turbulent = (BLASIUS_FRICTION * (area * viscosity / tube_bore) ** 0.25
                          * tube_length / (2.0 * tube_bore * area * area)
                          if self.tubed else 0.0)
        self.tube_index = self.air_index + (chambers if self.tracks_air else 0)
        self.size = self.tube_index + (2 * chambers if self.tubed else 0)


def valve_flow(s: PlantSpec, command: float, chamber: float, output: float) -> float:
    """The valve's mass flow [kg/s] into a chamber at the absolute pressure ``chamber`` [Pa].

    A regulator's from its absolute ``output`` pressure [Pa] through its conductance (back
    where the chamber is the higher); a flow valve's under its ``command`` u in [-1, 1],
    from the supply through u C (u > 0) or to the exhaust through -u C (u < 0).
    """
    if s.regulated:
        return iso_mass_flow(s.sonic, s.critical_ratio, s.subsonic_index, output, chamber,
                             s.temperature)
    return proportional_flow(s.sonic, s.critical_ratio, s.subsonic_index, command, s.supply,
                             chamber, s.ambient, s.temperature)


def proportional_flow(sonic: float, critical_ratio: float, subsonic_index: float,
                      command: float, supply: float, chamber: float, exhaust: float,
                      temperature: float) -> float:
    """A proportional flow valve's mass flow [kg/s] into the chamber, absolute pressures [Pa].

    Under its command u in [-1, 1]: from the supply through u C (u > 0), to the exhaust
    through -u C (u < 0), none at 0 (:func:`sfm_core.plant.valves.flow_valve_mass_flow`).
    """
    if command > 0.0:
        return iso_mass_flow(sonic * command, critical_ratio, subsonic_index, supply,
                             chamber, temperature)
    if command < 0.0:
        return -iso_mass_flow(-sonic * command, critical_ratio, subsonic_index, chamber,
                              exhaust, temperature)
    return 0.0


def branch_code(point: Point, regime: int) -> int:
    """Which smooth piece of the rates a chamber lies on, at its :func:`chamber_point`.

    Its status, whether dV/dp is 0 (the straight tube, the slack cylinder below p* or
    on its caps) or not (the barrel, the slack bridge), and its valve's
    :func:`flow_regime`: the rates are smooth within a piece and have a kink or a jump
    between two (the fibres that tighten, p*, the bridge's end, the tube that bulges
    into a barrel, the flow that turns laminar or changes its way).
    """
    return 8 * (2 * point[0] + (1 if point[5] == 0.0 else 0)) + regime


def flow_regime(s: PlantSpec, command: float, chamber: float, output: float) -> int:
    """The piece of :func:`valve_flow`'s formula at these pressures [Pa, absolute].

    2 way + laminar: the way 0 for a closed flow valve, 1 from the supply (or through a
    regulator, whose flow is smooth through 0), 2 to the exhaust, 3 back through a
    regulator where charging and discharging have their own exponents; laminar 1 within
    0.1 % of equal pressures (:func:`iso_mass_flow`), where the formula's piece changes.
    """
    if s.regulated:
        # a regulator's flow is smooth through 0, its rate too unless the way's
        # exponents differ
        way, high, low = 1, output, chamber
        if chamber > output and s.charging != s.discharging:
            way = 3
    elif command > 0.0:
        way, high, low = 1, s.supply, chamber
    elif command < 0.0:
        way, high, low = 2, chamber, s.ambient
    else:
        return 0
    if low > high:
        high, low = low, high
    return 2 * way + (1 if low > LAMINAR_RATIO * high else 0)


def plant_rates(s: PlantSpec, y: list[float], commands: list[float], angles: list[float],
                points: list[Point] | None,
                branches: list[int] | None = None) -> tuple[list[float], int, int]:
    """dy/dt at the state ``y`` under ``commands`` held to the valve's range.

    ``angles``: each chamber's last wall angle (NaN: none), a warm start for
    :func:`chamber_point`, updated in place. ``points``, where given, gets each
    chamber's :func:`chamber_point` with its mass flow [kg/s] appended in place of
    the angle; ``branches``, where given, each chamber's :func:`branch_code`.
    Returns ``(dy, chamber, status)``: chamber -1 where the rates hold, else the
    first chamber beyond the model and its status (dy then incomplete).
    """
    x_index = s.position_index
    position, velocity = y[x_index], y[x_index + 1]
    chambers = s.chambers
    ambient, n = s.ambient, s.exponent
    gas = AIR_GAS_CONSTANT * s.temperature
    dy = [0.0] * s.size
    drawn = x_index + 2
    generalised = 0.0              # sum_i slope_i F_i: the muscles' pull on the load
    for i in range(chambers):
        p = y[i]
        slope = s.slopes[i]
        point = chamber_point(s.constants[i], p, s.offsets[i] + slope * position, angles[i])
        volume = point[4]
        if not -math.inf < volume < math.inf:
            return dy, i, point[0]
        angles[i] = point[7]
        absolute = p + ambient
        command = commands[i]
        # the valve feeds the tube where there is one, else the chamber
        fed = y[s.tube_index + i] + ambient if s.tubed else absolute
        if s.regulated:
            output = y[chambers + i] + ambient
            flow = valve_flow(s, command, fed, output)
            dy[chambers + i] = (command - y[chambers + i]) / s.time_constant
            drawing = flow if flow > 0.0 else 0.0
        else:
            output = _NAN
            if s.spooled:
                # the spool's opening lags the command: the valve passes what it opens
                opening = y[chambers + i]
                dy[chambers + i] = (command - opening) / s.spool_time_constant
                command = opening
            flow = valve_flow(s, command, fed, output)
            drawing = flow if command > 0.0 else 0.0
        if branches is not None:
            branches.append(branch_code(point, flow_regime(s, command, fed, output)))
        valve = flow
        if s.tubed:
            # the tube, isothermal (a thin wall's air at the wall's temperature), holds
            # P_t V_t / (R T); its air flows on by its inertance against its friction
            line = y[s.tube_index + chambers + i]
            density = (fed + absolute) / (2.0 * gas)
            tube_rate = gas * (valve - line) / s.tube_volume
            if not -math.inf < tube_rate < math.inf:
                return dy, i, _INVALID_INPUT      # a tube below 0 Pa absolute
            dy[s.tube_index + i] = tube_rate
            dy[s.tube_index + chambers + i] = s.inertance * (
                fed - absolute - line_loss(s.laminar, s.turbulent, line, density))
            flow = line
        # the dead volume (rigid, at the chamber's pressure) adds to the capacity only;
        # the flow's heat by its way's exponent, n_q R T q (a factor exactly 1 where
        # it is the volume's n)
        ratio = (s.charging if flow > 0.0 else s.discharging) / n
        rate = polytropic_rate(n, gas, flow * ratio, absolute, volume + s.dead_volume,
                               point[5], point[6], slope * velocity)
        if s.tracks_air:
            dy[s.air_index + i] = flow
        if not -math.inf < rate < math.inf:
            # no volume to fill (a length of 1e-310 m), or none the rate fits in
            return dy, i, _INVALID_INPUT
        dy[i] = rate
        dy[drawn + i] = drawing                # (the valve's, from the supply)
        generalised += slope * point[1]
        if points is not None:
            points.append((point[0], point[1], point[2], point[3], volume, point[5],
                           point[6], flow))
    if s.moving:
        dy[x_index] = velocity
        bias = s.bias
        if s.gravity_torque != 0.0:
            bias += s.gravity_torque * math.sin(position + s.gravity_offset)
        dy[x_index + 1] = (bias - generalised - s.damping * velocity
                           - s.stiffness * (position - s.rest_position)) / s.inertia
    return dy, -1, _OK


def rk4_steps(s: PlantSpec, y: list[float], first: list[float], commands: list[list[float]],
              step: float, angles: list[float]) -> tuple[list[float], int, int]:
    """The state after ``len(commands) // 2`` classical Runge-Kutta steps of ``step`` [s].

    ``first``: dy/dt at ``y`` (the caller's, who has them), or empty. ``commands``
    holds the commands at each half step, from the start to the end (2 per step + 1),
    held to the valve's range. Returns ``(y, chamber, status)`` as :func:`plant_rates`
    (chamber -1: all steps done; else y is where the last whole step ended).
    """
    half = 0.5 * step
    sixth = step / 6.0
    size = len(y)
    k1 = first
    for j in range(0, len(commands) - 1, 2):
        if j > 0 or len(k1) == 0:
            k1, failed, status = plant_rates(s, y, commands[j], angles, None)
            if failed >= 0:
                return y, failed, status
        k2, failed, status = _stage(s, y, k1, half, commands[j + 1], angles)
        if failed < 0:
            k3, failed, status = _stage(s, y, k2, half, commands[j + 1], angles)
        if failed < 0:
            k4, failed, status = _stage(s, y, k3, step, commands[j + 2], angles)
        if failed >= 0:
            return y, failed, status
        y = [y[k] + sixth * (k1[k] + 2.0 * (k2[k] + k3[k]) + k4[k]) for k in range(size)]
    return y, -1, _OK


def rk4_branch_steps(s: PlantSpec, y: list[float], first: list[float],
                     commands: list[list[float]], step: float, angles: list[float],
                     branches: list[int], points: list[Point]
                     ) -> tuple[list[float], list[float], int, int, int]:
    """:func:`rk4_steps` on one smooth piece of the rates: it stops before a seam.

    ``first``: dy/dt at ``y``, whose chambers lie on ``branches`` (their
    :func:`branch_code`). A step is taken only where each of its stages and its end lie
    on the same ``branches``; ``points`` gets the end's :func:`chamber_point` records,
    as :func:`plant_rates` gives them. Returns ``(y, dy, done, chamber, status)``: the
    state after ``done`` whole steps and dy/dt there (under the commands of that
    instant, and ``points`` its records: empty where ``done`` is 0); chamber -1 where all
    steps were taken, -2 where step ``done`` would leave the branches (y, dy then its
    start), else the chamber beyond the model and its status (as :func:`rk4_steps`).
    """
    half = 0.5 * step
    sixth = step / 6.0
    size = len(y)
    steps = len(commands) // 2
    k1 = first
    codes: list[int] = []
    previous: list[Point] = []
    for j in range(steps):
        c = 2 * j
        del codes[:]
        k2, failed, status = plant_rates(s, [y[k] + half * k1[k] for k in range(size)],
                                         commands[c + 1], angles, None, codes)
        # a stage on another branch is a seam at once: the next stage's rates are those
        # of the far side (a slack 50 g's 18 ms step whose third stage pulled on the
        # fibres sent its fourth beyond the model, which ended the run)
        if failed < 0 and _left(codes, branches):
            return y, k1, j, -2, _OK
        if failed < 0:
            k3, failed, status = plant_rates(s, [y[k] + half * k2[k] for k in range(size)],
                                             commands[c + 1], angles, None, codes)
        if failed < 0 and _left(codes, branches):
            return y, k1, j, -2, _OK
        if failed < 0:
            k4, failed, status = plant_rates(s, [y[k] + step * k3[k] for k in range(size)],
                                             commands[c + 2], angles, None, codes)
        if failed < 0 and _left(codes, branches):
            return y, k1, j, -2, _OK
        if failed >= 0:
            return y, k1, j, failed, status
        end = [y[k] + sixth * (k1[k] + 2.0 * (k2[k] + k3[k]) + k4[k]) for k in range(size)]
        del points[:]
        rates, failed, status = plant_rates(s, end, commands[c + 2], angles, points, codes)
        if failed >= 0:
            points[:] = previous
            return y, k1, j, failed, status
        for k in range(len(codes)):
            if codes[k] != branches[k % len(branches)]:
                points[:] = previous
                return y, k1, j, -2, _OK
        y = end
        k1 = rates
        previous = points[:]
    return y, k1, steps, -1, _OK


def _left(codes: list[int], branches: list[int]) -> bool:
    """Whether a chamber's :func:`branch_code` in ``codes`` is not its one in ``branches``."""
    for k in range(len(codes)):
        if codes[k] != branches[k % len(branches)]:
            return True
    return False


def _stage(s: PlantSpec, y: list[float], rates: list[float], step: float,
           commands: list[float], angles: list[float]) -> tuple[list[float], int, int]:
    """:func:`plant_rates` at a Runge-Kutta stage, ``y + step * rates``."""
    return plant_rates(s, [y[k] + step * rates[k] for k in range(len(y))], commands, angles,
                       None)
