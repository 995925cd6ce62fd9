"""`orbitscan reconstruct`: one-line errors with exit 2, JSON report on a small rendered orbit."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from orbitscan.cli import main


def _make_orbit_run():  # the MuJoCo box orbit of tests/io/test_reconstruct.py
    path = Path(__file__).resolve().parents[1] / "io" / "test_reconstruct.py"
    spec = importlib.util.spec_from_file_location("_orbitscan_recon_scene", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.make_orbit_run


def _one_line_error(capsys: pytest.CaptureFixture[str], needle: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("orbitscan: error:"), err
    assert needle in err
    assert "Traceback" not in err


def test_missing_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reconstruct", str(tmp_path / "nope")]) == 2
    _one_line_error(capsys, "does not exist")


def test_no_images(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "images").mkdir()
    assert main(["reconstruct", str(tmp_path)]) == 2
    _one_line_error(capsys, "no JPEG images")


def test_corrupt_jpeg(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "IMG_0001.jpg").write_bytes(b"\xff\xd8\xff garbage")
    assert main(["reconstruct", str(tmp_path)]) == 2
    _one_line_error(capsys, "IMG_0001.jpg: not a readable JPEG")


def test_missing_exif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "images").mkdir()
    Image.fromarray(np.zeros((30, 40, 3), np.uint8)).save(tmp_path / "images" / "IMG_0001.jpg")
    assert main(["reconstruct", str(tmp_path)]) == 2
    _one_line_error(capsys, "no EXIF focal length")


def test_bad_matcher(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reconstruct", str(tmp_path), "--matcher", "vocab"]) == 2
    _one_line_error(capsys, "matcher must be one of sequential, exhaustive")


def test_bad_point_filter(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reconstruct", str(tmp_path), "--min-tri-angle", "95"]) == 2
    _one_line_error(capsys, "min_tri_angle_deg must be in [0, 90), got 95.0")


def test_bad_quality(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reconstruct", str(tmp_path), "--quality", "ultra"]) == 2
    _one_line_error(capsys, "--quality must be one of draft, normal, high, got 'ultra'")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _make_orbit_run()(tmp_path_factory.mktemp("cli") / "run", n_images=16)


def test_json_report_on_small_orbit(small_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = small_run
    code = main(
        [
            "reconstruct",
            str(run),
            "--json",
            "--no-dense",
            "--max-features",
            "1500",
            "--overlap",
            "4",
        ]
    )
    out = capsys.readouterr().out
    report = json.loads(out)
    assert code == 0, report["problems"]
    assert report["images_total"] == 16
    assert report["images_registered"] == 16
    assert report["models"] == 1
    assert report["pairs"] == 16 * 4  # cyclic neighbours; the spatial ones coincide
    assert 0 < report["reprojection_error_px"] < 1.0
    assert report["points"] > 100
    assert report["points"] < report["points_mapped"]  # the point filter dropped some
    assert report["min_track_length"] == 3 and report["max_point_error_px"] == 1.0
    assert 0 < report["accuracy_frac_within_1cm_mapped"] <= 1
    assert set(report["stage_cpu_s"]) == set(report["stage_wall_s"])
    assert report["mean_track_length"] > 2
    assert report["wall_s"] > 0
    assert report["camera_rmse_pct_radius"] < 1.0
    assert 0 < report["accuracy_frac_within_1cm"] <= 1
    assert 0 < report["completeness_frac"] <= 1
    assert (run / "colmap" / "report.json").is_file()


def test_summary_text(small_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The flight wrote report.html; the reconstruction adds its section and keeps the rest.
    flight_page = "<!doctype html><html><body><h1>Flight report: run</h1><p>flown</p>"
    (small_run / "report.html").write_text(flight_page + "</body></html>", encoding="utf-8")
    code = main(
        [
            "reconstruct",
            str(small_run),
            "--no-dense",
            "--matcher",
            "exhaustive",
            "--max-features",
            "1200",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "Reconstruction complete: 16/16 images registered, 1 model(s)" in out
    assert "camera centres: RMSE" in out
    assert "colmap/cloud.ply" in out
    page = (small_run / "report.html").read_text(encoding="utf-8")
    assert page.startswith(flight_page) and page.endswith("</body></html>")
    assert page.count("<!-- orbitscan:reconstruction -->") == 1
    assert "Reconstruction (COLMAP): complete" in page
    assert "<td>16 / 16</td>" in page
