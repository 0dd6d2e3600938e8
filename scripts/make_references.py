#!/usr/bin/env python3
"""Store the prototype's 40-digit solves that the suite checks the solver against.

    .venv/bin/python scripts/make_references.py      # writes test/data/prototype_40_digits.json

Each point is solved by test/reference.py (mpmath, 40 digits, the paper's five
equations together, from the solver's own angle as the guess) and stored as floats, so
that the suite reads them without mpmath, which rosdep has no key for. The points are
test_solve.py's: the grid of pressures and contractions, and the taut muscle that
pushes. test_solve.py checks that the stored values are what mpmath gives, where it can.
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from sfm_core import load_parameters, solve_force  # noqa: E402

import reference  # noqa: E402

BAR = 1e5
PRESSURES = [0.2 * BAR, 1 * BAR, 2 * BAR, 4 * BAR, 8 * BAR]
CONTRACTIONS = [-0.01, 0.0, 0.025, 0.05, 0.1, 0.3]
OTHERS = [(1 * BAR, 0.07)]          # taut fibres, F < 0: no pull
OUT = ROOT / 'test' / 'data' / 'prototype_40_digits.json'


def points(prototype):
    """The (pressure [Pa], length [m]) points the suite checks."""
    grid = [(p, prototype.initial_length * (1 - c)) for p in PRESSURES for c in CONTRACTIONS]
    return grid + OTHERS


def main() -> int:
    """Solve and store the points; 0."""
    prototype = load_parameters()
    solves = []
    for pressure, length in points(prototype):
        record = solve_force(prototype, pressure, length)
        if not record.status.has_equilibrium:
            continue                       # no equilibrium to check (a slack muscle)
        exact = reference.reference_solve(prototype, pressure, length, record.phi)
        solves.append({'pressure': pressure, 'length': length, **exact})
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps({
        'about': 'the 40-digit solves of equations (4)-(8) for config/prototype.yaml, '
                 'stored as floats by scripts/make_references.py',
        'parameters': prototype.as_dict(), 'solves': solves}, indent=1) + '\n')
    print(f'wrote {len(solves)} solves to {OUT.relative_to(ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
