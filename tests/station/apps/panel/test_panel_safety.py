"""What a page of another site, a DNS-rebinding page or a file link cannot get from the panel,
and the panel over HTTPS: real uvicorn servers, real clients (raw HTTP over a socket, the
websockets library, urllib over TLS)."""

from __future__ import annotations

import asyncio
import json
import socket
import ssl
import subprocess
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
import websockets

from sim_backend.programs import load_registry
from station.apps.panel.connect import Connector, panel_world
from station.apps.panel.origin import OwnAddress
from station.apps.panel.server import TOKEN_COOKIE, Certificate, PanelServer
from station.apps.panel.session import PanelSession
from station.backend import read_swarm
from tests.station.cli_walk import run_cli

SECRET = "root:x:0:0 a file outside the trials folder"


def open_server(tmp_path: Path, **options) -> tuple[PanelSession, PanelServer]:
    """A panel on 2 simulated robots, served on 127.0.0.1 (its driver running)."""
    session = PanelSession(
        Connector(
            read_swarm("sim", time_scale=20.0), load_registry(), world=panel_world(2, seed=1)
        ),
        trials_out=tmp_path / "trials",
    )
    session.trials_out.mkdir()
    session.connect()
    server = PanelServer(session, port=0, notify=lambda text: None, **options)
    server.start()
    session.start()
    return session, server


@pytest.fixture
def served(tmp_path, warm_kernels) -> Iterator[tuple[PanelSession, PanelServer]]:
    session, server = open_server(tmp_path)
    yield session, server
    session.close("the test ended")
    server.close()


def port_of(server: PanelServer) -> int:
    return int(server.url.split(":")[2].split("/")[0])


def raw_request(port: int, path: str, headers: dict[str, str]) -> tuple[int, str]:
    """Status and body of a GET sent as written (Host and Origin as forged as asked)."""
    lines = [f"GET {path} HTTP/1.1", *(f"{k}: {v}" for k, v in headers.items())]
    if "Upgrade" not in headers:
        lines.append("Connection: close")
    else:
        lines.append("Connection: Upgrade")
    with socket.create_connection(("127.0.0.1", port), timeout=30) as connection:
        connection.sendall("\r\n".join([*lines, "", ""]).encode())
        reply = b""
        while b"\r\n\r\n" not in reply and (data := connection.recv(65536)):
            reply += data
        status = int(reply.split()[1])
        while status != 101 and (data := connection.recv(65536)):  # 101: a websocket, open
            reply += data
    return status, reply.decode(errors="replace").partition("\r\n\r\n")[2]


def upgrade(host: str, origin: str | None = None) -> dict[str, str]:
    """The headers of a websocket handshake (to ``/ws``) naming ``host`` and ``origin``."""
    headers = {"Host": host, "Upgrade": "websocket", "Sec-WebSocket-Version": "13"}
    headers["Sec-WebSocket-Key"] = "dGhlIHNhbXBsZSBub25jZQ=="
    return headers | ({"Origin": origin} if origin else {})


async def first_message(url: str, **options) -> dict:
    async with websockets.connect(url, max_size=None, **options) as ws:
        return json.loads(await ws.recv())


async def run_from(url: str, origin: str) -> None:
    """What a page of ``origin`` does: connect and ask the swarm to run."""
    async with websockets.connect(url, origin=origin) as ws:
        await ws.send(json.dumps({"action": "command", "name": "run", "keep": True}))
        await ws.recv()


def sent(session: PanelSession) -> list[str]:
    return [entry.text for entry in session.log if entry.kind == "sent"]


def test_a_page_of_another_site_cannot_open_the_websocket(served):
    session, server = served
    port = port_of(server)
    ws = f"ws://127.0.0.1:{port}/ws"
    for origin in ("http://evil.example", f"http://evil.example:{port}", "null"):
        with pytest.raises(websockets.InvalidStatus) as refusal:
            asyncio.run(run_from(ws, origin))
        assert refusal.value.response.status_code == 403
    for origin in (f"https://127.0.0.1:{port}", f"http://127.0.0.1:{port + 1}"):
        with pytest.raises(websockets.InvalidStatus):
            asyncio.run(run_from(ws, origin))
    assert sent(session) == [] and session.listeners == 0
    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}", None):
        first = asyncio.run(first_message(ws, origin=origin))
        assert first["type"] == "hello" and first["state"]["connected"]
    assert asyncio.run(first_message(f"ws://localhost:{port}/ws"))["type"] == "hello"


def test_a_dns_rebinding_page_gets_neither_the_page_nor_the_websocket(served):
    _, server = served
    port = port_of(server)
    for host in (f"rebind.example:{port}", "rebind.example", f"127.0.0.1:{port + 1}", "[::1]"):
        status, body = raw_request(port, "/", {"Host": host})
        assert status == 403 and "is not this panel's address" in body, (host, body)
        assert "kilostation panel</title>" not in body
        assert raw_request(port, "/static/panel.js", {"Host": host})[0] == 403
        own_origin = f"http://127.0.0.1:{port}"
        assert raw_request(port, "/ws", upgrade(host))[0] == 403
        assert raw_request(port, "/ws", upgrade(host, own_origin))[0] == 403
    assert raw_request(port, "/", {})[0] in (400, 403)  # no Host at all
    evil = f"http://rebind.example:{port}"
    assert raw_request(port, "/", {"Host": f"127.0.0.1:{port}", "Origin": evil})[0] == 403
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST:{port}"):
        status, body = raw_request(port, "/", {"Host": host})
        assert status == 200 and "<title>kilostation panel</title>" in body
        assert raw_request(port, "/ws", upgrade(host, f"http://{host}"))[0] == 101


