"""The muscle node with a fault injected: the core raises for one pressure and one target.

The tests start it as they start the node, to see that a defect in a callback (here a
core call that raises) neither ends the node nor publishes anything.
"""

from sfm_ros import muscle_node
from sfm_ros.node_support import end_process

#: The gauge pressure [Pa] and target force [N] for which the core raises.
FAULT = 4242.0

_solve_force, _solve_pressure = muscle_node.solve_force, muscle_node.solve_pressure


def solve_force(params, pressure, length):
    if pressure == FAULT:
        raise RuntimeError('fault injected by the test')
    return _solve_force(params, pressure, length)


def solve_pressure(params, force, length, max_pressure):
    if force == FAULT:
        raise RuntimeError('fault injected by the test')
    return _solve_pressure(params, force, length, max_pressure)


muscle_node.solve_force, muscle_node.solve_pressure = solve_force, solve_pressure
end_process(muscle_node.main())
