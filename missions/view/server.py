"""The web view's server: one run folder's page, its data, and live updates (aiohttp).

:class:`ViewServer` serves, on loopback unless asked otherwise:

- ``/`` and ``/static/…``: the page (plain JavaScript shipped in the package; nothing
  from the network);
- ``/api/meta``: the mission (name, UAVs, cells, field size, FoV), the colour table;
- ``/api/steps?from=K``: every whole step's numbers from step K on;
- ``/api/maps/K``: the recorded maps of step K — the ground truth then each UAV's
  belief, one byte a cell (``application/octet-stream``);
- ``/ws``: a WebSocket that tells the page when new steps are written
  (``{"type": "steps", …}``) and, in ``fly``, each vehicle's state
  (``{"type": "vehicles", …}``), at most 5 and :data:`PUSH_HZ` times a second.

The server only reads the run folder, which the mission writes anyway: the decision
loop never waits for a page. It runs in ``fly``'s asyncio loop, or in a process of
its own beside ``sim`` and ``replay`` (:mod:`missions.view.live`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import weakref
from collections.abc import Awaitable, Callable
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

from aiohttp import WSMsgType, web

from missions.config import MissionError
from missions.view import palette
from missions.view.options import check_host
from missions.view.run_data import RunData

__all__ = ["PUSH_HZ", "VehicleSource", "ViewServer"]

PUSH_HZ = 10.0  # vehicle states pushed per second, at most (the telemetry's rate)
_STEPS_EVERY = 2  # pushes: new steps are looked for at half that rate
_STATIC = ("index.html", "view.js", "view.css")
_CONTENT_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]
T = TypeVar("T")
VehicleSource = Callable[[], list[dict[str, Any]]]
"""Each vehicle's state now (``fly``): a list of JSON-ready dicts, one per UAV."""

log = logging.getLogger(__name__)


def _static(name: str) -> bytes:
    return resources.files("missions.view").joinpath("static", name).read_bytes()


