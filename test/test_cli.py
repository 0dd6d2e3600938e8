"""The `sfm` command, run as users run it."""

import json
import subprocess
import sys

import pytest

from sfm_core import solve_force, solve_length, solve_pressure
from sfm_core.cli import main

FIELDS = ['force', 'pressure', 'length', 'contraction', 'phi', 'curvature_radius',
          'fibre_length', 'fibre_tension', 'max_radius', 'max_strain', 'fibre_strain',
          'status']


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
    assert ok.returncode == 0 and 'F at 4 bar [N]' in ok.stdout and 'Traceback' not in ok.stderr
    bad = subprocess.run(command + ['force', '--pressure', 'x', '--length', '1'],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    unknown = subprocess.run(command + ['force', '--pressure', '1', '--length', '1',
                                        '--set', 'colour=3'], capture_output=True, text=True)
    assert unknown.returncode == 2 and 'colour' in unknown.stderr


# -- the design tool's commands -------------------------------------------------------

def test_characteristic_in_every_output_mode(capsys, tmp_path, prototype):
    assert main(['characteristic', '--vs', 'pressure', '--pressures', '1e5,3e5']) == 0
    table = capsys.readouterr().out
    assert 'threshold pressure' in table and 'F at 5 % [N]' in table
    out = run_json(capsys, 'characteristic', '--pressures', '1e5,3e5', '--json')
    assert out['rows'][2][2] == pytest.approx(solve_force(prototype, 3e5, 0.095).force,
                                              rel=1e-12)
    assert main(['characteristic', '--csv', '--contractions', '0:0.1:3']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('contraction [1],') and len(lines) == 4
    plot = tmp_path / 'fig.png'
    assert main(['characteristic', '--plot', str(plot)]) == 0
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and plot.stat().st_size > 10_000


def test_sweep_optimise_mckibben_commands(capsys, tmp_path):
    out = run_json(capsys, 'sweep', 'radius', '--values', '0.005:0.02:4', '--pressures',
                   '1e5', '--contractions', '0', '--json')
    assert len(out['rows']) == 4 and out['strain_limit'] == 4.5
    design_file = tmp_path / 'design.yaml'
    out = run_json(capsys, 'optimise', '--force', '300', '--contraction', '0.05',
                   '--pressure', '2e5', '--length-bounds', '0.03', '0.3', '--radius-bounds',
                   '0.003', '0.03', '--json', '--out', str(design_file))
    assert out['rows'][0] == ['feasible', True]
    assert 'meets 300 N' in out['message']
    from sfm_core import load_parameters
    assert load_parameters(design_file).chamber_radius == out['rows'][2][1]
    assert main(['mckibben', '--csv', '--pressures', '3e5', '--plot',
                 str(tmp_path / 'mk.png')]) == 0
    assert 'McKibben 3 bar [N]' in capsys.readouterr().out
    assert (tmp_path / 'mk.png').stat().st_size > 10_000


def test_fit_command_writes_parameters_the_node_loads(capsys, tmp_path, prototype):
    truth = prototype.replace(rubber_youngs_modulus=1.5e6)
    rows = ['pressure,length,force']
    for p, c in [(1e5, 0.0), (2e5, 0.02), (3e5, 0.05), (4e5, 0.08), (2.5e5, 0.1)]:
        length = 0.1 * (1 - c)
        rows.append(f'{p},{length},{solve_force(truth, p, length).force}')
    data = tmp_path / 'data.csv'
    data.write_text('\n'.join(rows) + '\n')
    out_file = tmp_path / 'calibrated.yaml'
    out = run_json(capsys, 'fit', str(data), '--out', str(out_file), '--json')
    assert out['rows'][0][1] == pytest.approx(1.5e6 * truth.wall_thickness, rel=1e-6)
    from sfm_core.params import read_parameter_section
    section = read_parameter_section(out_file)
    assert section['rubber_youngs_modulus'] == pytest.approx(1.5e6, rel=1e-6)
    bad = tmp_path / 'bad.csv'
    bad.write_text('pressure,length,force\n1,2,x\n1,1,1\n1,1,1\n')
    assert main(['fit', str(bad)]) == 2
    assert 'row 2, column 3 (force)' in capsys.readouterr().err


def test_figures_command_writes_the_papers_figures(capsys, tmp_path):
    assert main(['figures', '--out', str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob('*.png'))
    assert names == sorted(['fig4_force_vs_contraction.png', 'fig7_force_vs_pressure.png',
                            'fig8_force_vs_initial_length.png',
                            'fig9_strain_vs_initial_length.png', 'fig10_strain_vs_radius.png',
                            'fig11_force_vs_radius.png'])
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob('*.png'))


def test_bad_design_input_exits_2(capsys):
    assert main(['optimise', '--force', '-1', '--contraction', '0.05',
                 '--pressure', '2e5']) == 2
    assert 'target_force' in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(['sweep', 'radius', '--values', 'a:b:c'])
    assert exit_info.value.code == 2
