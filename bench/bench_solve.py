"""Benchmark of the core solves, with a naive fsolve baseline measured in the same run.

    .venv/bin/python bench/bench_solve.py

Prints the median time of one scalar forward solve and one scalar inverse solve, and
the same scalar forward solve by scipy.optimize.fsolve over the five equations written
straight from the paper, timed in turns with the others so that their ratio is taken
under the same load, and the forward kernel alone as imported (mypyc's build, where
set-up made one) and as plain Python; the per-point time of a forward solve over 10^6
points against a plain numpy bisection of the reduced equation (60 halvings) over the
same points, back to back and in turns (with the page faults a batch call takes each
way: its results' first touch of fresh memory), and each alone in fresh processes taking
turns; and the time of the first array solve in a fresh process, with an empty numba
cache (compilation) and again with the cache it left.
"""

import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import fsolve

from sfm_core import compiled, kernel, load_parameters, solve_force, solve_pressure
from sfm_core.equilibrium import paper_terms

import report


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


def page_faults(call):
    """The page faults (first touches of fresh memory) one ``call`` takes."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    call()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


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


def numpy_bisection(params, pressure, length, halvings=60):
    """The forward angle by bisection of G = M - p P on (phi0 guess, pi / 2), in numpy."""
    c = params.constants
    contraction = np.maximum((c.initial_length - length) / c.initial_length, 1e-18)
    lo = np.sqrt(6 * contraction * (1 + 0.3 * contraction))
    hi = np.full_like(lo, math.pi / 2)

    def reduced(phi):
        sin, cos = np.sin(phi), np.cos(phi)
        a = (sin - phi * cos) / sin**2
        d = (phi - sin * cos) / sin**2
        held = (length * c.quarter_membrane * a + c.cap_stretch * phi / sin
                + c.fibre_sum * (phi / c.initial_length - sin / length))
        return held - pressure * (0.25 * length * d + c.end_cap_radius)

    for _ in range(halvings):
        middle = 0.5 * (lo + hi)
        above = reduced(middle) > 0
        hi, lo = np.where(above, middle, hi), np.where(above, lo, middle)
    return 0.5 * (lo + hi)


FIRST_ARRAY_SOLVE = (
    'import time; start = time.perf_counter(); import numpy as np; '
    'from sfm_core import load_parameters, solve_force; '
    'solve_force(load_parameters(), np.array([3e5]), np.array([0.095])); '
    'print(time.perf_counter() - start)')


def first_array_solve(cache):
    """Seconds to the first array solve of a fresh process with numba's cache in ``cache``."""
    environment = dict(os.environ, NUMBA_CACHE_DIR=cache)
    result = subprocess.run([sys.executable, '-c', FIRST_ARRAY_SOLVE], env=environment,
                            capture_output=True, text=True, check=True)
    return float(result.stdout.split()[-1])


def batch_inputs(params, n=10**6):
    """The batch's points: pressures [Pa] over 1-4 bar, lengths over 0-10 % contraction."""
    rng = np.random.default_rng(0)
    pressures = rng.uniform(1e5, 4e5, n)
    return pressures, params.initial_length * (1 - rng.uniform(0.0, 0.1, n))


def alone(name, runs=4):
    """Print the per-point times [s] of ``runs`` calls of ``name`` ('batch', 'bisection').

    Timed in this process, after one warm-up call, with nothing else held in memory;
    then, on a line of its own, the page faults of one more call.
    """
    params = load_parameters()
    pressures, lengths = batch_inputs(params)
    solve = solve_force if name == 'batch' else numpy_bisection
    solve(params, pressures, lengths)
    print(*(mean_time(lambda: solve(params, pressures, lengths), 1) / pressures.size
            for _ in range(runs)))
    print(page_faults(lambda: solve(params, pressures, lengths)))


def isolated(rounds=2):
    """Each side alone in fresh processes, in turns (:func:`alone`).

    Returns ({'batch': per-point times [s], 'bisection': ...}, the most page faults a
    batch call took).
    """
    times, faults = {'batch': [], 'bisection': []}, 0
    for _ in range(rounds):
        for name in times:
            result = subprocess.run([sys.executable, __file__, '--alone', name],
                                    capture_output=True, text=True, check=True)
            timed, faulted = result.stdout.splitlines()[-2:]
            times[name] += [float(t) for t in timed.split()]
            if name == 'batch':
                faults = max(faults, int(faulted))
    return times, faults


