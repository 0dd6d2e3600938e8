"""ROS 2 parameter files, judged by one rule for the library, ``sfm`` and the nodes.

A file that :func:`sfm_core.load_parameters` or ``sfm --params`` takes also starts the
node, and one that either refuses is refused by both, with the same one-line message:
an unreadable or malformed file, a section rcl would not apply to the node, a key the
node does not declare (with the nearest declared one), a value of the wrong ROS 2 type,
a missing model parameter, or a set the model refuses.

The nodes' own settings (:data:`MUSCLE_NODE_SETTINGS`, :data:`JOINT_NODE_SETTINGS`) are
described here, beside the model's schema, so that every entry point knows them; sfm_ros
declares them as ROS parameters with descriptors. The parameters rclpy declares on every
node (:data:`ROS_PARAMETERS`: ``use_sim_time``, ...) are known keys too, so that a node's
``ros2 param dump`` starts it again.
"""

from __future__ import annotations

import difflib
import math
from collections import ChainMap
from pathlib import Path
from typing import Any, Callable, Mapping, NamedTuple, Sequence

import yaml

from .params import (PARAMETER_SPECS, MuscleParameters, RosYamlLoader, file_type_error,
                     flattened, prototype_file, spec_types)


class ParameterFileError(ValueError):
    """A parameter file (or a value for it) refused: the message is the one line to show."""


class Setting(NamedTuple):
    """One of a node's own parameters (the model's come from the core's schemas)."""

    name: str
    default: float | str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    #: NaN is a value of its own (it means what the description says), beside the range
    nan: bool = False

    def error(self, value: Any) -> str | None:
        """Why ``value`` (of the right type) cannot be this setting, or None."""
        if self.nan and value != value:
            return None
        if self.choices is not None and value not in self.choices:
            return f'{self.name} = {value!r}: expected one of {", ".join(self.choices)}'
        if self.minimum is not None and not self.minimum <= value <= self.maximum:
            return (f'{self.name} = {value!r}: expected a value in '
                    f'[{self.minimum:g}, {self.maximum:g}]')
        return None


#: The parameters rclpy declares on every node, by their ROS 2 types: known keys of every
#: node's file (a node's ``ros2 param dump`` lists them) and of ``-p`` at start-up, checked
#: for their type and left to rclpy; no model is built from them.
ROS_PARAMETERS: Mapping[str, type] = {'use_sim_time': bool,
                                      'start_type_description_service': bool}

