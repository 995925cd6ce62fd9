"""Replay of a finished run: the timeline from flight.jsonl, the run picker, the run's files."""

from __future__ import annotations

from dashboard_helpers import fake_factory, guard_for_tests, operator_client, short_config

from orbitscan.cli import main
from orbitscan.dashboard.replay import find_runs, load_replay
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession
from orbitscan.io.flightlog import read_flight_log


def test_the_replay_holds_every_frame_command_and_photo(finished_run):
    records = read_flight_log(finished_run / "flight.jsonl")
    kinds = [r["kind"] for r in records]
    r = load_replay(finished_run)
    assert len(r["timeline"]) == kinds.count("frame") > 0
    assert len(r["commands"]) == kinds.count("command")
    assert len(r["photos"]) == kinds.count("photo") == r["summary"]["images"] >= 8
    assert r["commands"][-1]["label"] == "LAND: round complete"
    assert r["t0_s"] <= r["timeline"][0]["t_s"] and r["t1_s"] >= r["commands"][-1]["t_s"]
    first = r["timeline"][0]
    assert (first["width"], first["height"]) == (160, 120) and len(first["markers_uv"]) >= 2
    assert first["segment"] is not None and first["y_t0"] == first["y_t"]  # the baseline frame
    # the photo shown at each moment is the newest one taken by then
    for e in r["timeline"]:
        assert e["photo"] == -1 or r["photos"][e["photo"]]["t_s"] <= e["t_s"] + 1e-6
    assert r["timeline"][-1]["photo"] == len(r["photos"]) - 1
    assert r["photos"][0]["url"] == "/runs/statue/images/IMG_0001.jpg"
    assert r["report"] == "/runs/statue/report.html"
    assert r["model"] == "/runs/statue/model/cloud.ply"
    assert len(r["path"]) == r["timeline"][-1]["path_n"]
    assert [x["name"] for x in find_runs(finished_run.parent)] == ["statue"]


def test_the_api_lists_replays_and_serves_the_run_files(finished_run, tmp_path):
    session = FlightSession(
        short_config(tmp_path / "live"), vehicle_factory=fake_factory, runs_dir=finished_run.parent
    )
    guard = guard_for_tests()
    app = create_app(session, guard=guard, replay="statue")
    with operator_client(app, guard) as client:
        assert '<meta name="orbitscan-replay" content="statue">' in client.get("/").text
        runs = client.get("/api/runs").json()["runs"]
        assert [r["name"] for r in runs] == ["statue"] and runs[0]["images"] >= 8
        replay = client.get("/api/replay/statue").json()
        assert replay["name"] == "statue" and replay["timeline"]
        photo = client.get(replay["photos"][0]["url"])
        assert photo.status_code == 200 and photo.content[:2] == b"\xff\xd8"
        assert client.get("/runs/statue/report.html").status_code == 200
        for bad in ("not-a-run", "..", ".hidden", "nope", "statue%2f.."):
            assert client.get(f"/api/replay/{bad}").status_code == 404, bad
        assert client.get("/runs/statue/../../etc/passwd").status_code == 404
        assert client.get("/runs/..%2f..%2fetc/passwd").status_code == 404


def test_cli_replay_needs_a_run_folder(capsys, tmp_path, finished_run, monkeypatch):
    import uvicorn

    assert main(["dashboard", "--replay", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "no flight.jsonl there" in err and len(err.strip().splitlines()) == 1
    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(app=app))
    assert main(["dashboard", "--fast", "--port", "18765", "--replay", str(finished_run)]) == 0
    assert seen["app"].state.session.runs_dir == finished_run.parent.resolve()
