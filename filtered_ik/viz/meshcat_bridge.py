"""meshcat's ZMQ/WebSocket server, bound to one address, with a session secret on every channel.

meshcat 0.3.2's own server listens on every network interface and trusts anyone who can reach
it. Run as ``python -m filtered_ik.viz.meshcat_bridge --host 127.0.0.1 --zmq-url URL
[--watch-stdin]`` with the session secret in ``$FILTERED_IK_VIEWER_TOKEN`` (an environment
variable: only the same user can read another process's environment, while its command
line is public); it prints ``zmq_url=`` and ``web_url=`` lines like meshcat's server.

* **Command channel** (ZMQ REP): the parent binds it on an ``ipc://`` socket inside a folder
  only this user can enter (or ``tcp://127.0.0.1`` where there is none), and every message
  must start with the secret as its first frame: ``[token, command, path, data]``; anything
  else is answered ``error: refused`` and ignored.
* **Web server** (HTTP and WebSocket, on ``--host`` only): every request must carry the
  secret as ``?token=`` (the printed URL has it; the page passes it on to its script and its
  WebSocket), a ``Host`` header naming this server (an IP literal or ``localhost`` and this
  port: a DNS-rebinding ``Host: evil.example`` is refused) and, if present, an ``Origin`` of
  the same. Refused requests get 403 and nothing else.
* The overlay the parent sets (``filtered_ik_overlay``) is JSON **data**, rendered here by
  :func:`~filtered_ik.viz.overlay.overlay_html` (escaped JSON, drawn with ``textContent``):
  no command inserts raw HTML into the page.

With ``--watch-stdin`` the server exits as soon as its stdin closes (its parent died).
"""

from __future__ import annotations

import argparse
import contextlib
import hmac
import ipaddress
import json
import os
import sys
import threading
import urllib.parse
from pathlib import Path
from typing import Any

import tornado.web
import zmq
from meshcat.servers.zmqserver import VIEWER_HTML, VIEWER_ROOT, WebSocketHandler, ZMQWebSocketBridge
from zmq.eventloop.zmqstream import ZMQStream

from .overlay import overlay_html

OVERLAY_COMMAND = "filtered_ik_overlay"
TOKEN_ENV = "FILTERED_IK_VIEWER_TOKEN"
#: Largest command message the bridge accepts [bytes] (a scene's meshes travel as triangles).
MAX_MESSAGE_BYTES = 512 * 2**20


def host_allowed(host_header: str, bound: str, port: int) -> bool:
    """Whether a request's ``Host`` (or ``Origin`` netloc) names this server: ``localhost`` or
    an IP literal (the bound address, a loopback address, or any address when bound to every
    interface), with this ``port``. A DNS name (``evil.example``) never does."""
    parsed = urllib.parse.urlsplit("//" + host_header)
    try:
        if parsed.port != port or parsed.hostname is None:
            return False
    except ValueError:
        return False
    name = parsed.hostname.lower()
    if name == "localhost":
        return True
    try:
        addr = ipaddress.ip_address(name)
        bound_addr = ipaddress.ip_address(bound)
    except ValueError:
        return False
    return addr == bound_addr or addr.is_loopback or bound_addr.is_unspecified


class _Guarded:
    """Request check shared by every handler: token, Host and Origin (see the module doc)."""

    bridge: BoundBridge
    request: Any

    def prepare(self) -> None:
        why = self.bridge.refusal(self.request)
        if why:
            raise tornado.web.HTTPError(403, why)


class _PageHandler(_Guarded, tornado.web.RequestHandler):
    def initialize(self, bridge: BoundBridge) -> None:
        self.bridge = bridge

    def get(self) -> None:
        token = urllib.parse.quote(self.bridge.token)
        page = (Path(VIEWER_ROOT) / VIEWER_HTML).read_text(encoding="utf-8")
        page = page.replace('src="main.min.js"', f'src="main.min.js?token={token}"', 1)
        page = page.replace(
            "viewer.connect();", "viewer.connect('ws://' + location.host + '/' + location.search);", 1
        )
        page = page.replace("</body>", self.bridge.overlay + "</body>", 1)
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Referrer-Policy", "no-referrer")  # the token never leaves in a Referer
        self.write(page)


class _StaticNoCache(_Guarded, tornado.web.StaticFileHandler):
    def initialize(  # type: ignore[override]
        self, bridge: BoundBridge, path: str, default_filename: str | None = None
    ) -> None:
        self.bridge = bridge
        super().initialize(path, default_filename)

    def set_extra_headers(self, path: str) -> None:
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")


