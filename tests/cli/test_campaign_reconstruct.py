"""`orbitscan campaign reconstruct`: a run folder reconstructed as a Ray task, its row in the
campaign table (kind "reconstruct"), and the --json summary."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from orbitscan.cli import main
from orbitscan.io.campaign_results import read_results


def _make_orbit_run():  # the MuJoCo box orbit of tests/io/test_reconstruct.py
    path = Path(__file__).resolve().parents[1] / "io" / "test_reconstruct.py"
    spec = importlib.util.spec_from_file_location("_orbitscan_recon_scene_c", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.make_orbit_run


def test_batch_reconstruction_row_and_json(tmp_path, capsys):
    run = _make_orbit_run()(tmp_path / "run", n_images=16)
    out = tmp_path / "batch"
    rc = main(["campaign", "reconstruct", str(run), "--out", str(out), "--no-dense",
               "--workers", "1", "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    summary = json.loads(captured.out)
    assert (summary["missions"], summary["ran"], summary["ok"]) == (1, 1, 1)
    rows = read_results(out).to_pylist()
    assert len(rows) == 1
    row = rows[0]
    assert row["kind"] == "reconstruct" and row["ok"] and row["error"] == ""
    assert row["metric.images_total"] == 16 and row["metric.images_registered"] == 16
    assert row["metric.points"] > 100 and row["factor.run"] == "run"
    assert row["replay"].startswith("orbitscan reconstruct ") and "--no-dense" in row["replay"]
    assert (run / "colmap" / "report.json").is_file()
