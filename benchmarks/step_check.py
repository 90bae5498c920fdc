"""The step check's margins (gebeam.solver.StepCheck, docs/integrators.md "Spurious roots"):
every case of every built-in example at its full length, with its shipped step: the largest
nodal rotation per step and the largest energy jump (relative to the run's energy scale) over the
accepted steps, and how many converged steps were rejected (the claim: none).

    python benchmarks/step_check.py            # all examples (~30 s)
    python benchmarks/step_check.py p3_follower_vs_dead:analysis.t_end=300   # with overrides
"""

from __future__ import annotations

import sys
import time

import gebeam as gb
from gebeam.examples import EXAMPLES, load_case


def main(argv):
    for item in argv or list(EXAMPLES):
        name, _, ov = item.partition(":")
        overrides = [o for o in ov.split(",") if o]
        for case in EXAMPLES[name].cases:
            model, analysis = load_case(case, overrides)
            analysis.sections = False
            t0 = time.perf_counter()
            status = "completed"
            try:
                res = gb.run(model, analysis)
            except gb.ConvergenceError as e:
                res, status = e.result, f"failed: {e}"
            info = res.info
            big = info.get("step_check", {})
            check = "rotation only (prescribed motion)" if model.prescribed else "rotation and energy"
            print(f"{name} / {case.label}: {len(info.get('timings', {})) and res.data['newton_iterations'].size} "
                  f"steps, largest rotation per step {big.get('rotation', 0):.3g} rad, largest energy jump "
                  f"{big.get('energy_jump', 0):.3g}; rejected {info.get('rejected_steps', 0)}, cuts "
                  f"{info.get('step_cuts', 0)}; checks: {check}; {time.perf_counter() - t0:.1f} s; {status}",
                  flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
