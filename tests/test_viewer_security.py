"""The live viewer's channels, with real sockets: every request needs the session token, a
Host (and Origin) naming this server, and the overlay is data, never raw HTML."""

import asyncio
import http.client
import json
import os
import stat
import urllib.parse
from pathlib import Path

import pytest
import zmq

import filtered_ik as fi
from filtered_ik.viz.live import live_scene
from filtered_ik.viz.meshcat_bridge import OVERLAY_COMMAND, host_allowed

pytestmark = pytest.mark.slow  # each test runs whole trajectories (or serves a page): the full suite runs them


@pytest.fixture(scope="module")
def server():
    robot = fi.load_robot("zebra_zero")
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.05)
    with live_scene([log]) as s:
        yield s


def _parts(server):
    u = urllib.parse.urlsplit(server.web_url)
    return u.hostname, u.port, urllib.parse.parse_qs(u.query)["token"][0]


def _get(server, path, headers=None, host=None):
    h, port, _ = _parts(server)
    conn = http.client.HTTPConnection(h, port, timeout=10)
    try:
        hdrs = {"Host": host or f"{h}:{port}", **(headers or {})}
        conn.request("GET", path, headers=hdrs)
        r = conn.getresponse()
        return r.status, r.read().decode(errors="replace")
    finally:
        conn.close()


def test_the_page_works_with_its_token_and_passes_it_on(server):
    _, _, token = _parts(server)
    status, page = _get(server, f"/static/?token={token}")
    assert status == 200 and 'id="fik-overlay"' in page
    assert f'src="main.min.js?token={token}"' in page and "location.search" in page
    assert _get(server, f"/static/main.min.js?token={token}")[0] == 200


@pytest.mark.parametrize("path", ["/static/", "/static/index.html", "/static/main.min.js", "/"])
@pytest.mark.parametrize("token", [None, "", "wrong-token-wrong-token-wrong", "SAME_LENGTH"])
def test_a_missing_or_wrong_token_is_refused_on_every_route(server, path, token):
    _, _, good = _parts(server)
    if token == "SAME_LENGTH":
        token = ("x" if good[0] != "x" else "y") + good[1:]
    query = "" if token is None else f"?token={urllib.parse.quote(token)}"
    status, body = _get(server, path + query)
    assert status == 403 and "fik-overlay" not in body and "MeshCat" not in body


@pytest.mark.parametrize(
    "host", ["evil.example", "evil.example:PORT", "127.0.0.1:1", "localhost.evil.example:PORT", "", "127.0.0.1"]
)
def test_a_host_header_naming_another_server_is_refused(server, host):
    """DNS rebinding: a page from evil.example resolving to 127.0.0.1 sends Host: evil.example."""
    _, port, token = _parts(server)
    status, _ = _get(server, f"/static/?token={token}", host=host.replace("PORT", str(port)) or " ")
    assert status in (400, 403)


@pytest.mark.parametrize(
    "origin", ["http://evil.example", "null", "http://127.0.0.1:1", "file://", "https://evil.example:PORT"]
)
def test_a_cross_origin_request_is_refused(server, origin):
    _, port, token = _parts(server)
    status, _ = _get(server, f"/static/?token={token}", {"Origin": origin.replace("PORT", str(port))})
    assert status == 403


def test_host_allowed_rules():
    assert host_allowed("127.0.0.1:7000", "127.0.0.1", 7000) and host_allowed("localhost:7000", "127.0.0.1", 7000)
    assert host_allowed("[::1]:7000", "127.0.0.1", 7000)
    assert not host_allowed("evil.example:7000", "127.0.0.1", 7000)
    assert not host_allowed("127.0.0.1:7001", "127.0.0.1", 7000)
    assert not host_allowed("10.0.0.5:7000", "127.0.0.1", 7000)
    assert host_allowed("10.0.0.5:7000", "0.0.0.0", 7000)  # every interface: any IP literal, never a name
    assert not host_allowed("evil.example:7000", "0.0.0.0", 7000)
    assert not host_allowed("127.0.0.1:notaport", "127.0.0.1", 7000)


