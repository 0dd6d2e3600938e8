"""Benchmark of a joint's position control off its model: feedback, feed-forward, both.

    .venv/bin/python bench/bench_control.py

The plant is the prototype joint (config/joint.yaml) on the plant node's default valve
and joint load (config/plant.yaml's regulator, C = 4e-9 m^3/(s Pa), 20 ms; inertia 2e-4
kg m^2, damping 0.02 N m s/rad), stepped as the plant node steps it (1 kHz, the fixed
step), its muscles off the controller's model: each muscle's E s and Ef Af by a seeded
draw within +-10 %, and a load torque of 0.3 N m the controller is not told. The
controller (sfm_core.control) runs at the same 1 kHz at K* = 30 N m/rad, in three modes
side by side in the same run, each with the same gains:

* feedback alone: the PID's torque at the measured angle (an effort command), nothing
  of the model's reference;
* feed-forward alone: the reference shaped (a critically damped prefilter, T = 20 ms)
  and its motion's pressures, with the set-points that bring the chambers their air
  through the regulators' model (conductance, lag, supply: PositionController.valves),
  no feedback;
* both: the feed-forward and the PID's torque on it (on the shaped reference).

Two sets of gains, each in every mode: GAINS (kp 30 N m/rad, ki 300 N m/(rad s), kd 0,
b 1), and TUNED (kp 400, ki 1000, kd 0): feedback alone's least rms error on the step of
a grid run once by hand (2026-12-21, not part of this bench: kp 15, 30, 60 with kd 0,
0.3, 1 and kp 100, 200, 400 with kd 0, 0.5, each with ki 100, 300, 1000), so that
feedback alone is not a detuned baseline (kp 400 is the grid's edge: the valve's bound
below leaves a higher kp at most 6 % of rms to gain).

For a step of 0.2 rad (at 0.1 s, 2 s long) and a 0.5 Hz sine of 0.2 rad (4 s) it prints
and writes to docs/benchmarks.md: the steady-state error (the step's last 0.1 s; the
sine's mean error over its last period), the overshoot (past the step, or past the
sine's amplitude), the settling time (to within 2 % of the step or amplitude, 4 mrad,
for good; '-' where it never stays there) and the rms tracking error (from the step,
or over the sine's last 3 s). Targets: with both, a steady-state error < 1e-3 rad and
an rms error at most half of feedback alone's. Beside them, the step's bound by the
valve: the muscles the model's and no load, the flexor's set-point at the supply and
the extensor's at 0 Pa for the best of 30-50 ms each (a grid of 9), then the
equilibrium point's pressures: no controller fills and vents the chambers faster.

    .venv/bin/python bench/bench_control.py --plot docs/figures/control_bench.png

also draws the runs' angles beside their references (matplotlib).
"""

import argparse
import dataclasses
import math
import time

import numpy as np

from sfm_core.control import (FeedbackGains, JointDynamics, PositionController, Reference,
                              run_loop)
from sfm_core.joint import load_joint
from sfm_core.plant import FixedStepper, JointLoad, Plant
from sfm_core.plant.settings import plant_from_settings

import report

#: The draws of the muscles' errors.
SEED = 2026
#: The load torque the controller is not told [N m].
UNMODELLED_TORQUE = 0.3
STIFFNESS = 30.0
GAINS = FeedbackGains(30.0, 300.0, 0.0, enabled=True)
#: Feedback alone's least rms error on the step of a grid of gains (the docstring).
TUNED = FeedbackGains(400.0, 1000.0, 0.0, enabled=True)
#: The reference's shaping time constant [s].
SHAPING = 0.02
#: The full-open pulses of the valve's bound [s].
PULSES = (0.03, 0.04, 0.05)
AMPLITUDE = 0.2
STEP_AT = 0.1
BAND = 0.02 * AMPLITUDE


def off_model(joint, rng):
    """``joint`` with each muscle's E s and Ef Af off by up to 10 %, and the factors."""
    factors = rng.uniform(0.9, 1.1, 4)

    def off(muscle, rubber, fibre):
        return dataclasses.replace(
            muscle, rubber_youngs_modulus=muscle.rubber_youngs_modulus * rubber,
            fibre_youngs_modulus=muscle.fibre_youngs_modulus * fibre)
    return dataclasses.replace(joint, flexor=off(joint.flexor, *factors[:2]),
                               extensor=off(joint.extensor, *factors[2:])), factors


