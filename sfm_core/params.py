"""The muscle's parameter record: one schema for the YAML file, the ROS node and the CLI.

Every parameter is described once, in :data:`PARAMETER_SPECS`, with its paper symbol, SI
unit and allowed range; :class:`MuscleParameters` validates itself against that list on
construction, and the ROS parameter descriptors and CLI ``--set`` keys are generated from
it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import re
import sys
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import yaml

#: The ROS node name under which the parameter file keeps its values.
NODE_NAME = 'muscle_node'

_PROTOTYPE = Path('share') / 'sfm_muscle' / 'config' / 'prototype.yaml'


def _prototype_candidates() -> list[Path]:
    """Where ``config/prototype.yaml`` may be, in the order it is looked for.

    The source tree's ``config/``; then ``<prefix>/share/sfm_muscle/config/`` for the
    prefix this package is installed in (``<prefix>/lib/pythonX.Y/site-packages``), for
    ``sys.prefix`` (``pip install .``) and for every prefix on ``AMENT_PREFIX_PATH`` (a
    sourced ROS workspace). Reading that variable needs no ROS import.
    """
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config' / 'prototype.yaml']
    if len(here.parents) > 3:
        candidates.append(here.parents[3] / _PROTOTYPE)
    candidates.append(Path(sys.prefix) / _PROTOTYPE)
    candidates += [Path(prefix) / _PROTOTYPE
                   for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                   if prefix]
    return candidates


def prototype_file() -> Path:
    """The prototype's parameter file ``config/prototype.yaml``.

    Raises
    ------
    ValueError
        If it is neither in the source tree nor installed.
    """
    candidates = _prototype_candidates()
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise ValueError('prototype parameter file not found; looked in '
                     + ', '.join(str(c) for c in candidates))


class ModelConstants(NamedTuple):
    """A muscle's constants as the equations use them.

    Floats only: the compiled kernel takes this record as it is.
    """

    quarter_membrane: float     # k / 4 = E s / (2 ri)          [Pa]
    cap_stretch: float          # K_r = E s (r0 - ri) / ri      [N/m]
    end_cap_radius: float       # r0                            [m]
    chamber_radius: float       # ri                            [m]
    initial_length: float       # l0                            [m]
    fibre_stiffness: float      # Ef Af                         [N]
    fibre_sum: float            # S Ef Af                       [N]
    fibre_count: float          # N                             [1]
    inflation_pressure: float   # K_r / r0                      [Pa]
    max_strain: float           # admissible hoop strain        [1]
    max_fibre_strain: float     # admissible fibre strain       [1]


class ParameterSpec(NamedTuple):
    """What one model parameter is, in which unit, and which values it may take."""

    name: str
    symbol: str
    unit: str
    description: str
    minimum: float
    maximum: float
    integer: bool = False

    @property
    def range_text(self) -> str:
        """The allowed range, as said in error messages and descriptors."""
        kind = 'an integer' if self.integer else 'a finite number'
        return f'{kind} in [{self.minimum:g}, {self.maximum:g}]'


# Ranges are wide on purpose (a designer sizes muscles far from the prototype); they only
# exclude values for which the model's equations have no meaning. Zero is excluded
# everywhere because every parameter is a size, a stiffness or a count.
PARAMETER_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec('initial_length', 'l0', 'm',
                  'length of the rubber chamber between the end caps, unloaded', 1e-4, 100.0),
    ParameterSpec('chamber_radius', 'ri', 'm',
                  'initial radius of the rubber chamber', 1e-5, 10.0),
    ParameterSpec('end_cap_radius', 'r0', 'm',
                  'radius of the end caps the chamber is clamped on (>= chamber_radius)',
                  1e-5, 10.0),
    ParameterSpec('wall_thickness', 's', 'm',
                  'thickness of the rubber wall', 1e-7, 1.0),
    ParameterSpec('rubber_youngs_modulus', 'E', 'Pa',
                  "Young's modulus of the rubber", 1.0, 1e12),
    ParameterSpec('fibre_count', 'N', '1',
                  'number of longitudinal fibres', 2, 10000, integer=True),
    ParameterSpec('fibre_youngs_modulus', 'Ef', 'Pa',
                  "Young's modulus of one fibre", 1.0, 1e13),
    ParameterSpec('fibre_area', 'Af', 'm^2',
                  'cross-section area of one fibre', 1e-14, 1.0),
    ParameterSpec('max_strain', 'eps_max', '1',
                  'admissible hoop strain of the rubber, a ratio (4.5 means 450 %)',
                  1e-6, 1000.0),
    ParameterSpec('max_fibre_strain', 'eps_f', '1',
                  'admissible strain of the fibres, a ratio (0.02 means 2 %)', 1e-6, 10.0),
)

SPECS_BY_NAME: Mapping[str, ParameterSpec] = {spec.name: spec for spec in PARAMETER_SPECS}


def check_value(spec: ParameterSpec, value: Any) -> float | int:
    """Return ``value`` as the spec's type, or raise ValueError saying what is wrong."""
    def fail(why: str) -> ValueError:
        return ValueError(f'{spec.name} ({spec.symbol}, {spec.unit}) = {value!r} {why}: '
                          f'expected {spec.range_text}')

    # numpy scalars are numbers.Real too; strings, None and bools are not numbers here
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise fail('is not a number')
    number = float(value)
    if not math.isfinite(number):
        raise fail('is not finite')
    if spec.integer:
        if number != int(number):
            raise fail('is not an integer')
        number = int(number)
    if not spec.minimum <= number <= spec.maximum:
        raise fail('is out of range')
    return number