def main():
    """Run the benchmark and print its figures."""
    params = load_parameters()
    p, length = 3e5, 0.095
    target = solve_force(params, p, length).force
    check = naive_fsolve(params, p, length)[0]
    plain = compiled.plain_copies('_plain')[kernel]
    samples = interleaved({
        'forward': (lambda: solve_force(params, p, length), 2000),
        'inverse': (lambda: solve_pressure(params, target, length), 1000),
        'baseline': (lambda: naive_fsolve(params, p, length), 100),
        # the kernel alone, as imported and as plain Python (where mypyc did not build it)
        'kernel': (lambda: kernel.forward_kernel(params.constants, p, length), 2000),
        'plain': (lambda: plain.forward_kernel(params.constants, p, length), 1000),
    })
    forward, inverse, baseline = (samples[k] for k in ('forward', 'inverse', 'baseline'))
    ratios = [b / f for b, f in zip(baseline, forward)]

    pressures, lengths = batch_inputs(params)
    n = pressures.size
    # warm-up at full size: the first call also starts numba's threads and faults in
    # the results' fresh memory, once per process
    batch = solve_force(params, pressures, lengths)
    bisected = numpy_bisection(params, pressures, lengths)      # the same warm-up
    solves = {'batch': (lambda: solve_force(params, pressures, lengths), 1),
              'bisection': (lambda: numpy_bisection(params, pressures, lengths), 1)}
    # back to back, each 5 times after one more, the allocator handing each call the
    # memory of the last; then in turns, which puts the 97 MB of the batch's results in
    # fresh memory, whose first touch costs this virtual machine ~70 ms
    warm = {name: [t / n for t in interleaved({name: call}, rounds=6)[name][1:]]
            for name, call in solves.items()}
    turns = {name: [t / n for t in times] for name, times in interleaved(solves, 5).items()}
    # what the memory costs a batch: its faults after another batch, and after a bisection
    solves['batch'][0]()
    batch_faults = {'back to back': page_faults(solves['batch'][0])}
    solves['bisection'][0]()
    batch_faults['in turns'] = page_faults(solves['batch'][0])
    apart, apart_faults = isolated()
    with tempfile.TemporaryDirectory() as cache:
        compile_time, cached_time = first_array_solve(cache), first_array_solve(cache)

    def us(values):
        return f'{statistics.median(values) * 1e6:8.3f} ({min(values) * 1e6:.3f}) us'

    kind = 'plain Python' if kernel.__file__.endswith('.py') else "mypyc's build"
    print(f'median (best) of {len(forward)} interleaved rounds, (p, l) = ({p:g} Pa, {length} m)'
          f'; the kernel: {kind} ({kernel.__file__})')
    inverse_ratio = statistics.median(i / f for i, f in zip(inverse, forward))
    print(f'scalar forward solve        {us(forward)}')
    print(f'scalar inverse solve        {us(inverse)}   inverse / forward, same round: '
          f'median {inverse_ratio:.2f}x (target <= 2x)')
    print(f'baseline: naive fsolve      {us(baseline)}')
    print(f'fsolve / forward, same round: median {statistics.median(ratios):.1f}x, '
          f'worst round {min(ratios):.1f}x (target >= 15x)')
    print(f'agreement with the baseline: |dF| = {abs(check - target):.3e} N')
    plain_ratio = statistics.median(a / b for a, b in zip(samples['plain'], samples['kernel']))
    print(f'forward kernel alone        {us(samples["kernel"])}; as plain Python '
          f'{us(samples["plain"])}: {plain_ratio:.2f}x')
    print(f'batch forward, 10^6 points, statuses {np.bincount(batch.status).tolist()}, '
          f'max |dphi| from the bisection {np.nanmax(np.abs(bisected - batch.phi)):.1e} rad')
    for title, times in (('back to back', warm), ('in turns    ', turns)):
        ratio = statistics.median(times['bisection']) / statistics.median(times['batch'])
        print(f'  {title}  batch {us(times["batch"])}/point, numpy bisection '
              f'{us(times["bisection"])}/point: {ratio:.1f}x (target >= 25x); '
              f'{batch_faults[title.strip()]} page faults a batch')
    ratio = statistics.median(apart['bisection']) / statistics.median(apart['batch'])
    print(f'  each alone, in fresh processes in turns  batch {us(apart["batch"])}/point, '
          f'numpy bisection {us(apart["bisection"])}/point: {ratio:.1f}x (target >= 25x); '
          f'{apart_faults} page faults a batch')
    print(f'first array solve of a process: {compile_time:.2f} s compiling, '
          f'{cached_time:.2f} s from the cache (target < 10 s)')

    def short(values, scale=1e6, unit='us'):
        return f'{statistics.median(values) * scale:.3g} {unit}'

    batch_ratio = statistics.median(warm['bisection']) / statistics.median(warm['batch'])
    report.record('bench_solve', [
        (f'scalar forward at (3 bar, 95 mm), {kind}', short(forward), 'naive fsolve '
         + short(baseline), f'{statistics.median(ratios):.1f}x', '>= 15x'),
        ('scalar inverse', short(inverse), 'forward ' + short(forward),
         f'{inverse_ratio:.2f}x', '<= 2x'),
        ('forward kernel, plain Python', short(samples['plain']),
         f'{kind} ' + short(samples['kernel']), f'{plain_ratio:.2f}x', ''),
        ('batch forward, 10^6 points, a point, back to back', short(warm['batch']),
         'numpy bisection ' + short(warm['bisection']), f'{batch_ratio:.1f}x', '>= 25x'),
        ('batch, each alone in fresh processes', short(apart['batch']),
         'numpy bisection ' + short(apart['bisection']), f'{ratio:.1f}x', ''),
        ('first array solve, compiling / cached', f'{compile_time:.2f} s',
         f'cached {cached_time:.2f} s', '', '< 10 s'),
    ])


if __name__ == '__main__':
    if sys.argv[1:2] == ['--alone']:
        alone(sys.argv[2])
    else:
        main()
