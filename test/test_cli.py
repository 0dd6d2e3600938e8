"""The `sfm` command, run as users run it."""

import json
import subprocess
import sys

import pytest

from sfm_core import solve_force, solve_length, solve_pressure
from sfm_core.cli import main

FIELDS = ['force', 'pressure', 'length', 'contraction', 'phi', 'curvature_radius',
          'fibre_length', 'fibre_tension', 'max_radius', 'max_strain', 'status']


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_force_json_has_the_record_fields_and_the_core_values(capsys, prototype):
    out = run_json(capsys, 'force', '--pressure', '3e5', '--length', '0.095', '--json')
    assert list(out) == FIELDS
    expected = solve_force(prototype, 3e5, 0.095)
    assert out['force'] == expected.force and out['status'] == 'ok'


def test_pressure_and_length_commands(capsys, prototype):
    out = run_json(capsys, 'pressure', '--force', '150', '--length', '0.095', '--json')
    assert out['pressure'] == solve_pressure(prototype, 150.0, 0.095).pressure
    assert out['force'] == pytest.approx(150.0, rel=1e-12)
    out = run_json(capsys, 'length', '--pressure', '3e5', '--force', '0', '--json')
    assert out['length'] == solve_length(prototype, 3e5, 0.0).length


def test_overrides_and_parameter_files(capsys, prototype, tmp_path):
    out = run_json(capsys, 'force', '--pressure', '3e5', '--length', '0.095', '--json',
                   '--set', 'fibre_count=16', '--set', 'wall_thickness=0.0005')
    assert out['force'] == solve_force(prototype.replace(fibre_count=16,
                                                         wall_thickness=0.0005),
                                       3e5, 0.095).force
    path = tmp_path / 'p.yaml'
    path.write_text('muscle_node:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v}\n' for k, v in prototype.replace(initial_length=0.2).as_dict().items()))
    out = run_json(capsys, 'force', '--pressure', '3e5', '--length', '0.19', '--json',
                   '--params', str(path))
    assert out['contraction'] == pytest.approx(0.05)


def test_non_ok_results_print_status_and_null_values(capsys):
    out = run_json(capsys, 'force', '--pressure', '1000', '--length', '0.095', '--json')
    assert out['status'] == 'slack' and out['force'] is None


@pytest.mark.parametrize('argv, fragment', [
    (['force', '--pressure', '3e5', '--length', '-1'], '--length = -1.0'),
    (['force', '--pressure', 'nan', '--length', '0.1'], '--pressure = nan'),
    (['pressure', '--force', '-5', '--length', '0.1'], 'a muscle only pulls'),
    (['force', '--pressure', '3e5', '--length', '0.1', '--set', 'fibre_count=1'],
     'fibre_count'),
    (['force', '--pressure', '3e5', '--length', '0.1', '--params', '/nonexistent.yaml'],
     'cannot read'),
])
def test_bad_input_is_one_line_and_exit_code_2(capsys, argv, fragment):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count('\n') == 1 and 'Traceback' not in err


def test_console_script_runs_with_argparse_errors_as_exit_2():
    command = [sys.executable, '-m', 'sfm_core.cli']
    ok = subprocess.run(command + ['characteristic'], capture_output=True, text=True)
    assert ok.returncode == 0 and '4.0' in ok.stdout and 'Traceback' not in ok.stderr
    bad = subprocess.run(command + ['force', '--pressure', 'x', '--length', '1'],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    unknown = subprocess.run(command + ['force', '--pressure', '1', '--length', '1',
                                        '--set', 'colour=3'], capture_output=True, text=True)
    assert unknown.returncode == 2 and 'colour' in unknown.stderr
