"""The edges of the `sfm` command (issue 27).

Statuses in every table and figure, one rendering of slack, one rule of input and exit,
and the core's own refusal of a pressure below vacuum.
"""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sfm_core import Status, solve_force, solve_length
from sfm_core.cli import main
from sfm_core.design import characteristic, plot, sweep
from sfm_core.results import VACUUM_GAUGE, input_error

#: the docs' example data, wherever the suite runs from (colcon test: the build folder)
DATA = Path(__file__).resolve().parents[1] / 'docs' / 'data'


def run(capsys, *argv):
    """Exit code, stdout and stderr of ``sfm argv``."""
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_error_line(err: str) -> str:
    """The one line of an error (hints and progress aside), and no traceback."""
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if 'error' in line]
    assert len(lines) == 1, err
    return lines[0]


# -- a gauge pressure below vacuum: refused by the core itself --------------------------

def test_the_core_refuses_a_gauge_pressure_below_vacuum(prototype):
    below = VACUUM_GAUGE * (1 + 1e-12)
    assert solve_force(prototype, -2e5, 0.101).status is Status.INVALID_INPUT
    assert solve_force(prototype, below, 0.101).status is Status.INVALID_INPUT
    assert solve_force(prototype, VACUUM_GAUGE, 0.101).status.has_equilibrium
    array = solve_force(prototype, np.array([-2e5, VACUUM_GAUGE, 0.0]), 0.101)
    assert list(array.status) == [Status.INVALID_INPUT, Status.OK, Status.OK]
    assert solve_length(prototype, -2e5, 0.0).status is Status.INVALID_INPUT
    assert 'absolute vacuum' in input_error('pressure', -2e5)
    assert input_error('pressure', VACUUM_GAUGE) is None


def test_sfm_force_below_vacuum_exits_2_in_one_line(capsys):
    code, out, err = run(capsys, 'force', '--pressure', '-2bar', '--length', '101mm')
    assert code == 2 and out == ''
    assert '--pressure = -200000.0 Pa' in one_error_line(err)


# -- statuses in tables ------------------------------------------------------------------

def test_characteristic_marks_the_fibre_limit_and_says_the_marks(capsys, prototype):
    # at 4 bar and 0 % the fibres would break (sfm force says fibre_limit, exit 3)
    assert solve_force(prototype, 4e5, 0.1).status is Status.FIBRE_LIMIT
    code, out, _ = run(capsys, 'characteristic', '--pressures', '1bar:4bar:4')
    assert code == 0
    first = out.splitlines()[2].split()
    assert first[0] == '0' and first[-1] == '-[f]'        # left out, and marked
    assert '3857.45' not in out
    assert 'marks: [f] fibre_limit: the fibres would stretch' in out
    code, out, _ = run(capsys, 'characteristic', '--pressures', '1bar:4bar:4', '--json')
    table = json.loads(out)
    assert table['statuses'][0][4] == 'fibre_limit' and table['rows'][0][4] is None
    assert table['statuses'][2][4] == 'ok' and table['statuses'][0][0] is None
    code, out, _ = run(capsys, 'characteristic', '--pressures', '1bar:4bar:4', '--csv')
    header, first = out.splitlines()[:2]
    assert header.endswith('status of F at 4 bar [N]') and first.endswith(',fibre_limit')


def test_characteristic_vs_pressure_renders_slack_as_0_n_and_no_pushing(capsys):
    code, out, _ = run(capsys, 'characteristic', '--vs', 'pressure',
                       '--pressures', '0:50kPa:6', '--contractions', '0,0.05')
    assert code == 0
    rows = [line.split() for line in out.splitlines()[2:8]]
    assert rows[0] == ['0', '0[s]', '0[s]']                  # slack: 0 N, not "no equilibrium"
    cells = [cell for row in rows for cell in row[1:]]
    assert not any(cell.startswith('-') for cell in cells)    # no negative "pulling force"
    assert any(cell == '0[n]' for cell in cells)              # below the threshold: no pull
    assert '[s] slack' in out and '[n] no_pull' in out
    thresholds = next(line for line in out.splitlines() if line.startswith('threshold'))
    assert '{' not in thresholds and 'at 0.05: 49883.2' in thresholds


def test_sweep_marks_strain_and_fibre_limits(capsys):
    code, out, _ = run(capsys, 'sweep', 'length', '--values', '0.03:0.3:5',
                       '--pressures', '1bar', '--contractions', '0,0.1')
    assert code == 0
    last = out.splitlines()[6].split()
    assert last == ['0.3', '-[f]', '4.5667[f]', '759.859[*]', '10.1043[*]']
    assert '[*] strain_limit' in out and '[f] fibre_limit' in out
    code, out, _ = run(capsys, 'sweep', 'length', '--values', '0.03:0.3:5',
                       '--pressures', '1bar', '--contractions', '0,0.1', '--json')
    assert json.loads(out)['statuses'][4][1:] == ['fibre_limit'] * 2 + ['strain_limit'] * 2


