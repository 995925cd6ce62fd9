"""Write a capture as a photogrammetry dataset: JPEG stills with EXIF/XMP plus side files that
COLMAP, OpenDroneMap, Metashape and RealityCapture read.

Layout written under ``run_dir``::

    images/IMG_0001.jpg ...   EXIF (make, model, time, focal, 35 mm focal, GPS) + XMP drone-dji
    poses.csv                 one row per image: ENU and WGS84 pose, angles, ground truth if known
    geo.txt                   OpenDroneMap image geolocation file (EPSG:4326)
    reference.csv             Metashape / RealityCapture camera reference (lon, lat, alt, angles)
    colmap_priors/            COLMAP text model of the known poses (cameras, images, no points)

Every file is valid after each :meth:`DatasetWriter.add`: the JPEG is written atomically and
fsynced (io/atomic.py), the side files' rows are appended and fsynced, and poses.csv's row comes
last: it commits the photo. A crash at any point leaves every committed photo whole; what a
crash left half-written (a JPEG without its poses.csv row, rows of it in other side files, a
``.tmp``) is set aside when the folder is opened again (io/dataset_repair.py).
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from orbitscan.core.camera import CameraIntrinsics, CameraSpec
from orbitscan.core.frames import heading_deg_from_yaw, world_from_camera
from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.telemetry import Photo, Telemetry
from orbitscan.io.atomic import append_durable, open_atomic, write_text_atomic
from orbitscan.io.dataset_repair import repair_dataset
from orbitscan.io.exif import camera_exif, drone_xmp

__all__ = [
    "POSES_COLUMNS",
    "CameraAngles",
    "DatasetWriter",
    "angles_from_world_from_camera",
    "read_poses_csv",
]

# Rows: optical axes (x right, y down, z forward) in FLU for a level camera (see core.frames).
_FLU_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

POSES_COLUMNS: tuple[str, ...] = (
    "image",
    "t_s",
    "east_m",
    "north_m",
    "up_m",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "rel_alt_m",
    "heading_deg",
    "flight_heading_deg",
    "gimbal_pitch_deg",
    "gimbal_yaw_deg",
    "gimbal_roll_deg",
    "flight_pitch_deg",
    "flight_roll_deg",
    "true_east_m",
    "true_north_m",
    "true_up_m",
    "true_heading_deg",
    "true_pitch_deg",
    "true_roll_deg",
    "true_qw",
    "true_qx",
    "true_qy",
    "true_qz",
)


# --- orientation ---------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class CameraAngles:
    """Camera orientation as drones report it: compass heading (deg clockwise from north),
    pitch (deg, 0 level, negative looks down) and roll (deg, right side down positive)."""

    heading_deg: float
    pitch_deg: float
    roll_deg: float


def angles_from_world_from_camera(world_from_cam: NDArray[np.float64]) -> CameraAngles:
    """Invert :func:`orbitscan.core.frames.world_from_camera` (rotation part only).

    >>> t = world_from_camera([0, 0, 10], yaw=math.radians(30), gimbal_pitch=math.radians(-40))
    >>> a = angles_from_world_from_camera(t)
    >>> round(a.heading_deg, 6), round(a.pitch_deg, 6), round(a.roll_deg, 6)
    (60.0, -40.0, 0.0)
    """
    r = np.asarray(world_from_cam, dtype=float)[:3, :3] @ _FLU_FROM_OPTICAL_LEVEL.T
    yaw = math.atan2(r[1, 0], r[0, 0])
    pitch = math.asin(max(-1.0, min(1.0, r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    return CameraAngles(
        heading_deg=heading_deg_from_yaw(yaw),
        pitch_deg=math.degrees(pitch),
        roll_deg=math.degrees(roll),
    )


def _quaternion_wxyz(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(r).as_quat()
    q = np.array([w, x, y, z])
    return -q if q[0] < 0 else q


# --- side files ----------------------------------------------------------------------------
def _append_line(path: Path, line: str, header: str | None = None) -> None:
    append_durable(path, line, header=header)


def _csv_line(values: list[object]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


@dataclass(frozen=True, kw_only=True, slots=True)
class _PhotoPose:
    """Where the vehicle says a photo was taken, in the forms the side files use."""

    p_est: NDArray[np.float64]  # (3,) local ENU (m), the vehicle's estimate
    lat_deg: float
    lon_deg: float
    alt_m: float  # above the WGS84 ellipsoid
    heading_deg: float  # the camera's compass heading (vehicle yaw + gimbal yaw)
    flight_heading_deg: float  # the vehicle's compass heading
    gimbal_pitch_deg: float
    when: datetime  # UTC wall-clock time of the shot


def _photo_pose(photo: Photo, origin: GeodeticOrigin, start_utc: datetime) -> _PhotoPose:
    tel = photo.telemetry
    p_est = np.asarray(tel.position_in_world, dtype=float).reshape(3)
    lat, lon, alt = (float(v) for v in geodetic_from_enu(p_est, origin)[0])
    return _PhotoPose(
        p_est=p_est,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
        heading_deg=heading_deg_from_yaw(tel.yaw + tel.gimbal_yaw),
        flight_heading_deg=heading_deg_from_yaw(tel.yaw),
        gimbal_pitch_deg=math.degrees(tel.gimbal_pitch),
        when=start_utc + timedelta(seconds=float(photo.t_s)),
    )


def _truth_columns(photo: Photo) -> list[object]:
    """The ten true_* cells of poses.csv (empty without ground truth)."""
    if photo.truth is None:
        return [""] * 10
    t = np.asarray(photo.truth.world_from_camera, dtype=float)
    a = angles_from_world_from_camera(t)
    q = _quaternion_wxyz(t[:3, :3])
    return [
        *(f"{v:.6f}" for v in t[:3, 3]),
        f"{a.heading_deg:.4f}",
        f"{a.pitch_deg:.4f}",
        f"{a.roll_deg:.4f}",
        *(f"{v:.9f}" for v in q),
    ]


def _poses_row(name: str, photo: Photo, pose: _PhotoPose, t_offset_s: float) -> list[object]:
    """One row of poses.csv, in the order of :data:`POSES_COLUMNS`."""
    tel = photo.telemetry
    t_s = photo.t_s + t_offset_s if t_offset_s else photo.t_s
    return [
        name,
        f"{t_s:.3f}",
        *(f"{v:.6f}" for v in pose.p_est),
        f"{pose.lat_deg:.9f}",
        f"{pose.lon_deg:.9f}",
        f"{pose.alt_m:.4f}",
        f"{pose.p_est[2]:.4f}",
        f"{pose.heading_deg:.4f}",
        f"{pose.flight_heading_deg:.4f}",
        f"{pose.gimbal_pitch_deg:.4f}",
        f"{math.degrees(tel.gimbal_yaw):.4f}",
        "0.0000",
        f"{math.degrees(tel.pitch):.4f}",
        f"{math.degrees(tel.roll):.4f}",
        *_truth_columns(photo),
    ]


_REFERENCE_HEADER = (
    "# WGS84 (EPSG:4326), altitude above ellipsoid (m); "
    "angles in degrees: yaw = compass heading, pitch 0 = nadir / 90 = horizon, roll\n"
    "#Label,Longitude,Latitude,Altitude,Yaw,Pitch,Roll\n"
)


def _reference_line(name: str, pose: _PhotoPose) -> str:
    """One row of reference.csv. Metashape's convention for camera angles: yaw = heading,
    pitch 0 = nadir, 90 = level."""
    return _csv_line(
        [
            name,
            f"{pose.lon_deg:.9f}",
            f"{pose.lat_deg:.9f}",
            f"{pose.alt_m:.4f}",
            f"{pose.heading_deg:.3f}",
            f"{pose.gimbal_pitch_deg + 90.0:.3f}",
            "0.000",
        ]
    )


_PRIOR_IMAGES_HEADER = (
    "# Image list with two lines of data per image:\n"
    "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
    "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    "# Poses: the vehicle's estimate, cam_from_world, world = local ENU (m)\n"
)


def _prior_image_lines(
    image_id: int, name: str, cam_id: int, tel: Telemetry, p_est: NDArray[np.float64]
) -> str:
    """The two lines of colmap_priors/images.txt for one image (no 2D points): the vehicle's
    estimated pose (position ``p_est`` (3,), local ENU) as cam_from_world."""
    wfc = world_from_camera(p_est, tel.yaw, tel.gimbal_pitch, gimbal_yaw=tel.gimbal_yaw)
    r_cw = wfc[:3, :3].T
    t_cw = -r_cw @ wfc[:3, 3]
    q = _quaternion_wxyz(r_cw)
    fields = [str(image_id), *(f"{v:.12f}" for v in q), *(f"{v:.9f}" for v in t_cw)]
    return " ".join([*fields, str(cam_id), name]) + "\n\n"


_IMG_RE = re.compile(r"IMG_(\d{4,})\.jpg$")


class DatasetWriter:
    """Write photos of one capture as a dataset that photogrammetry software reads.

    Parameters
    ----------
    run_dir
        The run folder; ``images/`` and the side files are created in it. Existing images are
        kept and numbering continues after the last one (a resumed run); what a crash left
        half-written is set aside first (:func:`orbitscan.io.dataset_repair.repair_dataset`,
        its result in :attr:`repair`).
    camera
        The camera as sold (make, model, focal and sensor size go into EXIF).
    origin
        Geodetic origin of the local ENU frame; positions become WGS84 through it.
    start_utc
        Wall-clock time of vehicle time ``t_s = 0`` (EXIF DateTimeOriginal); default: now.
    quality
        JPEG quality (1-95).
    t_offset_s
        Added to every photo's ``t_s`` in poses.csv: a later sortie of the same job continues
        the clock of the earlier ones (its vehicle clock starts again at 0).
    images
        False: no JPEG and no ``images/`` folder, only the side files' rows, each naming the
        image it would be (a campaign's metrics-only run, ``fly --images none``).

    Examples
    --------
    >>> import tempfile
    >>> from orbitscan.io.cameras import find_camera
    >>> from orbitscan.core.telemetry import Telemetry
    >>> spec = find_camera("phantom4pro")
    >>> tel = Telemetry(t_s=1.0, position_in_world=np.array([1.0, 2.0, 10.0]),
    ...                 velocity_in_world=np.zeros(3), yaw=0.0, gimbal_pitch=-0.5)
    >>> photo = Photo(image=np.zeros((48, 64, 3), np.uint8), t_s=1.0,
    ...               intrinsics=spec.intrinsics.scaled(64, 48), telemetry=tel, exposure_s=0.002)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     w = DatasetWriter(Path(d), camera=spec, origin=GeodeticOrigin(lat_deg=45, lon_deg=9))
    ...     print(w.add(photo).name)
    ...     w.close()
    IMG_0001.jpg
    """

    def __init__(
        self,
        run_dir: Path,
        *,
        camera: CameraSpec,
        origin: GeodeticOrigin,
        start_utc: datetime | None = None,
        quality: int = 95,
        t_offset_s: float = 0.0,
        images: bool = True,
    ) -> None:
        if not 1 <= quality <= 95:
            raise ValueError(f"quality must be in [1, 95], got {quality}")
        self.run_dir = Path(run_dir)
        self.camera = camera
        self.origin = origin
        self.start_utc = (start_utc or datetime.now(UTC)).astimezone(UTC)
        self.quality = quality
        self.t_offset_s = float(t_offset_s)
        self.images_dir = self.run_dir / "images"
        self.priors_dir = self.run_dir / "colmap_priors"
        self.images = images
        if images:
            self.images_dir.mkdir(parents=True, exist_ok=True)
        self.priors_dir.mkdir(parents=True, exist_ok=True)
        self.poses_path = self.run_dir / "poses.csv"
        self.geo_path = self.run_dir / "geo.txt"
        self.reference_path = self.run_dir / "reference.csv"
        self.repair = repair_dataset(self.run_dir)
        existing = [
            int(m.group(1))
            for p in (self.images_dir.iterdir() if self.images_dir.is_dir() else ())
            if (m := _IMG_RE.match(p.name))
        ]
        self._count = max(existing, default=0)
        self._cameras: dict[tuple[float, ...], int] = {}
        self._closed = False
        points = self.priors_dir / "points3D.txt"
        if not points.exists():
            write_text_atomic(points, "# 3D point list: none (pose priors only)\n")
        self._write_cameras_txt()

    # -- public -------------------------------------------------------------------------
    @property
    def count(self) -> int:
        """Number of the last image written (IMG_<count>.jpg)."""
        return self._count

    def add(self, photo: Photo) -> Path:
        """Write one photo and its rows in every side file; returns the JPEG's path."""
        if self._closed:
            raise ValueError("DatasetWriter.add() after close()")
        image = np.asarray(photo.image)
        if self.images and (image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8):
            raise ValueError(
                f"photo.image must be an RGB uint8 array (H, W, 3), got {image.dtype} {image.shape}"
            )
        self._count += 1
        name = f"IMG_{self._count:04d}.jpg"
        path = self.images_dir / name
        # without images, the size of the still the camera would have taken
        k = photo.intrinsics
        height_px, width_px = image.shape[:2] if self.images else (k.height_px, k.width_px)
        pose = _photo_pose(photo, self.origin, self.start_utc)
        if self.images:
            self._write_jpeg(path, photo, image, pose)
        # ODM: angles are optional there (used for radiometry); we give camera heading, pitch
        # with 0 = level as DJI reports it, and roll.
        _append_line(
            self.geo_path,
            f"{name} {pose.lon_deg:.9f} {pose.lat_deg:.9f} {pose.alt_m:.4f} "
            f"{pose.heading_deg:.3f} {pose.gimbal_pitch_deg:.3f} 0.000\n",
            header="EPSG:4326\n",
        )
        _append_line(self.reference_path, _reference_line(name, pose), header=_REFERENCE_HEADER)
        cam_id = self._camera_id(photo.intrinsics, width_px, height_px)
        _append_line(
            self.priors_dir / "images.txt",
            _prior_image_lines(self._count, name, cam_id, photo.telemetry, pose.p_est),
            header=_PRIOR_IMAGES_HEADER,
        )
        # the commit: a photo is in the dataset once its poses.csv row is on the disk
        _append_line(
            self.poses_path,
            _csv_line(_poses_row(name, photo, pose, self.t_offset_s)),
            header=_csv_line(list(POSES_COLUMNS)),
        )
        return path

    def close(self) -> None:
        """Finish the dataset (every file is already complete; this only rewrites
        cameras.txt once more and refuses further photos). Safe to call twice."""
        if self._closed:
            return
        self._write_cameras_txt()
        self._closed = True

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- private ------------------------------------------------------------------------
    def _write_jpeg(
        self, path: Path, photo: Photo, image: NDArray[np.uint8], pose: _PhotoPose
    ) -> None:
        """The JPEG with its EXIF and XMP, atomically; the camera's own JPEG is kept as it
        came (no recompression) when the photo carries one."""
        height_px, width_px = image.shape[:2]
        tel = photo.telemetry
        xmp = drone_xmp(
            alt_m=pose.alt_m,
            rel_alt_m=float(pose.p_est[2]),
            camera_heading_deg=pose.heading_deg,
            gimbal_pitch_deg=pose.gimbal_pitch_deg,
            flight_heading_deg=pose.flight_heading_deg,
            flight_pitch_deg=math.degrees(tel.pitch),
            flight_roll_deg=math.degrees(tel.roll),
        )
        exif = camera_exif(
            self.camera,
            width_px=width_px,
            height_px=height_px,
            lat_deg=pose.lat_deg,
            lon_deg=pose.lon_deg,
            alt_m=pose.alt_m,
            when=pose.when,
            exposure_s=photo.exposure_s,
        )
        with open_atomic(path) as fh:
            if photo.jpeg is not None:
                with Image.open(io.BytesIO(photo.jpeg)) as src:
                    src.save(fh, "JPEG", quality="keep", exif=exif, xmp=xmp)
            else:
                Image.fromarray(image, "RGB").save(
                    fh, "JPEG", quality=self.quality, exif=exif, xmp=xmp, subsampling=0
                )

    def _camera_id(self, intr: CameraIntrinsics, width_px: int, height_px: int) -> int:
        if (intr.width_px, intr.height_px) != (width_px, height_px):
            intr = intr.scaled(width_px, height_px)
        key = (
            float(width_px),
            float(height_px),
            intr.fx,
            intr.fy,
            intr.cx,
            intr.cy,
            intr.k1,
            intr.k2,
            intr.p1,
            intr.p2,
        )
        if key not in self._cameras:
            self._cameras[key] = len(self._cameras) + 1
            self._write_cameras_txt()
        return self._cameras[key]

    def _write_cameras_txt(self) -> None:
        lines = [
            "# Camera list with one line of data per camera:",
            "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
            "# OPENCV: fx fy cx cy k1 k2 p1 p2; COLMAP puts pixel centres at +0.5",
        ]
        for key, cam_id in self._cameras.items():
            w, h, fx, fy, cx, cy, k1, k2, p1, p2 = key
            params = [fx, fy, cx + 0.5, cy + 0.5, k1, k2, p1, p2]
            lines.append(
                f"{cam_id} OPENCV {int(w)} {int(h)} " + " ".join(f"{v:.9g}" for v in params)
            )
        write_text_atomic(self.priors_dir / "cameras.txt", "\n".join(lines) + "\n")


def read_poses_csv(path: Path) -> list[dict[str, float | str]]:
    """Rows of a poses.csv as dicts; numbers become floats, empty cells NaN, names stay str."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path} does not exist")
    rows: list[dict[str, float | str]] = []
    with path.open(encoding="utf-8", newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, float | str] = {}
            for k, v in raw.items():
                if k == "image":
                    row[k] = v
                else:
                    try:
                        row[k] = float(v) if v not in ("", None) else float("nan")
                    except ValueError as exc:
                        raise ValueError(f"{path}: column {k!r} has non-number {v!r}") from exc
            rows.append(row)
    return rows
