"""A run folder flown again: refused, replaced whole (its models too), or kept to resume."""

from __future__ import annotations

from pathlib import Path

import pytest

from orbitscan.app.prepare import open_run_folder
from orbitscan.io.run_folder import describe_run, holds_run


def _earlier_run(run: Path) -> None:
    for sub in ("images", "colmap/sparse/0", "model", "plots"):
        (run / sub).mkdir(parents=True)
    (run / "images" / "IMG_0001.jpg").write_bytes(b"\xff\xd8")
    (run / "poses.csv").write_text("image,t_s\nIMG_0001.jpg,1.0\n", encoding="utf-8")
    (run / "mission.json").write_text("{}", encoding="utf-8")
    (run / "notes.txt").write_text("mine", encoding="utf-8")


def test_new_refuses_replace_removes_the_run_and_its_models_resume_keeps_it(tmp_path: Path):
    run = tmp_path / "run"
    _earlier_run(run)
    assert holds_run(run)  # a run without its flight log (the dashboard's old bug) is one too
    assert describe_run(run) == "1 photo, a reconstruction (colmap/, model/)"
    with pytest.raises(ValueError, match="holds an earlier run.*--resume.*--overwrite"):
        open_run_folder(run, "new")
    assert (run / "poses.csv").is_file()
    open_run_folder(run, "resume")
    assert (run / "images" / "IMG_0001.jpg").is_file()
    open_run_folder(run, "replace")
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]
    assert not holds_run(run)
    open_run_folder(run, "new")  # nothing left to refuse
    with pytest.raises(ValueError, match="no run to resume"):
        open_run_folder(run, "resume")