def step(t):
    """The step's reference: 0 rad until STEP_AT, AMPLITUDE from then on."""
    return Reference(AMPLITUDE if t >= STEP_AT else 0.0)


def sine(t, omega=2 * math.pi * 0.5):
    """The 0.5 Hz sine's reference, with its rates."""
    return Reference(AMPLITUDE * math.sin(omega * t), AMPLITUDE * omega * math.cos(omega * t),
                     -AMPLITUDE * omega * omega * math.sin(omega * t))


def figures(trace, profile):
    """``(steady-state error [rad], overshoot [1], settling time [s] or NaN, rms [rad])``."""
    error = trace.reference - trace.angle
    t = trace.time
    if profile == 'step':
        after = t >= STEP_AT
        steady = float(np.mean(np.abs(error[t >= t[-1] - 0.1])))
        overshoot = (float(np.max(trace.angle)) - AMPLITUDE) / AMPLITUDE
        start = STEP_AT
    else:
        after = t >= 1.0
        steady = abs(float(np.mean(error[t >= t[-1] - 2.0])))
        overshoot = float(np.max(np.abs(trace.angle[after]))) / AMPLITUDE - 1.0
        start = 0.0
    outside = np.flatnonzero(np.abs(error) > BAND)
    settling = math.nan if outside.size and outside[-1] == len(t) - 1 else (
        float(t[outside[-1] + 1]) - start if outside.size else 0.0)
    return steady, overshoot, settling, float(np.sqrt(np.mean(error[after] ** 2)))


def valve_bound(default, joint):
    """The least rms error [rad] of full-open pulses on the step, and their lengths [s].

    The muscles the model's, no load torque: at the step the flexor's set-point at the
    supply and the extensor's at 0 Pa, each for one of PULSES, then the equilibrium
    point's pressures of the step's angle.
    """
    from sfm_core.control import position_command
    plant = Plant(default.valve, JointLoad(joint, default.load.inertia,
                                           default.load.damping))
    model = JointDynamics.of(plant.load)
    before = position_command(joint, model, 0.0, STIFFNESS).pressures
    after = position_command(joint, model, AMPLITUDE, STIFFNESS).pressures
    _, _, x_index, _, _ = plant._layout
    best = (math.inf, None)
    for flexing in PULSES:
        for venting in PULSES:
            y, stepper, errors = plant.state(list(before), 0.0, 0.0), FixedStepper(
                plant, 1e-3), []
            for tick in range(2001):
                t = tick * 1e-3
                if t >= STEP_AT:
                    errors.append(AMPLITUDE - y[x_index])
                held = list(after if t >= STEP_AT else before)
                if STEP_AT <= t < STEP_AT + flexing:
                    held[0] = default.valve.supply_pressure
                if STEP_AT <= t < STEP_AT + venting:
                    held[1] = 0.0
                y, _ = stepper.advance(y, held, t)
            rms = float(np.sqrt(np.mean(np.square(errors))))
            best = min(best, (rms, (flexing, venting)), key=lambda pair: pair[0])
    return best


