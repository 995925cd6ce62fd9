"""Hostile values and damaged files for the fuzz suite: what a typo, a new user, a wrong unit or a
broken disk hands the CLI.

Files are drawn as :class:`FileSpec` values (a kind and how to damage it), shown as such when
an example fails, and written into the example's own folder by :class:`FileMaker`.
"""

from __future__ import annotations

import functools
import json
import math
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hypothesis import strategies as st

__all__ = [
    "HOSTILE_INTS",
    "HOSTILE_NUMBERS",
    "HOSTILE_TEXT",
    "INPUT_KINDS",
    "OUTPUT_KINDS",
    "FileMaker",
    "FileSpec",
    "file_specs",
    "is_non_finite",
    "make_samples",
    "text_values",
]

# For float options and the string options that hold numbers (--gsd 2mm, --center LAT,LON).
HOSTILE_NUMBERS = (
    "nan", "NaN", "inf", "-inf", "+inf", "1e400", "-1", "0", "-0", "1e-9", "-1e-9", "1e9",
    "1e300", "-1e300", "", " ", "abc", "1,2", "1,2,3", "nan,nan", "inf,0", "1e300,1e300",
    "2 parsecs", "3mm", "3 mm", "0.01mm", "1e9km", "-2cm", "nanm", "infmm", "0x10", "1_000",
    "1e", "--", "½", "٣", "9" * 400,
)  # fmt: skip
HOSTILE_INTS = (
    "-1", "0", "1", "2", "3", "65536", "2147483648", "4294967297", "99999999999999999999999",
    "-99999999999999999999", "1e9", "1.5", "nan", "inf", "", "abc", "0x10", "9" * 400,
)  # fmt: skip
HOSTILE_TEXT = (
    "", " ", "abc", "nan", "inf", "-1", "0", "1,2", "1,2,3", "nan,nan", "2 parsecs", "3mm",
    "x" * 5000, "é∂ø", "..", "/", "-", "\t", "a\nb", "[red]x[/]", "%s%n", "{}", "$(true)",
    "default\x7f", "DEFAULT", " default",
)  # fmt: skip

# No NUL (no real argv holds one) and no lone surrogates (not encodable).
_ARGV_CHARS = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")


def text_values() -> st.SearchStrategy[str]:
    return st.text(_ARGV_CHARS, max_size=40)


def is_non_finite(value: str) -> bool:
    """Does some comma-separated part of ``value`` read as a NaN or an infinity (with or without
    a unit)?  The CLI must refuse those wherever a number is expected."""
    for part in value.split(","):
        m = re.fullmatch(
            r"\s*([-+]?(?:nan|inf|infinity|\d*\.?\d+(?:e[-+]?\d+)?))\s*[a-z]*\s*", part, re.I
        )
        if m is None:
            continue
        try:
            x = float(m.group(1))
        except ValueError:
            continue
        if not math.isfinite(x):
            return True
    return False


# -- files -----------------------------------------------------------------------------------

# Input kinds: name -> file name in the example folder ("run" is a folder).
INPUT_KINDS: Mapping[str, str] = {
    "camera_toml": "cameras.toml",
    "polygon_geojson": "area.geojson",
    "world_toml": "world.toml",
    "world_geojson": "world.geojson",
    "map": "grid.map",
    "scen": "grid.map.scen",
    "fly_toml": "fly.toml",
    "calibration_toml": "calibration.toml",
    "png": "frame.png",
    "jpeg": "frame.jpg",
    "scene_toml": "scene.toml",
    "plan": "mission.plan",
    "flight_jsonl": "flight.jsonl",
    "route_toml": "route.toml",
    "points_csv": "points.csv",
    "lines_csv": "lines.csv",
    "run": "run",
}
# Output kinds: name -> the suffixes a good name has.
OUTPUT_KINDS: Mapping[str, tuple[str, ...]] = {
    "png_out": (".png",),
    "export_out": (".plan", ".kml", ".csv", ".geojson"),
    "toml_out": (".toml",),
    "dir_out": ("",),
}
_TEXT_KINDS = {k for k in INPUT_KINDS if k not in ("png", "jpeg", "run")}
# Kinds whose every value number means something: a NaN in one must be refused.
_ALL_NUMBERS_MATTER = {
    "camera_toml", "polygon_geojson", "world_toml", "world_geojson", "map", "scen", "fly_toml",
    "calibration_toml", "scene_toml", "route_toml", "points_csv", "lines_csv",
}  # fmt: skip