@pytest.mark.parametrize('argv, rows', [
    (['optimise', '--force', '100', '--contraction', '0.1', '--pressure', '3bar'], 7),
    (['fit', str(DATA / 'synthetic_measurements.csv')], 5),
])
def test_tables_columns_fit_their_labels_and_cells(capsys, argv, rows):
    code, out, _ = run(capsys, *argv)
    assert code == 0
    table = out.splitlines()[1:2 + rows]       # the header and the rows, under the title
    # right-aligned columns, each as wide as its widest cell: every line as long
    assert len({len(line) for line in table}) == 1, '\n'.join(table)


# -- one rendering of slack --------------------------------------------------------------

def test_slack_is_0_n_in_force_and_joint_forward(capsys):
    code, out, _ = run(capsys, 'force', '--pressure', '1000', '--length', '0.095')
    assert code == 0 and 'force  0 N' in out and 'slack' in out
    code, out, _ = run(capsys, 'force', '--pressure', '1000', '--length', '0.095', '--json')
    assert json.loads(out)['force'] == 0.0
    code, out, _ = run(capsys, 'joint', 'forward', '--angle', '0', '--flexor-pressure', '0',
                       '--extensor-pressure', '0', '--json')
    values = json.loads(out)
    assert values['flexor_status'] == 'slack' and values['flexor_force'] == 0.0


# -- --plot and --out honoured or refused, before any work ------------------------------

@pytest.mark.parametrize('argv', [
    ['fit', str(DATA / 'synthetic_measurements.csv')],
    ['optimise', '--force', '100', '--contraction', '0.1', '--pressure', '3bar'],
    ['feedforward', str(DATA / 'force_trajectory.csv'), '--with', 'valve=flow'],
])
def test_a_command_that_draws_nothing_refuses_plot(capsys, tmp_path, argv):
    figure = tmp_path / 'x.png'
    code, out, err = run(capsys, *argv, '--plot', str(figure))
    assert code == 2 and out == '' and not figure.exists()
    assert 'draws no figure' in one_error_line(err)


def test_simulate_refuses_an_unwritable_plot_before_work(capsys):
    code, out, err = run(capsys, 'simulate', '--step', '3bar', '--plot', '/nonexistent/x.png')
    assert code == 2 and out == ''
    assert '--plot /nonexistent/x.png' in one_error_line(err)


def test_simulate_draws_its_plot(capsys, tmp_path):
    figure = tmp_path / 'run.png'
    code, _, _ = run(capsys, 'simulate', '--step', '3bar', '--duration', '20ms',
                     '--plot', str(figure))
    assert code == 0 and figure.read_bytes()[:4] == b'\x89PNG'


# -- units on every quantity option ------------------------------------------------------

@pytest.mark.parametrize('written, mass', [('2kg', 2.0), ('2000g', 2.0), ('2.5', 2.5)])
def test_plant_settings_take_their_units(capsys, written, mass):
    code, out, _ = run(capsys, 'simulate', '--step', '1bar', '--duration', '10ms',
                       '--with', 'load=mass', '--with', f'mass={written}',
                       '--with', 'length=95mm', '--json')
    assert code == 0
    # a heavier mass hangs lower: the start's length tells the mass was read as meant
    reference = json.loads(run(capsys, 'simulate', '--step', '1bar', '--duration', '10ms',
                               '--with', 'load=mass', '--with', f'mass={mass}',
                               '--json')[1])
    assert json.loads(out)['rows'][0] == reference['rows'][0]


@pytest.mark.parametrize('setting, fragment', [
    ('mass=2lb', "unknown unit 'lb'"), ('damping=5N', 'not a number in N s/m'),
    ('mass=heavy', 'is not a number'),
])
def test_a_plant_setting_in_a_wrong_unit_is_one_line(capsys, setting, fragment):
    code, out, err = run(capsys, 'simulate', '--step', '1bar', '--with', setting)
    assert code == 2 and fragment in one_error_line(err)


def test_a_bare_step_of_a_few_pascal_gets_a_hint(capsys, caplog):
    code, _, _ = run(capsys, 'simulate', '--step', '3', '--duration', '5ms')
    assert code == 0 and 'hint: --step 3 is read as 3 Pa' in caplog.text


def test_other_quantities_take_units(capsys):
    code, out, _ = run(capsys, 'mckibben', '--braid-angle', f'{math.radians(25)}rad',
                       '--pressures', '1bar', '--json')
    degrees = json.loads(run(capsys, 'mckibben', '--pressures', '1bar', '--json')[1])
    assert code == 0
    assert np.allclose(json.loads(out)['rows'], degrees['rows'], rtol=1e-12, atol=0)
    code, out, _ = run(capsys, 'simulate', '--step', '1bar', '--duration', '4ms',
                       '--rate', '1kHz', '--json')
    assert code == 0 and len(json.loads(out)['rows']) == 5


