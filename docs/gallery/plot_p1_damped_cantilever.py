"""
P1: damped cantilever (seed Figs. 2-4)
======================================

A cantilever of length 10 under a tip load pulse, with velocity damping on [6, 12]: tip
displacement, velocity and acceleration at h = 0.05 and h = 0.25, and generalised-alpha at
h = 0.25 against Newmark's noisy acceleration. Run here to t = 14 (the full run to t = 30:
``gebeam example p1_damped_cantilever --run``).
"""

import tempfile

from gebeam.examples import EXAMPLES, run_cases

cases = run_cases("p1_damped_cantilever", ["analysis.t_end=14"])
figures = EXAMPLES["p1_damped_cantilever"].figures(cases, tempfile.mkdtemp())
for label, (_, _, result) in cases.items():
    print(f"{label}: {result.n_steps} stored steps, max |u_y| at the tip "
          f"{abs(result.history('beam.end', 'uy')).max():.3f}")
