"""Where the view's server runs: in ``fly``'s asyncio loop, in a process of its own
beside ``sim`` and ``replay``, or in a thread (``uavsense view``).

``fly`` awaits its vehicles in an asyncio loop, so the server joins that loop
(:func:`serving`). ``sim`` and ``replay`` compute without awaiting anything, and a
thread beside them would take the GIL from the decision loop (+10 % on a 4-UAV
mission with a page following it): their server is ``uavsense view`` in a process of
its own (:class:`ViewProcess`), which needs nothing of theirs but the run folder.
``uavsense view`` itself serves from a thread (:class:`ViewThread`), while its main
thread waits for Ctrl-C.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import re
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import AsyncIterator
from pathlib import Path
from typing import IO

from missions.config import MissionError
from missions.view.options import ViewOptions
from missions.view.server import VehicleSource, ViewServer

__all__ = ["ViewProcess", "ViewThread", "make_server", "serving"]


def make_server(
    run_dir: Path, options: ViewOptions, *, vehicles: VehicleSource | None = None
) -> ViewServer:
    """A :class:`ViewServer` of ``run_dir`` where ``options`` say."""
    return ViewServer(
        run_dir,
        host=options.host,
        port=options.port,
        allow_remote=options.allow_remote,
        vehicles=vehicles,
    )


@contextlib.asynccontextmanager
async def serving(
    run_dir: Path, options: ViewOptions, *, vehicles: VehicleSource | None = None
) -> AsyncIterator[str]:
    """Serve ``run_dir`` live from the running loop; yields the page's URL."""
    server = make_server(run_dir, options, vehicles=vehicles)
    url = await server.start()
    try:
        yield url
    finally:
        await server.stop()


class ViewThread:
    """The view's server in a thread and an asyncio loop of its own.

    Parameters
    ----------
    options : ViewOptions
    """

    def __init__(self, options: ViewOptions) -> None:
        self.options = options
        self.url = ""
        self._loop = asyncio.new_event_loop()
        self._server: ViewServer | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, name="view", daemon=True)

    def start(self, run_dir: Path) -> str:
        """Serve ``run_dir``; returns the page's URL once listening.

        Raises
        ------
        MissionError
            The folder is no run folder, or the port or host cannot be had.
        """
        self._thread.start()
        try:
            self._server = make_server(run_dir, self.options)
            started = asyncio.run_coroutine_threadsafe(self._server.start(), self._loop)
            self.url = started.result()
        except BaseException:
            self._stop_loop()
            raise
        return self.url

    def stop(self) -> None:
        """Close the pages' sockets and stop serving."""
        if self._server is not None and self._thread.is_alive():
            stopping = asyncio.run_coroutine_threadsafe(self._server.stop(), self._loop)
            with contextlib.suppress(concurrent.futures.TimeoutError):
                stopping.result(timeout=5.0)
        self._stop_loop()

    def _stop_loop(self) -> None:
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)
        if not self._loop.is_running():
            self._loop.close()


class ViewProcess:
    """The view's server in a process of its own: ``uavsense view RUN_DIR``.

    Parameters
    ----------
    options : ViewOptions
    """

    def __init__(self, options: ViewOptions) -> None:
        self.options = options
        self.url = ""
        self._process: subprocess.Popen[str] | None = None
        self._errors: IO[str] | None = None

    def start(self, run_dir: Path) -> str:
        """Serve ``run_dir``; returns the page's URL once listening.

        Raises
        ------
        MissionError
            What the server said when it could not start (the port is taken).
        """
        o = self.options
        cmd = [sys.executable, "-m", "missions.cli", "view", str(run_dir)]
        cmd += ["--host", o.host, "--port", str(o.port)]
        cmd += ["--allow-remote"] if o.allow_remote else []
        # Its stdin is ours: when we end, even killed, it ends too (--exit-with-parent).
        # What it says after its address goes to a file nobody has to read: a pipe
        # left unread would stop it once full.
        self._errors = tempfile.TemporaryFile("w+", encoding="utf-8")
        process = subprocess.Popen(
            [*cmd, "--exit-with-parent"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._errors,
            text=True,
        )
        self._process = process
        assert process.stdout is not None
        found = re.match(r"view: (\S+)", process.stdout.readline())
        if found is None:
            process.communicate(timeout=30)
            self._errors.seek(0)
            lines = [line for line in self._errors.read().splitlines() if line.strip()]
            self._errors.close()
            reason = lines[-1].removeprefix("uavsense: error: ") if lines else "it exited"
            raise MissionError(f"the view's server did not start: {reason}")
        self.url = found.group(1)
        return self.url

    def stop(self) -> None:
        """Stop serving (as Ctrl-C would)."""
        process = self._process
        if self._errors is not None:
            self._errors.close()
        if process is None or process.poll() is not None:
            return
        process.send_signal(signal.SIGTERM)
        try:
            process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()