class ViewServer:
    """Serves one run folder's page.

    Parameters
    ----------
    run_dir : Path
        A run folder (finished, or being written by a running mission).
    host : str
        Where to listen (loopback by default; see :func:`check_host`).
    port : int
        0 picks a free port (:attr:`url` says which).
    allow_remote : bool
        Allow a non-loopback ``host``.
    vehicles : VehicleSource, optional
        The vehicles' state, pushed to the page (``fly``).

    Raises
    ------
    MissionError
        ``run_dir`` is no run folder, or ``host`` is not loopback (without
        ``allow_remote``).
    """

    def __init__(
        self,
        run_dir: Path,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        allow_remote: bool = False,
        vehicles: VehicleSource | None = None,
    ) -> None:
        check_host(host, allow_remote=allow_remote)
        self.allow_remote = allow_remote
        self.data = RunData(run_dir)
        self.host, self.port = host, port
        self._vehicles = vehicles
        self._sockets: weakref.WeakSet[web.WebSocketResponse] = weakref.WeakSet()
        self._runner: web.AppRunner | None = None
        self._pusher: asyncio.Task[None] | None = None
        # Reading the run folder and rebuilding a step's maps run off the loop (in
        # fly, the loop flies the vehicles); one at a time, on one file handle.
        self._reading = asyncio.Lock()
        self._hosts: set[str] = set()
        self.url = ""

    def _app(self) -> web.Application:
        app = web.Application(middlewares=[self._same_host])
        app.router.add_get("/", self._page)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/api/meta", self._meta)
        app.router.add_get("/api/steps", self._steps)
        app.router.add_get("/api/maps/{step}", self._maps)
        app.router.add_get("/ws", self._ws)
        return app

    async def start(self) -> str:
        """Listen; returns the page's URL.

        Raises
        ------
        MissionError
            The port cannot be had (in use, or not allowed).
        """
        self._runner = web.AppRunner(self._app(), access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        try:
            await site.start()
        except OSError as exc:
            await self._runner.cleanup()
            self.data.close()
            raise MissionError(
                f"--port {self.port}: cannot listen on {self.host} ({exc.strerror}); "
                "choose another port, or --port 0 for a free one"
            ) from None
        server = site._server
        sockets = getattr(server, "sockets", None) or []
        port = sockets[0].getsockname()[1] if sockets else self.port
        shown = f"[{self.host}]" if ":" in self.host else self.host
        self.url = f"http://{shown}:{port}/"
        if not self.allow_remote:
            names = {shown, "localhost", "127.0.0.1", "[::1]"}
            self._hosts = {f"{n}:{port}" for n in names}
        self._pusher = asyncio.create_task(self._push())
        return self.url

    async def stop(self) -> None:
        """Tell every page the run is over, close their sockets and stop listening."""
        if self._pusher is not None:
            self._pusher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pusher
        await self._poll()
        for ws in list(self._sockets):
            with contextlib.suppress(Exception):
                await ws.send_json(self._progress())
                await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()
        self.data.close()

    # ---- updates ---------------------------------------------------------------------

    async def _off_loop(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in a worker thread, one at a time; a cancelled caller still
        waits for the thread (two must never read the files at once)."""
        async with self._reading:
            work = asyncio.ensure_future(asyncio.to_thread(fn, *args))
            try:
                return await asyncio.shield(work)
            except asyncio.CancelledError:
                await asyncio.wait([work])
                raise

    async def _poll(self) -> None:
        try:
            await self._off_loop(self.data.poll)
        except (OSError, ValueError) as exc:  # a half-written file: next time
            log.debug("view: reading the run folder failed: %s", exc)

    def _progress(self) -> dict[str, Any]:
        return {
            "type": "steps",
            "steps_done": self.data.steps_done,
            "complete": self.data.complete,
        }

    async def _push(self) -> None:
        """Poll the run folder and the vehicles, and tell the pages what changed; a
        tick that fails is logged, and the next one tries again."""
        sent: list[tuple[int, bool] | None] = [None]
        tick = 0
        while True:
            await asyncio.sleep(1.0 / PUSH_HZ)
            tick += 1
            try:
                await self._tick(tick, sent)
            except Exception:
                log.exception("view: an update failed")

    async def _tick(self, tick: int, sent: list[tuple[int, bool] | None]) -> None:
        messages = []
        if tick % _STEPS_EVERY == 0:
            await self._poll()
            now = (self.data.steps_done, self.data.complete)
            if now != sent[0]:
                messages.append(self._progress())
                sent[0] = now
        if self._vehicles is not None:
            messages.append({"type": "vehicles", "vehicles": self._vehicles()})
        for ws in list(self._sockets):
            for message in messages:
                await self._send(ws, message)

    async def _send(self, ws: web.WebSocketResponse, message: dict[str, Any]) -> None:
        if ws.closed:
            self._sockets.discard(ws)
            return
        try:
            await ws.send_str(json.dumps(message, allow_nan=False))
        except (ConnectionError, RuntimeError):  # the page went away mid-send
            self._sockets.discard(ws)

    # ---- handlers --------------------------------------------------------------------

    @web.middleware
    async def _same_host(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        """On loopback, answer only requests addressed to it, and WebSockets opened by
        our page: another site open in the browser (or one that rebinds its name to
        127.0.0.1) must not read the mission."""
        if self._hosts:
            origin = request.headers.get("Origin")
            if request.host not in self._hosts or (
                origin is not None and origin.split("//", 1)[-1] not in self._hosts
            ):
                raise web.HTTPForbidden(text="the view answers its own page only")
        return await handler(request)

    async def _page(self, request: web.Request) -> web.Response:
        return web.Response(body=_static("index.html"), content_type="text/html")

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in _STATIC:
            raise web.HTTPNotFound()
        kind = _CONTENT_TYPES[Path(name).suffix]
        return web.Response(body=_static(name), content_type=kind)

    async def _meta(self, request: web.Request) -> web.Response:
        f = self.data.facts
        history = self.data.history
        shape = history.shape if history is not None else (f.cells, f.cells)
        return web.json_response(
            {
                "name": f.name,
                "tool": f.tool,
                "uavs": f.uavs,
                "rows": shape[0],
                "cols": shape[1],
                "size_m": f.size_m,
                "fov_deg": f.fov_deg,
                "steps_planned": f.steps_planned,
                "live": not self.data.complete,
                "run": self.data.run_id,
                "vehicles": self._vehicles is not None,
                "recorded": history is not None,
                "colormap": palette.COLORMAP,
                "lut": palette.lut().tolist(),
                "uav_colours": [list(c) for c in palette.UAV_COLOURS],
                **self._progress(),
            }
        )

    async def _steps(self, request: web.Request) -> web.Response:
        try:
            first = max(int(request.query.get("from", "0")), 0)
        except ValueError:
            raise web.HTTPBadRequest(text="from: give a step number") from None
        body = {**self._progress(), "from": first, "steps": self.data.steps[first:]}
        return web.Response(text=json.dumps(body, allow_nan=False), content_type="application/json")

    async def _maps(self, request: web.Request) -> web.Response:
        history = self.data.history
        try:
            step = int(request.match_info["step"])
        except ValueError:
            raise web.HTTPBadRequest(text="step: give a step number") from None
        if history is None or not 0 <= step <= min(self.data.steps_done, history.steps_done):
            raise web.HTTPNotFound(text=f"step {step} is not recorded (yet)")
        maps = await self._off_loop(history.beliefs_at, step)
        body = history.truth.tobytes() + maps.tobytes()
        return web.Response(
            body=body,
            content_type="application/octet-stream",
            headers={"X-Step": str(step), "Cache-Control": "no-store"},
        )

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self._sockets.add(ws)
        await self._send(ws, self._progress())
        async for msg in ws:  # the page sends nothing we need; read until it goes
            if msg.type == WSMsgType.ERROR:
                break
        self._sockets.discard(ws)
        return ws
