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
