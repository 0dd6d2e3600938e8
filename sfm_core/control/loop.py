"""The position controller against a simulated joint, at the rate a node steps both.

At each tick the controller reads the plant's angle and rate (as a node reads
``joint_states``), gives the regulators' set-points (:func:`sfm_core.control.feedback.
control_step`), and the plant's fixed-step scheme (:class:`sfm_core.plant.FixedStepper`,
the plant node's) holds them over the tick: the loop a node and the plant node would
close over ROS, without it.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from ..plant import FixedStepper, JointLoad, LeftModel, Plant
from ..plant.system import checked
from ..results import Status
from .feedback import FeedbackState, PositionController, Reference, control_step


class LoopTrace(NamedTuple):
    """A closed loop's run, one row a tick; SI units.

    Attributes
    ----------
    time : ndarray [s]
    reference : ndarray [rad]
        The reference's angle.
    angle, velocity : ndarray [rad], [rad/s]
        The plant's.
    pressure : ndarray [Pa], (ticks, 2)
        The chambers' gauge pressures.
    command : ndarray [Pa], (ticks, 2)
        The set-points held over the tick that starts there.
    feedback_torque : ndarray [N m]
        The feedback's share of the torque the set-points were solved for.
    ended : Status
        OK where the run reached its end; else the plant's status as it left the model.
    message : str
    """

    time: np.ndarray
    reference: np.ndarray
    angle: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    command: np.ndarray
    feedback_torque: np.ndarray
    ended: Status = Status.OK
    message: str = 'reached the end'


def run_loop(plant: Plant, controller: PositionController,
             reference: Callable[[float], Reference], duration: float,
             initial: np.ndarray | None = None, rate: float = 1000.0) -> LoopTrace:
    """Close ``controller``'s loop on ``plant`` for ``duration`` [s] at ``rate`` [Hz].

    Parameters
    ----------
    plant : Plant
        A joint on regulators (the set-points are the commanded pressures).
    controller : PositionController
        Its model may differ from the plant's: that is what the feedback is for.
    reference : callable
        The :class:`Reference` at a time [s].
    duration : float [s]
        > 0.
    initial : ndarray, optional
        The plant's state at the start; by default at rest at the reference's angle
        at time 0, at the pressures the controller commands there.
    rate : float [Hz]
        The controller's and the plant's tick, > 0.

    Raises
    ------
    ValueError
        For a plant that is not a joint on regulators, or a duration or rate out of
        range.
    """
    if not (isinstance(plant.load, JointLoad) and plant.regulated):
        raise ValueError('plant: expected a JointLoad on regulators')
    checked('duration', duration, 's')
    interval = 1.0 / checked('rate', rate, 'Hz')
    count = int(math.floor(duration * rate + 1e-9)) + 1
    feedback = FeedbackState()
    if initial is None:
        start = reference(0.0)
        first = control_step(controller, feedback, start, start.angle, start.velocity,
                             interval).command
        # (at the reference's angle: the command's may be ahead of it, by the lead)
        initial = plant.state(list(first.pressures), start.angle, start.velocity)
    y = np.asarray(initial, dtype=float)
    stepper = FixedStepper(plant, interval)
    _, _, x_index, v_index, _ = plant._layout
    rows = {name: np.full(count, math.nan) for name in ('reference', 'angle', 'velocity',
                                                        'feedback')}
    pressure, command = np.full((count, 2), math.nan), np.full((count, 2), math.nan)
    held = [0.0, 0.0]
    ended, message = Status.OK, 'reached the end'
    last = count
    for tick in range(count):
        time = tick * interval
        target = reference(time)
        step = control_step(controller, feedback, target, float(y[x_index]),
                            float(y[v_index]), interval)
        feedback = step.state
        if all(math.isfinite(p) for p in step.setpoints):
            held = list(step.setpoints)              # else the last set-points stand
        rows['reference'][tick], rows['angle'][tick] = target.angle, y[x_index]
        rows['velocity'][tick], rows['feedback'][tick] = y[v_index], step.feedback_torque
        pressure[tick], command[tick] = y[:2], held
        if tick == count - 1:
            break
        try:
            y, _ = stepper.advance(y, held, time)
        except LeftModel as error:
            ended, message, last = error.status, str(error), tick + 1
            break
    times = np.arange(count) * interval
    return LoopTrace(times[:last], rows['reference'][:last], rows['angle'][:last],
                     rows['velocity'][:last], pressure[:last], command[:last],
                     rows['feedback'][:last], ended, message)
