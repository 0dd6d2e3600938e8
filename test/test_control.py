"""The joints commanded: position, effort and trajectory commands, the loop, the arm."""

import dataclasses
import math

import numpy as np
import pytest

from sfm_core.control import (Arm, ArmStepper, FeedbackGains, FeedbackState, JointDynamics,
                              LoadTorque, PositionController, Reference, arm_from_group,
                              control_step, effort_command, position_command, run_loop,
                              shaped_reference, trajectory_command,
                              trajectory_flow_feedforward)
from sfm_core.group import load_group
from sfm_core.joint import joint_forward, load_joint, torque_range
from sfm_core.plant import (GRAVITY, FlowValve, JointLoad, Plant, Regulator, conductance,
                            joint_flow_feedforward, mass_flow)
from sfm_core.plant.feedforward import regulator_output_for
from sfm_core.results import Status

VALVE = conductance(4e-9, 0.3, 0.5)
#: The plant node's default valve: a regulator of 20 ms on the default conductance.
REGULATOR = Regulator(VALVE, 0.02, 6e5)
INERTIA, DAMPING = 2e-4, 0.02


@pytest.fixture(scope='module')
def joint():
    return load_joint()


# -- position, effort and trajectory commands ---------------------------------------

@pytest.mark.parametrize('load', [LoadTorque(0.5), LoadTorque(-1.0, 1.5, 0.2, 0.3),
                                  LoadTorque(0.0, 0.8, 0.25, math.pi / 2)])
@pytest.mark.parametrize('angle, stiffness', [(0.2, 30.0), (-0.3, 50.0), (0.0, math.nan)])
def test_a_position_command_balances_the_load_at_the_stiffness(joint, load, angle, stiffness):
    command = position_command(joint, load, angle, stiffness)
    assert command.as_asked, command.reason
    state = joint_forward(joint, angle, *command.pressures)
    expected = -(load.constant + load.mass * GRAVITY * load.arm * math.sin(angle + load.offset))
    assert state.torque == pytest.approx(expected, abs=1e-9)
    if math.isnan(stiffness):
        assert min(command.pressures) == 0.0        # the least co-contraction
    else:
        assert state.stiffness == pytest.approx(stiffness, rel=1e-9)


def test_a_load_s_slope_is_its_torque_s_derivative():
    load = LoadTorque(0.3, 1.2, 0.2, 0.4)
    h = 1e-6
    for angle in (-0.5, 0.0, 0.4):
        assert load.slope(angle) == pytest.approx(
            (load.torque(angle + h) - load.torque(angle - h)) / (2 * h), rel=1e-7)


def test_an_angle_outside_the_range_is_held_at_its_end_and_said(joint):
    command = position_command(joint, LoadTorque(0.2), 0.9, 30.0)
    assert command.angle == joint.max_angle and command.requested_angle == 0.9
    assert 'outside' in command.reason and not command.as_asked
    assert joint_forward(joint, joint.max_angle, *command.pressures).torque == pytest.approx(
        -0.2, abs=1e-9)


def test_a_stiffness_out_of_reach_becomes_the_nearest_reachable(joint):
    command = position_command(joint, LoadTorque(0.5), 0.2, 3000.0)
    assert command.status is Status.OK and 'stiffness' in command.reason
    state = joint_forward(joint, 0.2, *command.pressures)
    assert state.torque == pytest.approx(-0.5, abs=1e-9)
    assert state.stiffness == pytest.approx(command.stiffness, rel=1e-9)
    assert command.stiffness < 3000.0
    # the most the joint gives there: a little more is out of reach too
    assert position_command(joint, LoadTorque(0.5), 0.2, command.stiffness * 1.01).reason


def test_a_load_no_pressures_hold_is_held_at_the_nearest_angle_that_holds_it(joint):
    # 30 N m into flexion: past what the extensor gives at +0.2 rad, where it is short
    low, _ = torque_range(joint, 0.2)
    load = LoadTorque(-low + 5.0)
    command = position_command(joint, load, 0.2, math.nan)
    assert command.angle != 0.2 and 'nearest angle' in command.reason
    assert command.status.pulls
    state = joint_forward(joint, command.angle, *command.pressures)
    assert state.torque == pytest.approx(-load.constant, abs=1e-6)
    # the nearest: a hair nearer the angle asked for, the load is no longer held
    step = 1e-6 * (command.angle - 0.2) / abs(command.angle - 0.2)
    low_nearer, _ = torque_range(joint, command.angle - step)
    assert -load.constant < low_nearer


