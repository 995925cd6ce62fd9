"""`orbitscan dashboard`: options, one-line errors, and the app it would serve."""

from __future__ import annotations

import socket

import pytest
from fastapi.testclient import TestClient

from orbitscan.cli import main


def test_help_lists_the_options(capsys):
    assert main(["dashboard", "--help"]) == 0
    out = capsys.readouterr().out
    for flag in ("--scene", "--host", "--port", "--out", "--controller", "--autostart", "--fast"):
        assert flag in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "pid"], "--controller must be paper or servo"),
        (["--scene", "no/such/scene.toml"], "does not exist"),
        (["--port", "0"], "--port must be in 1..65535"),
        (["--shots", "2"], "shots: Input should be greater than or equal to 4"),
        (["--track", "nowhere"], "no route named 'nowhere'"),
        (["--track", "short", "--track-height", "nan"], "--track-height nan"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message, tmp_path):
    assert main(["dashboard", "--out", str(tmp_path / "r"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_a_busy_port_is_refused(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["dashboard", "--port", str(port)]) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err


def test_serves_the_configured_app(monkeypatch, tmp_path, capsys):
    import uvicorn

    seen = {}

    def fake_run(app, **kwargs):  # what the CLI would serve, without blocking
        guard = app.state.guard
        with TestClient(app, base_url=f"http://127.0.0.1:{kwargs['port']}") as client:
            seen["state"] = client.get(
                "/api/state", headers={"X-Orbitscan-Token": guard.token}
            ).json()
            seen["page"] = client.get("/").text
        seen["guard"] = guard
        seen.update(kwargs)

    monkeypatch.setattr(uvicorn, "run", fake_run)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["dashboard", "--fast", "--controller", "paper", "--shots", "12"]
    argv += ["--port", str(port), "--out", str(tmp_path / "run")]
    assert main(argv) == 0
    state = seen["state"]
    assert state["state"] == "idle"
    assert state["config"]["controller"] == "paper" and state["config"]["shots_per_round"] == 12
    assert state["config"]["realtime"] is False
    assert seen["host"] == "127.0.0.1" and seen["port"] == port
    err = capsys.readouterr().err
    assert f"http://127.0.0.1:{port}/" in err and "#token=" not in err and "warning" not in err
    assert seen["guard"].token in seen["page"]  # the loopback page carries the token


def test_tracking_mode_is_served(monkeypatch, tmp_path):
    import uvicorn

    seen = {}

    def fake_run(app, **kwargs):
        guard = app.state.guard
        with TestClient(app, base_url=f"http://127.0.0.1:{kwargs['port']}") as client:
            seen["state"] = client.get(
                "/api/state", headers={"X-Orbitscan-Token": guard.token}
            ).json()
        seen["session"] = app.state.session

    monkeypatch.setattr(uvicorn, "run", fake_run)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["dashboard", "--track", "uturn", "--track-height", "25", "--port", str(port)]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 0
    config = seen["state"]["config"]
    assert config["mode"] == "track" and config["route"] == "uturn"
    assert seen["session"].track.follow.height_m == 25.0


def _served(monkeypatch, argv):
    import uvicorn

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw, guard=app.state.guard))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["dashboard", "--fast", "--port", str(port), *argv])
    return code, seen, port


def test_beyond_loopback_the_url_carries_the_token_with_a_qr_code(monkeypatch, capsys, tmp_path):
    token = "field-token-0123456789"
    code, seen, port = _served(
        monkeypatch, ["--host", "0.0.0.0", "--token", token, "--out", str(tmp_path / "r")]
    )
    assert code == 0
    err = capsys.readouterr().err
    assert f":{port}/#token={token}" in err
    assert "plain HTTP on 0.0.0.0" in err and "--tls-cert" in err
    assert "█" in err or "▀" in err  # the QR code
    guard = seen["guard"]
    assert guard.token == token and not guard.loopback and not guard.viewers


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--token", "short"], "token must be 16-128 characters"),
        (["--tls-cert", "cert.pem"], "--tls-cert and --tls-key go together"),
        (["--tls-cert", "nope.pem", "--tls-key", "nope.key"], "--tls-cert nope.pem: no such file"),
        (["--allow-origin", "tablet.local"], "must be scheme://host[:port]"),
    ],
)
def test_bad_security_options_are_one_line(monkeypatch, capsys, argv, message, tmp_path):
    code, _, _ = _served(monkeypatch, [*argv, "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
