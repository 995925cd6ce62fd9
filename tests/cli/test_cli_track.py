"""`orbitscan track`: bad input is one line and exit code 2, before anything flies."""

from __future__ import annotations

import pytest

from orbitscan.cli import main


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--route", "nowhere"], "no route named 'nowhere'"),
        (["--height", "nan"], "--height nan"),
        (["--height", "500"], "--height 500"),
        (["--speed", "0"], "--speed 0"),
        (["--mode", "circle"], "--mode 'circle'"),
        (["--video", "640by480"], "--video"),
        (["--force", "gps"], "need --connect URL"),
        (["--video-url", "http://127.0.0.1:1/v.mjpg"], "need --connect URL"),
        (["--connect", "udpin://127.0.0.1"], "is not a MAVLink connection URL"),
        (["--connect", "udpin://127.0.0.1:14540", "--force", "wings"], "not a pre-flight check"),
        (["--connect", "udpin://127.0.0.1:14540", "--system-id", "0"], "--system-id 0"),
        (["--connect", "udpin://127.0.0.1:14540", "--geofence", "max-height=nan"], "max_height"),
    ],
)
def test_bad_flags(args, says, capsys):
    code = main(["track", *args, "--out", "/nonexistent/never"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and says in err and err.startswith("orbitscan: error:")


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("start = [0.0, 0.0]\n[[leg]]\nstraight_m = nan\n", "leg 1: straight_m must be finite"),
        ("start = [0.0, 0.0]\n[[leg]]\nstraight_m = 5.0\n", "too short"),
        ("start = [0.0]\n[[leg]]\nstraight_m = 50.0\n", "start must be [x, y]"),
        ("start = [0.0, 0.0]\n", "needs at least one [[leg]]"),
        ('start = [0.0, 0.0]\n[[leg]]\nturn = "up"\n', 'turn must be "left" or "right"'),
        ('start = [0.0, 0.0]\n[[leg]]\nstraight_m = 50\nturn = "left"\n', "exactly one"),
        ("start = [0.0, 0.0]\nspeed = 3\n[[leg]]\nstraight_m = 50\n", "unknown key(s) speed"),
        ("start = [0.0, 0.0\n", "not valid TOML"),
    ],
)
def test_bad_route_files(tmp_path, text, says, capsys):
    route = tmp_path / "r.toml"
    route.write_text(text, encoding="utf-8")
    code = main(["track", "--route", str(route), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and says in err
    assert not (tmp_path / "run").exists()  # refused before anything was built


def test_help_names_the_modes(capsys):
    code = main(["track", "--help"])
    assert code == 0 and "standoff" in capsys.readouterr().out
