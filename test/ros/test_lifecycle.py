"""The four nodes as managed nodes, driven by the real ``ros2 lifecycle`` command line.

Each node is started with ``autostart:=false`` (unconfigured, for a supervisor) as its
own process; ``ros2 lifecycle get/list`` reads it, and it is taken through configure,
activate, deactivate, cleanup and shutdown: the muscle node by ``ros2 lifecycle set``,
the others by the change_state service that command calls. A parameter file the node
cannot be built from fails configure, with the reason in its log and on /diagnostics,
and the node stays unconfigured until a good one is loaded. The ros2 command line comes
from the workplace's shared/ros2cli (test_ros2cli.py's fixture): without it the tests
skip, saying why.
"""

import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

from rostest_support import CONFIG, EXECUTABLE, TIMEOUT, NodeProcess
from test_ros2cli import ros2  # noqa: F401 (the fixture cli stands on)

#: Per node: its parameter file.
NODES = {'muscle_node': 'prototype.yaml', 'joint_node': 'joint.yaml',
         'plant_node': 'plant.yaml', 'group_node': 'arm.yaml'}


@pytest.fixture(scope='module')
def cli(ros2):  # noqa: F811
    """test_ros2cli.py's runner of ros2 commands (its build, skips and daemon)."""
    return ros2


def start(executable: str, namespace: str, *ros_args: str, params_file=None):
    """The node, unconfigured, as its own process (this worktree's code)."""
    return NodeProcess(namespace, '-p', 'autostart:=false', *ros_args,
                       params_file=params_file or CONFIG.with_name(NODES[executable]),
                       command=[str(EXECUTABLE.with_name(executable))])


def ask(cli, command: str):
    """``ros2 lifecycle COMMAND``'s result, asked again while the CLI has not found the node.

    On a loaded machine ``ros2 lifecycle`` now and then says "Node not found" of a node
    it answered a moment before: its graph is the daemon's, which can lag (a clean clone's
    CI run saw it miss a node through six calls). Then it asks again without the daemon,
    its own participant given 2 s to discover the node.
    """
    verb, _, rest = command.partition(' ')
    result = cli(f'ros2 lifecycle {command}', check=False, timeout=TIMEOUT * 3)
    for _ in range(3):
        if 'Node not found' not in result.stderr:
            break
        result = cli(f'ros2 lifecycle {verb} --no-daemon --spin-time 2 {rest}', check=False,
                     timeout=TIMEOUT * 3)
    return result


def lifecycle(cli, command: str):
    """``ros2 lifecycle COMMAND``, which must succeed (see :func:`ask`)."""
    result = ask(cli, command)
    assert result.returncode == 0, f'ros2 lifecycle {command}:\n{result.stdout}{result.stderr}'
    return result


def service_state(probe, name: str) -> str:
    """The node's lifecycle state from its ``get_state`` service, as the CLI prints it."""
    current = probe.call(GetState, f'{name}/get_state', GetState.Request()).current_state
    return f'{current.label} [{current.id}]'


def wait_for_node(cli, name: str) -> str:
    """Until the node's lifecycle services answer (a fresh process's discovery).

    Returns its state as ``ros2 lifecycle get`` first printed it: its last line (Fast
    DDS can print an error of its shared-memory transport on stdout before it, as a CI
    run on three workers saw: "Failed init_port fastrtps_port7007: open_and_lock_file
    failed", the call answered all the same).
    """
    end = time.monotonic() + TIMEOUT
    while True:
        result = ask(cli, f'get {name}')
        if result.returncode == 0 and result.stdout.strip():
            return result.stdout.strip().splitlines()[-1]
        if time.monotonic() > end:
            pytest.fail(f'{name} did not answer ros2 lifecycle get: '
                        f'{result.stdout}{result.stderr}')


#: The round trip: each transition and the state after it.
ROUND_TRIP = (('configure', 'inactive [2]'), ('activate', 'active [3]'),
              ('deactivate', 'inactive [2]'), ('cleanup', 'unconfigured [1]'),
              ('configure', 'inactive [2]'), ('activate', 'active [3]'),
              ('shutdown', 'finalized [4]'))
#: Transition ids by the CLI's labels (shutdown from active: lifecycle_msgs' own id).
TRANSITIONS = {'configure': Transition.TRANSITION_CONFIGURE,
               'activate': Transition.TRANSITION_ACTIVATE,
               'deactivate': Transition.TRANSITION_DEACTIVATE,
               'cleanup': Transition.TRANSITION_CLEANUP,
               'shutdown': Transition.TRANSITION_ACTIVE_SHUTDOWN}


@pytest.mark.parametrize('executable', list(NODES))
def test_the_lifecycle_round_trip_with_the_real_cli_on_each_node(cli, probe, executable):
    # Every node: the CLI's get and list, then the round trip. The CLI's set calls the
    # node's change_state service, which all four serve from one base class
    # (sfm_ros.node_support.ModelNode): the muscle node takes it through the CLI, the
    # others through that service, as the CLI would (each CLI call is a process of its
    # own, 1-2 s of CPU); each node's own hooks run either way.
    namespace = f'/lifecycle_{executable}'
    name = f'{namespace}/{executable}'
    node = start(executable, namespace)
    try:
        assert wait_for_node(cli, name) == 'unconfigured [1]'
        transitions = lifecycle(cli, f'list {name}').stdout
        assert 'configure [1]' in transitions and 'shutdown [5]' in transitions
        for transition, after in ROUND_TRIP:
            if executable == 'muscle_node':
                result = lifecycle(cli, f'set {name} {transition}')
                assert 'Transitioning successful' in result.stdout, (transition, result.stdout)
            else:
                request = ChangeState.Request(transition=Transition(
                    id=TRANSITIONS[transition]))
                assert probe.call(ChangeState, f'{name}/change_state', request).success, \
                    transition
            # the state after it from the node's get_state service, as the CLI's get reads
            # it (the CLI's get is tested above): a CLI start less per transition
            assert service_state(probe, name) == after, transition
        assert node.alive()
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'Traceback' not in output, output


def test_a_bad_file_fails_configure_with_the_reason_and_a_good_one_configures(
        cli, tmp_path, probe):
    namespace = '/lifecycle_bad'
    name = f'{namespace}/muscle_node'
    good = yaml.safe_load(CONFIG.read_text())
    section = next(iter(good))
    bad = {section: {'ros__parameters': {
        **good[section]['ros__parameters'], 'end_cap_radius': 0.001}}}
    bad_file = tmp_path / 'bad.yaml'
    bad_file.write_text(yaml.safe_dump(bad))
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
    node = start('muscle_node', namespace)
    try:
        wait_for_node(cli, name)
        # unconfigured, a node takes any values of the declared types: configure judges
        cli(f'ros2 param load --timeout 10 {name} {bad_file}')
        result = ask(cli, f'set {name} configure')
        assert 'Transitioning failed' in result.stdout + result.stderr, result.stdout
        assert service_state(probe, name) == 'unconfigured [1]'

        def said():
            return any(s.name == name and 'configure failed' in s.message
                       and 'end_cap_radius' in s.message
                       for array in diagnostics for s in array.status)
        probe.wait_for(said, 'the diagnostics to say why configure failed',
                       timeout=TIMEOUT)
        # and again, with a good file
        cli(f'ros2 param load --timeout 10 {name} {CONFIG}')
        result = lifecycle(cli, f'set {name} configure')
        assert 'Transitioning successful' in result.stdout
        assert service_state(probe, name) == 'inactive [2]'
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'configure failed' in output and 'end_cap_radius' in output, output