INPUT_VARIANTS = (
    "valid", "truncated", "random", "flipped", "number", "drop_line", "other_kind", "empty",
    "missing", "directory", "wrong_suffix", "latin1", "bomb",
)  # fmt: skip
RUN_VARIANTS = (
    "valid", "poses_truncated", "poses_random", "poses_number", "poses_drop_line", "no_poses",
    "image_truncated", "image_random", "image_png", "image_empty", "no_images", "images_empty",
    "images_is_file", "flight_random", "flight_truncated", "mesh_random", "run_is_file",
    "missing",
)  # fmt: skip
OUTPUT_VARIANTS = (
    "fresh", "fresh", "wrong_suffix", "existing_file", "existing_dir", "missing_parent",
    "parent_is_file", "long_name", "empty",
)  # fmt: skip
_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")
_NUMBER_REPLACEMENTS = (
    "nan", "inf", "-inf", "-1", "0", "1e300", "-1e300", "1e9", "1e-9", "99999999999", "0.0",
    "-0.5", "1e6", "100000",
)  # fmt: skip


@dataclass(frozen=True)
class FileSpec:
    """A file (or folder) to write for one option: its kind and how it is damaged."""

    kind: str
    variant: str = "valid"
    cut: float = 0.5  # where to truncate, as a fraction of the length
    data: bytes = b""  # random bytes, or the bytes written over the sample
    pick: int = 0  # which number / line / other kind / suffix
    replacement: str = "nan"


def file_specs(kind: str) -> st.SearchStrategy[FileSpec]:
    """Every way of giving a file of ``kind``: valid, or damaged in one way."""
    if kind in OUTPUT_KINDS:
        variants = OUTPUT_VARIANTS
    elif kind == "run":
        variants = RUN_VARIANTS
    else:
        variants = INPUT_VARIANTS
    return st.builds(
        FileSpec,
        kind=st.just(kind),
        variant=st.sampled_from(variants),
        cut=st.floats(0.0, 1.0),
        data=st.binary(max_size=600),
        pick=st.integers(0, 10_000),
        replacement=st.sampled_from(_NUMBER_REPLACEMENTS),
    )


def _truncate(data: bytes, cut: float) -> bytes:
    return data[: min(len(data) - 1, int(len(data) * cut))] if data else b""


def _flip(data: bytes, noise: bytes, pick: int) -> bytes:
    if not data or not noise:
        return data
    start = pick % len(data)
    out = bytearray(data)
    for i, b in enumerate(noise[:32]):
        out[(start + 97 * i) % len(out)] = b
    return bytes(out)


def _value_numbers(text: str) -> list[re.Match[str]]:
    """The numbers of ``text`` that are values: not in a # comment, not inside a string."""
    out = []
    for m in _NUMBER.finditer(text):
        line_start = text.rfind("\n", 0, m.start()) + 1
        before = text[line_start : m.start()]
        if "#" not in before and before.count('"') % 2 == 0:
            out.append(m)
    return out


def _replace_number(text: str, pick: int, replacement: str) -> tuple[str, str]:
    """``text`` with one value number replaced, and where (``key = old``), or "" if none."""
    hits = _value_numbers(text)
    if not hits:
        return text, ""
    m = hits[pick % len(hits)]
    line_start = text.rfind("\n", 0, m.start()) + 1
    line_end = text.find("\n", m.end())
    line = text[line_start : line_end if line_end >= 0 else len(text)].strip()
    return text[: m.start()] + replacement + text[m.end() :], f"{line[:60]!r}: {m.group(0)}"


def _drop_line(text: str, pick: int) -> str:
    lines = text.splitlines(keepends=True)
    if not lines:
        return text
    del lines[pick % len(lines)]
    return "".join(lines)


