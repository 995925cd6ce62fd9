"""Smoke tests of `orbitscan fly` argument handling (no flight: each fails before take-off)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orbitscan.cli import main


def test_fly_bad_connect_url_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    rc = main(["fly", "--connect", "bogus://nowhere", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "--connect bogus://nowhere" in err and "Traceback" not in err


def test_fly_missing_calibration_file_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    missing = tmp_path / "nope.json"
    rc = main(["fly", "--calibration", str(missing), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2 and "--calibration" in err and "nope.json" in err
    assert not (tmp_path / "run" / "flight.jsonl").exists()


def test_fly_video_without_connect_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    rc = main(["fly", "--video", "udp://127.0.0.1:5600", "--out", str(tmp_path / "run")])
    assert rc == 2 and "--connect" in capsys.readouterr().err


def test_fly_shots_and_step_exclusive(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    rc = main(["fly", "--shots", "8", "--step-deg", "10", "--out", str(tmp_path / "run")])
    assert rc == 2 and "--shots" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--force", "gps"], "need --connect URL"),
        (["--system-id", "3"], "need --connect URL"),
        (["--geofence", "max-height=60"], "need --connect URL"),
        (["--connect", "udpin://127.0.0.1:14540", "--force", "wings"], "not a pre-flight check"),
        (["--connect", "udpin://127.0.0.1:14540", "--system-id", "0"], "--system-id 0"),
        (["--connect", "udpin://127.0.0.1:14540", "--geofence", "max-height=nan"], "max_height"),
    ],
)
def test_fly_mavlink_flags_checked_as_track_checks_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], says: str
):
    """The MAVLink flags fly and track share (cli/common.py's MavlinkFlags) are refused the same
    way by both, on the ground: no run folder is made."""
    rc = main(["fly", *args, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and says in err and err.startswith("orbitscan: error:")
    assert not (tmp_path / "run").exists()
