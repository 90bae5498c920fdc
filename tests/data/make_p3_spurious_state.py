"""Writes p3_follower_t37.99.npz: the state of the seed's P3 follower-load example (shipped model
file, Newmark, h = 0.01) at t = 37.99, one step before the step in which Newton converges to a
spurious root (tests/test_step_check.py).  About 15 s:  python tests/data/make_p3_spurious_state.py"""

from pathlib import Path

import numpy as np

import gebeam as gb
from gebeam.examples import EXAMPLES, load_case

if __name__ == "__main__":
    model, analysis = load_case(EXAMPLES["p3_follower_vs_dead"].cases[0], ["analysis.t_end=37.99"])
    analysis.sections = False
    res = gb.run(model, analysis)
    s = res.final_state
    arrays = {"t": np.float64(s.t), "x": s.x, "q": s.q, "v": s.v, "a": s.a, "W": s.W, "A": s.A}
    for k, (Q, K) in enumerate(s.gauss):
        arrays[f"gauss_Q_{k}"], arrays[f"gauss_K_{k}"] = Q, K
    for name, arr in s.aux.items():
        arrays[f"aux_{name}"] = arr
    E = res.kinetic_energy + res.strain_energy  # the step check's energy scale (gebeam.solver.StepCheck)
    scale = max(np.abs(E).max(), np.abs(res.external_work).max(), np.abs(res.damping_work).max())
    arrays["march"] = np.array([0.0, 0.01, res.external_work[-1], res.damping_work[-1], scale])
    np.savez_compressed(Path(__file__).with_name("p3_follower_t37.99.npz"), **arrays)
