"""Valid examples of every file kind the CLI reads, made once per session; fuzz_inputs.py
damages copies of them."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

__all__ = ["make_samples", "png_bomb"]

CAMERA_TOML = """[camera.fuzzcam]
name = "Fuzz camera"
make = "orbitscan"
model = "FZ1"
sensor_width_mm = 6.17
sensor_height_mm = 4.55
focal_mm = 3.61
width_px = 4000
height_px = 3000
min_photo_interval_s = 2.0
shutter_s = 0.002
cruise_speed_m_s = 10.0
max_speed_m_s = 16.0
battery_min = 28.0
battery_wh = 81.3
hover_power_w = 174.0
"""
AREA_GEOJSON = {
    "type": "Feature",
    "properties": {},
    "geometry": {
        "type": "Polygon",
        "coordinates": [[[9.19, 45.47], [9.1915, 45.47], [9.192, 45.4708], [9.1905, 45.4712],
                         [9.19, 45.47]]],
    },
}  # fmt: skip
WORLD_TOML = """name = "fuzz world"
margin_m = 2.0
bounds_m = [0, 0, 60, 60]
[origin]
lat_deg = 45.0
lon_deg = 9.0
[[obstacles]]
type = "tower"
center_m = [30, 30]
radius_m = 2.0
height_m = 40
[[obstacles]]
type = "house"
center_m = [20, 45]
size_m = [10, 6]
height_m = 8
"""
WORLD_GEOJSON = {
    "type": "FeatureCollection",
    "orbitscan": {"margin_m": 2.0, "origin": {"lat_deg": 45.0, "lon_deg": 9.0, "alt_m": 0.0}},
    "features": [
        {
            "type": "Feature",
            "properties": {"name": "mast", "radius_m": 2.0, "height_m": 40},
            "geometry": {"type": "Point", "coordinates": [9.00038, 45.00027]},
        },
        {
            "type": "Feature",
            "properties": {"name": "barn", "height_m": 8},
            "geometry": {
                "type": "Polygon",
                "coordinates": [[[9.0002, 45.0004], [9.0003, 45.0004], [9.0003, 45.00045],
                                 [9.0002, 45.00045], [9.0002, 45.0004]]],
            },
        },
    ],
}  # fmt: skip
GRID_MAP = "type octile\nheight 3\nwidth 4\nmap\n.@..\n.T..\n....\n"
GRID_SCEN = "version 1\n0\tgrid.map\t4\t3\t0\t0\t3\t0\t6.41421356\n"
FLY_TOML = 'controller = "servo"\nshots = 8\nseed = 1\n[mission]\n'
CAMPAIGN_TOML = (
    'name = "fuzz"\nseeds = 2\n[fly]\nshots = 8\n[factors]\nwind_speed_m_s = [0.0, 3.0]\n'
    'controller = ["servo", "paper"]\n[linked.controller.paper]\nshots = 12\n'
    '[design]\nkind = "full"\n'
)
PLAN_JSON = {
    "fileType": "Plan",
    "version": 1,
    "groundStation": "QGroundControl",
    "mission": {
        "version": 2,
        "firmwareType": 12,
        "vehicleType": 2,
        "cruiseSpeed": 5,
        "hoverSpeed": 5,
        "plannedHomePosition": [45.0, 9.0, 0],
        "items": [
            {
                "type": "SimpleItem",
                "command": 16,
                "frame": 3,
                "params": [0, 0, 0, None, 45.0001, 9.0001, 20],
                "autoContinue": True,
                "doJumpId": 1,
            }
        ],
    },
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "rallyPoints": {"points": [], "version": 2},
}
FLIGHT_JSONL = (
    '{"kind": "event", "t_s": 0.0, "message": "start"}\n'
    '{"kind": "frame", "t_s": 0.5, "x_m": 1.0, "y_m": 2.0, "z_m": 3.0}\n'
)


@functools.cache
def png_bomb(width: int, height: int) -> bytes:
    """A valid black RGB PNG of ``width`` x ``height`` in a few hundred KiB: a file that claims
    (and decodes to) far more memory than its size suggests.

    Its pixel data (all zero bytes) is one deflate piece, compressed once and repeated: after a
    full flush a piece does not refer back, so copies of it in a row are a valid stream.
    """
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body) & 0xFFFFFFFF
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    def piece(n: int) -> bytes:
        z = zlib.compressobj(9, zlib.DEFLATED, -15)
        return z.compress(bytes(n)) + z.flush(zlib.Z_FULL_FLUSH)

    total = height * (1 + 3 * width)  # a filter byte 0 and black pixels on every row
    step = 1 << 22
    adler = 1
    for _ in range(total // step):
        adler = zlib.adler32(bytes(step), adler)
    adler = zlib.adler32(bytes(total % step), adler)
    last = zlib.compressobj(9, zlib.DEFLATED, -15)
    body = piece(step) * (total // step) + piece(total % step) + last.flush(zlib.Z_FINISH)
    idat = b"\x78\xda" + body + struct.pack(">I", adler)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat)
        + chunk(b"IEND", b"")
    )  # fmt: skip


def _frame_images(folder: Path) -> tuple[bytes, bytes, bytes]:
    """A small synthetic marker frame as PNG and JPEG, and the calibration measured from it."""
    import cv2

    from orbitscan.core.markers import calibrate_markers
    from orbitscan.io.calibration import save_calibration
    from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame

    frame = make_synthetic_frame(
        SyntheticParams(
            width_px=160,
            height_px=120,
            n_balls=2,
            n_shadowed=0,
            radius_px=(12.0, 14.0),
            n_distractors=0,
            n_specks=0,
        ),
        seed=7,
    )
    bgr = frame.image[..., ::-1]
    png = cv2.imencode(".png", bgr)[1].tobytes()
    jpeg = cv2.imencode(".jpg", bgr)[1].tobytes()
    cal_path = folder / "calibration.toml"
    save_calibration(calibrate_markers(frame.image), cal_path)
    return png, jpeg, cal_path.read_bytes()


def _write_run(run: Path) -> None:
    """A tiny run folder as `orbitscan fly` writes it: four 96x72 stills with EXIF, poses.csv,
    flight.jsonl and the truth mesh."""
    import numpy as np
    import trimesh

    from orbitscan.core.camera import CameraSpec
    from orbitscan.core.frames import world_from_camera
    from orbitscan.core.planning.route import GeodeticOrigin
    from orbitscan.core.telemetry import GroundTruth, Photo, Telemetry
    from orbitscan.io.dataset import DatasetWriter

    camera = CameraSpec(
        key="fuzz96",
        name="fuzz camera",
        make="orbitscan",
        model="fuzz96",
        sensor_width_mm=6.4,
        sensor_height_mm=4.8,
        focal_mm=5.5,
        width_px=96,
        height_px=72,
    )
    writer = DatasetWriter(run, camera=camera, origin=GeodeticOrigin(lat_deg=45.0, lon_deg=9.0))
    rng = np.random.default_rng(3)
    for i in range(4):
        a = 2 * math.pi * i / 4
        p = np.array([3 * math.cos(a), 3 * math.sin(a), 2.0])
        tel = Telemetry(
            t_s=float(i),
            position_in_world=p,
            velocity_in_world=np.zeros(3),
            yaw=a + math.pi,
            gimbal_pitch=-0.3,
        )
        image = rng.integers(0, 255, (72, 96, 3), dtype=np.uint8)
        truth = GroundTruth(world_from_camera=world_from_camera(p, a + math.pi, -0.3))
        writer.add(
            Photo(
                image=image,
                t_s=tel.t_s,
                intrinsics=camera.intrinsics,
                telemetry=tel,
                exposure_s=1e-3,
                truth=truth,
            )
        )
    writer.close()
    (run / "flight.jsonl").write_text(FLIGHT_JSONL, encoding="utf-8")
    (run / "truth").mkdir(exist_ok=True)
    trimesh.creation.box(extents=[1.0, 1.0, 1.0]).export(run / "truth" / "object.ply")


def _pose_tables() -> tuple[str, str]:
    """Point (x,y,z,u,v) and line correspondences of a phantom4 photo taken from a known pose."""
    import numpy as np

    from orbitscan.core.frames import transform_points, world_from_camera, yaw_from_heading_deg
    from orbitscan.io.cameras import find_camera

    k = find_camera("phantom4").intrinsics
    camera_from_world = np.linalg.inv(
        world_from_camera([3.0, -22.0, 14.0], yaw_from_heading_deg(10.0), math.radians(-32.0))
    )
    rng = np.random.default_rng(0)
    pts = rng.uniform([-8, -8, 0], [8, 8, 6], (12, 3))
    uv = k.project(transform_points(camera_from_world, pts))
    points = "x,y,z,u,v\n" + "".join(
        ",".join(f"{v:.4f}" for v in (*p, *q)) + "\n" for p, q in zip(pts, uv, strict=True)
    )
    ends = rng.uniform([-8, -8, 0], [8, 8, 6], (8, 2, 3))
    cam = transform_points(camera_from_world, ends.reshape(-1, 3)).reshape(8, 2, 3)
    on = cam[:, :1] + np.array([0.1, 0.8])[None, :, None] * (cam[:, 1:] - cam[:, :1])
    uv_lines = k.project(on.reshape(-1, 3)).reshape(8, 4)
    lines = "x1,y1,z1,x2,y2,z2,u1,v1,u2,v2\n" + "".join(
        ",".join(f"{v:.4f}" for v in (*e.ravel(), *q)) + "\n"
        for e, q in zip(ends, uv_lines, strict=True)
    )
    return points, lines


def make_samples(folder: Path) -> tuple[dict[str, bytes], Path]:
    """The valid example of every input kind (bytes) and a valid run folder, made in ``folder``."""
    from importlib.resources import files

    png, jpeg, calibration = _frame_images(folder)
    points, lines = _pose_tables()
    data = files("orbitscan") / "data"
    scene = (data / "scenes" / "default.toml").read_bytes()
    samples = {
        "camera_toml": CAMERA_TOML.encode(),
        "polygon_geojson": json.dumps(AREA_GEOJSON).encode(),
        "world_toml": WORLD_TOML.encode(),
        "world_geojson": json.dumps(WORLD_GEOJSON).encode(),
        "map": GRID_MAP.encode(),
        "scen": GRID_SCEN.encode(),
        "fly_toml": FLY_TOML.encode(),
        "calibration_toml": calibration,
        "png": png,
        "jpeg": jpeg,
        "scene_toml": scene,
        "plan": json.dumps(PLAN_JSON, indent=2).encode(),
        "flight_jsonl": FLIGHT_JSONL.encode(),
        "route_toml": (data / "routes" / "short.toml").read_bytes(),
        "png_bomb": png_bomb(16_000, 12_000),  # 192 MP: about 1.1 GB to detect markers in
        "points_csv": points.encode(),
        "lines_csv": lines.encode(),
        "campaign_toml": CAMPAIGN_TOML.encode(),
    }
    run = folder / "run"
    _write_run(run)
    return samples, run
