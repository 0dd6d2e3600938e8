"""The ``sfm`` command: the core's face on the command line. Parse, call, print.

    sfm force    --pressure P --length L       force from pressure and length
    sfm pressure --force F --length L          pressure for a target force
    sfm length   --pressure P --force F        equilibrium length under a load
    sfm characteristic [--vs pressure]         force vs contraction (Fig. 4) or pressure (7)
    sfm sweep length|radius                    force and strain vs l0 or ri = r0 (Figs. 8-11)
    sfm optimise --force F --contraction C --pressure P    the smallest muscle that does it
    sfm fit DATA.csv [--out FILE.yaml]         calibrate E*s and Ef*Af on measurements
    sfm fit --bag REC.mcap [--out FILE.yaml]   ... on a recording's quasi-static windows
    sfm mckibben                               beside a McKibben muscle of the same radius
    sfm figures --out DIR                      the paper's Figs. 4 and 7-11 as PNG files
    sfm joint forward|inverse|map              the antagonistic joint
    sfm simulate --step P [--with k=v]         the muscle on its valve and load, in time
    sfm feedforward TARGET.csv                 a flow valve's commands for a force target

Each takes ``--params FILE`` (default: the prototype), ``--set name=value`` overrides
and ``--json``; the tables also ``--csv`` and ``--plot FILE.png`` (those that draw no
figure refuse it). SI units out; in, every quantity bare (SI) or with its unit (3bar,
95mm, 2kg), negative ones too. Bad input: exit code 2 and a one-line message, before any
work. No answer (a record that does not say what the muscle pulls, a state of the joint
without values, an infeasible design, Ctrl-C or SIGTERM): 3. The tables mark each state that is
not ``ok`` and say the marks; a slack muscle pulls 0 N everywhere (docs/model.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import signal
import sys
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from ..params import PARAMETER_SPECS, SPECS_BY_NAME, MuscleParameters, dump_parameters
from ..parameter_file import load_parameters
from ..results import Equilibrium, Status, input_error
from ..length import solve_length
from ..solve import DEFAULT_MAX_PRESSURE, solve_force, solve_pressure
from .units import argument_type as _quantity, parse_quantity
from .output import (Parser, Table, UsageError, check_plot, legend, marked, negative_numbers,
                     refuse_plot, writable)
from .plant import PLANT_COMMANDS, Failed as PlantFailed, add_parsers as add_plant_parsers

logger = logging.getLogger('sfm')

#: Units of the record's fields, for the human-readable output.
FIELD_UNITS = {
    'force': 'N', 'pressure': 'Pa', 'length': 'm', 'contraction': '1', 'phi': 'rad',
    'curvature_radius': 'm', 'fibre_length': 'm', 'fibre_tension': 'N',
    'max_radius': 'm', 'max_strain': '1', 'fibre_strain': '1', 'volume': 'm^3',
    'status': '',
}


#: What each branch of the model means, as the text output says it.
BRANCHES = {'straight': 'the wall is straight (below p*), the stretched fibres pull',
            'bulged': 'the wall bulges into a barrel'}


class NoAnswer(Exception):
    """No acceptable answer (an infeasible design, a degenerate fit): exit code 3."""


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


def _degrees(text: str) -> float:
    """An argparse type: an angle in degrees [deg], bare or with its unit (30deg, 0.5rad)."""
    try:
        value = float(text)
    except ValueError:
        try:
            value = math.degrees(parse_quantity(text, 'angle'))
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    # (a braid angle of a subnormal degree divides McKibben's force by sin^2 = 0)
    if not 0.1 <= value <= 89.9:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a braid angle in [0.1, 89.9] '
                                         'deg')
    return value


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
    parser = Parser(
        prog='sfm', description='Static model of the straight-fibres pneumatic muscle '
        '(SI units: Pa gauge, m, N).')
    commands = parser.add_subparsers(dest='command', required=True)
    force = commands.add_parser('force', parents=[common],
                                help='pulling force at a pressure and a length')
    force.add_argument('--pressure', type=_quantity('pressure'),
                       required=True, help='gauge pressure [Pa]')
    force.add_argument('--length', type=_quantity('length'), required=True, help='length [m]')
    pressure = commands.add_parser('pressure', parents=[common],
                                   help='gauge pressure that gives a target force')
    pressure.add_argument('--force', type=_quantity('force'),
                          required=True, help='target force [N]')
    pressure.add_argument('--length', type=_quantity('length'), required=True, help='length [m]')
    pressure.add_argument('--max-pressure', type=_quantity('pressure'),
                          default=DEFAULT_MAX_PRESSURE,
                          help='supply limit [Pa] (default %(default)g)')
    length = commands.add_parser('length', parents=[common],
                                 help='equilibrium length at a pressure under a load')
    length.add_argument('--pressure', type=_quantity('pressure'),
                        required=True, help='gauge pressure [Pa]')
    length.add_argument('--force', type=_quantity('force'), required=True,
                        help='load [N]; 0 gives the free contraction (stroke)')
    output = argparse.ArgumentParser(add_help=False)
    output.add_argument('--csv', action='store_true', help='print CSV instead of a table')
    output.add_argument('--plot', metavar='FILE.png',
                        help='also draw the figure (needs pip install ".[plot]")')
    grid = argparse.ArgumentParser(add_help=False)
    grid.add_argument('--pressures', type=_floats('pressure'), default=[1e5, 2e5, 3e5, 4e5],
                      help='gauge pressures [Pa]: "a,b,c" or "start:stop:count"')
    grid.add_argument('--contractions', type=_floats('ratio'),
                      default=[0.0, 0.025, 0.05, 0.075, 0.10],
                      help='contraction ratios [1]: "a,b,c" or "start:stop:count"')
    characteristic = commands.add_parser(
        'characteristic', parents=[common, output, grid],
        help='force vs contraction (Fig. 4) or vs pressure (Fig. 7), with thresholds')
    characteristic.add_argument('--vs', choices=('contraction', 'pressure'),
                                default='contraction', help='the x axis')
    sweep = commands.add_parser('sweep', parents=[common, output, grid],
                                help='force and max strain vs l0 or ri = r0 (Figs. 8-11)')
    sweep.add_argument('parameter', choices=('length', 'radius'))
    sweep.add_argument('--values', type=_floats('length'), required=True,
                       help='initial lengths or radii [m]: "start:stop:count" or a list')
    optimise = commands.add_parser('optimise', parents=[common, output],
                                   help='the smallest l0 and ri = r0 meeting a target force')
    optimise.add_argument('--force', type=_quantity('force'),
                          required=True, help='target force [N]')
    optimise.add_argument('--contraction', type=_quantity('ratio'), required=True, help='[1]')
    optimise.add_argument('--pressure', type=_quantity('pressure'),
                          required=True, help='gauge [Pa]')
    optimise.add_argument('--length-bounds', type=_quantity('length'),
                          nargs=2, default=[0.02, 0.5],
                          metavar=('MIN', 'MAX'), help='initial length bounds [m]')
    optimise.add_argument('--radius-bounds', type=_quantity('length'),
                          nargs=2, default=[0.002, 0.05],
                          metavar=('MIN', 'MAX'), help='radius bounds [m]')
    optimise.add_argument('--out', metavar='FILE.yaml', help='write the design')
    fit = commands.add_parser('fit', parents=[common, output],
                              help='calibrate E*s and Ef*Af on measured forces (CSV, or '
                                   'the quasi-static windows of an MCAP recording)')
    fit.add_argument('data', nargs='?', help='CSV with columns pressure [Pa], force [N] and '
                                             'length [m] or contraction [1]')
    fit.add_argument('--out', metavar='FILE.yaml',
                     help='write the calibrated parameters (the node loads it as is)')
    fit.add_argument('--weighting', choices=('relative', 'absolute'), default='relative',
                     help='errors of the measured forces: a share of the force (relative, '
                          'as a load cell\'s; the default) or the same on every row')
    fit.add_argument('--folds', type=int, metavar='K',
                     help='judge the fit by K-fold held-out prediction (default: leave one '
                          'pressure level out, k-fold where there are fewer than 3 levels)')
    _bag_options(fit)
    mckibben = commands.add_parser('mckibben', parents=[common, output, grid],
                                   help='beside a McKibben muscle of the same radius')
    mckibben.add_argument('--braid-angle', type=_degrees, default=25.0,
                          help='initial braid angle [deg] (bare: degrees, or with its '
                               'unit: 0.44rad)')
    mckibben.add_argument('--correction', type=_quantity('ratio'), default=1.0,
                          help="Tondu-Lopez correction factor k (1: Chou-Hannaford)")
    figures = commands.add_parser('figures', parents=[common],
                                  help="the paper's Figs. 4 and 7-11 as PNG files")
    figures.add_argument('--out', required=True, metavar='DIR')
    _joint_parser(commands, output)
    add_plant_parsers(commands, common, output)
    return parser


def _bag_options(fit) -> None:
    """``sfm fit --bag``: the recording's topics, its reference and its windows' rules.

    Each defaults to None: RecordingOptions' own default then holds (the defaults in
    the help are its), and it judges the values given (scipy and mcap stay unloaded
    until a fit runs).
    """
    bag = fit.add_argument_group('a recording (--bag instead of DATA.csv)')
    bag.add_argument('--bag', metavar='FILE.mcap|DIR',
                     help='an MCAP recording of the rig (ros2 bag record), or its folder')
    for role, kind, default in (
            ('pressure', 'sensor_msgs/FluidPressure', '/muscle/pressure'),
            ('length', 'std_msgs/Float64 [m]', '/muscle/length'),
            ('force', 'std_msgs/Float64 or geometry_msgs/WrenchStamped [N]',
             '/muscle/measured_force')):
        bag.add_argument(f'--{role}-topic', help=f'{kind} (default: {default})')
    bag.add_argument('--force-axis', metavar='[-]x|y|z',
                     help="a WrenchStamped's force axis (default: z; '-z': the reading's "
                          'sign flipped)')
    bag.add_argument('--pressure-reference', choices=('absolute', 'gauge'),
                     help="the pressure readings, as the nodes' setting (default: absolute)")
    bag.add_argument('--ambient-pressure', type=_quantity('pressure'),
                     help='subtracted from absolute readings [Pa] (default: 101325)')
    bag.add_argument('--tolerance', type=_quantity('time'),
                     help='nearest pressure and length to each force sample within [s] '
                          '(default: 0.005)')
    bag.add_argument('--pressure-rate', type=float,
                     help='quasi-static below [Pa/s] (default: 2000)')
    bag.add_argument('--length-rate', type=float,
                     help='quasi-static below [m/s] (default: 5e-4)')
    bag.add_argument('--rate-span', type=_quantity('time'),
                     help='the rates from the means over this span [s] (default: 0.1)')
    bag.add_argument('--quiet-time', type=_quantity('time'),
                     help='a window holds still at least [s] (default: 1)')


def _joint_parser(commands, output) -> None:
    """``sfm joint forward|inverse|map``: the antagonistic pair of sfm_core.joint."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--params', metavar='FILE',
                        help='joint parameter YAML (default: config/joint.yaml)')
    common.add_argument('--json', action='store_true', help='print JSON')
    joint = commands.add_parser('joint', help='an antagonistic pair on a pulley: torque '
                                              '[N m] and stiffness [N m/rad]')
    actions = joint.add_subparsers(dest='joint_command', required=True)
    forward = actions.add_parser('forward', parents=[common],
                                 help='torque and stiffness at an angle and two pressures')
    forward.add_argument('--angle', type=_quantity('angle'),
                         required=True, help='[rad], + in flexion')
    for name in ('flexor', 'extensor'):
        forward.add_argument(f'--{name}-pressure', type=_quantity('pressure'), required=True,
                             help='gauge [Pa]')
    inverse = actions.add_parser('inverse', parents=[common],
                                 help='the two pressures for a torque and a stiffness')
    inverse.add_argument('--angle', type=_quantity('angle'), required=True, help='[rad]')
    inverse.add_argument('--torque', type=_quantity('torque'), required=True, help='[N m]')
    inverse.add_argument('--stiffness', type=_quantity('stiffness'),
                         help='[N m/rad] (default: the least co-contraction)')
    joint_map = actions.add_parser(
        'map', parents=[common, output],
        help='torque and stiffness over the angle range at two pressures, or (with '
             '--region) the reachable torque and stiffness at some angles')
    for name in ('flexor', 'extensor'):
        joint_map.add_argument(f'--{name}-pressure', type=_quantity('pressure'), help='gauge [Pa]')
    joint_map.add_argument('--angles', type=_floats('angle'),
                           help='angles [rad] (default: the range in 13 steps; with '
                                '--region: -max, 0, +max)')
    joint_map.add_argument('--region', action='store_true',
                           help='the reachable (torque, stiffness) region at each angle: '
                                'the least and most stiffness at 21 torques')