def plot(traces, path):
    """The runs' angles and references, a panel a profile, to ``path`` (a PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, panels = plt.subplots(2, 1, figsize=(8, 6.5))
    for axes, profile in zip(panels, ('step', 'sine')):
        runs = traces[profile]
        first = next(iter(runs.values()))
        axes.plot(first.time, first.reference, 'k:', label='reference')
        for mode, trace in runs.items():
            axes.plot(trace.time, trace.angle, label=mode)
        axes.set_xlabel('time [s]')
        axes.set_ylabel('angle [rad]')
        axes.set_title(f'{profile}: the prototype joint off its model')
        axes.legend(fontsize='small', ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f'wrote {path}')


def main():
    """Run the benchmark, print its figures and write them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--plot', metavar='FILE.png', help='draw the runs there too')
    arguments = parser.parse_args()
    traces = {'step': {}, 'sine': {}}
    default = plant_from_settings({'load': 'joint'})
    joint = load_joint()
    plant_joint, factors = off_model(joint, np.random.default_rng(SEED))
    plant = Plant(default.valve, JointLoad(plant_joint, default.load.inertia,
                                           default.load.damping, UNMODELLED_TORQUE))
    model = JointDynamics.of(default.load)
    print(f'plant off the model: E s x {factors[0]:.3f} / {factors[2]:.3f}, Ef Af x '
          f'{factors[1]:.3f} / {factors[3]:.3f} (flexor / extensor); an unmodelled '
          f'{UNMODELLED_TORQUE} N m')
    valves = Plant(default.valve, model.joint_load(joint))
    modes = {'feedback alone': (True, False), 'feed-forward alone': (False, True),
             'both': (True, True)}
    rows = []
    for profile, reference, duration in (('step', step, 2.0), ('sine', sine, 4.0)):
        first = {}
        for label, gains in (('', GAINS), (', tuned gains', TUNED)):
            results = {}
            for mode, (feedback, feed_forward) in modes.items():
                if label and not feedback:
                    results[mode] = first[mode]     # no gains: the run above
                    continue
                controller = PositionController(
                    joint, model, dataclasses.replace(gains, enabled=feedback), STIFFNESS,
                    feed_forward, 0.0, valves if feed_forward else None,
                    SHAPING if feed_forward else 0.0)
                start = time.perf_counter()
                trace = run_loop(plant, controller, reference, duration)
                elapsed = time.perf_counter() - start
                if trace.ended.value != 0:
                    raise SystemExit(f'{profile}, {mode}{label}: {trace.message}')
                results[mode] = figures(trace, profile)
                traces[profile][mode + label] = trace
                steady, overshoot, settling, rms = results[mode]
                print(f'{profile:4s} {mode + label:30s} steady {steady:.2e} rad, overshoot '
                      f'{overshoot * 100:6.1f} %, settling {settling:.3f} s (nan: never), '
                      f'rms {rms:.2e} rad ({elapsed:.1f} s for {duration} s)')
            first = results
            baseline = results['feedback alone'][3]
            for mode, (steady, overshoot, settling, rms) in results.items():
                if label and mode == 'feed-forward alone':
                    continue
                name = ('a 0.2 rad step' if profile == 'step'
                        else 'a 0.5 Hz sine of 0.2 rad')
                settled = '-' if math.isnan(settling) else f'{settling:.3f} s'
                target = ('steady < 1e-3 rad, rms <= 0.5x feedback alone' if mode == 'both'
                          else '')
                rows.append((f'control on {name}, off the model{label}: {mode}',
                             f'steady {steady:.1e} rad, overshoot {overshoot * 100:.1f} %, '
                             f'settling {settled}, rms {rms:.1e} rad',
                             f'feedback alone{label} rms {baseline:.1e} rad',
                             f'{rms / baseline:.2g}x', target))
            both = results['both']
            print(f'{profile}{label}: both steady {both[0]:.1e} rad (target < 1e-3), rms / '
                  f'feedback alone {both[3] / baseline:.2g} (target <= 0.5)')
            if profile == 'step' and label:
                tuned = baseline
    bound, (flexing, venting) = valve_bound(default, joint)
    print(f'step: the valve\'s bound (full-open pulses {flexing * 1e3:.0f} / '
          f'{venting * 1e3:.0f} ms, the model\'s muscles) rms {bound:.2e} rad, '
          f'{bound / tuned:.2f}x feedback alone tuned')
    rows.append(('control on a 0.2 rad step: the valve\'s bound (full-open pulses, then '
                 'the equilibrium point; the muscles the model\'s, no load)',
                 f'rms {bound:.1e} rad (flexor {flexing * 1e3:.0f} ms at the supply, '
                 f'extensor {venting * 1e3:.0f} ms at 0 Pa)',
                 f'feedback alone, tuned gains rms {tuned:.1e} rad',
                 f'{bound / tuned:.2g}x', ''))
    report.record('bench_control', rows)
    if arguments.plot:
        plot(traces, arguments.plot)


if __name__ == '__main__':
    main()
