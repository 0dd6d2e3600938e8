"""The plant node's settings: the plant they make, where it starts, and its file.

One schema (:data:`sfm_core.parameter_file.PLANT_NODE_SETTINGS`) for the plant node's
parameters, its file (config/plant.yaml) and ``sfm simulate``.
"""

from __future__ import annotations

import numpy as np

from ..parameter_file import (PLANT_NODE_ONLY_SETTINGS, PLANT_NODE_SETTINGS, FileSchema,
                              load_file, load_parameters)
from .system import (FlowValve, HangingMass, Isometric, JointLoad, LeftModel, Load, Plant,
                     Regulator, Valve)
from .simulation import FixedStepper
from .valves import conductance


#: The plant node's own parameters (how it starts, its watchdog): no plant's settings,
#: so that a plant node's file (``ros2 param dump``) makes its plant as it is.
_NODE_ONLY = frozenset(setting.name for setting in PLANT_NODE_ONLY_SETTINGS)


def _settings(values) -> dict:
    """``values`` over the plant node's defaults; ValueError naming an unknown one.

    The node's own parameters (:data:`~sfm_core.parameter_file.PLANT_NODE_ONLY_SETTINGS`)
    are left out.
    """
    settings = {setting.name: setting.default for setting in PLANT_NODE_SETTINGS}
    values = {name: value for name, value in values.items() if name not in _NODE_ONLY}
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
                    else FlowValve(flow, settings['supply_pressure'],
                                   settings['spool_time_constant']))
    # the flow's own exponents, where the settings ask for three (as a load's settings
    # are read for their load only, and a spool's for a flow valve)
    exponents = ((settings['charging_exponent'], settings['discharging_exponent'])
                 if settings['heat_exchange'] == 'three' else (None, None))
    muscle = None
    if settings['load'] == 'joint':
        from ..joint import load_joint
        load: Load = JointLoad(load_joint(settings['joint_file'] or None),
                               settings['inertia'], settings['joint_damping'],
                               settings['load_torque'])
    else:
        muscle = load_parameters(settings['muscle_file'] or None)
        load = (Isometric(settings['length']) if settings['load'] == 'isometric'
                else HangingMass(settings['mass'], settings['damping'],
                                 settings['spring_stiffness'], settings['spring_length']))
    return Plant(valve, load, muscle, settings['temperature'],
                 settings['polytropic_exponent'], settings['ambient_pressure'],
                 settings['dead_volume'], *exponents, settings['tube_length'],
                 settings['tube_bore'])


def initial_state(plant: Plant, values) -> tuple[np.ndarray, list[float]]:
    """The plant's state at the start its settings ``values`` give, and its commands there.

    Each chamber at ``initial_pressure``, held there by its regulator (a flow valve
    closed); a joint at its ``initial_angle`` at rest, a muscle where its load rests
    (:meth:`Plant.at_rest`), or, a hanging mass whose ``initial_length`` is given (not
    0), held still at that length and let go (a slack muscle dropped onto its fibres).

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
    if isinstance(plant.load, HangingMass) and settings['initial_length'] > 0.0:
        state = plant.state(pressures, settings['initial_length'])
        try:
            plant.rates(state, commands)
        except LeftModel as error:
            raise ValueError(f"initial_length = {settings['initial_length']!r} m: a start "
                             f'beyond the model at {pressure!r} Pa ({error})') from None
        return state, commands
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
PLANT_FILE = FileSchema('plant_node', {}, (*PLANT_NODE_SETTINGS, *PLANT_NODE_ONLY_SETTINGS),
                        started_plant)


def load_plant(path=None) -> Plant:
    """The plant of a ROS 2 parameter file (``/**/plant_node``; config/plant.yaml default).

    Raises
    ------
    ValueError
        For a file refused by the rule of :mod:`sfm_core.parameter_file`.
    """
    if path is None:
        from ..params import prototype_file
        path = prototype_file().with_name('plant.yaml')
    return load_file(path, PLANT_FILE)
