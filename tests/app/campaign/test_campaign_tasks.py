"""What a campaign task skips: fsync inside ``without_fsync`` (io/atomic.py), the report
page of a flight whose config says ``report=False`` (app/summary.py); and how many simulator
worlds its worker keeps."""

from __future__ import annotations

import os
from pathlib import Path

from orbitscan.app.summary import finish_outputs
from orbitscan.io.atomic import append_durable, without_fsync, write_text_atomic
from orbitscan.sim.scene import load_scene


def test_without_fsync_keeps_the_writes_and_skips_the_flushes(tmp_path, monkeypatch):
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd) or real(fd))
    write_text_atomic(tmp_path / "a.txt", "one\n")
    durable = len(calls)
    assert durable >= 2  # the file, then its folder
    with without_fsync():
        write_text_atomic(tmp_path / "a.txt", "two\n")
        append_durable(tmp_path / "b.csv", "1\n", header="n\n")
    assert len(calls) == durable
    assert (tmp_path / "a.txt").read_text() == "two\n"
    assert (tmp_path / "b.csv").read_text() == "n\n1\n"
    assert not list(tmp_path.glob("*.tmp"))
    append_durable(tmp_path / "b.csv", "2\n")  # after the block: flushed again
    assert len(calls) == durable + 1


def test_finish_outputs_without_the_report(tmp_path):
    scene = load_scene()
    finish_outputs(tmp_path, scene, {}, report=False)
    assert (tmp_path / "truth" / "object.ply").is_file()  # the reconstruction check's truth
    assert not (tmp_path / "report.html").exists()


def test_a_worker_keeps_every_world_of_a_small_campaign_and_one_of_a_large():
    from orbitscan.app.campaign import load_campaign
    from orbitscan.app.campaign.tasks import kept_worlds_for, world_group

    here = Path(__file__).resolve().parents[3] / "benchmarks" / "campaigns"
    groups = {}
    for name in ("throughput", "l9_controllers", "smoke"):
        missions = load_campaign(here / f"{name}.toml").missions
        groups[name] = {world_group(m.fly, m.scene) for m in missions}
    # throughput: 2 winds x 2 suns: the wind is physics, the sun is in the model: 2 worlds
    assert len(groups["throughput"]) == 2 and kept_worlds_for(2) == 2
    # the L9 design: 3 scenes x 3 suns (the controller is no part of the world): 9 worlds
    assert len(groups["l9_controllers"]) == 9 and kept_worlds_for(9) == 1
    assert kept_worlds_for(len(groups["smoke"])) == 1
