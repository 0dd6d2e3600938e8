"""The ``sfm`` command: the core's face on the command line. Parse, call, print.

    sfm force    --pressure P --length L       force from pressure and length
    sfm pressure --force F --length L          pressure for a target force
    sfm length   --pressure P --force F        equilibrium length under a load
    sfm characteristic                         force table, 1-4 bar x 0-10 % contraction

Each takes ``--params FILE`` (default: the prototype), ``--set name=value`` overrides
and ``--json``. SI units in and out. Bad input: exit code 2 and a one-line message.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from typing import Sequence

from .params import PARAMETER_SPECS, SPECS_BY_NAME, MuscleParameters, load_parameters
from .results import Equilibrium, Status
from .solve import DEFAULT_MAX_PRESSURE, solve_force, solve_length, solve_pressure

logger = logging.getLogger('sfm')

#: Units of the record's fields, for the human-readable output.
FIELD_UNITS = {
    'force': 'N', 'pressure': 'Pa', 'length': 'm', 'contraction': '1', 'phi': 'rad',
    'curvature_radius': 'm', 'fibre_length': 'm', 'fibre_tension': 'N',
    'max_radius': 'm', 'max_strain': '1', 'status': '',
}


class UsageError(Exception):
    """Bad input on the command line: reported in one line, exit code 2."""


def _override(text: str) -> tuple[str, float]:
    name, sep, value = text.partition('=')
    if not sep or name not in SPECS_BY_NAME:
        raise argparse.ArgumentTypeError(
            f'--set expects name=value with name one of: {", ".join(SPECS_BY_NAME)}; '
            f'got {text!r}')
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f'--set {name}: {value!r} is not a number') \
            from None


def _parser() -> argparse.ArgumentParser:
    parameter_help = '; '.join(f'{s.name} [{s.unit}]' for s in PARAMETER_SPECS)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--params', metavar='FILE',
                        help='parameter YAML (ROS 2 parameter-file form); '
                             'default: the prototype, config/prototype.yaml')
    common.add_argument('--set', metavar='NAME=VALUE', type=_override, action='append',
                        default=[], help=f'override one parameter (SI): {parameter_help}')
    common.add_argument('--json', action='store_true',
                        help='print one JSON object with the result record fields')
    parser = argparse.ArgumentParser(
        prog='sfm', description='Static model of the straight-fibres pneumatic muscle '
        '(SI units: Pa gauge, m, N).')
    commands = parser.add_subparsers(dest='command', required=True)
    force = commands.add_parser('force', parents=[common],
                                help='pulling force at a pressure and a length')
    force.add_argument('--pressure', type=float, required=True, help='gauge pressure [Pa]')
    force.add_argument('--length', type=float, required=True, help='length [m]')
    pressure = commands.add_parser('pressure', parents=[common],
                                   help='gauge pressure that gives a target force')
    pressure.add_argument('--force', type=float, required=True, help='target force [N]')
    pressure.add_argument('--length', type=float, required=True, help='length [m]')
    pressure.add_argument('--max-pressure', type=float, default=DEFAULT_MAX_PRESSURE,
                          help='supply limit [Pa] (default %(default)g)')
    length = commands.add_parser('length', parents=[common],
                                 help='equilibrium length at a pressure under a load')
    length.add_argument('--pressure', type=float, required=True, help='gauge pressure [Pa]')
    length.add_argument('--force', type=float, required=True,
                        help='load [N]; 0 gives the free contraction (stroke)')
    commands.add_parser('characteristic', parents=[common],
                        help='force table for 1-4 bar and 0-10 %% contraction')
    return parser


def _parameters(args) -> MuscleParameters:
    params = load_parameters(args.params)
    return params.replace(**dict(args.set)) if args.set else params


def _check_inputs(**inputs: float) -> None:
    """Refuse inputs no solve can use, naming the value and the range."""
    rules = {
        'pressure': ('a finite gauge pressure [Pa]', lambda v: math.isfinite(v)),
        'length': ('a finite length > 0 [m]', lambda v: math.isfinite(v) and v > 0),
        'force': ('a finite force >= 0 [N] (a muscle only pulls)',
                  lambda v: math.isfinite(v) and v >= 0),
        'max_pressure': ('a finite pressure > 0 [Pa]', lambda v: math.isfinite(v) and v > 0),
    }
    for name, value in inputs.items():
        expected, ok = rules[name]
        if not ok(value):
            raise UsageError(f'--{name.replace("_", "-")} = {value!r}: expected {expected}')


def _json_value(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _print_record(record: Equilibrium, as_json: bool) -> None:
    values = record.to_dict()
    if as_json:
        print(json.dumps({k: _json_value(v) for k, v in values.items()}))
        return
    status = Status(int(record.status))
    for name, value in values.items():
        if name == 'status':
            print(f'{"status":>17}  {value}: {status.meaning}')
        else:
            print(f'{name:>17}  {value:.10g} {FIELD_UNITS[name]}')


def _characteristic(params: MuscleParameters, as_json: bool) -> None:
    import numpy as np
    pressures = np.array([1e5, 2e5, 3e5, 4e5])
    contractions = np.array([0.0, 0.025, 0.05, 0.075, 0.10])
    lengths = params.initial_length * (1.0 - contractions)
    record = solve_force(params, pressures[:, None], lengths[None, :])
    if as_json:
        print(json.dumps({
            'pressure': pressures.tolist(), 'contraction': contractions.tolist(),
            'force': [[_json_value(float(v)) for v in row] for row in record.force],
            'status': [[Status(int(s)).label for s in row] for row in record.status]}))
        return
    print('Pulling force F [N] of the muscle (gauge pressure by rows, contraction by '
          'columns)')
    print(f'{"p [bar]":>8}' + ''.join(f'{c * 100:>10.1f} %' for c in contractions))
    for p, forces, statuses in zip(pressures, record.force, record.status):
        cells = ''.join(f'{f:>12.1f}' if Status(int(s)).pulls else f'{Status(int(s)).label:>12}'
                        for f, s in zip(forces, statuses))
        print(f'{p / 1e5:>8.1f}' + cells)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 bad input)."""
    logging.basicConfig(level=logging.WARNING, format='sfm: %(message)s')
    args = _parser().parse_args(argv)
    try:
        params = _parameters(args)
        if args.command == 'force':
            _check_inputs(pressure=args.pressure, length=args.length)
            record = solve_force(params, args.pressure, args.length)
        elif args.command == 'pressure':
            _check_inputs(force=args.force, length=args.length,
                          max_pressure=args.max_pressure)
            record = solve_pressure(params, args.force, args.length, args.max_pressure)
        elif args.command == 'length':
            _check_inputs(pressure=args.pressure, force=args.force)
            record = solve_length(params, args.pressure, args.force)
        else:
            _characteristic(params, args.json)
            return 0
    except (UsageError, ValueError) as error:
        print(f'sfm: error: {error}', file=sys.stderr)
        return 2
    _print_record(record, args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
