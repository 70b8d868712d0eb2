"""``python -m antnav.viewer``: watch a run in the browser, record it to MCAP, or replay it.

    python -m antnav.viewer --connect tcp/127.0.0.1:7447            # live page of a running world
    python -m antnav.viewer --connect tcp/127.0.0.1:7447 --record run.mcap [--no-serve]
    python -m antnav.viewer --replay run.mcap --speed 5             # the same page, from a file
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
import threading
from pathlib import Path

from antnav.base.console import Parser, add_log_level, run_main, zid
from antnav.base.protocol import PREFIX, Keys
from antnav.base.security import OPERATOR, SecurityError, load_credentials
from antnav.base.transport import exit_with_parent

from .config import ViewerConfig
from .live import LiveSource
from .model import ViewModel
from .recorder import Recorder
from .replay import RecordingError, ReplaySource, recorded_root
from .web import close, make_app, serve

log = logging.getLogger("viewer")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.viewer", description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--connect", default=None, metavar="ENDPOINT",
                     help="Zenoh endpoint of the world (default tcp/127.0.0.1:7447)")
    src.add_argument("--replay", type=Path, default=None, metavar="FILE.mcap",
                     help="play a recording back instead")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed (default 1)")
    p.add_argument("--start-paused", action="store_true",
                   help="replay: open paused on the first instant; the page's Resume plays it "
                        "(default: play once a page opens)")
    p.add_argument("--record", type=Path, default=None, metavar="FILE.mcap",
                   help="record every message of the run to this MCAP file")
    p.add_argument("--port", type=int, default=8765,
                   help="port of the page on 127.0.0.1 (default 8765; 0: a free one)")
    p.add_argument("--no-serve", action="store_true", help="record only: no page")
    p.add_argument("--zid", type=zid, default=None, metavar="ZID",
                   help="this session's zenoh id; a world started with --recorder-zid ZID "
                        "then waits for this recorder's link when it is full, so the "
                        "recording misses nothing on a busy machine (launch.py --record "
                        "gives both; docs/RELIABILITY.md)")
    p.add_argument("--exit-on-finish", action="store_true",
                   help="exit once the run has finished (the launcher's viewer does)")
    p.add_argument("--namespace", default="", help="the run's namespace, if any")
    p.add_argument("--credentials", type=Path, default=None, metavar="FILE",
                   help="operator credentials for a secured world (OUT/security/operator.json "
                        "of launch.py --secure; docs/SECURITY.md)")
    add_log_level(p, "INFO")
    args = p.parse_args(argv)
    if args.start_paused and args.replay is None:
        p.error("--start-paused is for --replay")
    if args.replay is not None and (args.record or args.no_serve):
        p.error("--replay plays a recording in the page; it takes neither --record "
                "nor --no-serve")
    if not 0 < args.speed <= 1000:
        p.error("--speed must lie in (0, 1000]")
    if not 0 <= args.port <= 65535:
        p.error("--port must lie in 0..65535")
    if args.no_serve and args.record is None:
        p.error("--no-serve without --record would do nothing")
    if args.record is not None and args.record.suffix != ".mcap":
        p.error(f"--record {args.record}: the file name must end in .mcap")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s viewer %(levelname)s %(message)s")
    config = ViewerConfig()
    lock = threading.Lock()
    source: ReplaySource | LiveSource
    if args.replay is not None:
        try:
            root = recorded_root(args.replay)
            keys = Keys(root[len(PREFIX) + 1:] if root.startswith(PREFIX + "/") else "")
            model = ViewModel(keys, config, mode="replay", source=str(args.replay))
            source = ReplaySource(args.replay, model, lock, keys, speed=args.speed,
                                  start_paused=args.start_paused)
        except (RecordingError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    else:
        try:
            keys = Keys(args.namespace)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        endpoint = args.connect or "tcp/127.0.0.1:7447"
        try:
            settings = (load_credentials(args.credentials, OPERATOR).zenoh_settings()
                        if args.credentials else {})
        except SecurityError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if args.zid:
            settings["id"] = args.zid
        model = ViewModel(keys, config, mode="live", source=endpoint)
        try:
            recorder = Recorder(args.record, keys) if args.record else None
        except OSError as exc:
            print(f"error: cannot write {args.record}: {exc.strerror}", file=sys.stderr)
            return 2
        source = LiveSource(endpoint, model, lock, keys, config, recorder,
                            exit_on_finish=args.exit_on_finish, settings=settings)
    return asyncio.run(_run(args, model, lock, source, config))


async def _run(args: argparse.Namespace, model: ViewModel, lock: threading.Lock, source,
               config: ViewerConfig) -> int:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    exit_with_parent(lambda: loop.call_soon_threadsafe(stop.set))
    runner = None
    if not args.no_serve:
        try:
            runner, url = await serve(make_app(model, lock, source, config), args.port)
        except OSError as exc:
            print(f"error: cannot serve the page on 127.0.0.1:{args.port}: {exc.strerror}",
                  file=sys.stderr)
            return 2
        when = "paused" if args.start_paused else "once the page opens"
        what = f"replaying {args.replay} {when}" if args.replay else f"world {model.source}"
        print(f"viewer: {url} ({what})", flush=True)
    source.start()
    live_done = getattr(source, "exit_on_finish", False) or args.no_serve
    while not stop.is_set():
        if live_done and source.done.is_set():
            break
        try:
            await asyncio.wait_for(stop.wait(), timeout=0.2)
        except TimeoutError:
            pass
    source.stop()
    await asyncio.to_thread(source.done.wait, 10.0)
    if runner is not None:
        await close(runner)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "viewer"))