@dataclasses.dataclass(frozen=True)
class MuscleParameters:
    """The straight-fibres muscle, in SI units; validated on construction.

    Parameters
    ----------
    initial_length : float [m]
        l0, chamber length between the end caps, unloaded.
    chamber_radius : float [m]
        ri, initial radius of the rubber chamber.
    end_cap_radius : float [m]
        r0, radius of the end caps; at least ``chamber_radius``.
    wall_thickness : float [m]
        s, thickness of the rubber wall.
    rubber_youngs_modulus : float [Pa]
        E, Young's modulus of the rubber.
    fibre_count : int [1]
        N, number of fibres, at least 2.
    fibre_youngs_modulus : float [Pa]
        Ef, Young's modulus of one fibre.
    fibre_area : float [m^2]
        Af, cross-section area of one fibre.
    max_strain : float [1]
        Admissible hoop strain of the rubber as a ratio (4.5 means 450 %).
    max_fibre_strain : float [1]
        Admissible strain of the fibres, T / (Ef Af), as a ratio (0.02 means 2 %,
        typical of aramid and glass fibres).

    Raises
    ------
    ValueError
        If a value is not a finite number in its range (the message names the field,
        the value and the range), or if ``end_cap_radius < chamber_radius``.
    """

    initial_length: float
    chamber_radius: float
    end_cap_radius: float
    wall_thickness: float
    rubber_youngs_modulus: float
    fibre_count: int
    fibre_youngs_modulus: float
    fibre_area: float
    max_strain: float
    max_fibre_strain: float

    def __post_init__(self) -> None:
        for spec in PARAMETER_SPECS:
            object.__setattr__(self, spec.name, check_value(spec, getattr(self, spec.name)))
        if self.end_cap_radius < self.chamber_radius:
            raise ValueError(
                f'end_cap_radius (r0, m) = {self.end_cap_radius!r} is smaller than '
                f'chamber_radius (ri, m) = {self.chamber_radius!r}: expected r0 >= ri '
                '(the chamber is stretched onto the end caps, never squeezed)')

    # Derived constants of the equations, computed once per record. cached_property
    # writes to the instance __dict__ directly, so it works on a frozen dataclass.

    @functools.cached_property
    def fibre_projection_sum(self) -> float:
        """Sum of cos(2 pi n / N) for |n| <= N/4, the factor of T in equation (4) [1].

        It projects the tensions of the fibres on one half of the circumference onto the
        x axis; for N not a multiple of 4 the sum runs over the integers |n| <= N/4.
        """
        n_max = self.fibre_count // 4
        return math.fsum(math.cos(2.0 * math.pi * n / self.fibre_count)
                         for n in range(-n_max, n_max + 1))

    @functools.cached_property
    def fibre_stiffness(self) -> float:
        """Ef * Af, the axial stiffness of one fibre [N]."""
        return self.fibre_youngs_modulus * self.fibre_area

    @functools.cached_property
    def membrane_pressure(self) -> float:
        """2 E s / ri, the rubber's membrane stiffness expressed as a pressure [Pa].

        Above this gauge pressure the rubber alone cannot contain a fully developed
        barrel; only the fibres then hold the muscle together.
        """
        return 2.0 * self.rubber_youngs_modulus * self.wall_thickness / self.chamber_radius

    @functools.cached_property
    def cap_stretch_stiffness(self) -> float:
        """E s (r0 - ri) / ri, hoop force per unit length of the chamber on its caps [N/m]."""
        return (self.rubber_youngs_modulus * self.wall_thickness
                * (self.end_cap_radius - self.chamber_radius) / self.chamber_radius)

    @functools.cached_property
    def inflation_pressure(self) -> float:
        """E s (r0 - ri) / (ri r0), the gauge pressure that holds the tube open on its caps [Pa].

        Below it the hoop pre-stress of the chamber stretched from ri onto r0 exceeds the
        pressure's push, no barrel forms and the fibres stay slack.
        """
        return self.cap_stretch_stiffness / self.end_cap_radius

    @functools.cached_property
    def constants(self) -> 'ModelConstants':
        """The derived constants the solver kernel needs, as one record of floats."""
        return ModelConstants(
            0.25 * self.membrane_pressure, self.cap_stretch_stiffness, self.end_cap_radius,
            self.chamber_radius, self.initial_length, self.fibre_stiffness,
            self.fibre_projection_sum * self.fibre_stiffness, float(self.fibre_count),
            self.inflation_pressure, self.max_strain, self.max_fibre_strain)

    def replace(self, **changes: Any) -> 'MuscleParameters':
        """Return a validated copy with ``changes`` applied (names as in the schema)."""
        unknown = set(changes) - set(SPECS_BY_NAME)
        if unknown:
            raise ValueError(f'unknown parameter(s) {sorted(unknown)}; '
                             f'known: {", ".join(SPECS_BY_NAME)}')
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float | int]:
        """The parameters as a plain dict, keyed by the schema's names."""
        return {spec.name: getattr(self, spec.name) for spec in PARAMETER_SPECS}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'MuscleParameters':
        """Build a record from a mapping holding exactly the schema's names.

        Raises
        ------
        ValueError
            For a missing or unknown name, or any invalid value.
        """
        missing = [name for name in SPECS_BY_NAME if name not in values]
        unknown = sorted(set(values) - set(SPECS_BY_NAME))
        if missing or unknown:
            parts = []
            if missing:
                parts.append(f'missing {missing}')
            if unknown:
                parts.append(f'unknown {unknown}')
            raise ValueError('muscle parameters: ' + ', '.join(parts))
        return cls(**{name: values[name] for name in SPECS_BY_NAME})


