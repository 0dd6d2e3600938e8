#!/usr/bin/env python3
"""Write the example data of the docs: SYNTHETIC, made here, never measured.

docs/data/synthetic_measurements.csv, measurements for `sfm fit`; and
docs/data/force_trajectory.csv, a force target for `sfm feedforward`: 150 N + 100 N
sin(2 pi t) over 2 s, a row each 10 ms.

    .venv/bin/python scripts/make_example_data.py

Not measured on any muscle: the forces are the model's own, for the prototype of
config/prototype.yaml with a stiffer rubber and softer fibres than its estimates
(rubber_youngs_modulus 1.5e6 Pa, fibre_youngs_modulus 5.0e10 Pa: E s = 495 N/m and
Ef Af = 10,000 N), at 1-4 bar and 0-10 % contraction, each force with 1 % Gaussian
noise (seed 2026). `sfm fit docs/data/synthetic_measurements.csv` should find those two
products back within its standard errors.
"""

import csv
import sys
from pathlib import Path

import numpy as np

from sfm_core import load_parameters, solve_force

OUT = Path(__file__).resolve().parents[1] / 'docs' / 'data' / 'synthetic_measurements.csv'
TRAJECTORY = OUT.with_name('force_trajectory.csv')
TRUE = {'rubber_youngs_modulus': 1.5e6, 'fibre_youngs_modulus': 5.0e10}
NOISE = 0.01
SEED = 2026


def main() -> int:
    """Write the file; 0."""
    muscle = load_parameters().replace(**TRUE)
    rng = np.random.default_rng(SEED)
    rows = []
    for pressure in (1e5, 2e5, 3e5, 4e5):
        for contraction in (0.0, 0.025, 0.05, 0.075, 0.1):
            record = solve_force(muscle, pressure, muscle.initial_length * (1 - contraction))
            if record.status.pulls:
                noisy = record.force * (1 + NOISE * rng.standard_normal())
                rows.append([f'{pressure:g}', f'{contraction:g}', f'{noisy:.2f}'])
    with OUT.open('w', newline='') as handle:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(['pressure', 'contraction', 'force'])
        writer.writerows(rows)
    print(f'wrote {len(rows)} synthetic rows to {OUT}')
    times = np.round(np.arange(201) * 0.01, 2)
    with TRAJECTORY.open('w', newline='') as handle:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(['time_s', 'force_N'])
        writer.writerows([f'{t:g}', f'{150.0 + 100.0 * np.sin(2 * np.pi * t):.6f}']
                         for t in times)
    print(f'wrote {len(times)} rows of a force target to {TRAJECTORY}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
