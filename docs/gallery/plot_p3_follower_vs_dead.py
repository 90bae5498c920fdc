"""
P3: follower against dead tip load (seed Figs. 6-7)
===================================================

A steel bar clamped at one end under a tip load F0 sin(2t) that stays normal to the tip section
(follower) or keeps its direction (dead). Run here to t = 3, the first load cycle (the full run to
t = 10: ``gebeam example p3_follower_vs_dead --run``). The animation draws both cases together.
"""

import tempfile
from pathlib import Path

from gebeam.examples import EXAMPLES, run_cases

out = Path(tempfile.mkdtemp())
cases = run_cases("p3_follower_vs_dead", ["analysis.t_end=3"])
figures = EXAMPLES["p3_follower_vs_dead"].figures(cases, out)

# %%
# The motion of both cases, follower (blue) and dead (orange):

figures = [EXAMPLES["p3_follower_vs_dead"].animate(cases, out / "p3_follower_vs_dead.gif")]