#: The settings every node reads its pressures and judges its inputs by.
INPUT_SETTINGS = (
    Setting('pressure_reference', 'absolute',
            "how pressure readings and commands are meant: 'absolute' (FluidPressure's "
            "definition; gauge = reading - ambient_pressure) or 'gauge'",
            choices=('absolute', 'gauge')),
    # from 1 kPa: an ambient of 0 Pa (a vacuum) has no exhaust for a valve to vent to
    Setting('ambient_pressure', 101325.0, 'ambient pressure [Pa]', 1e3, 1e7),
    Setting('input_timeout', 1.0,
            'age [s] after which an input counts as stale: the diagnostics say so, and no '
            'command is computed from it until a fresh one arrives', 1e-3, 3600.0),
)
#: How the nodes read their pressure sensors (the plant node's commands are no sensor's).
SENSOR_SETTINGS = (
    Setting('ambient_tolerance', 1000.0,
            'how far below ambient [Pa] a pressure reading may lie and still read as 0 Pa '
            "gauge (a sensor's offset and noise at ambient; said on /diagnostics); a "
            'reading further below is refused', 0.0, 1e5),
)
#: A flow valve and the air it feeds: the plant's, and the muscle node's for the
#: feed-forward of a flow valve (one schema for both).
VALVE_SETTINGS = (
    Setting('valve_conductance', 4e-9, "the valve's sonic conductance C, fully open, by "
            'ISO 6358-1 [m^3/(s Pa)]', 1e-13, 1e-3),
    Setting('valve_critical_ratio', 0.3, "the valve's critical pressure ratio b [1]", 0.0,
            0.999),
    Setting('valve_subsonic_index', 0.5, "the valve's subsonic index m [1]", 0.01, 10.0),
    Setting('supply_pressure', 6e5, "the supply's gauge pressure [Pa]", 1.0, 1e8),
    Setting('temperature', 293.15, "the air's temperature [K]", 1.0, 2000.0),
    Setting('polytropic_exponent', 1.2, 'n of the polytropic law, 1 (isothermal) to 1.4 '
            '(adiabatic) [1]', 1.0, 1.4),
)
#: How every node starts: configured and active by itself, or left to a supervisor.
LIFECYCLE_SETTINGS = (
    Setting('autostart', True,
            'configure and activate the node at start (true), or leave it unconfigured '
            'for a supervisor (ros2 lifecycle set, a lifecycle manager)'),
)
#: The safe-state rule of a commanding node (the muscle, joint and group nodes): what
#: it sends on deactivate, shutdown, a stale input its commands depend on, or a fault.
SAFE_SETTINGS = (
    Setting('safe_command', 'vent',
            "what the node sends on deactivate, shutdown, a stale input or a fault: 'vent' "
            "(0 Pa gauge; u = -1 for a flow valve), 'pressure' (safe_pressure; a "
            "regulator only) or 'hold' (nothing more: the valve keeps its last command)",
            choices=('vent', 'pressure', 'hold')),
    Setting('safe_pressure', 0.0,
            "the gauge pressure [Pa] of safe_command: 'pressure'", 0.0, 1e8),
)
#: The plant node's own, beside the plant's settings: its valve's command watchdog.
PLANT_WATCHDOG_SETTINGS = (
    Setting('command_timeout', 0.0,
            'age [s] of the last command past which the simulated valve goes to '
            'command_timeout_action, as a valve driver\'s watchdog; 0: no watchdog',
            0.0, 3600.0),
    Setting('command_timeout_action', 'vent',
            "the valve's own safe state past command_timeout: 'vent' (0 Pa gauge set-point; "
            "u = -1 for a flow valve) or 'hold' (a regulator keeps its set-point, a flow "
            'valve closes: u = 0)', choices=('vent', 'hold')),
)
#: The muscle node's settings.
MUSCLE_NODE_SETTINGS = (
    *INPUT_SETTINGS,
    *SENSOR_SETTINGS,
    Setting('max_pressure', 1.0e6,
            'highest gauge pressure [Pa] the inverse solves may ask for', 1.0, 1e8),
    Setting('valve', 'regulator', "the muscle's valve: 'regulator' (pressure_command for "
            "each force_target) or 'flow' (also a valve_command for each stamped "
            'force_trajectory target, by the valve settings below)',
            choices=('regulator', 'flow')),
    *VALVE_SETTINGS,
    *LIFECYCLE_SETTINGS,
    *SAFE_SETTINGS,
)
#: The plant node's settings (the simulated muscle's valve, load and air): also the
#: ``sfm simulate`` and ``sfm feedforward`` options' schema
#: (:func:`sfm_core.plant.settings.plant_from_settings`).
PLANT_NODE_SETTINGS = (
    Setting('muscle_file', '', "the simulated muscle's parameter file (a muscle node's, "
            "/**/muscle_node); '' for the prototype's"),
    Setting('valve', 'regulator', "the valve: 'regulator' (takes pressure_command) or "
            "'flow' (a proportional flow valve, takes valve_command in [-1, 1])",
            choices=('regulator', 'flow')),
    *VALVE_SETTINGS,
    Setting('regulator_time_constant', 0.02, "the regulator's time constant [s]", 1e-5,
            100.0),
    Setting('load', 'isometric', "the load: 'isometric' (held at length), 'mass' (a "
            "hanging mass with an optional spring and damper) or 'joint' (the antagonistic "
            'joint of joint_file, with its inertia)', choices=('isometric', 'mass', 'joint')),
    Setting('length', 0.095, 'the isometric length [m]', 1e-6, 100.0),
    Setting('mass', 2.0, 'the hanging mass [kg]', 1e-6, 1e6),
    Setting('damping', 50.0, "the load's damping [N s/m]", 0.0, 1e9),
    Setting('spring_stiffness', 0.0, 'the spring beside the muscle [N/m]', 0.0, 1e12),
    Setting('spring_length', 0.0, "the spring's relaxed length [m]", 0.0, 100.0),
    Setting('joint_file', '', "the joint's parameter file (a joint node's, /**/joint_node; "
            "load: joint); '' for the prototype joint's"),
    Setting('joint_name', 'joint', "the joint's name in joint_states (load: joint)"),
    Setting('inertia', 2e-4, "the joint's inertia [kg m^2] (load: joint)", 1e-9, 1e6),
    Setting('joint_damping', 0.02, "the joint's damping [N m s/rad] (load: joint)", 0.0,
            1e6),
    Setting('load_torque', 0.0, 'the torque on the joint, positive in flexion [N m] '
            '(load: joint)', -1e6, 1e6),
    Setting('initial_angle', 0.0, "the joint's angle at the start [rad] (load: joint)",
            -math.pi, math.pi),
    Setting('initial_pressure', 0.0, "the chamber's (or both chambers') gauge pressure at "
            'the start [Pa]', 0.0, 1e8),
    Setting('initial_length', 0.0, "the muscle's length at the start, the load at rest "
            'there, let go [m] (0: where the load rests; load: mass)', 0.0, 100.0),
    Setting('publish_rate', 1000.0, 'the rate of the sensor messages and of the fixed-step '
            'integration [Hz]', 1.0, 10000.0),
    Setting('load_cell_noise', 0.0, "the simulated load cell's noise on measured_force: "
            'its standard deviation as a share of the force, seeded (the same at every '
            'start) [1]', 0.0, 1.0),
    # the rig between valve and muscle (issue 31): each 0 is the plant without it
    Setting('dead_volume', 0.0, "each chamber's dead volume, fittings and end caps at its "
            'pressure [m^3] (0: none)', 0.0, 1e-2),
    Setting('spool_time_constant', 0.0, "the flow valve's spool, a first-order lag of its "
            'opening [s] (0: none; valve: flow)', 0.0, 1.0),
    Setting('heat_exchange', 'one', "the air's polytropic exponents: 'one' "
            "(polytropic_exponent, in, out and for the volume's change) or 'three' "
            '(charging_exponent in, discharging_exponent out, polytropic_exponent the '
            "volume's; the air mass a state)", choices=('one', 'three')),
    Setting('tube_length', 0.0, "each chamber's supply tube from its valve, a lumped line "
            '(its volume at its own pressure, its inertance and friction) [m] (0: none)',
            0.0, 100.0),
    Setting('tube_bore', 4e-3, "the supply tube's inner diameter [m] (tube_length > 0)",
            1e-4, 0.05),
    Setting('charging_exponent', 1.4, 'the polytropic exponent of the air flowing in [1] '
            '(heat_exchange: three)', 1.0, 1.4),
    Setting('discharging_exponent', 1.0, 'the polytropic exponent of the air flowing out '
            '[1] (heat_exchange: three)', 1.0, 1.4),
    *INPUT_SETTINGS,
)
#: The arm plant node's settings: every joint of a group file simulated, each joint's two
#: muscles on regulators (the plant node's valve, the same for every chamber), every
#: joint moving by the same law (inertia, damping, load torque).
ARM_PLANT_NODE_SETTINGS = (
    Setting('group_file', '', "the simulated arm's group file (a group node's, "
            "/**/group_node: its muscles and joints); '' for the package's config/arm.yaml"),
    *VALVE_SETTINGS,
    Setting('regulator_time_constant', 0.02, "each regulator's time constant [s]", 1e-5,
            100.0),
    Setting('inertia', 2e-4, "each joint's inertia [kg m^2]", 1e-9, 1e6),
    Setting('joint_damping', 0.02, "each joint's damping [N m s/rad]", 0.0, 1e6),
    Setting('load_torque', 0.0, 'the torque on each joint, positive in flexion [N m]',
            -1e6, 1e6),
    Setting('initial_angle', 0.0, "each joint's angle at the start [rad]", -math.pi,
            math.pi),
    Setting('initial_pressure', 0.0, "each chamber's gauge pressure at the start [Pa]",
            0.0, 1e8),
    Setting('publish_rate', 1000.0, 'the rate of the sensor messages and of the fixed-step '
            'integration [Hz]', 1.0, 10000.0),
    *INPUT_SETTINGS[:2],           # how its pressures are published (no input goes stale)
)
#: ros2_control's topic contract (joint_state_topic_hardware_interface/JointStateTopicSystem):
#: the plugin's own parameter names, so that one value is written in both places; the
#: defaults are its defaults made relative (the node's namespace places them).
CONTRACT_SETTINGS = (
    Setting('joint_commands_topic', 'robot_joint_commands',
            'the sensor_msgs/JointState commands of JointStateTopicSystem (its '
            'joint_commands_topic): a position, or an effort, by joint name'),
    Setting('joint_states_topic', 'robot_joint_states',
            'the sensor_msgs/JointState states JointStateTopicSystem reads (its '
            'joint_states_topic): the measured angle, its rate, the model\'s torque'),
)
#: How a joint takes a position command: the group node's per joint (``elbow.*``), the
#: joint node's its own.
JOINT_COMMAND_SETTINGS = (
    Setting('command_stiffness', math.nan,
            'K* [N m/rad], the stiffness a position command holds its angle at; NaN (the '
            'default): the least co-contraction', 0.0, 1e6, nan=True),
    Setting('load_torque', 0.0, "the joint's load torque [N m], positive in flexion, "
            "that a position command's pressures balance", -1e6, 1e6),
    Setting('joint_damping', 0.0, "c [N m s/rad]: a commanded velocity's feed-forward "
            "torque is c theta'", 0.0, 1e9),
)
#: The group node's settings.
GROUP_NODE_SETTINGS = (
    *INPUT_SETTINGS,
    *SENSOR_SETTINGS,
    Setting('max_pressure', 1.0e6,
            'highest gauge pressure [Pa] the inverse solves may ask for', 1.0, 1e8),
    *CONTRACT_SETTINGS,
    Setting('trajectory_rate', 100.0, 'the rate [Hz] at which a joint_trajectory is '
            'interpolated and its position commands sent (read at start-up)', 1.0, 1000.0),
    *LIFECYCLE_SETTINGS,
    *SAFE_SETTINGS,
)
#: The joint node's settings.
JOINT_NODE_SETTINGS = (
    Setting('joint_name', 'joint', "the joint's name in joint_states"),
    *INPUT_SETTINGS,
    *SENSOR_SETTINGS,
    *CONTRACT_SETTINGS,
    *JOINT_COMMAND_SETTINGS,
    *LIFECYCLE_SETTINGS,
    *SAFE_SETTINGS,
)
#: The plant node's parameters that are the node's, not the plant's (no simulation
#: takes them): how it starts and its valve's watchdog.
PLANT_NODE_ONLY_SETTINGS = (*LIFECYCLE_SETTINGS, *PLANT_WATCHDOG_SETTINGS)
#: The arm plant node's own (no arm's settings): as the plant node's.
ARM_PLANT_NODE_ONLY_SETTINGS = PLANT_NODE_ONLY_SETTINGS


