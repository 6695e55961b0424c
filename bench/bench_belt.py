"""Benchmark: the elastic belt at the sizes of a long conveyor.

Times a 300 s start of the 3 km belt-3km conveyor (scenario belt-3km-start: fill, 60 s
ramp, breakaway, lockup, steady running) at rtol = 1e-6 with N = 50, 100, 200 and 400
elements per strand (4N + ~10 states), the C solve alone (``initialize`` + ``run`` with
one output row at the end), against two baselines run in the same process:

* the rigid belt (``belt.elements = 0``) on the same drive, the cost of the drive alone;
* scipy's BDF with the sparse Jacobian pattern (``jac_sparsity``, coloured finite
  differences) on the belt's equations re-derived in ``tests/belt_reference.py``, driven
  at the drive pulley by the belt speed of the C run: the belt alone, without the drive,
  its clutch, controller and thermal model, which the C run also carries.

The growth of the cost with N is fitted as cost ~ N^p over the sizes (p = 1 is linear).
Targets (reported, not asserted): N = 200 solves in <= 0.5 s; near-linear growth. The
process's CPU time is printed beside the wall time: on a shared machine the wall time
includes the time other processes held the cores.

    python bench/bench_belt.py [--sizes 50 100 200 400] [--repeats R] [--scipy-sizes 50 200]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from belt_reference import Belt, solve  # noqa: E402

from cstsim.model.simulation import build_model, prepare  # noqa: E402

SCENARIO = "belt-3km-start"
DURATION = 300.0
RTOL = 1e-6
TARGET_N200_S = 0.5


def solve_once(n: int):
    scn, pset = prepare(SCENARIO, None, {"belt.elements": n})
    model = build_model(scn, pset, RTOL)
    gc.collect()
    t0, c0 = time.perf_counter(), time.process_time()
    model.initialize(0.0)
    model.run(DURATION, DURATION)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    st = model.stats()
    st["cpu"] = cpu
    return wall, st, model


def best(n: int, repeats: int):
    runs = [solve_once(n) for _ in range(repeats)]
    return min(runs, key=lambda r: r[0])


def head_speed(n: int, dt: float = 0.05):
    """The belt speed at the drive pulley of the C run, sampled every dt."""
    scn, pset = prepare(SCENARIO, None, {"belt.elements": n})
    model = build_model(scn, pset, RTOL)
    model.initialize(0.0)
    _, belt_rows = model.run(DURATION, dt, belt=True)
    t = np.linspace(0.0, DURATION, len(belt_rows))
    return t, belt_rows[:, 0], pset.resolved()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--scipy-sizes", type=int, nargs="*", default=[50, 200])
    args = ap.parse_args()

    rigid_s, rigid_stats, _ = best(0, args.repeats)
    print(f"belt-3km-start, {DURATION:g} s at rtol {RTOL:g}; solve = initialize + run")
    print(
        f"  rigid belt (baseline): {rigid_s * 1e3:8.1f} ms  "
        f"{rigid_stats['steps']} steps, {rigid_stats['rhs_evaluations']} RHS"
    )
    print(
        f"  {'N':>5} {'states':>6} {'solve [s]':>10} {'CPU [s]':>8} {'x rigid':>8} {'steps':>6} "
        f"{'RHS':>7} {'LU':>6} {'border+band':>11}"
    )
    costs = {}
    for n in args.sizes:
        wall, st, model = best(n, args.repeats)
        costs[n] = wall
        nb, kc, lo, up = model.jacobian_structure()
        print(
            f"  {n:5d} {len(model.state()):6d} {wall:10.3f} {st['cpu']:8.3f} {wall / rigid_s:8.0f} "
            f"{st['steps']:6d} {st['rhs_evaluations']:7d} {st['lu_decompositions']:6d} "
            f"{nb}+{lo}/{up}"
        )
    ns = sorted(costs)
    if len(ns) >= 2:
        p = np.polyfit(np.log(ns), np.log([costs[k] for k in ns]), 1)[0]
        print(f"  growth: cost ~ N^{p:.2f} over N = {', '.join(map(str, ns))}")
    if 200 in costs:
        verdict = "meets" if costs[200] <= TARGET_N200_S else "misses"
        print(f"  N = 200: {costs[200]:.3f} s ({verdict} the target of {TARGET_N200_S} s)")

    for n in args.scipy_sizes:
        if n not in costs:
            continue
        t, v_head, values = head_speed(n)
        belt = Belt.from_values(values)
        gc.collect()
        t0 = time.perf_counter()
        sol = solve(belt, t, v_head, rtol=RTOL)
        wall = time.perf_counter() - t0
        ok = "" if sol.success else f" (failed: {sol.message})"
        print(
            f"  scipy BDF, sparse Jacobian, belt alone, N = {n}: {wall:.2f} s, "
            f"{sol.nfev} RHS, {sol.njev} Jacobians{ok}; cstsim (belt and drive) is "
            f"{wall / costs[n]:.1f}x faster"
        )


if __name__ == "__main__":
    main()