@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_a_position_that_is_not_finite_is_refused_with_its_reason(joint, bad):
    command = position_command(joint, LoadTorque(), bad, 30.0)
    assert command.status is Status.INVALID_INPUT and 'finite' in command.reason
    assert math.isnan(command.flexor_pressure) and math.isnan(command.extensor_pressure)
    assert position_command(joint, LoadTorque(), 0.1, -1.0).status is Status.INVALID_INPUT


def test_an_effort_command_is_the_torque_at_the_measured_angle(joint):
    command = effort_command(joint, 0.1, 2.0, 20.0)
    state = joint_forward(joint, 0.1, *command.pressures)
    assert (state.torque, state.stiffness) == pytest.approx((2.0, 20.0), rel=1e-9)
    # (docs/joint.md's example: 1.0115 / 0.6746 bar)
    assert command.pressures == pytest.approx((1.0115e5, 0.6746e5), rel=1e-4)


def test_a_trajectory_s_torque_is_the_plant_s_law_of_motion(joint):
    dynamics = JointDynamics(3e-3, 0.05, LoadTorque(0.2, 1.0, 0.1, 0.0))
    angle, velocity, acceleration = 0.15, -1.2, 8.0
    command = trajectory_command(joint, dynamics, angle, velocity, acceleration, 25.0, 0.1)
    expected = (3e-3 * acceleration + 0.05 * velocity
                - (0.2 + 1.0 * GRAVITY * 0.1 * math.sin(angle)) + 0.1)
    assert command.requested_torque == pytest.approx(expected, rel=1e-12)
    state = joint_forward(joint, angle, *command.pressures)
    assert (state.torque, state.stiffness) == pytest.approx((expected, 25.0), rel=1e-9)
    # at rest it is the position command
    assert trajectory_command(joint, dynamics, angle, stiffness=25.0).pressures == \
        pytest.approx(position_command(joint, dynamics, angle, 25.0).pressures, rel=1e-12)


def test_the_dynamics_of_a_plant_s_joint_load_are_its_own(joint):
    dynamics = JointDynamics.of(JointLoad(joint, 2e-4, 0.02, 0.7))
    assert (dynamics.inertia, dynamics.damping, dynamics.load.torque(0.3)) == (2e-4, 0.02, 0.7)


