"""
P2: robot arm spun up by a hinge moment (seed Fig. 5)
=====================================================

An arm pinned at one end, driven by a moment M = 80 about z on [0, 2.5]. Run here to t = 4 (the
full run to t = 15: ``gebeam example p2_robot_arm --run``): the angular momentum about the hinge
after the pulse is the applied impulse, 80 (2.5 + h/2).
"""

import tempfile

from gebeam.examples import EXAMPLES, run_cases

cases = run_cases("p2_robot_arm", ["analysis.t_end=4"])
figures = EXAMPLES["p2_robot_arm"].figures(cases, tempfile.mkdtemp())
(result,) = (c[2] for c in cases.values())
print(f"angular momentum about z after the pulse: {result.angular_momentum[-1, 2]:.4f}")
