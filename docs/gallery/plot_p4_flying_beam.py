"""
P4: free-flying beam (seed Fig. 9a)
===================================

A free beam pushed by a force and a moment at one end for 2.5 time units, then flying and
tumbling freely: its linear momentum after the pulse is the impulse, 8 (2.5 + h/2) along x, and
the energy is the work of the pulse. Run here to t = 8 (the full run, two revolutions to
t = 22.5: ``gebeam example p4_flying_beam --run``).
"""

import tempfile

from gebeam.examples import EXAMPLES, run_cases

cases = run_cases("p4_flying_beam", ["analysis.t_end=8"])
figures = EXAMPLES["p4_flying_beam"].figures(cases, tempfile.mkdtemp())
(result,) = (c[2] for c in cases.values())
print(f"linear momentum at t = {result.t[-1]:g}: {result.linear_momentum[-1].round(6)}")