def setting_types(settings) -> dict[str, type]:
    """The ROS 2 types of node settings, by name (a default's type is its parameter's)."""
    return {setting.name: type(setting.default) for setting in settings}


def check_settings(values: Mapping[str, Any], settings) -> None:
    """Raise ValueError, with the reason, for the first of ``settings`` ``values`` refuses.

    Only the settings ``values`` holds are checked (a parameter change holds a few).
    """
    for setting in settings:
        if setting.name in values:
            error = setting.error(values[setting.name])
            if error:
                raise ValueError(error)


class FileSchema(NamedTuple):
    """What a node's parameter file may hold, and how its model is built from it."""

    node_name: str              # the node, as the file's sections key it
    model_types: Mapping[str, type]   # the model's names (nested: 'flexor.name'), types
    settings: Sequence[Setting]       # the node's own
    build: Callable[[Mapping[str, Any]], Any]   # the model from them; ValueError if invalid
    #: the names a file must give, where not every model name (a group's names nest
    #: under the names its own lists give: its model_types is a mapping by pattern)
    required_names: Sequence[str] | None = None

    @property
    def types(self) -> Mapping[str, type]:
        """Every declared name and its ROS 2 type: the node's, the model's and ROS's own."""
        return ChainMap(setting_types(self.settings), self.model_types, ROS_PARAMETERS)

    @property
    def required(self) -> list[str]:
        """The names a parameter file must give: the model's."""
        return list(self.model_types if self.required_names is None
                    else self.required_names)


