"""A campaign on a local Ray instance: 4 short missions, a worker killed mid-task, the results
table, the resume of a half-finished campaign (same metrics bit for bit), a replay command."""

from __future__ import annotations

import json
import os
import shlex
import signal
import threading
import time
from pathlib import Path

import pytest

from orbitscan.app.campaign import parse_campaign, run_campaign
from orbitscan.app.campaign.cluster import ray_session
from orbitscan.app.campaign.tasks import run_mission
from orbitscan.cli import main
from orbitscan.io.campaign_results import (
    PARTS_DIR,
    RESULTS_FILE,
    flatten_metrics,
    metric_columns,
    read_results,
    write_rows,
)

# Short missions: 4 photos, small video, the true marker positions as the detector.
TINY = """
name = "tiny"
seeds = [5]
images = "none"
[fly]
shots = 4
detector = "truth"
video_size = [160, 120]
still_size = [64, 48]
[factors]
wind_speed_m_s = [0.0, 2.0]
sun_elevation_deg = [50.0, 30.0]
gust_ratio = [0.3]
"""


@pytest.fixture(scope="module")
def ray_local():
    with ray_session(workers=2) as session:
        yield session


def killing_once(marker: Path, victim: int):
    """The mission task, except that mission ``victim`` kills its own worker process in
    flight the first time it runs (once its flight log has begun): Ray must retry it."""

    def task(job):
        if job.index == victim and not marker.exists():
            marker.write_text("killed once\n")
            log = Path(job.out_dir) / "runs" / job.mission_id / "flight.jsonl"

            def kill_when_flying() -> None:
                while not log.exists():
                    time.sleep(0.05)
                os.kill(os.getpid(), signal.SIGKILL)

            threading.Thread(target=kill_when_flying, daemon=True).start()
        return run_mission(job)

    return task


@pytest.fixture(scope="module")
def campaign_dir(ray_local, tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "tiny"
    marker = out.parent / "killed.marker"
    campaign = parse_campaign(TINY, source="tiny.toml")
    seen = []
    outcome = run_campaign(
        campaign, out, progress=seen.append, mission_fn=killing_once(marker, victim=1)
    )
    assert marker.exists()  # the worker was killed once
    return out, campaign, outcome, seen


def test_four_missions_one_row_each_after_a_killed_worker(campaign_dir):
    out, campaign, outcome, seen = campaign_dir
    assert (outcome.missions, outcome.ran, outcome.resumed) == (4, 4, 0)
    t = read_results(out)
    rows = t.to_pylist()
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert [r["mission_id"] for r in rows] == [m.mission_id for m in campaign.missions]
    assert all(r["ok"] and r["land_reason"] == "round complete" and r["error"] == "" for r in rows)
    # the killed mission ran twice and still has exactly one row
    assert [r["attempts"] for r in rows] == [1, 2, 1, 1]
    assert all(r["metric.images"] >= 4 for r in rows)
    assert {r["factor.wind_speed_m_s"] for r in rows} == {0.0, 2.0}
    assert all(r["wall_s"] > 0 and r["cpu_s"] > 0 and r["worker_max_rss_mb"] > 50 for r in rows)
    assert all(r["code_version"].startswith("0.") and r["seed"] == 5 for r in rows)
    assert "metric.radial_error_rms_pct" in metric_columns(t)
    # compacted at the end; the progress went up to 4 done of 4
    assert (out / RESULTS_FILE).is_file() and not list((out / PARTS_DIR).glob("*.parquet"))
    assert seen[-1]["done"] == 4 and seen[-1]["total"] == 4 and seen[-1]["failed"] == 0
    # each run folder keeps the flight log, not the photos nor a report page (the campaign's
    # report replaces it: mission_report = false by default)
    for r in rows:
        run = out / "runs" / r["mission_id"]
        assert (run / "flight.jsonl").is_file() and (run / "poses.csv").is_file()
        assert not list(run.glob("images/*.jpg"))
        assert not (run / "report.html").exists()


def test_resume_runs_only_the_missing_rows_with_the_same_metrics(campaign_dir, capsys):
    out, _, _, _ = campaign_dir
    before = read_results(out).to_pylist()
    lost = before[2]
    write_rows(out / RESULTS_FILE, [r for r in before if r["mission_id"] != lost["mission_id"]])
    campaign_file = out.parent / "tiny.toml"
    campaign_file.write_text(TINY)
    # without --resume an earlier campaign in --out is refused
    assert main(["campaign", "run", str(campaign_file), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    rc = main(["campaign", "run", str(campaign_file), "--out", str(out), "--resume", "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    summary = json.loads(captured.out)
    assert (summary["ran"], summary["resumed"], summary["ok"]) == (1, 3, 1)
    after = {r["mission_id"]: r for r in read_results(out).to_pylist()}
    assert len(after) == 4
    again = after[lost["mission_id"]]
    metrics = [k for k in lost if k.startswith("metric.")]
    # the same mission on another worker, after other missions: bit for bit
    assert {k: again[k] for k in metrics} == {k: lost[k] for k in metrics}


def test_replay_command_flies_the_same_mission(campaign_dir, capsys):
    out, _, _, _ = campaign_dir
    row = read_results(out).to_pylist()[0]
    args = shlex.split(row["replay"])
    assert args[:2] == ["orbitscan", "fly"]
    assert main([*args[1:], "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (Path(summary["run_dir"]) / "report.html").is_file()  # a replay writes its page
    replayed = flatten_metrics(summary, skip=("wall_s", "run_dir"))
    expected = {k: v for k, v in row.items() if k.startswith("metric.") and v is not None}
    assert replayed == expected


def test_report_page_of_the_campaign(campaign_dir, capsys):
    pytest.importorskip("orbitscan.io.campaign_report")
    out, _, _, _ = campaign_dir
    report_dir = out.parent / "report"
    assert main(["campaign", "report", str(out), "--out", str(report_dir)]) == 0
    pages = list(report_dir.glob("*.html"))
    assert pages and "tiny" in pages[0].read_text(encoding="utf-8")


def test_a_task_larger_than_ray_memory_is_refused(ray_local, tmp_path):
    huge = parse_campaign(TINY.replace('name = "tiny"', 'name = "huge"\nmemory_mb = 256000'))
    with pytest.raises(ValueError, match="declares 256000 MB but Ray has"):
        run_campaign(huge, tmp_path / "huge")
    assert not (tmp_path / "huge" / "runs").exists()
