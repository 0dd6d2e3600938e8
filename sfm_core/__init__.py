"""sfm_core: the static model of the straight-fibres pneumatic muscle.

A pure numerical library (numpy, scipy; no ROS): the parameter record, the seed paper's
equations (4)-(8), and the solves built on them.

>>> from sfm_core import load_parameters, solve_force
>>> muscle = load_parameters()                 # the prototype, config/prototype.yaml
>>> state = solve_force(muscle, pressure=3e5, length=0.095)
>>> state.status.label, round(state.force, 1)
('ok', 1859.6)
"""

from .params import (PARAMETER_SPECS, MuscleParameters, ParameterSpec, dump_parameters,
                     prototype_file)
from .parameter_file import load_parameters
from .length import solve_length
from .results import Equilibrium, Status, Stiffness
from .solve import (DEFAULT_MAX_PRESSURE, solve_force, solve_pressure, stiffness,
                    threshold_pressure)

__all__ = [
    'PARAMETER_SPECS', 'MuscleParameters', 'ParameterSpec', 'dump_parameters',
    'load_parameters', 'prototype_file', 'Equilibrium', 'Status', 'Stiffness',
    'DEFAULT_MAX_PRESSURE', 'solve_force', 'solve_length', 'solve_pressure', 'stiffness',
    'threshold_pressure',
]