def _parameters(args) -> MuscleParameters:
    params = load_parameters(args.params)
    return params.replace(**dict(args.set)) if args.set else params


def _check_inputs(rule: str | None = None, **inputs: float) -> None:
    """Refuse inputs no solve can use, naming the option, the value and the rule.

    Each input's rule is the solve input of its name (``pressure``, ``length``, ...), or
    ``rule`` for all of them (``flexor_pressure`` is a ``pressure``).
    """
    for name, value in inputs.items():
        error = input_error(rule or name, value)
        if error:
            raise UsageError(f'--{name.replace("_", "-")}{error[len(rule or name):]}')


def _json_value(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _print_record(record: Equilibrium, as_json: bool) -> None:
    values = record.to_dict()
    # the pull, as every face says it: 0 N for a slack muscle (docs/model.md)
    values['force'] = record.pull()
    if as_json:
        print(json.dumps({k: _json_value(v) for k, v in values.items()}))
        return
    status = Status(int(record.status))
    for name, value in values.items():
        if name == 'status':
            print(f'{"status":>17}  {value}: {status.meaning}')
        elif name == 'branch':
            if value:
                print(f'{"branch":>17}  {value}: {BRANCHES[value]}')
        else:
            print(f'{name:>17}  {value:.10g} {FIELD_UNITS[name]}')


def _emit(table: Table, args) -> None:
    statuses = table.statuses
    if args.json:
        fields = {'title': table.title, 'columns': table.columns,
                  'rows': [[_json_value(v) for v in row] for row in table.rows]} \
            if table.columns else {}
        if statuses is not None:
            fields['statuses'] = statuses
        print(json.dumps({**fields, **{k: _json_value(v) for k, v in table.extra.items()}}))
        return
    if args.csv:
        # each state's status in a column of its own, after the values
        states = [i for i in range(len(table.columns))
                  if statuses and any(row[i] is not None for row in statuses)]
        writer = csv.writer(sys.stdout, lineterminator='\n')
        writer.writerow(table.columns + [f'status of {table.columns[i]}' for i in states])
        for index, row in enumerate(table.rows):
            writer.writerow(['' if isinstance(v, float) and not math.isfinite(v) else v
                             for v in row] + [statuses[index][i] for i in states])
        return
    print(table.title)
    cells = [[marked(_cell(v), statuses[index][i] if statuses else None)
              for i, v in enumerate(row)] for index, row in enumerate(table.rows)]
    # each column as wide as its label and its widest cell: the columns stay aligned
    widths = [max([len(c), 12] + [len(row[i]) for row in cells])
              for i, c in enumerate(table.columns)]
    print('  '.join(f'{c:>{w}}' for c, w in zip(table.columns, widths)))
    for row in cells:
        print('  '.join(f'{v:>{w}}' for v, w in zip(row, widths)))
    marks = legend(statuses) if statuses else None
    if marks:
        print(marks)
    for key, value in table.extra.items():
        if isinstance(value, dict):         # 'at 0: 1.2e4, at 0.05: ...', not a dict's repr
            value = ', '.join(f'at {k}: {_cell(v)}' for k, v in value.items())
        print(f'{key}: {value}')


def _cell(value) -> str:
    if value is None:
        return '-'
    if isinstance(value, float):
        return '-' if not math.isfinite(value) else f'{value:.6g}'
    return str(value)


def _floats(kind: str):
    """An argparse type: a non-empty list of finite ``kind`` values.

    '1e5,2e5,3e5' or a range 'start:stop:count', each value with its unit or in SI.
    """
    def parse(text: str) -> list[float]:
        try:
            if ':' in text:
                start, stop, count = text.split(':')
                if int(count) < 1:
                    raise argparse.ArgumentTypeError(
                        f'{text!r}: the count must be at least 1')
                values = list(np.linspace(parse_quantity(start, kind),
                                          parse_quantity(stop, kind), int(count)))
            else:
                values = [parse_quantity(v, kind) for v in text.split(',') if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'{text!r}: expected numbers "a,b,c" or a range "start:stop:count"') from None
        if not values:
            raise argparse.ArgumentTypeError(f'{text!r}: no values')
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f'{text!r}: every value must be finite')
        return [float(v) for v in values]
    parse.__name__ = f'{kind} list'
    return parse