def load_file(path: str | Path, schema: FileSchema, namespace: str | None = None):
    """The model a parameter file gives, judged as the node's start-up judges it.

    Parameters
    ----------
    path : str or Path
    schema : FileSchema
    namespace : str, optional
        The node's namespace, for the sections rcl applies to it; None: any namespace
        (a file keyed ``/arm/muscle_node`` is taken, as the node in ``/arm`` would).

    Raises
    ------
    ParameterFileError
        For every refusal the module's docstring lists.
    """
    values = file_values(path, schema.node_name, namespace)
    check_values(values, str(path), schema)
    return build_model(values, str(path), schema)


def build_model(values: Mapping[str, Any], where: str, schema: FileSchema):
    """``schema``'s model of a file's checked ``values`` (``where``: the file, for messages).

    Raises
    ------
    ParameterFileError
        For a missing model parameter or a set the model refuses.
    """
    missing = [name for name in schema.required if name not in values]
    if missing:
        raise ParameterFileError(
            f'{where}: missing {", ".join(missing)} (a parameter file gives every model '
            "parameter, so that none is left at the prototype's value by mistake)")
    try:
        return schema.build({name: value for name, value in values.items()
                             if name not in ROS_PARAMETERS})
    except ValueError as error:
        raise ParameterFileError(f'{where}: {error}') from None


