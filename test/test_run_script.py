"""scripts/run at its edges: --help, a Ctrl-C during the set-up, the nodes of each mode.

Run on a copy of the script beside a stand-in scripts/setup, so that nothing of the
clone's environment is set up or started.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_help_prints_the_usage_and_starts_nothing(tmp_path):
    # a copy with no scripts/setup and no nodes beside it: anything started would fail
    (tmp_path / 'scripts').mkdir()
    shutil.copy(ROOT / 'scripts' / 'run', tmp_path / 'scripts' / 'run')
    for option in ('--help', '-h'):
        result = _run_script(tmp_path, option)
        assert result.returncode == 0, result.stderr
        assert 'scripts/run [--no-sim] [ARGS...]' in result.stdout
        assert result.stderr == ''


def _run_script(tmp_path, *options):
    """Run the copy of scripts/run in ``tmp_path`` with ``options``: its CompletedProcess."""
    return subprocess.run([str(tmp_path / 'scripts' / 'run'), *options],
                          capture_output=True, text=True, timeout=60)


def _wait_for(predicate, what, timeout=60.0):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f'no {what} within {timeout} s'
        time.sleep(0.01)


def test_a_ctrl_c_during_the_set_up_ends_it_without_a_traceback(tmp_path):
    (tmp_path / 'scripts').mkdir()
    shutil.copy(ROOT / 'scripts' / 'run', tmp_path / 'scripts' / 'run')
    started, pid_file = tmp_path / 'started', tmp_path / 'pid'
    # the set-up's Python caught by the Ctrl-C (its compileall, in the real one)
    setup = tmp_path / 'scripts' / 'setup'
    setup.write_text(
        '#!/usr/bin/env bash\n'
        f'exec {sys.executable} -c "import os, time; '
        f"open('{pid_file}', 'w').write(str(os.getpid())); "
        f"open('{started}', 'w').close(); time.sleep(60)\"\n")
    setup.chmod(0o755)
    # Ctrl-C reaches the terminal's whole process group: the script's, here its own
    run = subprocess.Popen([str(tmp_path / 'scripts' / 'run')], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for(started.exists, 'set-up running')
        os.killpg(run.pid, signal.SIGINT)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 0, err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err
    assert 'stopped during the set-up; nothing was started' in err
    setup_pid = int(pid_file.read_text())

    def gone():
        try:
            os.kill(setup_pid, 0)
        except ProcessLookupError:
            return True
        return False
    _wait_for(gone, 'end of the set-up')


def _stand_ins(tmp_path, started):
    """A copy of scripts/run beside a set-up that does nothing and nodes that say their args.

    Each stand-in node writes its arguments, one a line, to ``<name>.args`` and exits 0
    once every node named in ``started`` has: scripts/run stops the plant when the served
    node ends, and a plant stopped before it ran would say nothing of its arguments.
    """
    (tmp_path / 'scripts').mkdir()
    shutil.copy(ROOT / 'scripts' / 'run', tmp_path / 'scripts' / 'run')
    setup = tmp_path / 'scripts' / 'setup'
    setup.write_text('#!/usr/bin/env bash\nexit 0\n')
    setup.chmod(0o755)
    nodes = tmp_path / '.venv' / 'lib' / 'sfm_muscle'
    nodes.mkdir(parents=True)
    for name in ('muscle_node', 'plant_node', 'group_node', 'arm_plant_node'):
        node = nodes / name
        others = ' '.join(f'{tmp_path}/{other}.args' for other in started)
        node.write_text(f'#!/usr/bin/env bash\nprintf "%s\\n" "$@" > {tmp_path}/{name}.args\n'
                        f'for _ in $(seq 1000); do ls {others} > /dev/null 2>&1 && exit 0; '
                        'sleep 0.01; done\n')
        node.chmod(0o755)


def _started(tmp_path):
    return {path.stem: path.read_text().splitlines() for path in tmp_path.glob('*.args')}


@pytest.mark.parametrize('options, expected', [
    (['--arm', '-p', 'max_pressure:=3e5'], {
        'group_node': ['--ros-args', '-p', 'max_pressure:=3e5', '--params-file',
                       'config/arm.yaml', '-r', '__ns:=/arm'],
        'arm_plant_node': ['--ros-args', '-p', 'group_file:=config/arm.yaml', '-r',
                           '__ns:=/arm']}),
    ([], {'muscle_node': ['--ros-args', '--params-file', 'config/prototype.yaml', '-r',
                          '__ns:=/muscle'],
          'plant_node': ['--ros-args', '--params-file', 'config/plant.yaml', '-p',
                         'muscle_file:=config/prototype.yaml', '-r', '__ns:=/muscle']}),
    (['--no-sim'], {'muscle_node': ['--ros-args', '--params-file', 'config/prototype.yaml',
                                    '-r', '__ns:=/muscle']}),
])
def test_each_mode_starts_its_nodes_with_their_files_and_namespace(tmp_path, options,
                                                                   expected):
    # --arm: the group node on config/arm.yaml in /arm (ARGS its own) beside the arm plant
    _stand_ins(tmp_path, expected)
    result = _run_script(tmp_path, *options)
    assert result.returncode == 0, result.stderr
    assert _started(tmp_path) == expected
    if '--arm' in options:
        assert 'scripts/run: group_node in /arm with config/arm.yaml, and a simulated arm ' \
            '(arm_plant_node' in result.stderr


def test_a_plant_that_dies_of_the_stop_it_is_sent_has_stopped_as_asked(tmp_path):
    # the node ends; the plant, told to stop, dies of the INT (as one does that has not
    # yet set its handlers): the run stopped as asked, exit 0, where a node's own code
    # is passed on
    expected = {'muscle_node', 'plant_node'}
    _stand_ins(tmp_path, expected)
    plant = tmp_path / '.venv' / 'lib' / 'sfm_muscle' / 'plant_node'
    plant.write_text(
        '#!/usr/bin/env bash\n'
        f'exec {sys.executable} -c "import signal, time; '
        'signal.signal(signal.SIGINT, signal.SIG_DFL); '
        f"open('{tmp_path}/plant_node.args', 'w').close(); time.sleep(60)\"\n")
    result = _run_script(tmp_path)
    assert result.returncode == 0, result.stderr
    assert set(_started(tmp_path)) == expected
    served = tmp_path / '.venv' / 'lib' / 'sfm_muscle' / 'muscle_node'
    served.write_text(served.read_text().replace('exit 0', 'exit 3'))
    for said in tmp_path.glob('*.args'):
        said.unlink()
    result = _run_script(tmp_path)
    assert result.returncode == 3, result.stderr