def test_feedforward_of_a_free_mass_names_what_to_give(capsys):
    code, out, err = run(capsys, 'feedforward', str(DATA / 'force_trajectory.csv'),
                         '--with', 'valve=flow', '--with', 'load=mass')
    line = one_error_line(err)
    assert code == 2 and 'length_m column' in line and 'initial_length' not in line


def test_argparse_errors_are_one_line(capsys):
    code, out, err = run(capsys, 'force', '--pressure', 'x', '--length', '1')
    assert code == 2 and err.count('\n') == 1 and 'see sfm force --help' in err
    code, out, err = run(capsys, 'force', '--help')
    assert code == 0 and out.startswith('usage: sfm force')


# -- statuses in the figures -------------------------------------------------------------

@pytest.fixture
def drawn(monkeypatch):
    """The figures the plot functions would save, kept open to look at."""
    figures = []

    def keep(figure, path):
        figures.append(figure)
        return path
    monkeypatch.setattr(plot, '_save', keep)
    yield figures
    import matplotlib.pyplot as plt
    for figure in figures:
        plt.close(figure)


def test_figures_leave_out_the_fibre_limit_and_say_so(drawn, prototype):
    result = characteristic(prototype, [1e5, 4e5], [0.0, 0.05, 0.1])
    assert result.status[1, 0] == Status.FIBRE_LIMIT
    plot.plot_force_vs_contraction(result, 'x.png')
    axes = drawn[-1].axes[0]
    four_bar = next(line for line in axes.lines if line.get_label() == 'p = 4 bar')
    assert math.isnan(four_bar.get_ydata()[0]) and four_bar.get_ydata()[1] > 0
    labels = [text.get_text() for text in axes.get_legend().get_texts()]
    assert 'not drawn: fibre_limit' in labels


def test_sweep_figures_mark_the_strain_limit(drawn, prototype):
    round_muscle = prototype.replace(chamber_radius=0.007, end_cap_radius=0.007)
    result = sweep(round_muscle, 'initial_length', [0.03, 0.165, 0.3], [1e5], [0.0, 0.1])
    assert result.status[2, 0, 1] == Status.STRAIN_LIMIT
    plot.plot_sweep(result, 'x.png')
    labels = [text.get_text() for text in drawn[-1].axes[0].get_legend().get_texts()]
    assert "x: past the rubber's strain limit (strain_limit)" in labels
    assert 'not drawn: fibre_limit' in labels
    markers = [line for line in drawn[-1].axes[0].lines if line.get_marker() == 'x'
               and len(line.get_xdata())]
    assert markers and 300.0 in list(markers[0].get_xdata())


@pytest.mark.parametrize('argv', [
    ['figures', '--out', ''],                      # was the working folder: figures there
    ['characteristic', '--plot', ''],              # was no plot, and no word of it
    ['simulate', '--step', '1bar', '--out', ''],
])
def test_an_empty_output_path_is_refused(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == '' and 'an empty one' in one_error_line(err)


def test_a_run_too_long_to_hold_is_refused_before_work(capsys):
    code, out, err = run(capsys, 'simulate', '--step', '1bar', '--duration', '1e9')
    assert code == 2 and 'more than the 1e+06 a run may have' in one_error_line(err)


@pytest.mark.parametrize('number', [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_long_command_in_one_line(number):
    # a long sweep, stopped once sfm has its handler (its SigCgt mask says SIGTERM)
    process = subprocess.Popen([sys.executable, '-m', 'sfm_core.cli', 'sweep', 'length',
                                '--values', '0.03:0.3:100000'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 120
        while not _catches_sigterm(process.pid):
            assert time.monotonic() < end and process.poll() is None, 'sfm did not start'
            time.sleep(0.001)
        process.send_signal(number)
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 3 and 'Traceback' not in err, err
    assert err.splitlines()[-1] == 'sfm: interrupted'


@pytest.mark.parametrize('where', ['signal', 'simplefilter'])
def test_ctrl_c_as_the_handler_is_set_is_one_line_too(capsys, monkeypatch, where):
    # the instant the CI run above once hit: Ctrl-C just after the SIGTERM handler was
    # set, before the command ran (a traceback and exit -2, where one line and 3 are due)
    import importlib
    cli = importlib.import_module('sfm_core.cli.main')     # (the package's main is its function)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli.signal if where == 'signal' else cli.warnings, where,
                        interrupted)
    assert cli.main(['force', '--pressure', '2bar', '--length', '95mm']) == 3
    assert capsys.readouterr().err == 'sfm: interrupted\n'


def _catches_sigterm(pid: int) -> bool:
    with open(f'/proc/{pid}/status') as status:
        caught = next(line for line in status if line.startswith('SigCgt:'))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