def test_behind_a_token_the_origin_is_checked_too(tmp_path, warm_kernels):
    session, server = open_server(tmp_path, token="t0ken")
    try:
        port = port_of(server)
        cookie = {"Cookie": f"{TOKEN_COOKIE}=t0ken"}
        ws = f"ws://127.0.0.1:{port}/ws"
        with pytest.raises(websockets.InvalidStatus):
            asyncio.run(first_message(ws, origin="http://evil.example", additional_headers=cookie))
        with pytest.raises(websockets.InvalidStatus):
            asyncio.run(first_message(ws, origin=f"http://127.0.0.1:{port}"))  # no token
        good = asyncio.run(
            first_message(ws, origin=f"http://127.0.0.1:{port}", additional_headers=cookie)
        )
        assert good["type"] == "hello"
        status, _ = raw_request(port, "/?token=t0ken", {"Host": f"rebind.example:{port}"})
        assert status == 403
    finally:
        session.close("the test ended")
        server.close()


def test_served_on_every_interface_the_machine_and_the_address_used_are_its_own():
    own = OwnAddress.of("0.0.0.0", 8765)
    assert own.host_refusal(f"{socket.gethostname()}:8765", "192.0.2.7") is None
    assert own.host_refusal("192.0.2.7:8765", "192.0.2.7") is None  # the address it came in on
    assert own.host_refusal("192.0.2.8:8765", "192.0.2.7") is not None
    assert own.host_refusal("rebind.example:8765", "192.0.2.7") is not None
    assert own.origin_refusal("http://192.0.2.7:8765", "192.0.2.7") is None
    assert own.origin_refusal("http://rebind.example:8765", "192.0.2.7") is not None


def test_report_pages_and_figures_do_not_follow_links_out_of_the_trials_folder(served, tmp_path):
    session, server = served
    port = port_of(server)
    outside = tmp_path / "outside"
    (outside / "figures").mkdir(parents=True)
    (outside / "report.md").write_text(SECRET)
    (outside / "figures" / "a.png").write_bytes(b"\x89PNG secret")
    trial = session.trials_out / "20240101-000000-x"
    (trial / "figures").mkdir(parents=True)
    (trial / "report.md").symlink_to(outside / "report.md")
    (trial / "figures" / "a.png").symlink_to(outside / "figures" / "a.png")
    (session.trials_out / "linked").symlink_to(outside)
    (session.trials_out / "own").mkdir()
    (session.trials_out / "own" / "report.md").write_text("# own report\n")
    (session.trials_out / "own-link").symlink_to(session.trials_out / "own")
    host = {"Host": f"127.0.0.1:{port}"}
    for path in (
        f"/trials/{trial.name}/report",
        f"/trials/{trial.name}/figures/a.png",
        "/trials/linked/report",
        "/trials/linked/figures/a.png",
    ):
        status, body = raw_request(port, path, host)
        assert status == 404 and "secret" not in body.lower(), (path, body)
    for name in ("own", "own-link"):  # a link that stays inside is the file it names
        status, body = raw_request(port, f"/trials/{name}/report", host)
        assert status == 200 and "<h1>own report</h1>" in body


def self_signed(folder: Path) -> tuple[Path, Path]:
    """A certificate for 127.0.0.1 and its key, made by openssl."""
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
        + ["-keyout", str(key), "-out", str(cert), "-subj", "/CN=127.0.0.1"]
        + ["-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
        check=True,
        capture_output=True,
    )
    return cert, key


def test_over_https_the_page_the_cookie_and_the_websocket_are_encrypted(tmp_path, warm_kernels):
    cert, key = self_signed(tmp_path)
    session, server = open_server(tmp_path, token="t0ken", certificate=Certificate(cert, key))
    try:
        port = port_of(server)
        assert server.url == f"https://127.0.0.1:{port}/?token=t0ken"
        trusted = ssl.create_default_context(cafile=cert)
        with urllib.request.urlopen(server.url, context=trusted, timeout=30) as response:
            assert "<title>kilostation panel</title>" in response.read().decode()
            set_cookie = response.headers["Set-Cookie"]
        assert set_cookie.startswith(f"{TOKEN_COOKIE}=t0ken") and "Secure" in set_cookie
        first = asyncio.run(
            first_message(
                f"wss://127.0.0.1:{port}/ws",
                ssl=trusted,
                origin=f"https://127.0.0.1:{port}",
                additional_headers={"Cookie": set_cookie.split(";")[0]},
            )
        )
        assert first["type"] == "hello"
        with pytest.raises(websockets.InvalidStatus):  # a page served over plain HTTP
            asyncio.run(
                first_message(
                    f"wss://127.0.0.1:{port}/ws",
                    ssl=trusted,
                    origin=f"http://127.0.0.1:{port}",
                    additional_headers={"Cookie": set_cookie.split(";")[0]},
                )
            )
    finally:
        session.close("the test ended")
        server.close()


def test_a_certificate_that_cannot_be_read_is_one_line(tmp_path, capsys):
    cert, key = self_signed(tmp_path)
    junk = tmp_path / "junk.pem"
    junk.write_text("not a certificate\n")
    out = ["--backend", "sim", "--out", str(tmp_path / "trials"), "--http-port", "0"]
    cases = [
        (["--certfile", str(tmp_path / "none.pem")], "none.pem is not a file"),
        (["--certfile", str(cert), "--keyfile", str(tmp_path / "no.key")], "no.key is not a file"),
        (["--certfile", str(junk), "--keyfile", str(key)], "not a PEM certificate"),
        (["--certfile", str(cert)], "not a PEM certificate and its private key"),
        (["--keyfile", str(key)], "--keyfile is the key of --certfile"),
    ]
    for argv, expected in cases:
        status = run_cli(["panel", *out, *argv])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and expected in err, err
