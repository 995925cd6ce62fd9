"""Smoke tests of `orbitscan calibrate` and `orbitscan detect`."""

from __future__ import annotations

import json
from pathlib import Path

import cv2

from orbitscan.cli import main
from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame


def _write(path: Path, rgb) -> Path:  # type: ignore[no-untyped-def]
    cv2.imwrite(str(path), rgb[..., ::-1])
    return path


def test_calibrate_and_detect(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    ref = make_synthetic_frame(
        SyntheticParams(
            width_px=400,
            height_px=300,
            n_balls=1,
            n_shadowed=0,
            radius_px=(40.0, 40.0),
            n_distractors=0,
            n_specks=0,
        ),
        seed=99,
    )
    ref_path = _write(tmp_path / "ref.png", ref.image)
    calib = tmp_path / "calib.toml"
    assert main(["calibrate", str(ref_path), "-o", str(calib)]) == 0
    assert calib.is_file() and "mean_rgb" in calib.read_text()
    b = ref.balls[0]
    assert (
        main(["calibrate", str(ref_path), "--point", f"{b.u:.0f},{b.v:.0f}", "-o", str(calib)]) == 0
    )
    frame = make_synthetic_frame(
        SyntheticParams(
            width_px=640, height_px=480, n_balls=3, n_shadowed=1, radius_px=(10.0, 14.0)
        ),
        seed=2,
    )
    img = _write(tmp_path / "frame.png", frame.image)
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"not a jpeg")
    capsys.readouterr()
    code = main(
        [
            "detect",
            str(img),
            str(bad),
            "--calibration",
            str(calib),
            "--json",
            "--min-radius",
            "6",
            "--overlay",
            str(tmp_path / "ov"),
        ]
    )
    out = capsys.readouterr()
    assert code == 2
    assert "broken.jpg" in out.err and "cannot be decoded" in out.err and "Traceback" not in out.err
    doc = json.loads(out.out)
    assert doc["image"].endswith("frame.png") and len(doc["markers"]) == 3
    assert set(doc["markers"][0]) >= {"u", "v", "radius_px", "circularity", "score"}
    assert (tmp_path / "ov" / "frame_markers.png").is_file()
    assert main(["detect", str(img), "--calibration", str(calib), "--method", "paper"]) == 0
    assert "marker(s)" in capsys.readouterr().out
    assert main(["detect", str(img), "--calibration", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_calibrate_warns_when_the_ground_has_the_balls_colour(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # a yellow ball on grass striped with the ball's own colour: no colour test tells them apart
    import numpy as np

    h, w = 300, 400
    hsv = np.zeros((h, w, 3), np.uint8)
    hsv[..., 0], hsv[..., 1], hsv[..., 2] = 60, 160, 90
    hsv[:, (np.arange(w) // 6) % 8 == 0] = (40, 215, 160)
    cv2.circle(hsv, (200, 150), 40, (40, 215, 200), -1)
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB_FULL)
    ref_path = _write(tmp_path / "ref.png", rgb)
    assert (
        main(["calibrate", str(ref_path), "--point", "200,150", "-o", str(tmp_path / "c.toml")])
        == 0
    )
    err = capsys.readouterr().err
    assert "warning:" in err and "cannot be shut out" in err
