"""Where the view's server runs: in ``fly``'s asyncio loop, or in a thread of its own
beside ``sim``, ``replay`` and ``view``.

``fly`` awaits its vehicles in an asyncio loop, so the server joins that loop
(:func:`serving`); ``sim`` and ``replay`` compute without awaiting anything, so the
server gets a thread and a loop of its own (:class:`ViewThread`). Either way it only
reads the run folder the mission writes.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import threading
from collections.abc import AsyncIterator
from pathlib import Path

from missions.view.options import ViewOptions
from missions.view.server import VehicleSource, ViewServer

__all__ = ["ViewThread", "make_server", "serving"]


def make_server(
    run_dir: Path, options: ViewOptions, *, live: bool, vehicles: VehicleSource | None = None
) -> ViewServer:
    """A :class:`ViewServer` of ``run_dir`` where ``options`` say."""
    return ViewServer(
        run_dir,
        host=options.host,
        port=options.port,
        allow_remote=options.allow_remote,
        vehicles=vehicles,
        live=live,
    )


@contextlib.asynccontextmanager
async def serving(
    run_dir: Path, options: ViewOptions, *, vehicles: VehicleSource | None = None
) -> AsyncIterator[str]:
    """Serve ``run_dir`` live from the running loop; yields the page's URL."""
    server = make_server(run_dir, options, live=True, vehicles=vehicles)
    url = await server.start()
    try:
        yield url
    finally:
        server.live = False
        await server.stop()


class ViewThread:
    """The view's server in a thread and an asyncio loop of its own.

    Parameters
    ----------
    options : ViewOptions
    live : bool
        The run folder is being written (the page follows it).
    """

    def __init__(self, options: ViewOptions, *, live: bool = True) -> None:
        self.options = options
        self.live = live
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
        self._server = make_server(run_dir, self.options, live=self.live)
        started = asyncio.run_coroutine_threadsafe(self._server.start(), self._loop)
        try:
            self.url = started.result()
        except BaseException:
            self._stop_loop()
            raise
        return self.url

    def finished(self) -> None:
        """The run has ended: the page stops following it (the server goes on)."""
        if self._server is not None:
            self._server.live = False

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
