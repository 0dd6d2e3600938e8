"""Diagnostics that tell: a refused target WARNs with itself and why, until a good one.

Before, a refused target (NaN, -1, 1e30) left /diagnostics OK; a stale-input ERROR
stayed after fresh inputs until a target was served; warnings throttled per call site
hid a second, different cause for 5 s; "unreachable" named neither the input nor the
bound.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64

from sfm_muscle.msg import JointTarget, MuscleValues
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, RELIABLE, Inputs, NodeProcess

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def latest(diagnostics, name):
    """The latest status of ``name`` on /diagnostics, or None."""
    found = [s for a in diagnostics for s in a.status if s.name == name]
    return found[-1] if found else None


def says(diagnostics, name, level, fragment=''):
    """A condition: the latest status of ``name`` is at ``level`` and has ``fragment``."""
    def condition():
        status = latest(diagnostics, name)
        return status is not None and status.level == level and fragment in status.message
    return condition


def test_a_refused_force_target_warns_with_it_until_a_good_one(probe, ros_context):
    node = NodeProcess('/tell')
    try:
        inputs = Inputs(probe, namespace='/tell')
        target = probe.connected(probe.create_publisher(Float64, '/tell/force_target',
                                                        RELIABLE), 'force_target')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        name = '/tell/muscle_node'

        def keep(value):
            def publish():     # the inputs kept fresh, the target sent again
                inputs.publish(2e5, 0.095)
                target.publish(Float64(data=value))
            return publish
        inputs.send(2e5, 0.095)
        probe.wait_for(says(diagnostics, name, OK), 'OK', again=keep(150.0))
        probe.wait_for(says(diagnostics, name, WARN, 'force_target nan N refused: target '
                            'force = nan N'), 'a WARN naming the NaN target',
                       again=keep(math.nan))
        probe.wait_for(says(diagnostics, name, WARN, 'force_target 1e+30 N refused: '
                            'unreachable: 1e+30 N at 0.095 m needs more than max_pressure '
                            '1e+06 Pa'), 'a WARN naming the target and the bound',
                       again=keep(1e30))
        probe.wait_for(says(diagnostics, name, OK), 'OK after a good target',
                       again=keep(150.0))
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_a_stale_length_error_clears_on_the_first_fresh_length(probe, ros_context):
    node = NodeProcess('/tell_stale', '-p', 'input_timeout:=0.3')
    try:
        inputs = Inputs(probe, namespace='/tell_stale')
        target = probe.connected(probe.create_publisher(
            Float64, '/tell_stale/force_target', RELIABLE), 'force_target')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        name = '/tell_stale/muscle_node'
        inputs.send(2e5, 0.095)
        probe.wait_for(says(diagnostics, name, ERROR, 'the length is stale'),
                       'the ERROR of a target withheld for a stale length',
                       again=lambda: target.publish(Float64(data=150.0)))

        def fresh():                # fresh inputs, and no target
            inputs.publish(2e5, 0.095)
        # the stale ERROR clears on fresh inputs alone; the vent the stale length sent
        # stays said (WARN) until a command goes out again (docs/nodes.md, the safe state)
        probe.wait_for(says(diagnostics, name, WARN, '(vent) sent'),
                       'the stale ERROR cleared, the vent still said', again=fresh)
        assert 'stale' not in latest(diagnostics, name).message.split('; safe command')[0]
        probe.wait_for(says(diagnostics, name, OK), 'OK once a command went out again',
                       again=lambda: (fresh(), target.publish(Float64(data=150.0))))
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_two_causes_are_both_warned_within_the_throttle(probe, ros_context):
    node = NodeProcess('/tell_causes')
    try:
        inputs = Inputs(probe, namespace='/tell_causes')
        inputs.send(2e5, 0.095)
        inputs.send_length(-0.1)               # one cause, and at once another
        inputs.send(math.nan, 0.095)
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'length = -0.1 m' in output and 'pressure nan Pa is not finite' in output, output


def test_the_joint_nodes_refused_target_names_it_and_the_bound(probe, ros_context):
    node = NodeProcess('/tell_joint', '-p', 'joint_name:=elbow',
                       params_file=CONFIG.with_name('joint.yaml'),
                       command=[str(EXECUTABLE.with_name('joint_node'))])
    try:
        def publisher(kind, topic):
            return probe.connected(probe.create_publisher(kind, f'/tell_joint/{topic}',
                                                          RELIABLE), topic)
        angle = publisher(JointState, 'joint_states')
        pressures = [publisher(FluidPressure, f'{m}/pressure') for m in ('flexor',
                                                                         'extensor')]
        target = publisher(JointTarget, 'target')
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')

        def publish(torque):
            def again():
                angle.publish(JointState(name=['elbow'], position=[0.1]))
                for p in pressures:
                    p.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5))
                target.publish(JointTarget(torque=torque, stiffness=100.0))
            return again
        probe.wait_for(says(diagnostics, '/tell_joint/joint_node', WARN,
                            'target (10.0 N m, 100.0 N m/rad) refused: unreachable: '),
                       'a WARN naming the target', again=publish(10.0))
        assert 'max_pressure' in latest(diagnostics, '/tell_joint/joint_node').message
    finally:
        code, output = node.stop()
    assert code == 0, output


def test_the_groups_refused_target_warns_on_its_muscle_until_a_good_one(probe, ros_context):
    node = NodeProcess('/tell_arm', params_file=CONFIG.with_name('arm.yaml'),
                       command=[str(EXECUTABLE.with_name('group_node'))])
    try:
        def publisher(topic):
            return probe.connected(probe.create_publisher(
                MuscleValues, f'/tell_arm/{topic}', RELIABLE), topic)
        lengths, pressures, targets = (publisher(t) for t in ('lengths', 'pressures',
                                                              'force_targets'))
        diagnostics = probe.collect(DiagnosticArray, '/diagnostics')
        name = '/tell_arm/group_node/elbow_flexor'

        def publish(force):
            def again():
                lengths.publish(MuscleValues(name=['elbow_flexor'], value=[0.095]))
                pressures.publish(MuscleValues(name=['elbow_flexor'], value=[AMBIENT + 2e5]))
                targets.publish(MuscleValues(name=['elbow_flexor'], value=[force]))
            return again
        probe.wait_for(says(diagnostics, name, OK, 'ok'), 'ok', again=publish(150.0))
        probe.wait_for(says(diagnostics, name, WARN, 'force_targets 1e+30 N refused: '
                            'unreachable'), 'a WARN naming the target',
                       again=publish(1e30))
        assert 'needs more than max_pressure 1e+06 Pa' in latest(diagnostics, name).message
        probe.wait_for(says(diagnostics, name, OK, 'ok'), 'ok after a good target',
                       again=publish(150.0))
    finally:
        code, output = node.stop()
    assert code == 0, output
