"""
The flying spaghetti in space (Simo & Vu-Quoc 1988)
===================================================

The free beam of P4 in 3D, pushed by a force along x and moments about y and z: it flies about
six of its lengths while it tumbles. The shapes are drawn at one scale in a box tight around the
flight; the animation follows the beam, drawn about its centre with its section triads t1 (red),
t2 (green), t3 (blue). Run here to t = 8 (the full run to t = 15:
``gebeam example flying_spaghetti_3d --run``).
"""

import tempfile
from pathlib import Path

from gebeam.examples import EXAMPLES, run_cases

out = Path(tempfile.mkdtemp())
cases = run_cases("flying_spaghetti_3d", ["analysis.t_end=8"])
figures = EXAMPLES["flying_spaghetti_3d"].figures(cases, out)

# %%
# The animation, following the beam:

figures = [EXAMPLES["flying_spaghetti_3d"].animate(cases, out / "flying_spaghetti_3d.gif")]
