"""Benchmark: the cost of the cooling model per start, against today's model, same run.

Times one cst-start (300 s, rtol 1e-6, the C solve alone: a prebuilt core model,
``initialize`` + ``advance``) on

* cst-example: the thesis's model (the HTC table read at equivalent conditions, one
  separator node, the oil at 40 degC), the baseline;
* cst-example with groove flow only (thermal.htc = "groove-flow", its grooves and lube
  flow, both faces cooled: the lumped pack, no sump);
* cst-example-cooled: groove flow, the three-node pack, the sump and the air cooler,

each repeated (the cases in turn, CPU time of the thread, so that other loads on a
shared machine count less), reported as median and best and as the ratio of the medians to the
baseline's. Also one start of a duty (``DutyRunner.start``, the same solve plus the
carried states).

Target (reported, not asserted): the groove-flow model <= 1.5x the baseline's solve time
per start.

    python bench/bench_cooling.py [--repeats N]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

from cstsim.analysis.duty import DutyRunner
from cstsim.model.simulation import build_model, prepare

RTOL = 1e-6
TARGET_RATIO = 1.5
GROOVES = {
    "thermal.htc": "groove-flow",
    "thermal.cooled_faces": 2,
    "clutch.groove_count": 180,
    "clutch.groove_width": "3 mm",
    "clutch.groove_depth": "0.5 mm",
    "oil.lube_flow": "300 L/min",
    "oil.viscosity_100": "8.7 mm^2/s",
    "oil.expansion_coefficient": "6.5e-4 1/K",
}
CASES = {
    "cst-example (thesis model, baseline)": ("cst-example", {}),
    "cst-example, groove flow (lumped, no sump)": ("cst-example", GROOVES),
    "cst-example-cooled (three-node, sump, cooler)": ("cst-example-cooled", {}),
}


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        gc.collect()
        t0 = time.thread_time()  # CPU time of this thread: the machine may be shared
        fn()
        times.append(time.thread_time() - t0)
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    medians = {}
    print(f"cst-start, 300 s, rtol {RTOL:g}, {args.repeats} repeats (C solve alone)")
    print(f"{'case':48s} {'median ms':>10s} {'best ms':>9s} {'steps':>6s} {'ratio':>6s}")
    runs = {}
    for label, (params, over) in CASES.items():
        scn, pset = prepare("cst-start", params, over)
        model = build_model(scn, pset, RTOL)

        def once(model=model, t_end=scn.duration):
            model.initialize(0.0)
            model.advance(t_end)

        runs[label] = (once, model)
    # the cases take turns, so that a load from elsewhere on the machine falls on all
    times: dict[str, list[float]] = {label: [] for label in CASES}
    for _ in range(args.repeats):
        for label, (once, _) in runs.items():
            times[label] += timed(once, 1)
    base = statistics.median(times[next(iter(CASES))])
    best_base = min(times[next(iter(CASES))])
    for label, (_, model) in runs.items():
        med = statistics.median(times[label])
        medians[label] = med
        steps = model.stats()["steps"]
        print(
            f"{label:48s} {med * 1e3:10.2f} {min(times[label]) * 1e3:9.2f} {steps:6d} "
            f"{med / base:6.2f} (best/best {min(times[label]) / best_base:.2f})"
        )
    scn, pset = prepare("cst-start", "cst-example-cooled", None)
    runner = DutyRunner(scn, pset, RTOL)
    x = runner.rest()
    times = timed(lambda: runner.start(x, 360.0), args.repeats)
    base = medians[next(iter(CASES))]
    print(
        f"{'one duty start of cst-example-cooled (360 s)':48s} "
        f"{statistics.median(times) * 1e3:10.2f} {min(times) * 1e3:9.2f} {'':6s} "
        f"{statistics.median(times) / base:6.2f}"
    )
    groove = list(medians.values())[1] / base
    print(
        f"\ngroove flow / baseline = {groove:.2f} (target <= {TARGET_RATIO}): "
        f"{'met' if groove <= TARGET_RATIO else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
