"""The meshcat server process behind the live viewer: started on one address, tied to its parent.

The server (:mod:`filtered_ik.viz.meshcat_bridge`) runs in its own session, so a Ctrl-C in
the terminal reaches only the parent, which then stops it. It also watches its stdin, a pipe
from the parent: when the parent dies for any reason (SIGKILL, SIGHUP, a crash) the pipe
closes and the server exits at once, so no port is left listening.
"""

from __future__ import annotations

import atexit
import contextlib
import ipaddress
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import IO, Any

from ..errors import InvalidParameterError
from .scene import ViewerError


def check_host(host: str) -> str:
    """``host`` if it is an IP address of this machine (or ``localhost``), else
    :class:`InvalidParameterError` saying what is accepted. No DNS lookup is made (none can
    hang); the address is checked by binding a throw-away socket to it."""
    if not isinstance(host, str) or not host.strip():
        raise InvalidParameterError(
            "--host is empty; give an address, e.g. 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)"
        )
    host = host.strip()
    if host == "localhost":
        return "127.0.0.1"
    try:
        addr = ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        raise InvalidParameterError(
            f"--host '{host}' is not an IP address; give one of this machine's addresses, "
            "e.g. 127.0.0.1, ::1 or 0.0.0.0"
        ) from None
    if isinstance(addr, ipaddress.IPv6Address) and addr.ipv4_mapped is not None:
        addr = addr.ipv4_mapped  # ::ffff:127.0.0.1 is 127.0.0.1 (the web server listens on IPv4)
    if addr.is_multicast or (
        isinstance(addr, ipaddress.IPv4Address) and addr == ipaddress.IPv4Address("255.255.255.255")
    ):
        raise InvalidParameterError(
            f"--host {addr} is a multicast or broadcast address, which a server cannot listen on; "
            "use 127.0.0.1 (this machine only), 0.0.0.0 (every interface) or one of its addresses"
        )
    family = socket.AF_INET6 if addr.version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((str(addr), 0))
        except OSError as exc:
            raise InvalidParameterError(
                f"--host {addr} is not an address of this machine ({exc.strerror}); "
                "use 127.0.0.1, or an address listed by `ip addr`"
            ) from None
    return str(addr)


def host_scope(host: str) -> str:
    """Who can reach a server listening on ``host``, in words."""
    addr = ipaddress.ip_address(host)
    if addr.is_loopback:
        return "this machine only (loopback)"
    if addr.is_unspecified:
        return "every network interface: reachable from the network"
    return f"address {host}: reachable from the networks it is on"


def _drain(stream: IO[bytes]) -> None:
    for _ in iter(lambda: stream.read1(65536), b""):  # type: ignore[attr-defined]
        pass


class MeshcatServer:
    """A meshcat server subprocess with its web port on ``host`` only; a context manager.

    Stopped on exit from the ``with`` block, at interpreter exit, and, through the stdin pipe
    it watches, whenever this process dies. Its output pipes are drained (meshcat's own
    launcher never reads them and hangs after a few hundred browser connections).
    """

    def __init__(self, host: str = "127.0.0.1", timeout: float = 20.0) -> None:
        self.host = check_host(host)
        self.timeout = timeout
        self.proc: subprocess.Popen[bytes] | None = None
        self.zmq_url = ""
        self.web_url = ""
        self.visualizer: Any = None

    @property
    def scope(self) -> str:
        return host_scope(self.host)

    def start(self) -> Any:
        """Start the server and return a connected ``meshcat.Visualizer``."""
        import meshcat

        cmd = [sys.executable, "-u", "-m", "filtered_ik.viz.meshcat_bridge", "--host", self.host, "--watch-stdin"]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
        )
        atexit.register(self.stop)
        assert self.proc.stdout is not None and self.proc.stderr is not None
        deadline = time.monotonic() + self.timeout
        buf = b""
        while not (self.zmq_url and self.web_url):
            left = deadline - time.monotonic()
            ready = select.select([self.proc.stdout], [], [], max(0.0, min(left, 0.5)))[0] if left > 0 else []
            chunk = os.read(self.proc.stdout.fileno(), 4096) if ready else b""
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                text = line.decode(errors="replace").strip()
                if text.startswith("zmq_url="):
                    self.zmq_url = text.split("=", 1)[1]
                elif text.startswith("web_url="):
                    self.web_url = text.split("=", 1)[1]
            if (ready and not chunk) or self.proc.poll() is not None or left <= 0:
                if self.zmq_url and self.web_url:
                    break
                self.stop()
                err = self.proc.stderr.read().decode(errors="replace").strip().splitlines()
                why = err[-1] if err else f"no answer within {self.timeout:g} s"
                raise ViewerError(f"the meshcat server did not start on '{self.host}': {why}")
        for s in (self.proc.stdout, self.proc.stderr):
            threading.Thread(target=_drain, args=(s,), daemon=True).start()
        with contextlib.redirect_stdout(None):  # meshcat prints its URL on connect
            self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        return self.visualizer

    def send(self, command: dict[str, Any], store_at: str | None = None) -> None:
        """Send one lowered meshcat command (packed with ``msgpack``). ``store_at``: the
        server-side node that keeps it for browsers that connect later (default: its path)."""
        from .packing import packb

        sock = self.visualizer.window.zmq_socket
        path = command.get("path", "") if store_at is None else store_at
        sock.send_multipart([command["type"].encode(), str(path).encode(), packb(command)])
        sock.recv()

    def send_raw(self, kind: str, payload: bytes) -> bytes:
        """Send a custom (non-meshcat) command to the bridge; return its answer."""
        sock = self.visualizer.window.zmq_socket
        sock.send_multipart([kind.encode(), b"", payload])
        return bytes(sock.recv())

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        if self.proc is not None and self.proc.stdin is not None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
        with contextlib.suppress(Exception):
            atexit.unregister(self.stop)

    def __enter__(self) -> Any:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