class RosYamlLoader(yaml.SafeLoader):
    """YAML loader that reads 1e-7 and 2e5 as floats, as ROS 2 parameter files do.

    PyYAML follows YAML 1.1, where a float needs a dot ("1.0e-7"); ROS 2's parser
    (YAML 1.2 rules) takes the short forms too, so the same file must mean the same here.
    """


RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$'
               r'|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$'),
    list('-+0123456789.'))


#: ROS 2's names of the parameter types, for messages.
TYPE_NAMES = {int: 'an integer', float: 'a double', str: 'a string', bool: 'a boolean',
              type(None): 'empty (null)', list: 'a list'}


def spec_types(specs, prefix: str = '') -> dict[str, type]:
    """The ROS 2 types of a schema's parameters, their names after ``prefix``."""
    return {prefix + spec.name: int if spec.integer else float for spec in specs}


def file_type_error(name: str, value: Any, kind: type) -> str | None:
    """Why rcl would refuse a parameter file's ``value`` for ``name`` of type ``kind``.

    YAML types a file's values and rcl does not convert them: an integer is no double
    (``1`` for ``1.0``), nor a double an integer. None where rcl takes the value.
    """
    if kind is float and type(value) is int:
        return (f'{name} = {value} is an integer; ROS 2 takes a double only with a '
                f'decimal point ({float(value)!r})')
    if type(value) is not kind:
        return (f'{name} = {value!r} is {TYPE_NAMES.get(type(value), type(value).__name__)}'
                f', expected {TYPE_NAMES[kind]}')
    return None