class _GuardedWebSocket(_Guarded, WebSocketHandler):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        bridge = kwargs["bridge"]
        super().__init__(*args, **kwargs)  # meshcat's handler takes the bridge out of kwargs
        self.bridge = bridge

    def check_origin(self, origin: str) -> bool:
        return self.bridge.refusal(self.request) == ""

    def on_message(self, message: Any) -> None:  # the page has nothing to tell the server
        return


class _BoundApplication(tornado.web.Application):
    """A tornado application that listens on one address whatever ``listen`` is asked."""

    def __init__(self, handlers: list[Any], address: str) -> None:
        super().__init__(handlers)
        self._address = address

    def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
        return super().listen(port, address=self._address, **kwargs)


class BoundBridge(ZMQWebSocketBridge):
    """A meshcat bridge whose HTTP/WebSocket server listens on ``web_host`` only and whose
    every channel requires ``token`` (see the module doc)."""

    def __init__(self, web_host: str, token: str, zmq_url: str | None = None, **kwargs: Any) -> None:
        if len(token) < 16:
            raise ValueError("the viewer token must be a random secret of at least 16 characters")
        self._web_host = web_host
        self.token = token
        self.overlay = ""
        super().__init__(zmq_url=zmq_url, host="127.0.0.1", **kwargs)
        display = f"[{web_host}]" if ":" in web_host else web_host
        self.page_url = f"http://{display}:{self.fileserver_port}/static/"
        self.web_url = f"{self.page_url}?token={urllib.parse.quote(token)}"

    def make_app(self) -> Any:
        return _BoundApplication(
            [
                (r"/static/", _PageHandler, {"bridge": self}),
                (r"/static/index.html", _PageHandler, {"bridge": self}),
                (r"/static/(.*)", _StaticNoCache, {"bridge": self, "path": VIEWER_ROOT}),
                (r"/", _GuardedWebSocket, {"bridge": self}),
            ],
            self._web_host,
        )

    def refusal(self, request: Any) -> str:
        """Why ``request`` (a tornado request) is refused, or ``""`` (see the module doc)."""
        token = (request.query_arguments.get("token") or [b""])[0]
        if not hmac.compare_digest(token, self.token.encode()):
            return "missing or wrong token"
        host = request.headers.get("Host", "")
        if not host_allowed(host, self._web_host, self.fileserver_port):
            return "Host header does not name this server"
        origin = request.headers.get("Origin")
        if origin is not None:
            parts = urllib.parse.urlsplit(origin)
            if parts.scheme not in ("http", "https") or not host_allowed(
                parts.netloc, self._web_host, self.fileserver_port
            ):
                return "cross-origin request"
        return ""

    def setup_zmq(self, url: str) -> Any:
        sock = self.context.socket(zmq.REP)
        sock.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)
        sock.setsockopt(zmq.LINGER, 0)
        sock.bind(url)
        stream = ZMQStream(sock)
        stream.on_recv(self.handle_zmq)
        return sock, stream, url

    def handle_zmq(self, frames: list[Any]) -> None:
        if len(frames) < 2 or not hmac.compare_digest(bytes(frames[0]), self.token.encode()):
            self.zmq_socket.send(b"error: refused")
            return
        frames = frames[1:]
        if bytes(frames[0]) == OVERLAY_COMMAND.encode():
            try:
                data = json.loads(bytes(frames[2]).decode("utf-8")) if len(frames) == 3 else None
                if not isinstance(data, dict):
                    raise ValueError("the overlay is a JSON object")
                self.overlay = overlay_html(data)
            except (ValueError, TypeError, UnicodeDecodeError) as exc:
                self.zmq_socket.send(f"error: bad overlay data ({exc})".encode())
                return
            self.zmq_socket.send(b"ok")
            return
        super().handle_zmq(frames)


def _exit_when_stdin_closes() -> None:
    with contextlib.suppress(OSError):
        while sys.stdin.buffer.read(4096):
            pass
    os._exit(0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--host", default="127.0.0.1", help="address of the web server")
    parser.add_argument("--zmq-url", help="where to bind the command socket [tcp://127.0.0.1:<free port>]")
    parser.add_argument("--watch-stdin", action="store_true", help="exit when stdin closes (parent died)")
    args = parser.parse_args()
    token = os.environ.pop(TOKEN_ENV, "")
    if len(token) < 16:
        parser.error(f"set ${TOKEN_ENV} to the session secret (at least 16 random characters)")
    if args.watch_stdin:
        threading.Thread(target=_exit_when_stdin_closes, daemon=True).start()
    bridge = BoundBridge(args.host, token, zmq_url=args.zmq_url)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    main()
