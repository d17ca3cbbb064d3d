"""Where a run's Rerun stream goes (kept apart from rerun_log so that runs without Rerun
never import the Rerun SDK, which takes about a second), and the up-front checks that a
viewer can be reached: a failure is one line before the run, never a silent hang after it."""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urlsplit

from puma_contact.settings import SettingsError

CONNECT_TIMEOUT = 3.0  # s: a viewer on a reachable host accepts within milliseconds
# What the gRPC server of --rerun-serve keeps for viewers that join late, in MiB
# (--rerun-serve-memory): beyond it, the oldest data goes first. Rerun's default is 1 GiB,
# which a run fills at about 1 MB per simulated second.
SERVE_MEMORY_MIB = 256

# Live outputs whose closing did not return (see `close_within`): the CLI then exits
# without running the interpreter's exit handlers, once its own files are closed.
STUCK_OUTPUTS: list[str] = []


def close_within(close: Callable[[], object], timeout: float, name: str) -> bool:
    """Run `close` in a daemon thread and wait at most `timeout` s for it; False (and `name`
    noted in STUCK_OUTPUTS) if it is still running. A viewer that stops reading can block a
    server's or stream's closing forever, and the run must still end."""
    closing = threading.Thread(target=close, daemon=True, name=f"puma-contact-close-{name}")
    closing.start()
    closing.join(timeout)
    if closing.is_alive():
        STUCK_OUTPUTS.append(name)
        return False
    return True


@dataclass(frozen=True)
class RerunTargets:
    """Where a run's live and saved streams go besides its MCAP file: Rerun (any combination,
    or none) and a live Foxglove WebSocket server."""

    save: str | None = None
    connect: str | None = None
    serve_port: int | None = None
    spawn: bool = False
    serve_wait: bool = False  # keep serving after the run until Ctrl-C
    serve_memory_mib: int = SERVE_MEMORY_MIB  # kept by the server for late joiners
    foxglove_port: int | None = None
    foxglove_wait: bool = False  # start the run when the first Foxglove client subscribes

    @property
    def any(self) -> bool:
        return bool(self.save or self.connect or self.serve_port is not None or self.spawn)

    @property
    def serve_url(self) -> str | None:
        """The URL a viewer joins to see a served stream."""
        return None if self.serve_port is None else f"rerun+http://127.0.0.1:{self.serve_port}/proxy"


def require_display(option: str) -> None:
    """A viewer window needs a display; without one the viewer dies and the stream hangs."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise SettingsError(
            f"{option}: no display to open a viewer on ($DISPLAY and $WAYLAND_DISPLAY are unset); "
            "save an .rrd instead, or serve the stream and join from a machine with a display"
        )


def require_reachable(option: str, url: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """A TCP connection to the viewer's host:port within `timeout` seconds, or a one-line error."""
    parts = urlsplit(url)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host, port = None, None
    if not host:
        raise SettingsError(f"{option} {url}: expected rerun+http://HOST:PORT/proxy")
    if port is None:
        port = 443 if parts.scheme == "rerun+https" else 9876
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise SettingsError(f"{option} {url}: no viewer at {host}:{port} ({reason} within {timeout:g} s)") from None


def require_free_port(option: str, port: int) -> None:
    """Bind 127.0.0.1:port for a moment, as the server will: a port in use is one line before
    the run (Rerun's server would only log the error and leave the stream unserved)."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds it
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            raise SettingsError(f"{option} {port}: cannot serve on 127.0.0.1:{port} ({exc.strerror})") from None
