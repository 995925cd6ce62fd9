"""Dataset writer: EXIF/XMP round trip through exiftool, side files parse back."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.frames import world_from_camera
from orbitscan.core.geodesy import enu_from_geodetic, geodetic_from_enu
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.telemetry import GroundTruth, Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.io.dataset import (
    POSES_COLUMNS,
    DatasetWriter,
    angles_from_world_from_camera,
    read_poses_csv,
)

ORIGIN = GeodeticOrigin(lat_deg=-33.4489, lon_deg=-70.6693, alt_m=520.0)
START = datetime(2026, 5, 17, 10, 30, 0, tzinfo=UTC)
SPEC = find_camera("phantom4pro")
W, H = 160, 120


def _photo(i: int, *, truth: bool = True) -> Photo:
    rng = np.random.default_rng(i)
    yaw = 0.4 * i - 1.0
    pos = np.array([12.0 * math.cos(yaw), 12.0 * math.sin(yaw), 8.0 + 0.5 * i])
    tel = Telemetry(
        t_s=3.0 + 2.125 * i,
        position_in_world=pos,
        velocity_in_world=np.zeros(3),
        yaw=yaw,
        pitch=math.radians(2.0),
        roll=math.radians(-1.5),
        gimbal_pitch=math.radians(-35.0),
        gimbal_yaw=math.radians(3.0),
    )
    gt = None
    if truth:
        gt = GroundTruth(
            world_from_camera=world_from_camera(
                pos + np.array([0.05, -0.02, 0.01]),
                yaw + 0.01,
                math.radians(-35.5),
                gimbal_roll=0.002,
            )
        )
    return Photo(
        image=rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
        t_s=tel.t_s,
        intrinsics=SPEC.intrinsics.scaled(W, H),
        telemetry=tel,
        exposure_s=1 / 500,
        truth=gt,
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Photo]]:
    run = tmp_path_factory.mktemp("run")
    photos = [_photo(i, truth=i != 2) for i in range(4)]
    with DatasetWriter(run, camera=SPEC, origin=ORIGIN, start_utc=START) as w:
        for p in photos:
            w.add(p)
    return run, photos


def _exiftool(paths: list[Path]) -> list[dict]:
    out = subprocess.run(
        ["exiftool", "-j", "-n", "-G1", "-a", *map(str, paths)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out)


@pytest.mark.skipif(
    shutil.which("exiftool") is None, reason="exiftool (libimage-exiftool-perl) absent"
)
def test_exiftool_reads_every_tag(dataset: tuple[Path, list[Photo]]) -> None:
    run, photos = dataset
    paths = sorted((run / "images").glob("IMG_*.jpg"))
    assert [p.name for p in paths] == [f"IMG_{i:04d}.jpg" for i in range(1, 5)]
    for i, (tags, photo) in enumerate(zip(_exiftool(paths), photos, strict=True)):
        tel = photo.telemetry
        lat, lon, alt = geodetic_from_enu(tel.position_in_world, ORIGIN)[0]
        assert tags["IFD0:Make"] == SPEC.make
        assert str(tags["IFD0:Model"]) == SPEC.model
        assert tags["ExifIFD:FocalLength"] == pytest.approx(SPEC.focal_mm)
        assert tags["ExifIFD:FocalLengthIn35mmFormat"] == round(SPEC.focal_35mm)
        assert tags["ExifIFD:ExifImageWidth"] == W
        assert tags["ExifIFD:ExifImageHeight"] == H
        assert tags["ExifIFD:FocalPlaneXResolution"] == pytest.approx(W / SPEC.sensor_width_mm)
        sec = 3.0 + 2.125 * i
        t = START.timestamp() + sec
        stamp = datetime.fromtimestamp(int(t), UTC).strftime("%Y:%m:%d %H:%M:%S")
        assert tags["ExifIFD:DateTimeOriginal"] == stamp
        assert int(tags["ExifIFD:SubSecTimeOriginal"]) == round((t % 1) * 1000)
        assert tags["ExifIFD:ExposureTime"] == pytest.approx(1 / 500)
        # Signed composite values and the raw refs; 1e-8 deg is ~1 mm.
        assert tags["Composite:GPSLatitude"] == pytest.approx(lat, abs=1e-8)
        assert tags["Composite:GPSLongitude"] == pytest.approx(lon, abs=1e-8)
        assert tags["GPS:GPSLatitudeRef"] == "S"
        assert tags["GPS:GPSLongitudeRef"] == "W"
        assert tags["GPS:GPSAltitude"] == pytest.approx(alt, abs=1e-3)
        assert tags["GPS:GPSAltitudeRef"] == 0
        heading = (90.0 - math.degrees(tel.yaw + tel.gimbal_yaw)) % 360.0
        heading = heading - 360 if heading > 180 else heading
        flight = (90.0 - math.degrees(tel.yaw)) % 360.0
        flight = flight - 360 if flight > 180 else flight
        expected = {
            "GimbalPitchDegree": -35.0,
            "GimbalYawDegree": heading,
            "GimbalRollDegree": 0.0,
            "FlightYawDegree": flight,
            "FlightPitchDegree": 2.0,
            "FlightRollDegree": -1.5,
            "RelativeAltitude": tel.position_in_world[2],
            "AbsoluteAltitude": alt,
        }
        for key, value in expected.items():
            assert float(tags[f"XMP-drone-dji:{key}"]) == pytest.approx(value, abs=0.006), key


def test_poses_csv_round_trip(dataset: tuple[Path, list[Photo]]) -> None:
    run, photos = dataset
    rows = read_poses_csv(run / "poses.csv")
    assert len(rows) == len(photos)
    assert tuple(rows[0]) == POSES_COLUMNS
    for row, photo in zip(rows, photos, strict=True):
        p = photo.telemetry.position_in_world
        assert [row["east_m"], row["north_m"], row["up_m"]] == pytest.approx(p, abs=1e-6)
        back = enu_from_geodetic([[row["lat_deg"], row["lon_deg"], row["alt_m"]]], ORIGIN)[0]
        assert back == pytest.approx(p, abs=2e-3)
        if photo.truth is None:
            assert math.isnan(float(row["true_east_m"]))
        else:
            t = photo.truth.world_from_camera
            got = [row["true_east_m"], row["true_north_m"], row["true_up_m"]]
            assert got == pytest.approx(t[:3, 3], abs=1e-6)
            assert float(row["true_pitch_deg"]) == pytest.approx(-35.5, abs=1e-3)


def test_geo_txt_and_reference_parse_back(dataset: tuple[Path, list[Photo]]) -> None:
    run, photos = dataset
    lines = (run / "geo.txt").read_text().splitlines()
    assert lines[0] == "EPSG:4326"
    assert len(lines) == 1 + len(photos)
    for line, photo in zip(lines[1:], photos, strict=True):
        name, lon, lat, alt, *angles = line.split()
        assert name.startswith("IMG_")
        p = enu_from_geodetic([[float(lat), float(lon), float(alt)]], ORIGIN)[0]
        assert p == pytest.approx(photo.telemetry.position_in_world, abs=2e-3)
        assert float(angles[1]) == pytest.approx(-35.0, abs=1e-3)
    ref = [r for r in (run / "reference.csv").read_text().splitlines() if not r.startswith("#")]
    assert len(ref) == len(photos)
    assert float(ref[0].split(",")[5]) == pytest.approx(55.0, abs=1e-3)  # 0 = nadir


def test_colmap_priors_parse_back(dataset: tuple[Path, list[Photo]]) -> None:
    run, photos = dataset
    rec = pycolmap.Reconstruction()
    rec.read_text(str(run / "colmap_priors"))
    assert rec.num_images() == len(photos)
    assert rec.num_points3D() == 0
    cam = rec.cameras[1]
    k = SPEC.intrinsics.scaled(W, H)
    assert cam.params[:4] == pytest.approx([k.fx, k.fy, k.cx + 0.5, k.cy + 0.5])
    for image in rec.images.values():
        photo = photos[int(image.name[4:8]) - 1]
        tel = photo.telemetry
        assert image.projection_center() == pytest.approx(tel.position_in_world, abs=1e-6)
        # The optical axis points along the commanded heading and gimbal pitch.
        wfc = world_from_camera(
            tel.position_in_world, tel.yaw, tel.gimbal_pitch, gimbal_yaw=tel.gimbal_yaw
        )
        assert image.viewing_direction() == pytest.approx(wfc[:3, 2], abs=1e-9)


def test_files_valid_without_close_and_resume(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path, camera=SPEC, origin=ORIGIN, start_utc=START)
    w.add(_photo(0))
    w.add(_photo(1))
    # "Crash": no close(); everything written so far parses.
    assert len(read_poses_csv(tmp_path / "poses.csv")) == 2
    rec = pycolmap.Reconstruction()
    rec.read_text(str(tmp_path / "colmap_priors"))
    assert rec.num_images() == 2
    w2 = DatasetWriter(tmp_path, camera=SPEC, origin=ORIGIN, start_utc=START)
    assert w2.add(_photo(2)).name == "IMG_0003.jpg"
    w2.close()
    assert [r["image"] for r in read_poses_csv(tmp_path / "poses.csv")] == [
        "IMG_0001.jpg",
        "IMG_0002.jpg",
        "IMG_0003.jpg",
    ]
    with pytest.raises(ValueError, match="after close"):
        w2.add(_photo(3))


def test_rejects_non_rgb(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path, camera=SPEC, origin=ORIGIN)
    p = _photo(0)
    bad = Photo(
        image=np.zeros((H, W), np.uint8),
        t_s=0.0,
        intrinsics=p.intrinsics,
        telemetry=p.telemetry,
        exposure_s=0.001,
    )
    with pytest.raises(ValueError, match="RGB uint8"):
        w.add(bad)


@settings(max_examples=80, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.5, 0.5),
    roll=st.floats(-0.3, 0.3),
)
def test_angles_invert_world_from_camera(yaw: float, pitch: float, roll: float) -> None:
    a = angles_from_world_from_camera(world_from_camera([1, 2, 3], yaw, pitch, gimbal_roll=roll))
    assert (90.0 - a.heading_deg - math.degrees(yaw) + 180.0) % 360.0 - 180.0 == pytest.approx(
        0.0, abs=1e-7
    )
    assert a.pitch_deg == pytest.approx(math.degrees(pitch), abs=1e-7)
    assert a.roll_deg == pytest.approx(math.degrees(roll), abs=1e-7)
