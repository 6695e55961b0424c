"""``cstsim observe``, ``cstsim plc-sim`` and ``cstsim history``: the online observer,
a simulated CST PLC to observe, and queries of the observer's history."""

from __future__ import annotations

import argparse
from datetime import datetime


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    o = sub.add_parser(
        "observe",
        parents=[common],
        help="run the online clutch-temperature observer (a service; docs/observer.md)",
    )
    o.add_argument("config", help="the observer's TOML file")
    o.add_argument("--check", action="store_true", help="check the file and stop")
    o.add_argument(
        "--exit-when-done",
        action="store_true",
        help="stop when every input has ended (replayed logs), after writing the history",
    )
    o.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    o.set_defaults(func=cmd_observe)

    s = sub.add_parser(
        "plc-sim",
        parents=[common],
        help="a simulated CST PLC: an OPC UA server that plays a drive from a log",
    )
    s.add_argument(
        "log",
        nargs="?",
        default=None,
        help="plant log (CSV or Parquet, its .map.toml next to it); default: the shipped "
        "synthetic log with known truth (site-log-synthetic)",
    )
    s.add_argument("--map", default=None, help="the log's column map (default: LOG.map.toml)")
    s.add_argument("--endpoint", default="opc.tcp://127.0.0.1:4840/plc/")
    s.add_argument("--drive", default="CV-101", help="the drive's name in the node ids")
    s.add_argument(
        "--speed", type=float, default=1.0, help="log seconds per second (a time-lapse above 1)"
    )
    s.add_argument("--start", type=float, default=None, help="first log time played [s]")
    s.add_argument("--end", type=float, default=None, help="last log time played [s]")
    s.add_argument("--loop", action="store_true", help="play the log again and again")
    s.set_defaults(func=cmd_plc_sim)

    h = sub.add_parser(
        "history", parents=[common], help="past starts and the journal from the observer's history"
    )
    h.add_argument("store", help="the observer's config, its SQLite file or a postgresql:// URL")
    h.add_argument("--drive", default=None, help="one drive only")
    h.add_argument(
        "--csv", metavar="FILE", default=None, help="write the starts as CSV ('-': stdout)"
    )
    h.add_argument("--figure", metavar="PNG", default=None, help="heat and peak per start")
    h.add_argument("--journal", action="store_true", help="the latest link and alarm events")
    h.add_argument(
        "--drop-checkpoint",
        metavar="DRIVE",
        default=None,
        help="delete a drive's checkpoint (it then starts afresh at the next start)",
    )
    h.set_defaults(func=cmd_history)


def _logging(level: str) -> None:
    import logging

    logging.basicConfig(
        level=level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )


def run_until_stopped(main) -> None:
    """Run coroutine function ``main(stop)`` until it returns or SIGINT/SIGTERM set
    ``stop`` (then it finishes cleanly: history written, checkpoints saved)."""
    import asyncio
    import signal

    async def runner():
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await main(stop)

    asyncio.run(runner())


def cmd_observe(args) -> int:
    from ..observe.config import load_config
    from ..observe.service import Observer

    cfg = load_config(args.config)
    if args.check:
        print(f"{args.config}: {len(cfg.drives)} drive(s), history {cfg.history}: ok")
        return 0
    _logging(args.log_level)
    observer = Observer(cfg, exit_when_done=args.exit_when_done)
    observer.setup()
    run_until_stopped(observer.run)
    return 0


def cmd_plc_sim(args) -> int:
    from importlib import resources

    from ..errors import CstError
    from ..io.logs import read_log
    from ..observe.plcsim import PLC_UNITS, PlcSim

    path = args.log or str(resources.files("cstsim") / "data" / "logs" / "site-log-synthetic.csv")
    if args.speed <= 0:
        raise CstError(f"--speed must be > 0 (got {args.speed:g})")
    log = read_log(path, args.map)
    _logging("info")
    sim = PlcSim(log, args.endpoint, args.drive, speed=args.speed, start=args.start, end=args.end)

    async def main(stop):
        await sim.open()
        print(f"plc-sim: {path} on {args.endpoint}, {len(sim.times)} samples at {args.speed:g} x")
        print("[drive.signals] for cstsim observe:")
        for sig in sim.signals:
            print(f'{sig} = {{ node = "{sim.address(sig)}", unit = "{PLC_UNITS[sig][0]}" }}')
        try:
            while not stop.is_set():
                play = asyncio.create_task(sim.play())
                halt = asyncio.create_task(stop.wait())
                await asyncio.wait([play, halt], return_when=asyncio.FIRST_COMPLETED)
                halt.cancel()
                if not play.done():
                    play.cancel()
                    break
                play.result()
                if not args.loop:
                    break
        finally:
            await sim.close()

    import asyncio

    run_until_stopped(main)
    return 0


COLUMNS = (  # title, unit, width
    ("drive", "", 10),
    ("#", "", 4),
    ("start", "", 20),
    ("duration", "[s]", 9),
    ("heat", "[MJ]", 9),
    ("heat (P_in)", "[MJ]", 11),
    ("peak", "[degC]", 8),
)


def _cells(r) -> list[str]:
    def missing(x) -> bool:
        return x is None or x != x  # NaN

    when = (
        datetime.fromtimestamp(r.start).isoformat(sep=" ", timespec="seconds")
        if r.start > 1e8
        else f"{r.start:.1f} s"
    )
    return [
        str(r.drive),
        str(r.start_no),
        when,
        "under way" if missing(r.duration) else f"{r.duration:.1f}",
        f"{r.heat_model / 1e6:.3f}",
        "-" if missing(r.heat_static) else f"{r.heat_static / 1e6:.3f}",
        f"{r.peak_disc_temperature:.1f}",
    ]


def _starts_text(df) -> str:
    if df.empty:
        return "no starts in the history"
    rows = [[c[0] for c in COLUMNS], [c[1] for c in COLUMNS]]
    rows += [_cells(r) for r in df.itertuples()]
    return "\n".join(
        " ".join(
            cell.ljust(w) if k == 0 else cell.rjust(w)
            for k, (cell, (_, _, w)) in enumerate(zip(row, COLUMNS, strict=True))
        )
        for row in rows
    )


def _figure(df, path: str) -> None:
    from ..model.figures import plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, constrained_layout=True)
    for drive, part in df.groupby("drive"):
        a1.plot(part["start_no"], part["heat_model"] / 1e6, "o-", label=str(drive))
        a2.plot(part["start_no"], part["peak_disc_temperature"], "o-", label=str(drive))
    a1.set_ylabel("clutch heat [MJ]")
    a2.set_ylabel("peak disc temperature [°C]")
    a2.set_xlabel("start [-]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("cstsim observer: heat and peak per start", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_history(args) -> int:
    import sys

    from ..observe.history import drop_checkpoint, journal_frame, open_history, starts_frame

    h = open_history(args.store)
    try:
        if args.drop_checkpoint:
            gone = drop_checkpoint(h, args.drop_checkpoint)
            print(f"checkpoint of {args.drop_checkpoint}: {'deleted' if gone else 'none found'}")
            return 0
        if args.journal:
            print(journal_frame(h, args.drive).to_string(index=False))
            return 0
        df = starts_frame(h, args.drive)
        if args.csv:
            df.to_csv(sys.stdout if args.csv == "-" else args.csv, index=False, float_format="%.9g")
        if args.figure:
            _figure(df, args.figure)
        if not args.csv or args.csv != "-":
            print(_starts_text(df))
    finally:
        h.close()
    return 0
