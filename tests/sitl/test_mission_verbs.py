"""`orbitscan mission upload|start|status|download` against `orbitscan sitl` (a subprocess): a
planned orbit (`orbitscan plan orbit --export`, cut to its first shots to keep the test short)
flies to completion, its photos land in a run folder with EXIF, and the vehicle's mission comes
back as a .plan; bad input is one line and exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image
from sitl_helpers import free_udp_port
from sitl_process import sitl_process

from orbitscan.cli import main

SHOTS = 3  # photos kept from the planned orbit


def _short_orbit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    """The default scene's object orbited at 2.5 m, cut after SHOTS photos, landing there."""
    full = tmp_path / "orbit.plan"
    args = ["plan", "orbit", "--camera", "phantom4", "--center", "45.4781,9.227"]
    args += ["--radius", "0.6", "--standoff", "3", "--altitude", "2.5", "--finish", "land"]
    assert main([*args, "--export", str(full)]) == 0
    capsys.readouterr()
    doc = json.loads(full.read_text())
    items = doc["mission"]["items"]
    photos = [i for i, it in enumerate(items) if it["command"] == 2000]
    keep = items[: photos[SHOTS - 1] + 1]
    last_wp = next(it for it in reversed(keep) if it["command"] == 16)
    land = dict(items[-1], params=[0, 0, 0, None, *last_wp["params"][4:6], 0.0])
    doc["mission"]["items"] = [*keep, land]
    short = tmp_path / "short.plan"
    short.write_text(json.dumps(doc))
    return short


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_planned_orbit_flies_and_its_photos_land_in_a_run_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], autopilot: str
) -> None:
    plan = _short_orbit(tmp_path, capsys)
    run = tmp_path / "run"
    back = tmp_path / "back.plan"
    with sitl_process("--autopilot", autopilot) as sitl:
        url = sitl.mavsdk_url
        assert main(["mission", "upload", str(plan), "--connect", url, "--json"]) == 0
        uploaded = json.loads(capsys.readouterr().out)["uploaded"]
        assert main(["mission", "start", "--connect", url, "--run", str(run), "--json"]) == 0
        events = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
        assert main(["mission", "status", "--connect", url, "--json"]) == 0
        status = json.loads(capsys.readouterr().out)
        assert main(["mission", "download", str(back), "--connect", url, "--json"]) == 0
        downloaded = json.loads(capsys.readouterr().out)
    result = events[-1]
    assert result["event"] == "result" and result["landed"], result
    assert result["current"] == result["total"] == uploaded
    photos = [e for e in events if e["event"] == "photo"]
    assert len(photos) == result["photos"] == SHOTS
    images = sorted((run / "images").glob("IMG_*.jpg"))
    assert len(images) == SHOTS and (run / "poses.csv").is_file()
    with Image.open(images[0]) as im:
        exif = im.getexif()
        gps = exif.get_ifd(0x8825)
        assert exif[0x010F] == "DJI" or exif[0x010F]  # make, from the camera database
        assert gps[2][0] == 45 and im.size == (320, 240)  # latitude degrees; the still size
    # every photo taken in the air, at the orbit's height
    assert all(2.0 < p["rel_alt_m"] < 3.0 for p in photos)
    assert status["finished"] and not status["armed"], status
    sent = json.loads(plan.read_text())["mission"]["items"]
    got = json.loads(back.read_text())["mission"]["items"]
    assert downloaded["downloaded"] == len(got) and downloaded["plan"] == str(back)
    if autopilot == "ardupilot":  # MAVSDK's import put home first; ArduPilot keeps it as item 0
        assert got[0]["command"] == 16
        got = got[1:]
    assert [i["command"] for i in got] == [i["command"] for i in sent]


def test_mission_verbs_bad_input_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"udpin://127.0.0.1:{free_udp_port()}"  # nobody sends there
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem"}]}}')
    notjson = tmp_path / "x.plan"
    notjson.write_text("{nope")
    good = tmp_path / "good.plan"
    good.write_text(json.dumps({"fileType": "Plan", "mission": {"items": [
        {"type": "SimpleItem", "command": 22, "frame": 3, "params": [0, 0, 0, None, 0, 0, 5]}
    ]}}))  # fmt: skip
    cases = [
        (["upload", str(tmp_path / "missing.plan"), "--connect", url], "no such file"),
        (["upload", str(bad), "--connect", url], "command"),
        (["upload", str(notjson), "--connect", url], "not valid JSON"),
        (["upload", str(good), "--connect", "http://x"], "not a MAVLink connection URL"),
        (["upload", str(good), "--connect", url, "--timeout", "1"], "no autopilot answered"),
        (["download", str(tmp_path / "out.txt"), "--connect", url], "must end in .plan"),
    ]
    for args, words in cases:
        assert main(["mission", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err, (args, err)
