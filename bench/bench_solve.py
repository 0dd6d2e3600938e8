"""Benchmark of the core solves, with a naive fsolve baseline measured in the same run.

    .venv/bin/python bench/bench_solve.py

Prints the median time of one scalar forward solve and one scalar inverse solve, the
per-point time of a forward solve over 10^6 points, and the same scalar forward solve
by scipy.optimize.fsolve over the five equations written straight from the paper.
"""

import math
import statistics
import time

import numpy as np
from scipy.optimize import fsolve

from sfm_core import load_parameters, solve_force, solve_pressure
from sfm_core.equilibrium import paper_terms


def median_time(call, repeat=2000, rounds=9):
    """(median, best) over ``rounds`` of the mean time of ``repeat`` calls [s].

    The best round shows the code's own cost; the median what a loaded, shared machine
    (as these are) gives on a typical round.
    """
    samples = []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeat):
            call()
        samples.append((time.perf_counter() - start) / repeat)
    return statistics.median(samples), min(samples)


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
    forward = median_time(lambda: solve_force(params, p, length))
    target = solve_force(params, p, length).force
    inverse = median_time(lambda: solve_pressure(params, target, length))
    baseline = median_time(lambda: naive_fsolve(params, p, length), repeat=200)
    check = naive_fsolve(params, p, length)[0]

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

    print('median (best) of 9 rounds')
    print(f'scalar forward solve        {forward[0] * 1e6:8.2f} ({forward[1] * 1e6:.2f}) us'
          '   (target <= 10 us)')
    print(f'scalar inverse solve        {inverse[0] * 1e6:8.2f} ({inverse[1] * 1e6:.2f}) us'
          '   (target <= 20 us)')
    print(f'batch forward, 10^6 points  {batch_time * 1e6:8.3f} us/point (target <= 1 us)'
          f'   statuses {np.bincount(batch.status).tolist()}')
    print(f'baseline: naive fsolve      {baseline[0] * 1e6:8.2f} ({baseline[1] * 1e6:.2f}) us'
          f'   -> forward is {baseline[0] / forward[0]:.1f}x faster '
          f'({baseline[1] / forward[1]:.1f}x best to best; target >= 25x)')
    print(f'agreement with the baseline: |dF| = {abs(check - target):.3e} N')


if __name__ == '__main__':
    main()