@pytest.mark.parametrize('make, name', [
    (lambda: LoadTorque(mass=-1.0), 'mass'), (lambda: LoadTorque(arm=math.nan), 'arm'),
    (lambda: JointDynamics(0.0), 'inertia'), (lambda: JointDynamics(1e-3, -1.0), 'damping'),
    (lambda: FeedbackGains(proportional_gain=-1.0), 'proportional_gain'),
    (lambda: FeedbackGains(integral_gain=math.inf), 'integral_gain'),
    (lambda: FeedbackGains(derivative_gain=2e3), 'derivative_gain'),
    (lambda: FeedbackGains(enabled=1), 'enabled'),
])
def test_records_refuse_values_out_of_range_naming_them(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_the_flow_feed_forward_asks_the_trajectory_s_torque_of_its_load(joint):
    plant = Plant(FlowValve(VALVE, 6e5), JointLoad(joint, 2e-4, 0.02, 0.5))
    time = np.arange(0.0, 0.5 + 5e-4, 1e-3)
    angle = 0.1 * np.sin(np.pi * time)
    # a constant load: the plant's own feed-forward
    ours = trajectory_flow_feedforward(plant, JointDynamics.of(plant.load), time, angle, 20.0)
    theirs = joint_flow_feedforward(plant, time, angle, 20.0)
    assert np.allclose(ours.flexor.command, theirs.flexor.command, rtol=1e-12, atol=0)
    assert np.allclose(ours.torque, theirs.torque, rtol=1e-12, atol=1e-15)
    # a gravity load: its torque at each angle
    gravity = JointDynamics(2e-4, 0.02, LoadTorque(0.0, 1.0, 0.1, 0.2))
    moved = trajectory_flow_feedforward(plant, gravity, time, angle, 20.0)
    expected = theirs.torque + 0.5 - 1.0 * GRAVITY * 0.1 * np.sin(angle + 0.2)
    assert np.allclose(moved.torque, expected, rtol=1e-12, atol=1e-12)
    assert np.all(moved.status == Status.OK)


# -- the feedback -------------------------------------------------------------------

def test_the_feedback_is_off_by_default(joint):
    controller = PositionController(joint, JointDynamics(INERTIA, DAMPING, LoadTorque(0.5)),
                                    stiffness=30.0)
    step = control_step(controller, FeedbackState(), Reference(0.2), 0.1, 0.0, 1e-3)
    assert step.feedback_torque == 0.0 and step.state.integral == 0.0
    assert step.command.pressures == position_command(joint, LoadTorque(0.5), 0.2,
                                                      30.0).pressures


def test_the_feedback_adds_its_pid_torque_at_the_reference(joint):
    gains = FeedbackGains(20.0, 100.0, 0.5, enabled=True)
    controller = PositionController(joint, JointDynamics(INERTIA, DAMPING), gains, 30.0)
    state = FeedbackState(integral=0.3)
    step = control_step(controller, state, Reference(0.2, 1.0), 0.15, 0.4, 1e-3)
    expected = 20.0 * 0.05 + (0.3 + 100.0 * 0.05 * 1e-3) + 0.5 * (1.0 - 0.4)
    assert step.feedback_torque == pytest.approx(expected, rel=1e-12)
    assert step.state.integral == pytest.approx(0.3 + 100.0 * 0.05 * 1e-3, rel=1e-12)
    torque = joint_forward(joint, 0.2, *step.command.pressures).torque
    assert torque == pytest.approx(DAMPING * 1.0 + expected, rel=1e-9)


def test_the_integral_holds_where_the_torque_is_out_of_reach(joint):
    gains = FeedbackGains(0.0, 1e4, 0.0, enabled=True)
    controller = PositionController(joint, JointDynamics(INERTIA, DAMPING), gains, math.nan)
    _, high = torque_range(joint, 0.2)
    state = FeedbackState(integral=high + 1.0)        # already past what the joint gives
    step = control_step(controller, state, Reference(0.2), -0.3, 0.0, 1e-3)
    assert step.state.saturated and step.state.integral == state.integral
    assert step.command.torque == pytest.approx(high, rel=1e-6)
    # the error turning back: it integrates again
    back = control_step(controller, state, Reference(0.2), 0.4, 0.0, 1e-3)
    assert back.state.integral < state.integral


# -- against the plant ----------------------------------------------------------------

def _reachable_targets(joint, rng, count):
    """(angle, stiffness, muscles' torque) of random pressures' states, all usable."""
    targets = []
    while len(targets) < count:
        angle = rng.uniform(joint.min_angle, joint.max_angle)
        state = joint_forward(joint, angle, *rng.uniform(0.2, 0.9, 2) * joint.max_pressure)
        if state.status is Status.OK:
            targets.append((angle, state.stiffness, state.torque))
    return targets


def _settled(stepper, states, commands, seconds):
    for tick in range(round(seconds / stepper.interval)):
        states = stepper.advance(states, commands, tick * stepper.interval)
    return states


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_the_arm_with_no_feedback_settles_at_its_positions_at_their_stiffness(seed):
    # every joint of config/arm.yaml, simulated together, its muscles the model's: at rest
    # at theta* within 1e-4 rad, and a small torque step there gives K* within 1 %
    group = load_group()
    rng = np.random.default_rng(seed)
    dynamics, commands, targets = {}, {}, {}
    for member in group.joints:
        angle, stiffness, torque = _reachable_targets(member.joint, rng, 1)[0]
        dynamics[member.name] = JointDynamics(INERTIA, DAMPING, LoadTorque(-torque))
        command = position_command(member.joint, dynamics[member.name], angle, stiffness)
        assert command.as_asked, command.reason
        commands[member.name], targets[member.name] = command.pressures, (angle, stiffness)
    stepper = ArmStepper(arm_from_group(group, REGULATOR, dynamics), 1e-3)
    # each starts at its pressures 0.05 rad nearer the middle of its range, at rest (from
    # angle 0 a joint whose theta* is near a stretched end swings past its fibres' limit)
    start = stepper.at_rest({name: angle - math.copysign(0.05, angle)
                             for name, (angle, _) in targets.items()}, commands)
    settled = _settled(stepper, start, commands, 1.5)
    reading = stepper.reading(settled)
    assert reading.names == tuple(targets)
    for name, angle in zip(reading.names, reading.positions):
        assert angle == pytest.approx(targets[name][0], abs=1e-4)

    def moved(share):
        # each joint's load torque changed by share K*: it moves by share rad
        pushed = {name: JointDynamics(INERTIA, DAMPING, LoadTorque(
            dynamics[name].load.constant + share * targets[name][1])) for name in dynamics}
        stepper = ArmStepper(arm_from_group(group, REGULATOR, pushed), 1e-3)
        return stepper.reading(_settled(stepper, settled, commands, 0.5)).positions
    up, down = moved(2e-3), moved(-2e-3)
    for name, high, low in zip(reading.names, up, down):
        measured = 2 * 2e-3 * targets[name][1] / (high - low)
        assert measured == pytest.approx(targets[name][1], rel=1e-2)


def test_the_arm_reads_every_joint_and_refuses_what_it_cannot_simulate():
    group = load_group()
    dynamics = JointDynamics(INERTIA, DAMPING)
    stepper = ArmStepper(arm_from_group(group, REGULATOR, dynamics), 1e-3)
    states = stepper.at_rest({'elbow': 0.1}, {'wrist': (1e5, 2e5)})
    reading = stepper.reading(states)
    assert reading.names == ('shoulder', 'elbow', 'wrist')
    assert reading.positions == (0.0, 0.1, 0.0)
    assert reading.pressures['wrist_flexor'] == 1e5
    assert reading.pressures['wrist_extensor'] == 2e5
    assert set(reading.pressures) == set(group.names)
    with pytest.raises(ValueError, match='wrist'):
        stepper.advance(states, {'shoulder': (0, 0), 'elbow': (0, 0)}, 0.0)
    with pytest.raises(ValueError, match='elbow'):
        arm_from_group(group, REGULATOR, {'shoulder': dynamics})
    with pytest.raises(ValueError, match='knee'):
        stepper.arm.joint('knee')
    assert isinstance(stepper.arm, Arm)


def _off_model(joint, rng):
    """``joint`` with each muscle's E s and Ef Af off by up to 10 %, seeded."""
    def off(muscle):
        rubber, fibre = rng.uniform(-0.1, 0.1, 2)
        return dataclasses.replace(
            muscle, rubber_youngs_modulus=muscle.rubber_youngs_modulus * (1 + rubber),
            fibre_youngs_modulus=muscle.fibre_youngs_modulus * (1 + fibre))
    return dataclasses.replace(joint, flexor=off(joint.flexor), extensor=off(joint.extensor))


def test_feedback_and_feed_forward_together_beat_either_on_a_joint_off_its_model(joint):
    # the bench's check on a shorter run (bench/bench_control.py): the plant's muscles
    # off the model and a load torque nobody told the controller; the feed-forward the
    # shaped reference with the regulators' set-points, the same gains in every mode
    plant = Plant(REGULATOR, JointLoad(_off_model(joint, np.random.default_rng(7)),
                                       INERTIA, DAMPING, 0.3))
    gains = FeedbackGains(30.0, 300.0, 0.0, enabled=True)
    model = JointDynamics(INERTIA, DAMPING)
    valves = Plant(REGULATOR, model.joint_load(joint))
    omega = 2 * math.pi * 0.5

    def sine(t):
        return Reference(0.2 * math.sin(omega * t), 0.2 * omega * math.cos(omega * t),
                         -0.2 * omega ** 2 * math.sin(omega * t))

    def step(t):
        return Reference(0.2 if t >= 0.1 else 0.0)

    def run(feedback, feed_forward, reference, duration):
        controller = PositionController(
            joint, model, dataclasses.replace(gains, enabled=feedback), 30.0, feed_forward,
            0.0, valves if feed_forward else None, 0.02 if feed_forward else 0.0)
        trace = run_loop(plant, controller, reference, duration)
        assert trace.ended is Status.OK, trace.message
        return trace.reference - trace.angle
    both, alone = run(True, True, step, 1.5), run(False, True, step, 1.5)
    assert abs(both[-1]) < 1e-3 < abs(alone[-1])        # the model's error, corrected
    # the step's rise: both well under feedback alone's at these gains (0.57x on the
    # bench, where the valve's own bound is 0.53x: docs/control.md)
    feedback = run(True, False, step, 1.5)
    assert np.sqrt(np.mean(both[100:] ** 2)) <= 0.65 * np.sqrt(np.mean(feedback[100:] ** 2))
    rms = {name: np.sqrt(np.mean(run(*modes, sine, 2.0)[1000:] ** 2))
           for name, modes in (('both', (True, True)), ('feedback', (True, False)))}
    assert rms['both'] <= 0.05 * rms['feedback']


def test_the_torque_range_is_the_forward_torque_of_the_extreme_pressures(joint):
    # at angle 0 neither muscle is stretched: each pulls nothing at 0 Pa, most at the bound
    low, high = torque_range(joint, 0.0)
    bound = joint.max_pressure
    assert low == pytest.approx(joint_forward(joint, 0.0, 0.0, bound).torque, rel=1e-12)
    assert high == pytest.approx(joint_forward(joint, 0.0, bound, 0.0).torque, rel=1e-12)
    assert low < 0.0 < high
    assert all(math.isnan(v) for v in torque_range(joint, joint.max_angle + 0.1))


def test_the_lead_solves_the_feed_forward_ahead_along_the_reference(joint):
    dynamics = JointDynamics(INERTIA, DAMPING, LoadTorque(0.2))
    controller = PositionController(joint, dynamics, stiffness=30.0, lead=0.05)
    reference = Reference(0.1, 0.8, -2.0)
    step = control_step(controller, FeedbackState(), reference, 0.1, 0.8, 1e-3)
    ahead = trajectory_command(joint, dynamics, 0.1 + 0.05 * 0.8 - 0.5 * 0.05 ** 2 * 2.0,
                               0.8 - 0.05 * 2.0, -2.0, 30.0)
    assert step.command.pressures == pytest.approx(ahead.pressures, rel=1e-12)


def test_the_loop_refuses_a_plant_it_cannot_command(joint):
    controller = PositionController(joint, JointDynamics(INERTIA))
    flow = Plant(FlowValve(VALVE, 6e5), JointLoad(joint, INERTIA))
    with pytest.raises(ValueError, match='regulators'):
        run_loop(flow, controller, lambda t: Reference(0.0), 0.1)
    with pytest.raises(ValueError, match='lead'):
        PositionController(joint, JointDynamics(INERTIA), lead=-0.1)
    with pytest.raises(ValueError, match='stiffness'):
        PositionController(joint, JointDynamics(INERTIA), stiffness=math.inf)


# -- a gravity load in the plant ------------------------------------------------------

def test_the_plant_s_gravity_load_is_in_its_rates_and_its_jacobian(joint):
    load = JointLoad(joint, INERTIA, DAMPING, 0.2, 1.5, 0.1, 0.4)
    plant = Plant(REGULATOR, load)
    y = plant.state([1.5e5, 1e5], 0.15, 0.3)
    _, _, x_index, v_index, _ = plant._layout
    state = joint_forward(joint, 0.15, 1.5e5, 1e5)
    expected = (state.torque - DAMPING * 0.3 + 0.2 + 1.5 * GRAVITY * 0.1 * math.sin(0.55)) / (
        INERTIA)
    rates = plant.rates(y, [1.5e5, 1e5]).rates
    assert rates[v_index] == pytest.approx(expected, rel=1e-9)
    assert load.torque(0.15) == pytest.approx(0.2 + 1.5 * GRAVITY * 0.1 * math.sin(0.55))
    h = 1e-7
    moved = [plant.rates(y + sign * h * np.eye(plant.size)[x_index], [1.5e5, 1e5]).rates[
        v_index] for sign in (1, -1)]
    assert plant.jacobian(y, [1.5e5, 1e5])[v_index, x_index] == pytest.approx(
        (moved[0] - moved[1]) / (2 * h), rel=1e-5)
    # the plant's own feed-forward asks the gravity load's torque too
    assert JointDynamics.of(load).torque(0.15) == pytest.approx(-load.torque(0.15), rel=1e-15)


def test_the_arm_holds_its_positions_against_gravity_at_their_stiffness():
    # a mass on each joint's arm: at rest at theta*, and the joint feels K* less the
    # gravity load's slope there
    group = load_group()
    rng = np.random.default_rng(11)
    dynamics, commands, targets = {}, {}, {}
    for member in group.joints:
        angle, stiffness, torque = _reachable_targets(member.joint, rng, 1)[0]
        mass, arm, offset = rng.uniform(0.5, 2.0), rng.uniform(0.05, 0.2), rng.uniform(-3, 3)
        constant = -torque - mass * GRAVITY * arm * math.sin(angle + offset)
        dynamics[member.name] = JointDynamics(INERTIA, DAMPING,
                                              LoadTorque(constant, mass, arm, offset))
        command = position_command(member.joint, dynamics[member.name], angle, stiffness)
        assert command.as_asked, command.reason
        felt = stiffness - dynamics[member.name].load.slope(angle)
        commands[member.name], targets[member.name] = command.pressures, (angle, felt)
    stepper = ArmStepper(arm_from_group(group, REGULATOR, dynamics), 1e-3)
    start = stepper.at_rest({name: angle - math.copysign(0.05, angle)
                             for name, (angle, _) in targets.items()}, commands)
    settled = _settled(stepper, start, commands, 1.5)
    reading = stepper.reading(settled)
    for name, angle in zip(reading.names, reading.positions):
        assert angle == pytest.approx(targets[name][0], abs=1e-4)

    def moved(share):
        pushed = {name: dataclasses.replace(d, load=dataclasses.replace(
            d.load, constant=d.load.constant + share * targets[name][1]))
            for name, d in dynamics.items()}
        stepper = ArmStepper(arm_from_group(group, REGULATOR, pushed), 1e-3)
        return stepper.reading(_settled(stepper, settled, commands, 0.5)).positions
    up, down = moved(2e-3), moved(-2e-3)
    for name, high, low in zip(reading.names, up, down):
        measured = 2 * 2e-3 * targets[name][1] / (high - low)
        assert measured == pytest.approx(targets[name][1], rel=1e-2)


def test_position_commands_across_loads_angles_and_stiffnesses_say_what_they_give(joint):
    # seeded draws past the range, the loads and the stiffnesses the joint gives: each
    # command's pressures give the torque and stiffness it reports at the angle it names,
    # hold the load there unless it says the torque was out of reach, and say any change
    rng = np.random.default_rng(5)
    changed = 0
    for _ in range(120):
        load = LoadTorque(rng.uniform(-20, 20), rng.uniform(0, 3), rng.uniform(0, 0.3),
                          rng.uniform(-3, 3))
        angle = rng.uniform(-0.7, 0.7)
        stiffness = math.nan if rng.random() < 0.3 else rng.uniform(0, 300)
        command = position_command(joint, load, angle, stiffness)
        assert command.status.pulls, command.reason
        assert joint.min_angle <= command.angle <= joint.max_angle
        state = joint_forward(joint, command.angle, *command.pressures)
        assert state.torque == pytest.approx(command.torque, rel=1e-9, abs=1e-9)
        assert state.stiffness == pytest.approx(command.stiffness, rel=1e-9, abs=1e-9)
        if 'torque' not in command.reason:
            assert state.torque == pytest.approx(-load.torque(command.angle), abs=1e-6)
        moved = command.angle != angle or not (
            math.isnan(stiffness) or command.stiffness == pytest.approx(stiffness, rel=1e-9))
        assert bool(command.reason) == moved, command.reason
        changed += moved
    assert 20 < changed < 100          # the draws reach both sides of the edges


def test_a_torque_past_the_fibres_limit_at_the_least_co_contraction_gets_the_nearest(joint):
    # the least co-contraction's extensor would pass its fibres' limit (FIBRE_LIMIT, no
    # state): the nearest reachable torque is the span's end, at the least stiffness there
    angle = 0.42200854890417305
    low, _ = torque_range(joint, angle)
    command = effort_command(joint, angle, -62.8)
    assert command.status.pulls and 'torque' in command.reason
    assert command.torque == pytest.approx(low, rel=1e-6)


def test_effort_commands_and_control_steps_across_their_inputs_give_pressures(joint):
    rng = np.random.default_rng(9)
    for _ in range(100):
        angle, torque = rng.uniform(-0.6, 0.6), rng.uniform(-40, 40)
        stiffness = math.nan if rng.random() < 0.3 else rng.uniform(0, 300)
        command = effort_command(joint, angle, torque, stiffness)
        assert command.status.pulls, command.reason
        state = joint_forward(joint, command.angle, *command.pressures)
        assert state.torque == pytest.approx(command.torque, rel=1e-9, abs=1e-9)
        dynamics = JointDynamics(INERTIA, DAMPING, LoadTorque(rng.uniform(-5, 5)))
        regulated = rng.random() < 0.3
        controller = PositionController(
            joint, dynamics, FeedbackGains(rng.uniform(0, 100), rng.uniform(0, 1e3),
                                           rng.uniform(0, 1), True, rng.uniform(0, 1)),
            stiffness, bool(rng.random() < 0.7), rng.uniform(0, 0.2),
            Plant(REGULATOR, dynamics.joint_load(joint)) if regulated else None,
            rng.uniform(0.005, 0.05) if rng.random() < 0.3 else 0.0)
        reference = Reference(rng.uniform(-0.6, 0.6), rng.uniform(-3, 3), rng.uniform(-30, 30))
        state = FeedbackState(rng.uniform(-50, 50), False, *(
            (rng.uniform(-0.6, 0.6), rng.uniform(-3, 3)) if rng.random() < 0.5
            else (math.nan, 0.0)))
        step = control_step(controller, state, reference, angle, rng.uniform(-3, 3), 1e-3)
        assert step.command.status.pulls, step.command.reason
        # the regulators' set-points: finite, within what a regulator follows
        assert all(0.0 <= p <= REGULATOR.supply_pressure for p in step.setpoints)
        if not (regulated and controller.feed_forward):
            assert step.setpoints == step.command.pressures


# -- the two-degree-of-freedom loop on a step ------------------------------------------

def test_the_setpoint_weight_takes_the_reference_out_of_the_proportional_term(joint):
    controller = PositionController(joint, JointDynamics(INERTIA, DAMPING), FeedbackGains(
        20.0, 100.0, 0.5, enabled=True, setpoint_weight=0.25), 30.0)
    step = control_step(controller, FeedbackState(integral=0.3), Reference(0.2, 1.0), 0.15,
                        0.4, 1e-3)
    # kp (b theta_ref - theta); the integral and the derivative on the whole error
    expected = 20.0 * (0.25 * 0.2 - 0.15) + (0.3 + 100.0 * 0.05 * 1e-3) + 0.5 * (1.0 - 0.4)
    assert step.feedback_torque == pytest.approx(expected, rel=1e-12)
    # at b = 0 a step of the reference from where the joint rests kicks only the integral
    still = dataclasses.replace(controller, gains=dataclasses.replace(
        controller.gains, setpoint_weight=0.0, derivative_gain=0.0))
    kick = control_step(still, FeedbackState(), Reference(0.2), 0.0, 0.0, 1e-3)
    assert kick.feedback_torque == pytest.approx(100.0 * 0.2 * 1e-3, rel=1e-12)
    with pytest.raises(ValueError, match='setpoint_weight'):
        FeedbackGains(setpoint_weight=1.5)


def test_the_shaped_reference_approaches_a_step_critically_damped_and_follows_a_path():
    interval, shaping = 1e-4, 0.02
    state = FeedbackState(shaped_angle=0.0)   # at rest at 0 rad
    angles = []
    for _ in range(1000):                  # 0.1 s, 5 T, of a step of 0.2 rad at 0
        shaped, angle, velocity = shaped_reference(shaping, state, Reference(0.2), interval)
        angles.append(shaped.angle)
        state = FeedbackState(shaped_angle=angle, shaped_velocity=velocity)
    angles = np.array(angles)
    first, _, _ = shaped_reference(shaping, FeedbackState(shaped_angle=0.0), Reference(0.2),
                                   interval)
    assert first.acceleration == pytest.approx(0.2 / shaping ** 2, rel=1e-12)
    time = np.arange(1000) * interval
    exact = 0.2 * (1.0 - np.exp(-time / shaping) * (1.0 + time / shaping))
    # the semi-implicit Euler rule's error is first order, within 0.2 rad x interval / T
    assert np.max(np.abs(angles - exact)) < 0.2 * interval / shaping
    assert np.all(np.diff(angles) >= 0.0) and angles.max() <= 0.2  # no overshoot
    # a sine whose rates are its angle's, started on it, is followed as it is, to the
    # Euler rule's first-order error (A omega^2 T interval, 3.9e-6 rad here: 2e-5 of A)
    omega, state = 2 * math.pi * 0.5, FeedbackState()
    for tick in range(20000):
        t = tick * interval
        reference = Reference(0.2 * math.sin(omega * t), 0.2 * omega * math.cos(omega * t),
                              -0.2 * omega ** 2 * math.sin(omega * t))
        shaped, angle, velocity = shaped_reference(shaping, state, reference, interval)
        assert abs(shaped.angle - reference.angle) < 2.0 * 0.2 * omega ** 2 * shaping * interval
        state = FeedbackState(shaped_angle=angle, shaped_velocity=velocity)


def test_the_regulator_s_output_for_a_flow_feeds_that_flow():
    plant = Plant(REGULATOR, JointLoad(load_joint(), INERTIA))
    ambient = plant.ambient
    for pressure in (0.0, 1.2e5, 5.9e5):
        for flow in (-1e-4, -1e-6, 0.0, 1e-6, 1e-4):
            output, saturated = regulator_output_for(plant, flow, pressure)
            if saturated:
                assert output in (0.0, REGULATOR.supply_pressure)
                continue
            if output >= pressure:
                given = mass_flow(VALVE, output + ambient, pressure + ambient)
            else:
                given = -mass_flow(VALVE, pressure + ambient, output + ambient)
            assert given == pytest.approx(flow, rel=1e-9, abs=1e-15)
    # more than the supply gives through the conductance: the supply, said
    assert regulator_output_for(plant, 1.0, 1e5) == (REGULATOR.supply_pressure, True)
    assert regulator_output_for(plant, -1.0, 1e5) == (0.0, True)
    with pytest.raises(ValueError, match='Regulator'):
        regulator_output_for(Plant(FlowValve(VALVE, 6e5), JointLoad(load_joint(), INERTIA)),
                             0.0, 1e5)


def test_the_regulators_set_points_at_rest_are_the_pressures_and_lead_a_motion(joint):
    dynamics = JointDynamics(INERTIA, DAMPING, LoadTorque(0.2))
    valves = Plant(REGULATOR, dynamics.joint_load(joint))
    controller = PositionController(joint, dynamics, stiffness=30.0, valves=valves)
    rest = control_step(controller, FeedbackState(), Reference(0.1), 0.1, 0.0, 1e-3)
    assert rest.setpoints == pytest.approx(rest.command.pressures, rel=1e-9)
    # flexing: the flexor's chamber fills (its set-point above its pressure), the
    # extensor's vents (below)
    moving = control_step(controller, FeedbackState(), Reference(0.1, 1.0), 0.1, 1.0, 1e-3)
    flexor, extensor = moving.command.pressures
    assert moving.setpoints[0] > flexor + 1e3 and moving.setpoints[1] < extensor - 1e3
    with pytest.raises(ValueError, match='valves'):
        PositionController(joint, dynamics, valves=Plant(FlowValve(VALVE, 6e5),
                                                         dynamics.joint_load(joint)))


def test_the_flow_feed_forward_on_a_shaped_step_halves_the_step_s_error(joint):
    # the plant's muscles the model's, no feedback: the step's rise is the feed-forward's
    plant = Plant(REGULATOR, JointLoad(joint, INERTIA, DAMPING))
    dynamics = JointDynamics.of(plant.load)

    def rms(**options):
        controller = PositionController(joint, dynamics, stiffness=30.0, **options)
        trace = run_loop(plant, controller, lambda t: Reference(0.2 if t >= 0.1 else 0.0),
                         0.6)
        assert trace.ended is Status.OK, trace.message
        error = (trace.reference - trace.angle)[100:]
        return float(np.sqrt(np.mean(error ** 2))), float(np.max(trace.angle))
    pressures, _ = rms()
    flow, highest = rms(valves=plant, shaping=0.02)
    assert flow < 0.75 * pressures and highest < 0.2 * 1.01
