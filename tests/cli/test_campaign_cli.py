"""`orbitscan campaign`: bad input is one line and exit 2, before anything runs (no Ray, no
campaign folder)."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
from cli_helpers import refused

from orbitscan.app.campaign.cluster import parse_address

GOOD = """
name = "c"
[fly]
shots = 8
[factors]
wind_speed_m_s = [0.0, 3.0]
"""


def _file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("name = 'c'\n[factors\n", "not valid TOML"),
        ("[factors]\nwind = [1.0]\n", "unknown factor 'wind'"),
        ("[factors]\ncontroller = ['pid']\n", "controller"),
        ("[factors]\nscene = ['moon']\n", "scene 'moon'"),
        ("[design]\nkind = 'orthogonal'\narray = 'L7'\n", "orthogonal array 'L7'"),
        (
            "[factors]\nshots = [8, 12]\n[design]\nkind = 'orthogonal'\narray = 'L9'\n",
            "L9 holds up to 4 factors at 3 levels",
        ),
    ],
)
def test_bad_campaign_file(tmp_path, capsys, text, needle):
    out = tmp_path / "out"
    refused(capsys, ["campaign", "run", str(_file(tmp_path, text)), "--out", str(out)], needle)
    assert not out.exists()


def test_missing_file_and_bad_flags(tmp_path, capsys):
    f = _file(tmp_path, GOOD)
    out = str(tmp_path / "out")
    refused(capsys, ["campaign", "run", str(tmp_path / "nope.toml"), "--out", out],
            "does not exist")  # fmt: skip
    refused(capsys, ["campaign", "run", str(f), "--out", out, "--workers", "0"], "--workers")
    refused(capsys, ["campaign", "run", str(f), "--out", out, "--images", "some"],
            "accepted: none, low, full")  # fmt: skip
    refused(capsys, ["campaign", "run", str(f), "--out", out, "--workers", "2", "--address",
                     "127.0.0.1:6379"], "accepted: one of them")  # fmt: skip
    refused(capsys, ["campaign", "run", str(f), "--out", out, "--address", "http://x"],
            "not a Ray address; accepted: ray://HOST:PORT")  # fmt: skip
    assert not Path(out).exists()


def test_unreachable_address_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "out"
    port = _free_port()
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        refused(capsys, ["campaign", "run", str(_file(tmp_path, GOOD)), "--out", str(out),
                         "--address", address], "nothing answers there")  # fmt: skip
    assert not out.exists()
    refused(capsys, ["campaign", "reconstruct", str(tmp_path), "--out", str(out), "--address",
                     f"127.0.0.1:{port}"])  # fmt: skip


def test_campaign_folder_checks(tmp_path, capsys):
    f = _file(tmp_path, GOOD)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    refused(capsys, ["campaign", "run", str(f), "--out", str(busy)], "holds no campaign")
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "campaign.json").write_text(json.dumps({"name": "c", "fingerprint": "0" * 16}))
    refused(capsys, ["campaign", "run", str(f), "--out", str(earlier), "--resume"],
            "the campaign's missions changed")  # fmt: skip
    refused(capsys, ["campaign", "report", str(tmp_path / "none")], "no such file")
    refused(capsys, ["campaign", "reconstruct", str(busy), "--out", str(tmp_path / "r")],
            "not run folders with images/")  # fmt: skip


def test_address_forms():
    assert parse_address("ray://10.1.2.3:10001").url == "ray://10.1.2.3:10001"
    assert parse_address("head-node.local:6379").client is False
    assert parse_address("[::1]:6379").url == "[::1]:6379"
    for bad in ("", "head", "ray://head", "head:0", "head:99999", "a b:1", "-x:1"):
        with pytest.raises(ValueError, match="not a Ray address"):
            parse_address(bad)


def test_ray_client_address_without_ray_client_is_one_line(tmp_path, capsys):
    import importlib.util

    if importlib.util.find_spec("grpc") is not None:
        pytest.skip("ray[client] is installed here: a ray:// address would be dialled")
    with socket.socket() as server:  # something answers there, but it is no use without grpc
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"ray://127.0.0.1:{server.getsockname()[1]}"
        out = tmp_path / "out"
        refused(capsys, ["campaign", "run", str(_file(tmp_path, GOOD)), "--out", str(out),
                         "--address", address], "Ray Client is not installed")  # fmt: skip
    assert not out.exists()