async def _ws(server, token, host=None, origin=None):
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    h, port, _ = _parts(server)
    headers = {}
    if host:
        headers["Host"] = host
    if origin:
        headers["Origin"] = origin
    query = "" if token is None else f"?token={token}"
    request = HTTPRequest(f"ws://{h}:{port}/{query}", headers=headers, request_timeout=10)
    conn = await websocket_connect(request)
    try:
        return await asyncio.wait_for(conn.read_message(), 10)
    finally:
        conn.close()


def test_the_websocket_sends_the_scene_with_the_token(server):
    _, _, token = _parts(server)
    message = asyncio.run(_ws(server, token))
    assert isinstance(message, bytes) and len(message) > 0


@pytest.mark.parametrize(
    "kind", ["no token", "wrong token", "evil host", "evil origin", "null origin"]
)  # fmt: skip
def test_the_websocket_refuses_without_token_or_with_a_foreign_host_or_origin(server, kind):
    from tornado.httpclient import HTTPClientError

    _, port, token = _parts(server)
    args = {
        "no token": (None, None, None),
        "wrong token": ("x" * 43, None, None),
        "evil host": (token, f"evil.example:{port}", None),
        "evil origin": (token, None, "http://evil.example"),
        "null origin": (token, None, "null"),
    }[kind]
    with pytest.raises(HTTPClientError) as info:
        asyncio.run(_ws(server, *args))
    assert info.value.code == 403


def _raw(server, frames):
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, 5000)
    sock.connect(server.zmq_url)
    try:
        sock.send_multipart(frames)
        return sock.recv()
    finally:
        sock.close()


def test_the_command_channel_is_private_and_needs_the_token(server):
    _, _, token = _parts(server)
    assert server.zmq_url.startswith("ipc://")
    folder = Path(server.zmq_url[len("ipc://") :]).parent
    st = folder.lstat()
    assert stat.S_IMODE(st.st_mode) == 0o700 and st.st_uid == os.geteuid() and not stat.S_ISLNK(st.st_mode)
    script = b'{"title": "<script>alert(1)</script>"}'
    for frames in (
        [OVERLAY_COMMAND.encode(), b"", script],  # the old protocol: no token
        [b"wrong" * 9, OVERLAY_COMMAND.encode(), b"", script],
        [b"delete", b"", b""],
        [b"url"],
    ):
        assert _raw(server, frames) == b"error: refused"
    status, page = _get(server, f"/static/?token={token}")
    assert status == 200 and "alert(1)" not in page  # nothing changed


def test_the_overlay_is_data_rendered_as_text_never_raw_html(server):
    _, _, token = _parts(server)
    before = _get(server, f"/static/?token={token}")[1]
    raw_html = b"<script>document.title='pwned'</script>"
    answer = _raw(server, [server.token.encode(), OVERLAY_COMMAND.encode(), b"", raw_html])
    assert answer.startswith(b"error: bad overlay data")
    assert _get(server, f"/static/?token={token}")[1] == before
    data = json.loads(json.dumps({"title": "<script>alert(1)</script>", "runs": []}))
    assert _raw(server, [server.token.encode(), OVERLAY_COMMAND.encode(), b"", json.dumps(data).encode()]) == b"ok"
    page = _get(server, f"/static/?token={token}")[1]
    assert "<script>alert(1)" not in page and "\\u003cscript\\u003ealert(1)" in page


def test_the_browser_is_opened_on_a_private_page_not_on_the_token(server):
    url = server.browser_url()
    assert url.startswith("file://") and server.token not in url
    page = Path(urllib.parse.unquote(urllib.parse.urlsplit(url).path))
    assert stat.S_IMODE(page.stat().st_mode) == 0o600 and server.token in page.read_text()
