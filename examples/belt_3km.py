"""A 3 km belt conveyor with two 800 kW head drives: the belt's start and each drive's
clutch in one run.

    .venv/bin/python examples/belt_3km.py --out out/belt-3km [--elements 50]

Runs the built-in scenario belt-3km-start (the illustrative belt-3km set: St 2500 x
1200 mm, ~2000 t/h, 15 m lift, a gravity take-up at the tail, two cst-example CSTs on
the drive pulley) with the belt elastic, writes the run's folder (timeseries.csv,
belt.csv, belt_tension.csv, overview.png, belt.png, summary.json) and prints the numbers
a conveyor engineer checks: the tensions against the steady running tension, the slip
limit on the drive pulley and the sag limits, and each drive's clutch heat and peak
separator temperature. Then the same start with 20 % more load, one parameter.
"""

import argparse
from pathlib import Path

import cstsim


def report(r, label):
    s, b, d = r.summary, r.summary["belt"], r.summary["derived"]
    print(f"{label}:")
    print(
        f"  belt: peak tension {b['peak_tension'] / 1e3:.0f} kN at {b['peak_tension_time']:.1f} s"
        f" = {b['peak_dynamic_ratio']:.2f} x the steady running tension "
        f"{b['steady_running_tension'] / 1e3:.0f} kN; "
        f"the tail moves at {b['tail_start_time']:.1f} s"
    )
    print(
        f"  drive pulley: T1/T2 up to {b['max_tension_ratio']:.2f} against e^(mu theta) = "
        f"{b['slip_limit']:.2f}; smallest margin {b['min_slip_margin'] / 1e3:.0f} kN"
    )
    for strand in ("carry", "return"):
        print(
            f"  {strand} strand: lowest tension {b[f'min_tension_{strand}'] / 1e3:.1f} kN, "
            f"sag limit {b[f'sag_tension_{strand}'] / 1e3:.1f} kN"
        )
    print(
        f"  each of the {b['drives']} drives: clutch heat {s['clutch_heat'] / 1e6:.2f} MJ, "
        f"peak separator temperature {s['peak_disc_temperature']:.1f} degC, "
        f"lockup at {s['lockup_time']:.1f} s"
    )
    print(
        f"  energy balance of belt and drives: residual {b['energy']['relative_residual']:.1e}; "
        f"running resistance {d['belt.running_resistance'] / 1e3:.0f} kN, "
        f"lift {d['belt.lift_resistance'] / 1e3:.1f} kN"
    )
    for w in s["warnings"]:
        print(f"  warning: {w}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/belt-3km"))
    ap.add_argument("--elements", type=int, default=50)
    args = ap.parse_args()
    over = {"belt.elements": args.elements}
    r = cstsim.simulate("belt-3km-start", overrides=over)
    r.save(args.out, overwrite=True)
    report(r, f"belt-3km-start, {args.elements} elements per strand (files in {args.out})")
    more = cstsim.simulate("belt-3km-start", overrides={**over, "belt.load_factor": 1.2})
    report(more, "the same with 20 % more load (belt.load_factor = 1.2)")


if __name__ == "__main__":
    main()