def file_values(path: str | Path, node_name: str,
                namespace: str | None = None) -> dict[str, Any]:
    """The values of the sections of ``path`` that rcl applies to the node, flattened.

    Raises
    ------
    ParameterFileError
        For a missing, unreadable or malformed file, or no section for the node.
    """
    path = Path(path)
    if not path.exists():
        raise ParameterFileError(f'parameter file {path} does not exist')
    if path.is_dir():
        raise ParameterFileError(f'parameter file {path} is a directory, not a file')
    try:
        document = yaml.load(path.read_text(), Loader=RosYamlLoader)
    except OSError as error:
        raise ParameterFileError(
            f'cannot read parameter file {path}: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise ParameterFileError(f'cannot read parameter file {path}: not UTF-8 text '
                                 f'(byte {error.start})') from None
    except yaml.YAMLError as error:
        where = getattr(error, 'problem_mark', None)
        line = f' at line {where.line + 1}' if where is not None else ''
        raise ParameterFileError(f'parameter file {path} is not valid YAML{line}: '
                                 f'{getattr(error, "problem", error)}') from None
    if not isinstance(document, dict):
        raise ParameterFileError(f'{path}: expected a mapping of node names to '
                                 '"ros__parameters:" sections')
    full_name = f'{(namespace or "").rstrip("/")}/{node_name}'
    values: dict[str, Any] = {}
    for key, section in document.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'),
                                                           dict):
            raise ParameterFileError(
                f'{path}: section {key!r} has no "ros__parameters:" mapping')
        key = str(key)
        if key == node_name and namespace not in (None, '/'):
            raise ParameterFileError(
                f'{path}: section {key!r} applies only to a node outside any namespace, '
                f'and this one is {full_name}: key it "/**/{node_name}"')
        applies = key in (node_name, full_name, '/**', f'/**/{node_name}') or (
            namespace is None and key.rsplit('/', 1)[-1] == node_name)
        if applies:
            values.update(flattened(section['ros__parameters']))
    if not values:
        raise ParameterFileError(f'{path}: no section for {full_name} '
                                 f'(expected "/**/{node_name}: ros__parameters: ...")')
    return values


def check_values(values: Mapping[str, Any], where: str, schema: FileSchema) -> None:
    """Refuse the first of ``values`` that is undeclared, mistyped or out of its range.

    Raises
    ------
    ParameterFileError
        ``where: unknown parameter 'fibre_aera' (did you mean 'fibre_area'?); declared:
        ...``, the type's message of :func:`sfm_core.params.file_type_error`, or a node
        setting's (:meth:`Setting.error`). The model's own ranges are its record's to
        check (:func:`build_model`).
    """
    for name, value in values.items():
        check_value(name, value, where, schema)


def check_value(name: str, value: Any, where: str, schema: FileSchema) -> None:
    """Refuse ``value`` for ``name`` as :func:`check_values` does."""
    types = schema.types
    kind = types.get(name)
    if kind is None:
        nearest = difflib.get_close_matches(name, types, n=1)
        hint = f' (did you mean {nearest[0]!r}?)' if nearest else ''
        raise ParameterFileError(f'{where}: unknown parameter {name!r}{hint}; '
                                 f'declared: {", ".join(types)}')
    error = file_type_error(name, value, kind)
    setting = next((s for s in schema.settings if s.name == name), None)
    if error is None and setting is not None:
        error = setting.error(value)
    if error:
        raise ParameterFileError(f'{where}: {error}')


def _muscle(values: Mapping[str, Any]) -> MuscleParameters:
    return MuscleParameters(**{spec.name: values[spec.name] for spec in PARAMETER_SPECS})


#: The muscle node's file (``/**/muscle_node: ros__parameters:``): config/prototype.yaml.
MUSCLE_FILE = FileSchema('muscle_node', spec_types(PARAMETER_SPECS), MUSCLE_NODE_SETTINGS,
                         _muscle)


def load_parameters(path: str | Path | None = None) -> MuscleParameters:
    """Load parameters from a ROS 2 parameter file (``/**/muscle_node: ros__parameters:``).

    Judged by the muscle node's own rule (this module's): a file loaded here starts the
    node too, and one the node refuses is refused here with the same message. Its node
    settings (``pressure_reference``, ``input_timeout``, ...) are checked and left to
    the node.

    Parameters
    ----------
    path : str or Path, optional
        The YAML file; the prototype's file when omitted.

    Raises
    ------
    ValueError
        (:class:`ParameterFileError`) If the file cannot be read or parsed, lacks or
        misnames a parameter, or holds an invalid value: the message names the file, the
        key and the problem.
    """
    return load_file(prototype_file() if path is None else path, MUSCLE_FILE)
