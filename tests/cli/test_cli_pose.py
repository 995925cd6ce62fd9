"""`orbitscan pose`: --points, --lines and `relative`, JSON keys and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from orbitscan.cli import main
from orbitscan.core.frames import transform_points, world_from_camera, yaw_from_heading_deg
from orbitscan.io.cameras import find_camera

K = find_camera("phantom4").intrinsics
POSE = world_from_camera(
    [3.0, -22.0, 14.0], yaw_from_heading_deg(10.0), math.radians(-32.0), gimbal_roll=0.05
)
ABSOLUTE_KEYS = {
    "heading_deg",
    "pitch_deg",
    "roll_deg",
    "position_m",
    "height_m",
    "reprojection_rms_px",
    "inliers",
}
RELATIVE_KEYS = {
    "rotation_deg",
    "heading_deg",
    "pitch_deg",
    "roll_deg",
    "translation_dir",
    "inliers",
}


def _write(path: Path, header: str, rows: np.ndarray) -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows))
    return path


@pytest.fixture
def points_csv(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    pts = rng.uniform([-8, -8, 0], [8, 8, 6], (30, 3))
    uv = K.project(transform_points(np.linalg.inv(POSE), pts)) + rng.normal(0, 0.5, (30, 2))
    uv[:3] = rng.uniform(0, 3000, (3, 2))  # outliers
    return _write(tmp_path / "p.csv", "x,y,z,u,v", np.hstack([pts, uv]))


@pytest.fixture
def lines_csv(tmp_path: Path) -> Path:
    rng = np.random.default_rng(1)
    ends = rng.uniform([-8, -8, 0], [8, 8, 6], (20, 2, 3))
    cam = transform_points(np.linalg.inv(POSE), ends.reshape(-1, 3)).reshape(20, 2, 3)
    on = cam[:, :1] + np.array([0.1, 0.8])[None, :, None] * (cam[:, 1:] - cam[:, :1])
    uv = K.project(on.reshape(-1, 3)).reshape(20, 4) + rng.normal(0, 0.5, (20, 4))
    return _write(
        tmp_path / "l.csv", "x1,y1,z1,x2,y2,z2,u1,v1,u2,v2", np.hstack([ends.reshape(20, 6), uv])
    )


def _json(capsys: pytest.CaptureFixture[str], args: list[str]) -> dict:
    assert main(args) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("kind", ["points", "lines"])
def test_absolute_pose_json(
    kind: str, points_csv: Path, lines_csv: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = points_csv if kind == "points" else lines_csv
    out = _json(capsys, ["pose", "--camera", "phantom4", f"--{kind}", str(path), "--json"])
    assert set(out) >= ABSOLUTE_KEYS
    assert out["heading_deg"] == pytest.approx(10.0, abs=0.2)
    assert out["pitch_deg"] == pytest.approx(-32.0, abs=0.2)
    assert out["roll_deg"] == pytest.approx(math.degrees(0.05), abs=0.2)
    assert out["position_m"] == pytest.approx([3.0, -22.0, 14.0], abs=0.15)
    assert out["height_m"] == pytest.approx(14.0, abs=0.1)
    assert 0 < out["reprojection_rms_px"] < 1.5
    assert out["inliers"] == (27 if kind == "points" else 20)


def test_absolute_pose_table_and_camera_file(
    points_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["pose", "--camera", "phantom4", "--points", str(points_csv)]) == 0
    text = capsys.readouterr().out
    assert "heading" in text and "27 of 30" in text
    extra = tmp_path / "cams.toml"
    extra.write_text(
        "[camera.mycam]\nname='My cam'\nmake='X'\nmodel='Y'\nsensor_width_mm=6.17\n"
        "sensor_height_mm=4.55\nfocal_mm=3.61\nwidth_px=4000\nheight_px=3000\n"
    )
    out = _json(
        capsys,
        [
            "pose",
            "--camera",
            "mycam",
            "--camera-file",
            str(extra),
            "--points",
            str(points_csv),
            "--json",
        ],
    )
    assert out["heading_deg"] == pytest.approx(10.0, abs=0.2)


@pytest.fixture(scope="module")
def photo_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, np.ndarray]:
    from orbitscan.sim.scene import load_scene
    from orbitscan.sim.world import SimWorld, look_at

    target = np.array([0.0, 0.0, 2.0])
    eyes = [target + np.array([0.0, -18.0, 9.0]), target + np.array([5.0, -17.0, 9.5])]
    poses = [look_at(e, target) for e in eyes]
    k = K.scaled(640, 480)
    folder = tmp_path_factory.mktemp("pair")
    paths = [folder / "A.jpg", folder / "B.jpg"]
    with SimWorld(load_scene("building"), offscreen_size=(640, 480), shadow_size=2048) as world:
        for t, path in zip(poses, paths, strict=True):
            img = world.render(t, k, truth=False).image
            cv2.imwrite(str(path), img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    return paths[0], paths[1], np.linalg.inv(poses[0]) @ poses[1]


def test_relative_pose_json(photo_pair, capsys: pytest.CaptureFixture[str]) -> None:
    from orbitscan.core.pose import rotation_angle_deg

    a, b, a_from_b = photo_pair
    out = _json(capsys, ["pose", "relative", str(a), str(b), "--camera", "phantom4", "--json"])
    assert set(out) >= RELATIVE_KEYS
    assert out["rotation_deg"] == pytest.approx(rotation_angle_deg(a_from_b), abs=0.15)
    truth = a_from_b[:3, 3] / np.linalg.norm(a_from_b[:3, 3])
    assert np.dot(out["translation_dir"], truth) > math.cos(math.radians(1.0))
    assert np.linalg.norm(out["translation_dir"]) == pytest.approx(1.0)
    assert out["inliers"] > 50
    assert main(["pose", "relative", str(a), str(b), "--camera", "phantom4"]) == 0
    assert "rotation" in capsys.readouterr().out


def _one_error_line(capsys: pytest.CaptureFixture[str], args: list[str], *words: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("orbitscan: error:"), err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("x,y,z,u\n1,2,3,4\n", ["header"]),
        ("x,y,z,u,v\n1,2,3,4\n", ["line 2", "4 fields"]),
        ("x,y,z,u,v\n1,2,3,4,abc\n", ["line 2", "'abc'"]),
        ("x,y,z,u,v\n1,2,3,4,nan\n", ["line 2", "finite"]),
        ("x,y,z,u,v\n1,2,3,4,5\n2,3,4,5,6\n3,4,5,6,7\n", ["3 points", "at least 4"]),
        ("", ["empty"]),
    ],
)
def test_bad_points_file(
    text: str, words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    _one_error_line(capsys, ["pose", "--camera", "phantom4", "--points", str(path)], *words)


def test_bad_lines_and_images(
    tmp_path: Path, lines_csv: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    two = tmp_path / "two.csv"
    two.write_text("\n".join(lines_csv.read_text().splitlines()[:3]))
    _one_error_line(capsys, ["pose", "--camera", "phantom4", "--lines", str(two)], "2 lines")
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("x,y,z,u,v\n" + "\n".join(lines_csv.read_text().splitlines()[1:]))
    _one_error_line(capsys, ["pose", "--camera", "phantom4", "--lines", str(wrong)], "header")
    _one_error_line(
        capsys,
        ["pose", "--camera", "phantom4", "--lines", str(tmp_path / "no.csv")],
        "does not exist",
    )
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"not a jpeg at all")
    _one_error_line(
        capsys,
        ["pose", "relative", str(junk), str(junk), "--camera", "phantom4"],
        "cannot be decoded",
    )
    _one_error_line(capsys, ["pose", "--camera", "phantom4"], "--points")
    _one_error_line(capsys, ["pose", "--points", str(lines_csv)], "--camera")
    _one_error_line(
        capsys, ["pose", "--camera", "nope", "--lines", str(lines_csv)], "unknown camera"
    )


def test_degenerate_points_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = np.array([[i, 2 * i, 0.0, 100.0 + 10 * i, 200.0 + 5 * i] for i in range(6)])
    path = _write(tmp_path / "line.csv", "x,y,z,u,v", rows)
    _one_error_line(capsys, ["pose", "--camera", "phantom4", "--points", str(path)], "degenerate")
