"""Benchmark of the joint inverse, with an fsolve baseline measured in the same run.

    .venv/bin/python bench/bench_joint.py

The baseline is scipy.optimize.fsolve of the same two equations, tau(p1, p2) = tau and
K(p1, p2) = K, each evaluation a joint_forward (two forward solves and their
stiffness), from both muscles at half the pressure bound. Prints the median (best)
time of a scalar inverse of the prototype joint (config/joint.yaml) and of the
baseline, interleaved round by round so that their ratio is taken under the same load;
then both over 10^4 angles across the joint's range, with how many targets each
solved (a target is the forward state of random pressures, so each is reachable).
"""

import statistics
import time

import numpy as np
from scipy.optimize import fsolve

from sfm_core.joint import joint_forward, joint_inverse, load_joint

import report


def fsolve_inverse(joint, angle, torque, stiffness):
    """The two pressures [Pa] by fsolve of the joint's two equations, and if it converged."""
    def equations(pressures):
        state = joint_forward(joint, angle, *pressures)
        return [state.torque - torque, state.stiffness - stiffness]

    start = [0.5 * joint.max_pressure] * 2
    pressures, _, code, _ = fsolve(equations, start, xtol=1e-12, full_output=True)
    return pressures, code == 1


def mean_time(call, repeat):
    """The mean time of ``repeat`` calls [s]."""
    start = time.perf_counter()
    for _ in range(repeat):
        call()
    return (time.perf_counter() - start) / repeat


def main():
    """Run the benchmark and print its figures."""
    joint = load_joint()
    angle, torque, stiffness = 0.1, 2.0, 20.0
    solved = joint_inverse(joint, angle, torque, stiffness)
    baseline, converged = fsolve_inverse(joint, angle, torque, stiffness)
    ours, theirs = [], []
    for _ in range(15):
        ours.append(mean_time(lambda: joint_inverse(joint, angle, torque, stiffness), 200))
        theirs.append(mean_time(lambda: fsolve_inverse(joint, angle, torque, stiffness), 20))
    ratios = [t / o for o, t in zip(ours, theirs)]

    def us(values):
        return f'{statistics.median(values) * 1e6:8.1f} ({min(values) * 1e6:.1f}) us'

    print(f'median (best) of {len(ours)} interleaved rounds; (theta, tau, K) = ({angle} rad, '
          f'{torque} N m, {stiffness} N m/rad)')
    print(f'scalar joint inverse        {us(ours)}   status {solved.status.label}')
    difference = np.max(np.abs(baseline - [solved.flexor_pressure, solved.extensor_pressure]))
    print(f'baseline: fsolve            {us(theirs)}   converged {converged}, pressures '
          f'differ by {difference:.1e} Pa')
    print(f'fsolve / inverse, same round: median {statistics.median(ratios):.1f}x, worst '
          f'round {min(ratios):.1f}x (target >= 10x)')

    rng = np.random.default_rng(0)
    n = 10**4
    angles = rng.uniform(joint.min_angle, joint.max_angle, n)
    pressures = rng.uniform(0.2, 0.9, (2, n)) * joint.max_pressure
    targets = joint_forward(joint, angles, *pressures)
    # beyond the fibres' limit a state gives no target: both solvers get the others
    usable = np.isin(targets.status, (0, 3))
    angles, torques, stiffnesses = angles[usable], targets.torque[usable], \
        targets.stiffness[usable]
    start = time.perf_counter()
    states = joint_inverse(joint, angles, torques, stiffnesses)
    array_time = (time.perf_counter() - start) / angles.size
    start = time.perf_counter()
    converged = [fsolve_inverse(joint, *point)[1] for point in zip(
        angles.tolist(), torques.tolist(), stiffnesses.tolist())]
    fsolve_time = (time.perf_counter() - start) / angles.size
    good = np.isin(states.status, (0, 3))
    back = joint_forward(joint, angles, states.flexor_pressure, states.extensor_pressure)
    error = np.max(np.abs(back.torque - torques)[good])
    print(f'{angles.size} angles (the usable of 10^4 targets): inverse '
          f'{array_time * 1e6:.1f} us/angle, solved {int(good.sum())}, max |dtau| of the '
          f'round trip {error:.1e} N m')
    print(f'baseline: fsolve {fsolve_time * 1e6:.1f} us/angle, converged {sum(converged)}; '
          f'fsolve / inverse {fsolve_time / array_time:.1f}x')
    report.record('bench_joint', [
        (f'joint inverse at ({angle} rad, {torque} N m, {stiffness} N m/rad)',
         f'{statistics.median(ours) * 1e6:.1f} us',
         f'fsolve {statistics.median(theirs) * 1e6:.1f} us',
         f'{statistics.median(ratios):.1f}x', '>= 10x'),
        (f'joint inverse over {angles.size} reachable targets, solved {int(good.sum())}',
         f'{array_time * 1e6:.1f} us an angle',
         f'fsolve {fsolve_time * 1e6:.1f} us, converged {sum(converged)}',
         f'{fsolve_time / array_time:.1f}x', ''),
    ])


if __name__ == '__main__':
    main()
