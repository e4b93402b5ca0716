"""`kilostation panel`: prints its URL, serves beyond 127.0.0.1 only behind its token, ends on
Ctrl-C with the safe stop; what a user gets wrong is one line and exit status 2."""

from __future__ import annotations

import asyncio
import json
import select
import signal
import subprocess
import sys
import urllib.error
import urllib.request

import pytest
import websockets

from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from station.apps.panel.server import TOKEN_COOKIE
from tests.station.cli_walk import run_cli


def read_line(process, timeout_s: float = 60.0) -> str:
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    assert ready, "no output from kilostation panel"
    return process.stdout.readline().rstrip("\n")


def get(url: str, cookie: str | None = None) -> tuple[int, str, str | None]:
    """Status, body and Set-Cookie of a GET."""
    request = urllib.request.Request(url, headers={"Cookie": cookie} if cookie else {})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read().decode(), response.headers["Set-Cookie"]
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode(), None


async def hello(url: str, cookie: str | None) -> dict:
    headers = {"Cookie": cookie} if cookie else {}
    async with websockets.connect(url, additional_headers=headers, max_size=None) as ws:
        return json.loads(await ws.recv())


def test_the_panel_on_a_lab_file_serves_its_token_holders_and_stops_the_swarm_on_ctrl_c(
    tmp_path, warm_kernels
):
    with VirtualLab(LiveLabConfig(robots=3, time_scale=10.0, seed=4)) as lab:
        lab_file = lab.write_description(tmp_path / "lab.json")
        process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "station.apps.cli",
                "panel",
                "--lab",
                str(lab_file),
                "--host",
                "127.0.0.1",
                "--http-port",
                "0",
                "--out",
                str(tmp_path / "trials"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            url = read_line(process).removeprefix("kilostation panel: ")
            token = process.stdout.readline().split()[3]  # printed with the URL: buffered
            base = url.split("?")[0]
            assert url == f"{base}?token={token}" and base.startswith("http://127.0.0.1:")
            status, body, _ = get(base)
            assert status == 403 and "needs its token" in body
            status, body, set_cookie = get(url)
            assert status == 200 and "<title>kilostation panel</title>" in body
            cookie = set_cookie.split(";")[0]
            assert cookie == f"{TOKEN_COOKIE}={token}"
            assert get(base + "static/panel.js", cookie)[0] == 200
            assert get(base + "static/panel.js")[0] == 403
            ws = base.replace("http", "ws") + "ws"
            with pytest.raises(websockets.InvalidStatus):
                asyncio.run(hello(ws, None))
            first = asyncio.run(hello(ws, cookie))
            assert first["type"] == "hello" and first["state"]["port"] == lab.port
            assert first["state"]["programs"] == [b.name for b in load_registry()]
            program = load_registry().get("cpvm").program
            asyncio.run(run_swarm(ws, cookie))
            assert lab.wait_until(lambda ohc: set(ohc.states()) == {"RUNNING"}, 60.0)
            assert all(robot.program_hash == program.sha256 for robot in lab.robots)
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
        assert process.returncode == 0, err
        assert "safe stop (Ctrl-C ended the panel): paused every robot" in err, err
        assert "plain HTTP: the token crosses the network in clear" in err, err
        assert set(lab.status()["states"]) == {"IDLE"}
        assert lab.status()["ohc"]["broadcast"] is None


async def run_swarm(url: str, cookie: str) -> None:
    """Upload cpvm, then (the upload over: the panel refuses actions meanwhile) RUN kept
    repeating, as a tab would; return once the RUN was sent."""
    async with websockets.connect(url, additional_headers={"Cookie": cookie}) as ws:
        await ws.send(json.dumps({"action": "upload", "program": "cpvm", "passes": 3}))
        await log_entry(ws, "upload of cpvm ended by passes")
        await ws.send(json.dumps({"action": "command", "name": "run", "keep": True}))
        await log_entry(ws, "RUN (run)")


async def log_entry(ws, start: str, timeout_s: float = 120.0) -> None:
    """Wait for a log entry starting with ``start`` (views and states pass by)."""
    async with asyncio.timeout(timeout_s):
        while True:
            message = await ws.recv()
            if isinstance(message, str):
                data = json.loads(message)
                if data["type"] == "log" and data["entry"]["text"].startswith(start):
                    return


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([], "choose a backend: --lab LAB, --backend sim, --backend virtual or --backend real"),
        (["--backend", "simm"], "unknown backend 'simm'; did you mean 'sim'?"),
        (["--lab", "lab.json", "--backend", "sim"], "--lab cannot be used with the sim backend"),
        (["--backend", "sim", "--camera", "0"], "--camera cannot be used with the sim backend"),
        (["--backend", "real", "--roster", "r.toml"], "the real backend needs --camera (or --lab)"),
        (["--backend", "real", "--camera", "0"], "the real backend needs --roster (or --lab)"),
        (["--backend", "virtual", "--port", "p"], "--port cannot be used with the virtual backend"),
    ],
)
def test_a_backend_named_wrongly_is_one_line(argv, expected, capsys, tmp_path):
    status = run_cli(["panel", "--out", str(tmp_path / "trials"), *argv])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and expected in err, err