def _check_grid(option: str, values, low=-math.inf, high=math.inf, what='') -> None:
    """Refuse grid values outside (low, high), naming the option and the value."""
    for value in values:
        if not low < value < high:
            raise UsageError(f'{option}: {value:g} is out of range: {what}')


def _progress(done: int, total: int) -> None:
    """Progress of a long sweep on stderr: a counter on a terminal, else every 10 %."""
    if sys.stderr.isatty():
        print(f'\r  {done}/{total}', end='\n' if done == total else '', file=sys.stderr,
              flush=True)
    elif done == total or done % max(total // 10, 1) == 0:
        logger.info('%d/%d', done, total)


def _check_design_grids(args) -> None:
    _check_grid('--contractions', getattr(args, 'contractions', ()), high=1.0,
                what='a contraction below 1 (a length above 0)')
    check_plot(getattr(args, 'plot', None))


def _pulls(force, status) -> tuple[np.ndarray, np.ndarray]:
    """The pull [N] of each state, as every face renders it, and its status label.

    F where the muscle pulls (ok, strain_limit); 0 N where it cannot (slack, no_pull:
    one rendering of slack everywhere, docs/model.md); NaN where the state does not say
    (no equilibrium, fibres beyond their limit, ...).
    """
    codes = np.asarray(status, dtype=int)
    pulls = np.isin(codes, [Status.OK, Status.STRAIN_LIMIT])
    idle = np.isin(codes, [Status.SLACK, Status.NO_PULL])
    values = np.where(pulls, force, np.where(idle, 0.0, np.nan))
    labels = np.vectorize(lambda code: Status(int(code)).label, otypes=[object])(codes)
    return values, labels


def _characteristic(params, args) -> Table:
    from .. import design    # scipy: loaded only by the commands that use it
    _check_design_grids(args)
    result = design.characteristic(params, args.pressures, args.contractions)
    if args.plot:
        from ..design import plot
        draw = plot.plot_force_vs_pressure if args.vs == 'pressure' \
            else plot.plot_force_vs_contraction
        logger.info('wrote %s', draw(result, args.plot))
    force, labels = _pulls(result.force, result.status)
    if args.vs == 'pressure':
        columns = ['pressure [Pa]'] + [f'F at {100 * c:g} % [N]' for c in result.contraction]
        rows = [[float(p), *f] for p, f in zip(result.pressure, force.tolist())]
        statuses = [[None, *row] for row in labels.tolist()]
    else:
        columns = ['contraction [1]'] + [f'F at {p / 1e5:g} bar [N]' for p in result.pressure]
        rows = [[float(c), *f] for c, f in zip(result.contraction, force.T.tolist())]
        statuses = [[None, *row] for row in labels.T.tolist()]
    return Table('Pulling force F [N] (0: the muscle cannot pull; -: the state does not '
                 'say)', columns, rows, {'threshold pressure [Pa] per contraction': dict(zip(
                     [f'{c:g}' for c in result.contraction],
                     [_json_value(float(p)) for p in result.threshold_pressure]))}, statuses)


def _sweep(params, args) -> Table:
    from .. import design    # scipy: loaded only by the commands that use it
    _check_design_grids(args)
    _check_grid('--values', args.values, low=0.0, what='initial lengths and radii above 0 m')
    parameter = 'initial_length' if args.parameter == 'length' else 'radius'
    result = design.sweep(params, parameter, args.values, args.pressures, args.contractions,
                          progress=_progress)
    if args.plot:
        from ..design import plot
        logger.info('wrote %s', plot.plot_sweep(result, args.plot))
    force, labels = _pulls(result.force, result.status)
    name = 'initial_length [m]' if parameter == 'initial_length' else 'radius [m]'
    columns = [name]
    for p in result.pressure:
        for c in result.contraction:
            columns += [f'F {p / 1e5:g} bar {100 * c:g} % [N]',
                        f'strain {p / 1e5:g} bar {100 * c:g} % [1]']
    rows, statuses = [], []
    for index, value in enumerate(result.values):
        row, marks = [float(value)], [None]
        for i in range(result.pressure.size):
            for j in range(result.contraction.size):
                row += [float(force[index, i, j]), float(result.max_strain[index, i, j])]
                marks += [labels[index, i, j]] * 2
        rows.append(row)
        statuses.append(marks)
    return Table(f'Force and maximum hoop strain vs {name} (strain limit '
                 f'{result.strain_limit:g})', columns, rows,
                 {'strain_limit': result.strain_limit}, statuses)


def _optimise(params, args) -> Table:
    from .. import design    # scipy: loaded only by the commands that use it
    refuse_plot('optimise', args.plot)
    if args.out is not None:
        writable('--out', args.out)
    result = design.optimise(params, args.force, args.contraction, args.pressure,
                             tuple(args.length_bounds), tuple(args.radius_bounds),
                             progress=_progress)
    rows = [[name, value] for name, value in (
        ('feasible', result.feasible), ('initial_length [m]', result.initial_length),
        ('radius [m]', result.radius), ('force [N]', result.force),
        ('force_margin [1]', result.force_margin), ('max_strain [1]', result.max_strain),
        ('strain_margin [1]', result.strain_margin))]
    table = Table(result.message, ['quantity', 'value'], rows, {'message': result.message})
    if not result.feasible:
        _emit(table, args)                  # the closest design, for what it is worth
        raise NoAnswer(f'{result.message}; nothing written')
    if args.out:
        Path(args.out).write_text(dump_parameters(
            result.params, header=f'sfm optimise: {result.message}'))
    return table


def _recording_options(args):
    from ..design.recording import RecordingOptions
    given = {name: getattr(args, name) for name in (
        'pressure_topic', 'length_topic', 'force_topic', 'force_axis', 'pressure_reference',
        'ambient_pressure', 'tolerance', 'pressure_rate', 'length_rate', 'rate_span',
        'quiet_time')}
    return RecordingOptions(**{name: value for name, value in given.items()
                               if value is not None})


def _fit(params, args) -> Table:
    from .. import design    # scipy: loaded only by the commands that use it
    from ..design import recording
    refuse_plot('fit', args.plot)
    if (args.data is None) == (args.bag is None):
        raise UsageError('fit: give DATA.csv or --bag FILE.mcap, one of them')
    if args.out is not None:
        writable('--out', args.out)
    source, windows, series, errors = args.data or args.bag, None, None, None
    if args.bag:
        series, windows = recording.read_windows(args.bag, _recording_options(args))
        data, errors = windows.measurements(), windows.force_errors()
    else:
        data = design.read_measurements(args.data, params.initial_length)
    try:
        result = design.calibrate(params, data, args.weighting, errors)
    except design.FitError as error:
        raise NoAnswer(f'{source}: {error}; nothing written') from None
    held = design.held_out_error(params, data, args.weighting, args.folds)
    fit_max, fit_rms = design.error_figures(result.residuals, data.force)
    if args.out:
        Path(args.out).write_text(dump_parameters(result.params, header=(
            f'calibrated by sfm fit on {source}: E*s = {result.rubber_stiffness:.6g} '
            f'+- {result.rubber_stiffness_std:.3g} N/m, Ef*Af = {result.fibre_stiffness:.6g} '
            f'+- {result.fibre_stiffness_std:.3g} N, rms residual {result.rms:.4g} N, '
            f'held-out ({held.scheme}) max {held.max_error:.3g} % of the largest force')))
    gap = recording.hysteresis(windows) if windows is not None else None
    if args.json:
        # named fields, for programs
        fields = {
            'E_s': result.rubber_stiffness, 'E_s_stderr': result.rubber_stiffness_std,
            'Ef_Af': result.fibre_stiffness, 'Ef_Af_stderr': result.fibre_stiffness_std,
            'correlation': result.correlation, 'rms_residual': result.rms,
            'rows': result.rows, 'rows_down_weighted': result.outliers,
            'weighting': result.weighting,
            'rubber_youngs_modulus': result.params.rubber_youngs_modulus,
            'fibre_area': result.params.fibre_area,
            'residuals': [float(r) for r in result.residuals],
            'residual_max_percent': fit_max, 'residual_rms_percent': fit_rms,
            'held_out': {'scheme': held.scheme, 'folds': held.folds,
                         'failed_folds': held.failed, 'max_percent': held.max_error,
                         'rms_percent': held.rms_error,
                         'errors': [_json_value(float(e)) for e in held.errors]}}
        if windows is not None:
            fields.update(_recording_fields(series, windows, gap))
        return Table('', [], [], fields)
    rows = [['E*s [N/m]', result.rubber_stiffness, result.rubber_stiffness_std],
            ['Ef*Af [N]', result.fibre_stiffness, result.fibre_stiffness_std],
            ['rubber_youngs_modulus [Pa]', result.params.rubber_youngs_modulus, math.nan],
            ['fibre_area [m^2]', result.params.fibre_area, math.nan],
            ['rms residual [N]', result.rms, math.nan],
            ['fit residual max [% Fmax]', fit_max, math.nan],
            ['fit residual rms [% Fmax]', fit_rms, math.nan],
            ['held-out max [% Fmax]', held.max_error, math.nan],
            ['held-out rms [% Fmax]', held.rms_error, math.nan]]
    extra = {'held-out': f'{held.scheme}, {held.folds} fits ({held.failed} failed)',
             'residuals [N]': [float(r) for r in result.residuals]}
    if windows is not None:
        rows.append(['hysteresis gap [N]', gap.gap, math.nan])
        extra = {'windows': f'{windows.pressure.size} quasi-static ('
                            f'{int(windows.inflation.sum())} inflation, '
                            f'{int((~windows.inflation).sum())} deflation, '
                            f'{windows.at_rest} at rest left out) from {series.messages} '
                            f'messages, {series.unmatched} force samples unmatched',
                 'hysteresis': f'largest deflation - inflation force {gap.gap:.4g} N '
                               f'({gap.gap_share:.3g} % of the largest) over '
                               f'{gap.pressure.size} levels on both branches', **extra}
    return Table(f'Calibration on {result.rows} rows ({result.weighting} errors; geometry, '
                 f's and Ef as given), {result.outliers} down-weighted as outliers; '
                 f'correlation of the estimates {result.correlation:.3f}',
                 ['quantity', 'value', 'standard error'], rows, extra)


def _recording_fields(series, windows, gap) -> dict:
    """The windows and the hysteresis of a recording, as JSON fields."""
    return {
        'messages': series.messages, 'unmatched_force_samples': series.unmatched,
        'windows_at_rest': windows.at_rest,
        'windows': [{'start': float(a), 'end': float(b), 'pressure': float(p),
                     'length': float(length), 'force': float(f),
                     'pressure_spread': float(sp), 'length_spread': float(sl),
                     'force_spread': float(sf), 'samples': int(n),
                     'branch': 'inflation' if up else 'deflation'}
                    for a, b, p, length, f, sp, sl, sf, n, up in zip(*windows[:10])],
        'hysteresis': {'pressure': [float(p) for p in gap.pressure],
                       'inflation_force': [float(f) for f in gap.inflation_force],
                       'deflation_force': [float(f) for f in gap.deflation_force],
                       'gap': _json_value(gap.gap), 'gap_percent': _json_value(gap.gap_share)}}


def _mckibben(params, args) -> Table:
    from .. import design    # scipy: loaded only by the commands that use it
    _check_design_grids(args)
    if not 0.0 < args.correction < math.inf:
        raise UsageError(f'--correction = {args.correction!r}: expected a finite factor > 0')
    angle = math.radians(args.braid_angle)
    result = design.characteristic(params, args.pressures, args.contractions)
    if args.plot:
        from ..design import plot
        logger.info('wrote %s', plot.plot_mckibben(params, args.pressures, args.contractions,
                                                   args.plot, angle, args.correction))
    columns = ['contraction [1]']
    for p in result.pressure:
        columns += [f'straight {p / 1e5:g} bar [N]',
                    f'McKibben same rest radius {p / 1e5:g} bar [N]',
                    f'McKibben same inflated radius {p / 1e5:g} bar [N]']
    rows = []
    for j, c in enumerate(result.contraction):
        row = [float(c)]
        for i, p in enumerate(result.pressure):
            row += [float(result.force[i, j]),
                    *design.mckibben_forces(p, c, result.max_radius[i, j],
                                            params.end_cap_radius, angle, args.correction)]
        rows.append(row)
    model = ('Tondu-Lopez' if args.correction != 1.0 else 'Chou-Hannaford')
    return Table(f'Straight fibres vs McKibben ({model}, braid {args.braid_angle:g} deg, '
                 f'k = {args.correction:g}): of the same rest radius '
                 f'{params.end_cap_radius:g} m, and of the same inflated radius as the '
                 'straight-fibres barrel at each point', columns, rows, {})


def _figures(params, args) -> Table:
    writable('--out', args.out, directory=True)
    from ..design import plot
    written = plot.paper_figures(params, args.out,
                                 progress=lambda name: logger.info('drawing %s', name))
    return Table('Figures written', ['file'], [[str(p)] for p in written], {})


def _joint(args):
    """``sfm joint ...``: a state (forward, inverse) or a table over angles (map)."""
    from .. import joint
    pair = joint.load_joint(args.params)
    if args.joint_command == 'map':
        return _joint_map(joint, pair, args)
    if not pair.min_angle <= args.angle <= pair.max_angle:          # NaN included
        raise UsageError(f'--angle = {args.angle!r} rad: {_angle_rule(pair)}')
    if args.joint_command == 'forward':
        _check_inputs('pressure', flexor_pressure=args.flexor_pressure,
                      extensor_pressure=args.extensor_pressure)
        state = joint.joint_forward(pair, args.angle, args.flexor_pressure,
                                    args.extensor_pressure)
    else:
        _check_inputs(torque=args.torque)
        if args.stiffness is not None:
            _check_inputs(stiffness=args.stiffness)
        state = (joint.least_co_contraction(pair, args.angle, args.torque)
                 if args.stiffness is None
                 else joint.joint_inverse(pair, args.angle, args.torque, args.stiffness))
    values = {name: getattr(state, name) for name in (
        'angle', 'torque', 'stiffness', 'flexor_pressure', 'extensor_pressure',
        'reachable_torque', 'reachable_stiffness')}
    for name in ('flexor', 'extensor'):
        record = getattr(state, name)
        values[f'{name}_force'] = record.pull()     # 0 N for a slack muscle
        values[f'{name}_status'] = record.status.label
    values['status'] = state.status.label
    return values


def _angle_rule(pair) -> str:
    """What an angle of the joint ``pair`` must be, in words."""
    return f"an angle in the joint's range [{pair.min_angle:g}, {pair.max_angle:g}] rad"


def _joint_map(joint, pair, args) -> Table:
    """``sfm joint map``: the curves over angle, or the reachable regions."""
    # a grid's ends may lie past the range's by rounding (--angles=-0.5236:0.5236:25)
    _check_grid('--angles', args.angles or (), pair.min_angle - 1e-12, pair.max_angle + 1e-12,
                _angle_rule(pair))
    check_plot(args.plot)
    pressures = (args.flexor_pressure, args.extensor_pressure)
    if args.region:
        if pressures != (None, None):
            raise UsageError('--region takes no pressures: it spans them all')
        angles = args.angles or [pair.min_angle, 0.0, pair.max_angle]
        regions = [joint.reachable_region(pair, angle) for angle in angles]
        if args.plot:
            from ..design import plot
            logger.info('wrote %s', plot.plot_joint_region(regions, args.plot))
        rows = [[r.angle, t, low, high] for r in regions
                for t, low, high in zip(r.torque, r.min_stiffness, r.max_stiffness)]
        return Table('Reachable torque and stiffness with pressures up to '
                     f'{pair.max_pressure:g} Pa', ['angle [rad]', 'torque [N m]',
                                                   'least stiffness [N m/rad]',
                                                   'most stiffness [N m/rad]'], rows, {})
    for name, value in zip(('--flexor-pressure', '--extensor-pressure'), pressures):
        if value is None:
            raise UsageError(f'{name} is required (or --region)')
        _check_inputs('pressure', **{name[2:].replace('-', '_'): value})
    angles = args.angles or list(np.linspace(pair.min_angle, pair.max_angle, 13))
    states = joint.joint_forward(pair, np.array(angles), *pressures)
    if args.plot:
        from ..design import plot
        logger.info('wrote %s', plot.plot_joint_map(np.array(angles), states.torque,
                                                    states.stiffness, pressures, args.plot))
    rows = [[float(a), float(t), float(k), Status(int(s)).label]
            for a, t, k, s in zip(angles, states.torque, states.stiffness, states.status)]
    return Table(f'Joint torque and stiffness at {pressures[0]:g} / {pressures[1]:g} Pa '
                 '(flexor / extensor)',
                 ['angle [rad]', 'torque [N m]', 'stiffness [N m/rad]', 'status'], rows, {})


def _print_values(values: dict, as_json: bool, units: dict) -> None:
    if as_json:
        print(json.dumps({k: _json_value(v) for k, v in values.items()}))
        return
    for name, value in values.items():
        text = value if isinstance(value, str) else f'{value:.10g} {units.get(name, "")}'
        print(f'{name:>19}  {text}')


JOINT_UNITS = {'angle': 'rad', 'torque': 'N m', 'stiffness': 'N m/rad',
               'flexor_pressure': 'Pa', 'extensor_pressure': 'Pa', 'flexor_force': 'N',
               'extensor_force': 'N', 'reachable_torque': 'N m',
               'reachable_stiffness': 'N m/rad'}


DESIGN_COMMANDS = {'characteristic': _characteristic, 'sweep': _sweep, 'optimise': _optimise,
                   'fit': _fit, 'mckibben': _mckibben, 'figures': _figures}


def _with_output_defaults(args):
    """The output options, also on the commands that do not take them."""
    for name in ('csv', 'plot'):
        if not hasattr(args, name):
            setattr(args, name, None)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 bad input, 3 no acceptable answer)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        # Ctrl-C (or SIGTERM) at any instant: in a long sweep, or as the handler is set
        print('sfm: interrupted', file=sys.stderr)
        return 3


