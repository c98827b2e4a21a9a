"""Where the web view is served, and which addresses it refuses (no aiohttp here: the
command line reads these at start-up)."""

from __future__ import annotations

import importlib.util
import ipaddress
import socket
from dataclasses import dataclass

from missions.config import MissionError

__all__ = ["DEFAULT_PORT", "ViewOptions", "check_host", "require_server"]

DEFAULT_PORT = 8765


def require_server() -> None:
    """Raise :class:`MissionError` when the web server's library is not installed."""
    if importlib.util.find_spec("aiohttp") is None:
        raise MissionError(
            "the web view needs aiohttp, which is not installed: pip install 'uavsense[view]'"
        )


def check_host(host: str, *, allow_remote: bool) -> None:
    """Refuse an address other computers can reach, unless ``allow_remote``.

    Raises
    ------
    MissionError
        For a non-loopback ``host`` without ``allow_remote``.
    """
    if host == "localhost":
        return
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback and not allow_remote:
        raise MissionError(
            f"--host {host}: not a loopback address; the view has no login, so anyone who "
            "can reach the port sees the mission. Add --allow-remote to serve it anyway, "
            "or use an SSH tunnel (ssh -L PORT:127.0.0.1:PORT)"
        )


@dataclass(frozen=True)
class ViewOptions:
    """Where to serve the view (``--view``, ``--host``, ``--port``, ``--allow-remote``).

    Attributes
    ----------
    host : str
        Loopback by default: the view has no login.
    port : int
        0 picks a free one.
    allow_remote : bool
        Serve on a non-loopback ``host`` too.
    """

    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    allow_remote: bool = False

    def check(self) -> None:
        """Raise :class:`~missions.config.MissionError` for a host not allowed, a port
        taken, or without the web server's library: before a run writes anything."""
        check_host(self.host, allow_remote=self.allow_remote)
        require_server()
        if self.port:
            _check_port(self.host, self.port)


def _check_port(host: str, port: int) -> None:
    """Refuse a port someone listens on now (the server binds it again later: a
    clear error before the run beats one after its folder exists)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise MissionError(
                f"--port {port}: cannot listen on {host} ({exc.strerror}); choose another "
                "port, or --port 0 for a free one"
            ) from None
