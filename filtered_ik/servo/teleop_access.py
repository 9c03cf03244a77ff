"""Who may connect to the teleoperation page: loopback by default, a URL token, Host/Origin checks.

viser (the page's library) has no access control of its own: its websocket accepts any
client, whatever its ``Host`` or ``Origin`` header, and any client's GUI events move the arm.
A web page the user visits could open ``ws://127.0.0.1:PORT`` (browsers let pages open
websockets to any origin) and a DNS-rebinding page could read the scene. So the teleop page

- binds 127.0.0.1 unless another host is explicitly allowed (:func:`check_bind_host`);
- uses a random port by default;
- puts a random token (``secrets.token_urlsafe``) in the websocket URL the page connects to
  (``/?websocket=ws://HOST:PORT/TOKEN``): a connection whose path is not ``/TOKEN``, whose
  ``Host`` is not a loopback name (on a loopback bind), or whose ``Origin`` is not the page's
  own is closed before the server sends or accepts a single message (:func:`refusal`);
- accepts control events only from connections that passed the check.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..errors import InvalidParameterError

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")

#: websocket close code for a refused connection (RFC 6455 §7.4.1: policy violation).
POLICY_VIOLATION = 1008


def is_loopback(host: str) -> bool:
    """``host`` (a name or address, no port) is this machine's loopback interface."""
    if host.strip("[]") in ("localhost", *LOOPBACK_NAMES):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bind_host(host: str, allow_remote: bool) -> str:
    """``host`` if the page may bind it: a loopback address always, any other address only
    with ``allow_remote`` (the CLI's ``--allow-remote``), else :class:`InvalidParameterError`."""
    if not isinstance(host, str) or not host:
        raise InvalidParameterError(f"host must be an address such as 127.0.0.1, got {host!r}")
    if is_loopback(host) or allow_remote:
        return host
    raise InvalidParameterError(
        f"refusing to serve the teleoperation page on '{host}': anyone who can reach it could move "
        "the arm. Use --host 127.0.0.1 (the default; forward it with `ssh -L` to reach it from another "
        "machine), or pass --allow-remote to expose it on purpose (the URL token still applies)"
    )


def _host_name(host_header: str) -> str:
    """The name part of a ``Host`` header value (``[::1]:8080`` → ``::1``)."""
    h = host_header.strip()
    if h.startswith("["):
        return h[1 : h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


@dataclass(frozen=True)
class AccessPolicy:
    """The rule every websocket connection to the page must pass.

    Attributes:
        port: The port the page is served on.
        loopback_only: Require a loopback ``Host`` header (on a loopback bind; defeats DNS
            rebinding, where a foreign name resolves to 127.0.0.1).
        token: The secret path the page's websocket URL carries (``/TOKEN``).
    """

    port: int
    loopback_only: bool = True
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24), repr=False)

    def page_url(self, host: str) -> str:
        """The URL to open: the viser client, told to connect to the tokened websocket path."""
        h = f"[{host}]" if ":" in host else host
        return f"http://{h}:{self.port}/?websocket=ws://{h}:{self.port}/{self.token}"

    def refusal(self, path: str, headers: Mapping[str, str]) -> str | None:
        """Why a websocket handshake with request ``path`` and ``headers`` is refused, or
        ``None`` if it may connect. Checks the token (constant-time), the ``Host`` header and
        the ``Origin`` header (browsers always send one; it must be the page's own)."""
        got = path.partition("?")[0].strip("/")
        if not hmac.compare_digest(got.encode(), self.token.encode()):
            return "wrong or missing token in the websocket path"
        host = headers.get("Host") or headers.get("host") or ""
        if not host:
            return "no Host header"
        if self.loopback_only and not is_loopback(_host_name(host)):
            return f"Host '{host}' is not a loopback name (DNS rebinding?)"
        origin = headers.get("Origin") or headers.get("origin")
        if origin is not None and origin not in (f"http://{host}", f"https://{host}"):
            return f"Origin '{origin}' is not the page's own (http://{host})"
        return None