def _main(argv: Sequence[str] | None) -> int:
    """:func:`main`'s work, a KeyboardInterrupt left to it."""
    logging.basicConfig(level=logging.WARNING, format='sfm: %(message)s', stream=sys.stderr)
    logger.setLevel(logging.INFO)
    try:
        args = _parser().parse_args(negative_numbers(sys.argv[1:] if argv is None else argv))
    except SystemExit as stop:            # --help (0) or an argparse error (2, one line)
        return int(stop.code or 0)
    # SIGTERM as Ctrl-C: the run stops with one line and exit 3, not a bare kill
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        with warnings.catch_warnings():
            # numpy's and scipy's floating-point warnings from inside a solve or a fit (a
            # target of 1e-320 N): the answer says its statuses, in one line where it fails
            warnings.simplefilter('ignore', RuntimeWarning)
            return _run(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    """SIGTERM: stop the command as Ctrl-C does."""
    raise KeyboardInterrupt


def _run(args) -> int:
    """Run the parsed command line ``args``; returns the exit code."""
    try:
        if args.command == 'joint':
            result = _joint(_with_output_defaults(args))
            if isinstance(result, Table):
                _emit(result, args)
            else:
                _print_values(result, args.json, JOINT_UNITS)
                return 0 if result['status'] in ('ok', 'strain_limit') else 3
            return 0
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
        elif args.command in PLANT_COMMANDS:
            try:
                _emit(PLANT_COMMANDS[args.command](params, args), args)
            except PlantFailed as failed:       # the run's table, and exit 3
                _emit(failed.args[0], args)
                print(f'sfm: {failed.args[0].extra.get("message", "no full answer")}',
                      file=sys.stderr)
                return 3
            return 0
        else:
            _emit(DESIGN_COMMANDS[args.command](params, _with_output_defaults(args)), args)
            return 0
        _print_record(record, args.json)
    except (UsageError, ValueError) as error:
        print(f'sfm: error: {error}', file=sys.stderr)
        return 2
    except NoAnswer as error:
        print(f'sfm: {error}', file=sys.stderr)
        return 3
    except BrokenPipeError:          # `sfm ... | head`: the reader has what it wanted
        sys.stderr.close()
        return 0
    # as the node publishes no force there, a record that does not say the pull is no answer
    return 0 if Status(int(record.status)).pull_known else 3
