"""Benchmark: cstsim's C solver against scipy with a Python right-hand side, same model.

Times gear-ramp and cst-start

* with cstsim: the C solve alone (``summary["solver"]["wall_time"]``), the lowest-overhead
  Python path (a prebuilt core model, ``initialize`` + ``run`` with one output row at the
  end) and ``cstsim.simulate()`` end to end with a coarse output interval;
* with the independent reference of ``tests/reference_model.py`` (the same equations,
  a plain Python RHS, events and the method of steps for the HTC delay) under
  scipy's LSODA and Radau,

all at rtol = 1e-6, each repeated and reported as median and best. Accuracy is the
difference of the peak disc temperature and of the clutch heat to a Radau run of the
reference at rtol = 1e-10. "Per 100 s" scales the wall time to 100 s of simulated time
(the scenario's whole duration: 60 s for gear-ramp, 300 s for cst-start).

The C solve is timed twice, with the analytic Jacobian (the default where the
configuration has one, docs/numerics.md) and with the solver's finite
differences (``set_jacobian("differences")``), the two runs interleaved.

Targets (reported, not asserted): cstsim <= 0.5 ms per 100 s at rtol 1e-6, >= 25x
faster than scipy's LSODA in the same run, and the analytic Jacobian's solve at most
0.57 of the differenced one's (0.2 against 0.35 ms per 100 s on gear-ramp).

    python bench/bench_solver.py [--repeats N] [--scipy-repeats M]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import reference_model as ref  # noqa: E402

import cstsim  # noqa: E402
from cstsim.model.simulation import build_model, prepare  # noqa: E402

SCENARIOS = ["gear-ramp", "cst-start"]
RTOL = 1e-6
TIGHT = 1e-10
TARGET_MS_PER_100S = 0.5
TARGET_SPEEDUP = 25.0
# the analytic Jacobian against the differenced one, same machine, same run: gear-ramp
# at <= 0.2 ms per 100 s where it took 0.35 ms when that target was set
TARGET_JACOBIAN_RATIO = 0.2 / 0.35
C_SOLVE = "cstsim C solve (Rodas4)"
C_SOLVE_FD = "  same, differenced Jacobian"


def timed(fn, repeats):
    """Run ``fn`` ``repeats`` times; return (wall times in s, last result)."""
    times, result = [], None
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return times, result


def bench_scenario(name, repeats, scipy_repeats):
    scn, pset = prepare(name, None, None)  # as cstsim.simulate() resolves it
    duration = scn.duration
    base, _ = ref.simulate(name, method="Radau", rtol=TIGHT)
    rows = []

    def add(method, times, peak, heat, rhs):
        rows.append(
            {
                "method": method,
                "median": statistics.median(times),
                "best": min(times),
                "dpeak": abs(peak - base["peak_disc_temperature"]),
                "dheat": abs(heat - base["clutch_heat"]) / base["clutch_heat"],
                "rhs": rhs,
            }
        )

    # cstsim, lowest overhead: the model is built once, each repetition re-initialises it
    # and integrates to the end with a single output row; with the analytic Jacobian
    # (the default) and, as the baseline, with the solver's finite differences,
    # interleaved so that the machine's drifts fall on both alike
    models = {}
    for how in ("auto", "differences"):
        models[how] = build_model(scn, pset, RTOL)
        models[how].set_jacobian(how)
    wall = {how: [] for how in models}
    c_times = {how: [] for how in models}
    for _ in range(repeats):
        for how, model in models.items():
            gc.collect()
            t0 = time.perf_counter()
            model.initialize(0.0)
            model.run(duration, duration)
            wall[how].append(time.perf_counter() - t0)
            c_times[how].append(model.stats()["wall_time"])  # the C solver's own clock
    for how, label in (("auto", C_SOLVE), ("differences", C_SOLVE_FD)):
        summ, st = models[how].summary(), models[how].stats()
        peak, heat = summ["peak_disc_temperature"], summ["clutch_heat"]
        add(label, c_times[how], peak, heat, st["rhs_evaluations"])
        if how == "auto":
            add("cstsim core initialize+run", wall[how], peak, heat, st["rhs_evaluations"])

    # cstsim through the public API, end to end (files read, model built, summary made)
    wall, res = timed(lambda: cstsim.simulate(name, rtol=RTOL, output_interval=duration), repeats)
    s = res.summary
    add(
        "cstsim.simulate() end to end",
        wall,
        s["peak_disc_temperature"],
        s["clutch_heat"],
        s["solver"]["rhs_evaluations"],
    )

    # scipy with a Python right-hand side, the same equations
    for method in ("LSODA", "Radau"):
        wall, (out, _) = timed(
            lambda m=method: ref.simulate(name, method=m, rtol=RTOL), scipy_repeats
        )
        add(
            f"scipy {method} (Python RHS)",
            wall,
            out["peak_disc_temperature"],
            out["clutch_heat"],
            out["rhs_evaluations"],
        )
    return duration, base, rows


def print_table(name, duration, base, rows):
    c_solve = rows[0]["median"]
    print(
        f"\n{name}: {duration:g} s simulated, rtol {RTOL:g}; accuracy against Radau at "
        f"rtol {TIGHT:g} (peak {base['peak_disc_temperature']:.6f} degC, "
        f"heat {base['clutch_heat']:.6e} J)"
    )
    head = (
        f"{'method':32s} {'median ms':>10s} {'best ms':>9s} {'ms/100 s':>9s} "
        f"{'x cstsim':>9s} {'RHS evals':>10s} {'|dT_peak| K':>12s} {'|dQ|/Q':>9s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['method']:32s} {1e3 * r['median']:10.3f} {1e3 * r['best']:9.3f} "
            f"{1e3 * r['median'] * 100 / duration:9.3f} {r['median'] / c_solve:9.1f} "
            f"{r['rhs']:10d} {r['dpeak']:12.2e} {r['dheat']:9.2e}"
        )


def report_targets(results):
    print("\nTargets (x cstsim is against the C solve time; in parentheses against simulate())")
    for name, (duration, _, rows) in results.items():
        by = {r["method"]: r for r in rows}
        c = by[C_SOLVE]["median"]
        ratio = c / by[C_SOLVE_FD]["median"]
        ok3 = "met" if ratio <= TARGET_JACOBIAN_RATIO else "NOT met"
        e2e = by["cstsim.simulate() end to end"]["median"]
        lsoda = by["scipy LSODA (Python RHS)"]["median"]
        per100 = 1e3 * c * 100 / duration
        ok1 = "met" if per100 <= TARGET_MS_PER_100S else "NOT met"
        ok2 = "met" if lsoda / c >= TARGET_SPEEDUP else "NOT met"
        print(
            f"  {name:10s} cstsim {per100:.3f} ms per 100 s (target <= {TARGET_MS_PER_100S}): "
            f"{ok1};  LSODA / cstsim = {lsoda / c:.0f}x ({lsoda / e2e:.0f}x) "
            f"(target >= {TARGET_SPEEDUP:g}x): {ok2}"
        )
        print(
            f"  {'':10s} analytic / differenced Jacobian = {ratio:.2f} "
            f"(target <= {TARGET_JACOBIAN_RATIO:.2f}): {ok3}"
        )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30, help="repetitions of each cstsim timing")
    ap.add_argument("--scipy-repeats", type=int, default=5, help="repetitions of each scipy timing")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    results = {}
    for name in SCENARIOS:
        results[name] = bench_scenario(name, args.repeats, args.scipy_repeats)
        print_table(name, *results[name])
    report_targets(results)
    print(f"\n(benchmark took {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