def flattened(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested mappings as rcl reads them: ``{'flexor': {'a': 1}}`` is ``flexor.a``."""
    values: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            values.update(flattened(value, f'{prefix}{key}.'))
        else:
            values[f'{prefix}{key}'] = value
    return values


def check_file_types(values: Mapping[str, Any], types: Mapping[str, type]) -> None:
    """Raise ValueError for the first value of a file that rcl would refuse for its type.

    ``values`` as :func:`flattened` gives them, ``types`` as :func:`spec_types` does;
    names ``types`` lacks are not checked here.
    """
    for name, value in flattened(values).items():
        kind = types.get(name)
        error = file_type_error(name, value, kind) if kind is not None else None
        if error:
            raise ValueError(error)


def parse_value(text: str) -> Any:
    """A parameter value written as in a YAML file or a ``-p name:=value`` argument."""
    return yaml.load(text, Loader=RosYamlLoader)


def read_parameter_section(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """All values of the ``node_name`` section of a ROS 2 parameter file, unvalidated.

    The section's key may carry a namespace or wildcard (``/muscle/muscle_node``,
    ``/**/muscle_node``, ``/**``).

    Raises
    ------
    ValueError
        If the file cannot be read or has no such section.
    """
    path = Path(path)
    try:
        document = yaml.load(path.read_text(), Loader=RosYamlLoader)
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f'cannot read parameter file {path}: {error}') from None
    values = _ros_parameters(document, node_name)
    if values is None:
        raise ValueError(f'{path}: expected a mapping "/**/{node_name}: ros__parameters: '
                         '..." or a plain mapping of parameter names')
    return dict(values)


def _ros_parameters(document: Any, node_name: str) -> Mapping[str, Any] | None:
    """The parameter mapping inside a ROS 2 parameter file, or a plain mapping."""
    if not isinstance(document, Mapping):
        return None
    for key, section in document.items():
        # A node name may carry a namespace or wildcard ('/**', '/muscle/muscle_node').
        if str(key).rsplit('/', 1)[-1] in (node_name, '**') and isinstance(section, Mapping):
            values = section.get('ros__parameters')
            if isinstance(values, Mapping):
                return values
    return document if node_name == NODE_NAME and any(
        key in SPECS_BY_NAME for key in document) else None


def dump_parameters(parameters: MuscleParameters, extra: Mapping[str, Any] | None = None,
                    header: str = '') -> str:
    """Render parameters as a ROS 2 parameter file the node loads as is."""
    values: dict[str, Any] = dict(parameters.as_dict())
    if extra:
        values.update(extra)
    comment = ''.join(f'# {line}\n' for line in header.splitlines())
    # the wildcard key: rcl applies the file to the node in any namespace
    return comment + yaml.safe_dump({f'/**/{NODE_NAME}': {'ros__parameters': values}},
                                    sort_keys=False)
