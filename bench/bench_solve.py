"""Benchmark of the core solves, with a naive fsolve baseline measured in the same run.

    .venv/bin/python bench/bench_solve.py

Prints the median time of one scalar forward solve and one scalar inverse solve, the
per-point time of a forward solve over 10^6 points, and the same scalar forward solve
by scipy.optimize.fsolve over the five equations written straight from the paper,
timed in turns with the others so that their ratio is taken under the same load.
"""

import math
import statistics
import time

import numpy as np
from scipy.optimize import fsolve

from sfm_core import load_parameters, solve_force, solve_pressure
from sfm_core.equilibrium import paper_terms


def mean_time(call, repeat):
    """The mean time of ``repeat`` calls [s]."""
    start = time.perf_counter()
    for _ in range(repeat):
        call()
    return (time.perf_counter() - start) / repeat


def interleaved(calls, rounds=15):
    """Per-call times of each of ``calls`` ({name: (call, repeat)}), round by round.

    The calls take turns within each round, so that a ratio of two of them is taken
    under the same load: these machines are shared, and their speed wanders by up to
    half within a minute. Returns {name: list of per-round mean times [s]}.
    """
    samples = {name: [] for name in calls}
    for _ in range(rounds):
        for name, (call, repeat) in calls.items():
            samples[name].append(mean_time(call, repeat))
    return samples


def naive_fsolve(params, pressure, length):
    """Equations (4)-(8) as written in the paper, solved together by fsolve."""
    fibre_sum = params.fibre_projection_sum

    def equations(x):
        return [sum(terms) for terms in paper_terms(params, pressure, length, *x,
                                                    sin=math.sin, cos=math.cos,
                                                    fibre_sum=fibre_sum)]

    phi = 0.6
    R = length / (2 * math.sin(phi))
    return fsolve(equations, [1000.0, 100.0, params.initial_length, R, phi], xtol=1e-12)


def main():
    """Run the benchmark and print its figures."""
    params = load_parameters()
    p, length = 3e5, 0.095
    target = solve_force(params, p, length).force
    check = naive_fsolve(params, p, length)[0]
    samples = interleaved({
        'forward': (lambda: solve_force(params, p, length), 2000),
        'inverse': (lambda: solve_pressure(params, target, length), 1000),
        'baseline': (lambda: naive_fsolve(params, p, length), 100),
    })
    forward, inverse, baseline = (samples[k] for k in ('forward', 'inverse', 'baseline'))
    ratios = [b / f for b, f in zip(baseline, forward)]

    rng = np.random.default_rng(0)
    n = 10**6
    pressures = rng.uniform(1e5, 4e5, n)
    lengths = params.initial_length * (1 - rng.uniform(0.0, 0.1, n))
    solve_force(params, pressures[:1000], lengths[:1000])      # warm-up
    times = []
    for _ in range(3):
        start = time.perf_counter()
        batch = solve_force(params, pressures, lengths)
        times.append((time.perf_counter() - start) / n)
    batch_time = statistics.median(times)

    def us(values):
        return f'{statistics.median(values) * 1e6:8.2f} ({min(values) * 1e6:.2f}) us'

    print(f'median (best) of {len(forward)} interleaved rounds, (p, l) = ({p:g} Pa, {length} m)')
    print(f'scalar forward solve        {us(forward)}   (target <= 10 us)')
    print(f'scalar inverse solve        {us(inverse)}   (target <= 20 us)')
    print(f'batch forward, 10^6 points  {batch_time * 1e6:8.3f} us/point (target <= 1 us)'
          f'   statuses {np.bincount(batch.status).tolist()}')
    print(f'baseline: naive fsolve      {us(baseline)}')
    print(f'forward / baseline, same round: median {statistics.median(ratios):.1f}x, '
          f'worst round {min(ratios):.1f}x (target >= 25x)')
    print(f'agreement with the baseline: |dF| = {abs(check - target):.3e} N')


if __name__ == '__main__':
    main()