class FileMaker:
    """Writes the files of one example into ``folder`` from the session's valid ``samples``."""

    def __init__(self, folder: Path, samples: Mapping[str, bytes], run_sample: Path) -> None:
        self.folder = folder
        self.samples = samples
        self.run_sample = run_sample
        self._n = 0
        # The files given a NaN or an infinity where a value was: exit 0 then is a lie.
        self.non_finite: list[str] = []

    def _fresh(self, name: str) -> Path:
        self._n += 1
        d = self.folder / f"f{self._n}"
        d.mkdir()
        return d / name

    def make(self, spec: FileSpec) -> str:
        if spec.kind in OUTPUT_KINDS:
            return self._output(spec)
        if spec.kind == "run":
            return str(self._run(spec))
        return str(self._input(spec))

    def _damaged(self, spec: FileSpec) -> bytes:
        data = self.samples[spec.kind]
        v = spec.variant
        if v == "truncated":
            return _truncate(data, spec.cut)
        if v == "random":
            return spec.data
        if v == "flipped":
            return _flip(data, spec.data, spec.pick)
        if v == "empty":
            return b""
        if v == "other_kind":
            others = sorted(k for k in self.samples if k != spec.kind)
            return self.samples[others[spec.pick % len(others)]]
        if v == "latin1":
            return b"\xff\xfe" + data
        if v == "bomb":
            return self.samples["png_bomb"]
        if spec.kind in _TEXT_KINDS and v in ("number", "drop_line"):
            text = data.decode("utf-8")
            if v == "number":
                text, where = _replace_number(text, spec.pick, spec.replacement)
                if where and spec.kind in _ALL_NUMBERS_MATTER and is_non_finite(spec.replacement):
                    self.non_finite.append(
                        f"{INPUT_KINDS[spec.kind]} {where} -> {spec.replacement}"
                    )
                return text.encode("utf-8")
            return _drop_line(text, spec.pick).encode("utf-8")
        return data  # valid (and number / drop_line of a binary kind)

    def _input(self, spec: FileSpec) -> Path:
        name = INPUT_KINDS[spec.kind]
        if spec.variant == "wrong_suffix":
            name = Path(name).stem + (".txt", ".bin", "")[spec.pick % 3]
        path = self._fresh(name)
        if spec.variant == "missing":
            return path
        if spec.variant == "directory":
            path.mkdir()
            return path
        path.write_bytes(self._damaged(spec))
        return path

    def _output(self, spec: FileSpec) -> str:
        suffixes = OUTPUT_KINDS[spec.kind]
        suffix = suffixes[spec.pick % len(suffixes)]
        v = spec.variant
        if v == "empty":
            return ""
        if v == "long_name":
            return str(self._fresh("x" * 300 + suffix))
        if v == "wrong_suffix":
            suffix = (".txt", ".jpg", ".png", "")[spec.pick % 4] if suffix else ".png"
        path = self._fresh(f"out{suffix}")
        if v == "existing_file":
            path.write_bytes(b"already here\n")
        elif v == "existing_dir":
            path.mkdir()
        elif v == "missing_parent":
            path = path.parent / "new" / "deeper" / path.name
        elif v == "parent_is_file":
            blocker = path.parent / "a-file"
            blocker.write_text("x")
            path = blocker / path.name
        return str(path)

    def _run(self, spec: FileSpec) -> Path:
        run = self._fresh("run")
        v = spec.variant
        if v == "missing":
            return run
        if v == "run_is_file":
            run.write_text("not a folder")
            return run
        shutil.copytree(self.run_sample, run)
        images = sorted((run / "images").glob("*.jpg"))
        image = images[spec.pick % len(images)]
        poses = run / "poses.csv"
        text = poses.read_text(encoding="utf-8")
        if v == "poses_truncated":
            poses.write_bytes(_truncate(text.encode(), spec.cut))
        elif v == "poses_random":
            poses.write_bytes(spec.data)
        elif v == "poses_number":  # a NaN there is a missing value: no lie to leave the row out
            poses.write_text(_replace_number(text, spec.pick, spec.replacement)[0])
        elif v == "poses_drop_line":
            poses.write_text(_drop_line(text, spec.pick))
        elif v == "no_poses":
            poses.unlink()
        elif v == "image_truncated":
            image.write_bytes(_truncate(image.read_bytes(), spec.cut))
        elif v == "image_random":
            image.write_bytes(spec.data)
        elif v == "image_png":
            image.write_bytes(self.samples["png"])
        elif v == "image_empty":
            image.write_bytes(b"")
        elif v == "no_images":
            shutil.rmtree(run / "images")
        elif v == "images_empty":
            for p in images:
                p.unlink()
        elif v == "images_is_file":
            shutil.rmtree(run / "images")
            (run / "images").write_text("x")
        elif v == "flight_random":
            (run / "flight.jsonl").write_bytes(spec.data)
        elif v == "flight_truncated":
            f = run / "flight.jsonl"
            f.write_bytes(_truncate(f.read_bytes(), spec.cut))
        elif v == "mesh_random":
            (run / "truth" / "object.ply").write_bytes(spec.data)
        return run


# -- the valid samples -----------------------------------------------------------------------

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
    (and decodes to) far more memory than its size suggests."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body) & 0xFFFFFFFF
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    z = zlib.compressobj(9)
    row = bytes(1 + 3 * width)  # filter byte 0, then black pixels
    rows_per_step = max(1, (4 << 20) // len(row))
    parts = []
    for start in range(0, height, rows_per_step):
        parts.append(z.compress(row * min(rows_per_step, height - start)))
    parts.append(z.flush())
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", b"".join(parts))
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
    }
    run = folder / "run"
    _write_run(run)
    return samples, run
