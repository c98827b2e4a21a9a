"""``uavsense view`` and the ``--view`` option of ``sim``, ``fly`` and ``replay``: their
command line, and what they print.

``missions.cli`` registers the subcommand with :func:`add_parser` and the options with
:func:`add_view_arguments`; the work is :mod:`missions.view.live` (serving) and
:mod:`missions.view.animate` (``--export``).
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from missions.config import MissionError
from missions.signals import StopSignals
from missions.view.options import DEFAULT_PORT, ViewOptions

if TYPE_CHECKING:
    from missions.view.live import ViewProcess

__all__ = ["add_parser", "add_view_arguments", "linger", "live_view", "view", "view_options"]

_DESCRIPTION = """\
Serve a run folder's page on this computer: every UAV's belief map beside the ground
truth, the footprints and tracks over them, the metric curves, and a step slider with
play / pause. Open the printed address in a browser (through an SSH tunnel from
another computer: ssh -L 8765:127.0.0.1:8765 HOST). With --export, write the same
view as an animation instead (.gif or .mp4). "uavsense sim|fly|replay --view" serves
the page while the run goes. Ctrl-C stops."""


def add_view_arguments(p: argparse.ArgumentParser, *, live: bool) -> None:
    """``--host``, ``--port``, ``--allow-remote`` (and ``--view`` for a live run)."""
    g = p.add_argument_group("web view")
    if live:
        g.add_argument(
            "--view",
            action="store_true",
            help="serve the live page of the run (and after it, until Ctrl-C)",
        )
    g.add_argument("--host", default="127.0.0.1", help="where to serve (loopback: 127.0.0.1)")
    g.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"port ({DEFAULT_PORT}; 0: a free one)"
    )
    g.add_argument(
        "--allow-remote",
        action="store_true",
        help="serve on a --host other computers can reach (the page has no login)",
    )


def view_options(args: argparse.Namespace) -> ViewOptions | None:
    """The view's options of a command line (None without ``--view``); checks the
    host before anything runs."""
    if not getattr(args, "view", True):
        return None
    options = ViewOptions(host=args.host, port=args.port, allow_remote=args.allow_remote)
    options.check()
    return options


def _say(url: str) -> None:
    print(f"view: {url}  (open it in a browser)", flush=True)


def _linger(server: ViewProcess, stop: StopSignals) -> None:
    """Serve the finished run until Ctrl-C or SIGTERM."""
    print(f"run done; the view stays at {server.url} until Ctrl-C", flush=True)
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass


def linger(run_dir: Path, options: ViewOptions, stop: StopSignals) -> None:
    """After a flight (whose loop served the live view): serve its finished run folder
    on the same address until Ctrl-C or SIGTERM."""
    from missions.view.live import ViewProcess

    server = ViewProcess(options)
    try:
        server.start(run_dir)
        _linger(server, stop)
    finally:
        server.stop()


@contextmanager
def live_view(
    options: ViewOptions | None, stop: StopSignals
) -> Iterator[Callable[[Path], None] | None]:
    """Around a ``sim`` or ``replay`` run: yields the callback that starts the view
    once the run folder exists (None without ``--view``); after a run that ended
    normally, serves on until Ctrl-C."""
    if options is None:
        yield None
        return
    from missions.view.live import ViewProcess

    server = ViewProcess(options)

    def start(run_dir: Path) -> None:
        _say(server.start(run_dir))

    try:
        yield start
        if server.url and not stop.requested:
            _linger(server, stop)
    finally:
        server.stop()


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``view`` with the ``uavsense`` subcommands."""
    p = sub.add_parser(
        "view",
        help="watch a run folder in a browser, or export it as an animation",
        description=_DESCRIPTION,
    )
    p.add_argument("run", metavar="RUN_DIR", help="a run folder of uavsense sim, fly or replay")
    add_view_arguments(p, live=False)
    anim = p.add_argument_group("animation")
    anim.add_argument(
        "--export", metavar="FILE", help="write the view as FILE.gif or FILE.mp4, then exit"
    )
    anim.add_argument("--fps", type=float, default=10.0, help="frames per second (10)")
    anim.add_argument("--every", type=int, default=1, help="one frame every N steps (1)")
    # For ViewProcess: stop when the mission that started us is gone (our stdin ends).
    p.add_argument("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=view, stops_at_safe_points=True)


def _until_stopped(stop: StopSignals, *, or_stdin_ends: bool) -> None:
    """Wait for Ctrl-C or SIGTERM (or, with ``or_stdin_ends``, the end of stdin: the
    parent that holds our stdin exited, even killed)."""
    if not or_stdin_ends:
        stop.wait()
        return
    ended = threading.Event()

    def read_to_end() -> None:
        sys.stdin.buffer.read()
        ended.set()

    threading.Thread(target=read_to_end, name="parent-watch", daemon=True).start()
    while not stop.wait(0.2) and not ended.is_set():
        pass


def _export(args: argparse.Namespace, run_dir: Path) -> int:
    from missions.progress import StepProgress
    from missions.view.animate import export_animation

    if args.fps <= 0 or args.every < 1:
        raise MissionError(f"--fps {args.fps:g} --every {args.every}: give fps > 0 and every >= 1")
    bar = StepProgress(f"{run_dir.name} → {Path(args.export).name}", unit="frame")
    try:
        info = export_animation(
            run_dir, Path(args.export), fps=args.fps, every=args.every, progress=bar
        )
    finally:
        bar.close()
    print(
        f"{info.path}: {info.frames} frames, {info.width_px}x{info.height_px} px, {info.fps:g} fps"
    )
    return 0


def view(args: argparse.Namespace, stop: StopSignals) -> int:
    """``uavsense view RUN_DIR``: serve the page until Ctrl-C, or ``--export``."""
    run_dir = Path(args.run)
    if not run_dir.is_dir():
        raise MissionError(f"{run_dir}: no such folder (give a run folder of sim, fly or replay)")
    if args.export:
        return _export(args, run_dir)
    options = ViewOptions(host=args.host, port=args.port, allow_remote=args.allow_remote)
    options.check()
    from missions.view.live import ViewThread

    thread = ViewThread(options)
    try:
        _say(thread.start(run_dir))
        print("Ctrl-C stops", file=sys.stderr, flush=True)
        try:
            _until_stopped(stop, or_stdin_ends=args.exit_with_parent)
        except KeyboardInterrupt:
            pass
    finally:
        thread.stop()
    return 0
