"""Benchmark: a start-profile optimisation against the batch engine it stands on.

* ``cst-start-gentle`` (two objectives, NSGA-II, population 40 x 50 generations =
  2000 candidates on cst-start): target <= 30 s on this machine, with the share of the
  time spent in the C batch engine;
* the baseline, run in the same process: the same 2000 starts (the candidates the
  search visited) as one ``run_batch`` call with the same series sampled. The ratio is
  what the search adds around the runs (pymoo's sorting and selection, the metrics).

    python bench/bench_optimise.py [--population N] [--generations N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cstsim.analysis import optimise
from cstsim.analysis.batch import run_batch

TARGET_S = 30.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--generations", type=int, default=50)
    args = ap.parse_args()
    prob = optimise.load_problem("cst-start-gentle")
    prob.settings["nsga2"] = {"population": args.population, "generations": args.generations}
    t0 = time.perf_counter()
    out = optimise.optimise(prob, progress=False)
    wall = time.perf_counter() - t0
    ev = out.evaluations
    n = len(out.table)

    X = np.array(ev.x)
    series = optimise.Evaluator(prob)._series()  # the channels the search sampled
    t1 = time.perf_counter()
    run_batch(
        prob.spec,
        [v.name for v in prob.variables],
        X,
        series=series,
        n_samples=optimise.SAMPLES,
        progress=False,
    )
    base = time.perf_counter() - t1

    print(f"optimise {prob.name}: NSGA-II {args.population} x {args.generations}, {n} candidates")
    print(f"  optimisation             {wall:8.2f} s   (target <= {TARGET_S:g} s)")
    print(
        f"    in the batch engine    {ev.batch_time:8.2f} s   = {ev.batch_time / wall:6.1%} of it"
    )
    print(f"  the same {n} runs alone  {base:8.2f} s   (one run_batch call)")
    print(f"  optimisation / runs      {wall / base:8.2f} x")
    print(f"  Pareto set               {len(out.best):8d} starts")
    status = "met" if wall <= TARGET_S else "MISSED"
    print(f"  target {status}")


if __name__ == "__main__":
    main()
