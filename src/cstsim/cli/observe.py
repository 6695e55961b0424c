"""``cstsim observe``, ``cstsim plc-sim`` and ``cstsim history``: the online observer,
a simulated CST PLC to observe, and queries of the observer's history."""

from __future__ import annotations

import argparse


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
