"""The ``[web]`` config table: where the face page, control page and event stream are served."""

from __future__ import annotations

import ipaddress
import math
from dataclasses import dataclass

from babi.errors import ConfigError


@dataclass(frozen=True, slots=True)
class WebConfig:
    """``web.<field>`` keys; config.toml documents each one."""

    enabled: bool = True
    host: str = "127.0.0.1"
    """Bind address. Loopback (127.0.0.1, ::1, localhost) needs no token; any other address
    does (``babi web url`` prints the URL with it)."""
    port: int = 8765
    """TCP port; 0 lets the system choose a free one (tests), ``babi status`` shows it."""
    token_file: str = ""
    """Where the access token lives (mode 0600); empty: ``web-token`` in the state dir."""
    allowed_origins: tuple[str, ...] = ()
    """Origins besides the server's own whose pages may open the event stream or post
    requests, e.g. ``"http://192.168.1.20:8080"``."""
    max_clients: int = 16
    """Event-stream connections at once; more are refused with 503."""
    client_queue: int = 256
    """Messages buffered per event-stream client; beyond this its oldest is dropped."""
    send_timeout_s: float = 5.0
    """A client that takes longer than this to take one message is disconnected."""
    body_hz: float = 25.0
    """Body-state frames per second on the event stream while the body moves."""

    def __post_init__(self) -> None:
        if not self.host.strip():
            raise ConfigError("web.host must not be empty (127.0.0.1 for this machine only)")
        if isinstance(self.port, bool) or not 0 <= self.port <= 65535:
            raise ConfigError(f"web.port must be 0..65535 (0: any free port), got {self.port!r}")
        for key in ("max_clients", "client_queue"):
            value = getattr(self, key)
            if isinstance(value, bool) or value < 1:
                raise ConfigError(f"web.{key} must be >= 1, got {value!r}")
        if not math.isfinite(self.send_timeout_s) or self.send_timeout_s <= 0:
            raise ConfigError(f"web.send_timeout_s must be > 0, got {self.send_timeout_s!r}")
        if not math.isfinite(self.body_hz) or not 1 <= self.body_hz <= 100:
            raise ConfigError(f"web.body_hz must be within 1..100, got {self.body_hz!r}")
        for origin in self.allowed_origins:
            if not origin.startswith(("http://", "https://")) or origin.rstrip("/") != origin:
                raise ConfigError(
                    f"web.allowed_origins: {origin!r} must look like http://host:port (scheme, host, "
                    "optional port, no path or trailing slash)"
                )

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)


def is_loopback(host: str) -> bool:
    """True for names and addresses only this machine can reach."""
    name = host.strip().strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False
