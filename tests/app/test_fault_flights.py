"""Every injected fault ends in a valid run folder and a landed drone (simulator, small images);
a full disk stops the flight and its error is the one reported."""

from __future__ import annotations

import asyncio
import errno
from dataclasses import replace
from pathlib import Path

import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.runner import run_flight
from orbitscan.io.dataset import DatasetWriter
from orbitscan.io.dataset_repair import check_dataset
from orbitscan.io.flightlog import read_flight_log

SMALL = {"detector": "truth", "video_size": (160, 120), "still_size": (160, 120)}


def _cfg(out: Path, *faults: str, fraction: float = 0.5):
    cfg = load_fly_config(shots=16, out=str(out), **SMALL)
    mission = {**cfg.mission, "round_fraction": fraction, "overlap": 0.0}
    return replace(cfg, mission=mission, faults=parse_faults(faults))


def test_bad_photos_hidden_markers_and_a_gust_end_landed_in_a_valid_folder(tmp_path: Path):
    run = tmp_path / "run"
    # capture runs from about 9 s; the markers go at 17-19 s, the gust blows 22-30 s
    faults = ("blur-photo@2", "dark-photo@3", "markers-hidden@17-19", "gust@22")
    cfg = _cfg(run, *faults)
    cfg = replace(cfg, mission={**cfg.mission, "lost_timeout_s": 8.0})  # a short search
    s = asyncio.run(run_flight(cfg)).summary
    assert s["landed"]
    struck = {(e["fault"], e["action"]) for e in s["faults_injected"]}
    assert {("blur-photo@2", "photo"), ("dark-photo@3", "photo")} <= struck
    assert {("markers-hidden@17-19", "start"), ("gust@22", "start")} <= struck
    assert check_dataset(run).ok
    frames = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "frame"]
    hidden = [f for f in frames if 17.3 < f["t_s"] < 18.9]
    assert hidden and all(f["phase"] == "lost" for f in hidden)
    assert any(f["phase"] != "lost" for f in frames if 19.5 < f["t_s"] < 22.0)  # found again
    assert any(f["phase"] == "wind_hold" for f in frames), "the gust did not hold the mission"


def test_a_full_disk_mid_flight_lands_reports_its_own_error_and_leaves_no_tmp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    run = tmp_path / "run"
    add = DatasetWriter.add

    def filling(self: DatasetWriter, photo):
        if self.count >= 2:  # the third photo finds the disk full, and so does the clean-up
            monkeypatch.setattr(
                "orbitscan.io.dataset.write_text_atomic",
                lambda *a: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")),
            )
            raise OSError(errno.ENOSPC, "No space left on device")
        return add(self, photo)

    monkeypatch.setattr(DatasetWriter, "add", filling)
    with pytest.raises(OSError) as info:
        asyncio.run(run_flight(_cfg(run, fraction=0.4)))
    assert info.value.errno == errno.ENOSPC
    records = read_flight_log(run / "flight.jsonl")
    summary = records[-1]
    assert summary["message"] == "summary" and summary["landed"] and summary["images"] == 2
    assert "No space left" in summary["land_reason"]
    assert any("dataset" in w for w in summary["not_written"])
    assert not list(run.rglob("*.tmp"))
    assert check_dataset(run).ok
