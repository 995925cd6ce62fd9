"""Scene files: a TOML description of ground, object, markers, light, wind and start pose.

``load_scene(path)`` validates the file with pydantic and resolves it into a :class:`Scene`
(marker positions, start pose in the world, radians). Degrees appear only in the file.
Errors name the field and the line of the file.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.planning.route import GeodeticOrigin

__all__ = [
    "DistractorConfig",
    "GeodeticOriginConfig",
    "GroundConfig",
    "MarkersConfig",
    "ObjectConfig",
    "Scene",
    "SceneConfig",
    "StartConfig",
    "StartPose",
    "SunConfig",
    "WindConfig",
    "default_scene_path",
    "load_scene",
    "parse_scene",
    "scene_names",
]


# A position on the ground of the scene (m from its origin) and a positive extent (m).
Coord = Annotated[float, Field(ge=-10_000, le=10_000)]
Extent = Annotated[float, Field(gt=0.1, le=1000)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class GeodeticOriginConfig(_Model):
    """Where the world origin is on Earth (for EXIF GPS and geodetic exports); the scene gives
    it as a :class:`~orbitscan.core.planning.route.GeodeticOrigin`."""

    lat_deg: float = Field(default=45.4781, ge=-90, le=90)
    lon_deg: float = Field(default=9.2270, ge=-180, le=180)
    alt_m: float = Field(default=120.0, ge=-500, le=9000)


class GroundConfig(_Model):
    texture: Literal["grass", "gravel", "paving"] = "grass"
    size_m: float = Field(default=200.0, gt=10, le=5000)
    tile_m: float = Field(default=6.0, gt=0.5, le=100)  # one texture repeat on the ground
    texture_px: int = Field(default=2048, ge=256, le=8192)


class ObjectConfig(_Model):
    """The object to capture, base centre at ``centre`` on the ground."""

    kind: Literal["sculpture", "tower", "building", "mesh"] = "sculpture"
    centre: tuple[Coord, Coord] = (0.0, 0.0)
    height_m: float = Field(default=3.5, gt=0.1, le=500)
    width_m: float = Field(default=1.2, gt=0.05, le=500)
    depth_m: float | None = Field(default=None, gt=0.05, le=500)  # building: extent along y
    yaw_deg: float = Field(default=0.0, ge=-360, le=360)
    seed: int = 1
    style: Literal["stone", "bronze"] = "stone"
    mesh: str | None = None  # kind = "mesh": OBJ/STL/PLY path, relative to the scene file

    @model_validator(mode="after")
    def _mesh_given(self) -> ObjectConfig:
        if self.kind == "mesh" and not self.mesh:
            raise ValueError("kind = 'mesh' needs mesh = 'path/to/file.obj'")
        return self

    @property
    def radius_m(self) -> float:
        """Radius of a vertical cylinder (about the centre) that bounds the object."""
        if self.kind == "building":
            return 0.5 * math.hypot(self.width_m, self.depth_m or self.width_m)
        if self.kind == "tower":
            return self.width_m / math.sqrt(2.0)
        return 0.75 * self.width_m  # the sculpture's arms and lumps reach beyond its nominal width


class MarkersConfig(_Model):
    """Balls on the ground around the object (paper: 8 red balls on a circle or ellipse)."""

    count: int = Field(default=8, ge=0, le=200)
    radius_m: float = Field(default=0.10, gt=0.01, le=2.0)
    rgb: tuple[int, int, int] = (200, 25, 30)
    layout: Literal["circle", "ellipse", "polygon"] = "circle"
    distance_m: float = Field(default=2.5, gt=0.1, le=1000)  # circle radius from the object centre
    semi_axes_m: tuple[Extent, Extent] | None = None  # ellipse: (along x, along y)
    polygon: list[tuple[Coord, Coord]] | None = None  # polygon: vertices in world x, y (m)
    jitter_m: float = Field(default=0.05, ge=0.0, le=100)
    min_spacing_m: float = Field(default=0.5, ge=0.0, le=100)
    seed: int = 2

    @model_validator(mode="after")
    def _layout_args(self) -> MarkersConfig:
        if self.layout == "ellipse" and self.semi_axes_m is None:
            raise ValueError("layout = 'ellipse' needs semi_axes_m = [a, b]")
        if self.layout == "polygon" and (self.polygon is None or len(self.polygon) < 3):
            raise ValueError("layout = 'polygon' needs polygon = [[x, y], ...] with >= 3 points")
        if self.min_spacing_m < 2 * self.radius_m:
            raise ValueError(
                f"min_spacing_m ({self.min_spacing_m}) must be >= 2 * radius_m "
                f"({2 * self.radius_m}) so balls never touch"
            )
        return self


class DistractorConfig(_Model):
    """A red thing that is not a ball: the detector must reject it."""

    kind: Literal["car", "bench", "sign"]
    position: tuple[Coord, Coord]
    yaw_deg: float = Field(default=0.0, ge=-360, le=360)
    rgb: tuple[int, int, int] = (190, 30, 30)


class SunConfig(_Model):
    azimuth_deg: float = Field(default=135.0, ge=-360, le=360)  # compass bearing towards the sun
    elevation_deg: float = Field(default=50.0, gt=0, le=90)
    intensity: float = Field(default=0.75, ge=0, le=2)
    ambient: float = Field(default=0.35, ge=0, le=1)
    shadows: bool = True
    backlit: bool = False  # put the sun in front of the start camera (overrides azimuth)

    @property
    def direction_to_sun(self) -> NDArray[np.float64]:
        """Unit vector in the world (ENU) from the ground towards the sun."""
        yaw = yaw_from_heading_deg(self.azimuth_deg)
        el = math.radians(self.elevation_deg)
        return np.array([math.cos(el) * math.cos(yaw), math.cos(el) * math.sin(yaw), math.sin(el)])


class WindConfig(_Model):
    """Mean wind plus turbulence: first-order Gauss-Markov gusts per axis (Dryden-like)."""

    speed_m_s: float = Field(default=0.0, ge=0, le=30)
    from_deg: float = Field(
        default=270.0, ge=-360, le=360
    )  # compass direction the wind blows from (meteorological)
    gust_std_m_s: float = Field(default=0.0, ge=0, le=15)  # turbulence intensity (std per axis)
    gust_time_s: float = Field(default=3.0, gt=0.05, le=600)  # correlation time of the gusts
    vertical_frac: float = Field(
        default=0.3, ge=0, le=1
    )  # vertical gust std relative to horizontal

    @property
    def mean_in_world(self) -> NDArray[np.float64]:
        """Mean air velocity (m/s, ENU): where the air moves to."""
        yaw_to = yaw_from_heading_deg(self.from_deg + 180.0)
        return self.speed_m_s * np.array([math.cos(yaw_to), math.sin(yaw_to), 0.0])


class StartConfig(_Model):
    """Where the drone starts: on a bearing from the object, facing it."""

    bearing_deg: float = Field(
        default=180.0, ge=-360, le=360
    )  # compass bearing from the object centre to the drone
    orbit_radius_m: float = Field(default=4.5, gt=0.5, le=2000)
    height_m: float = Field(default=4.0, gt=0.3, le=500)
    gimbal_pitch_deg: float = Field(default=-34.0, ge=-90, le=30)


class SceneConfig(_Model):
    """The whole scene file."""

    name: str = "scene"
    camera: str = "phantom4"
    seed: int = 0
    geodetic_origin: GeodeticOriginConfig = GeodeticOriginConfig()
    ground: GroundConfig = GroundConfig()
    object: ObjectConfig = ObjectConfig()
    markers: MarkersConfig = MarkersConfig()
    distractors: list[DistractorConfig] = []
    sun: SunConfig = SunConfig()
    wind: WindConfig = WindConfig()
    start: StartConfig = StartConfig()


@dataclass(frozen=True, kw_only=True, slots=True)
class StartPose:
    """The start pose in the world: the camera sees the whole object and the near markers."""

    position_in_world: NDArray[np.float64]  # drone position (m, ENU)
    yaw: float  # rad, ENU, facing the object centre
    gimbal_pitch: float  # rad, < 0 looks down
    height_m: float  # above the ground


@dataclass(frozen=True, kw_only=True)
class Scene:
    """A resolved scene. Build with :func:`load_scene` or :func:`parse_scene`."""

    config: SceneConfig
    source: str = "<memory>"
    base_dir: Path | None = None  # where relative paths in the file resolve

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def camera(self) -> str:
        return self.config.camera

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def geodetic_origin(self) -> GeodeticOrigin:
        o = self.config.geodetic_origin
        return GeodeticOrigin(lat_deg=o.lat_deg, lon_deg=o.lon_deg, alt_m=o.alt_m)

    @property
    def ground(self) -> GroundConfig:
        return self.config.ground

    @property
    def object(self) -> ObjectConfig:
        return self.config.object

    @property
    def markers(self) -> MarkersConfig:
        return self.config.markers

    @property
    def distractors(self) -> list[DistractorConfig]:
        return self.config.distractors

    @property
    def wind(self) -> WindConfig:
        return self.config.wind

    @property
    def marker_radius_m(self) -> float:
        return self.config.markers.radius_m

    @property
    def marker_rgb(self) -> tuple[int, int, int]:
        return self.config.markers.rgb

    @property
    def object_centre_in_world(self) -> NDArray[np.float64]:
        """Centre of the object's base on the ground (m, ENU)."""
        cx, cy = self.config.object.centre
        return np.array([cx, cy, 0.0])

    @property
    def orbit_radius_m(self) -> float:
        return self.config.start.orbit_radius_m

    @property
    def start(self) -> StartPose:
        st = self.config.start
        b = yaw_from_heading_deg(st.bearing_deg)  # direction from object to drone (ENU)
        c = self.object_centre_in_world
        pos = c + np.array(
            [st.orbit_radius_m * math.cos(b), st.orbit_radius_m * math.sin(b), st.height_m]
        )
        yaw = math.atan2(c[1] - pos[1], c[0] - pos[0])
        return StartPose(
            position_in_world=pos,
            yaw=yaw,
            gimbal_pitch=math.radians(st.gimbal_pitch_deg),
            height_m=st.height_m,
        )

    @property
    def sun(self) -> SunConfig:
        """The sun; with ``backlit`` its azimuth is the start camera's heading."""
        sun = self.config.sun
        if sun.backlit:
            heading_to_object = (self.config.start.bearing_deg + 180.0) % 360.0
            return sun.model_copy(update={"azimuth_deg": heading_to_object})
        return sun

    def markers_in_world(self) -> NDArray[np.float64]:
        """Ball centres (N, 3) in the world (m, ENU), resting on the ground."""
        return self._markers.copy()

    @cached_property
    def _markers(self) -> NDArray[np.float64]:
        return _place_markers(self.config)


def _place_markers(cfg: SceneConfig) -> NDArray[np.float64]:
    m = cfg.markers
    n = m.count
    if n == 0:
        return np.empty((0, 3))
    rng = np.random.default_rng(m.seed)
    c = np.array(cfg.object.centre, dtype=float)
    # The start bearing falls midway between two balls, so the two nearest flank the mid-line.
    b0 = yaw_from_heading_deg(cfg.start.bearing_deg)
    if m.layout == "polygon":
        poly = np.array(m.polygon, dtype=float)
        closed = np.vstack([poly, poly[:1]])
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        s = (np.arange(n) + 0.5) / n * cum[-1]
        k = np.searchsorted(cum, s, side="right") - 1
        t = (s - cum[k]) / seg[k]
        xy = closed[k] * (1 - t)[:, None] + closed[k + 1] * t[:, None]
    else:
        ang = b0 + (np.arange(n) + 0.5) * 2.0 * math.pi / n
        if m.layout == "circle":
            a = b = m.distance_m
        else:
            assert m.semi_axes_m is not None
            a, b = m.semi_axes_m
        xy = c + np.stack([a * np.cos(ang), b * np.sin(ang)], axis=1)
    # Jitter, re-drawn for a ball that comes closer than min_spacing to one already placed.
    placed: list[NDArray[np.float64]] = []
    for p in xy:
        for _ in range(100):
            q = p + rng.normal(0.0, m.jitter_m, 2) if m.jitter_m > 0 else p
            if all(np.linalg.norm(q - o) >= m.min_spacing_m for o in placed):
                break
        else:
            raise ValueError(
                f"markers: cannot place {n} balls {m.min_spacing_m} m apart on this layout; "
                "lower count or min_spacing_m"
            )
        placed.append(q)
    out = np.c_[np.array(placed), np.full(n, m.radius_m)]
    return out


# --- loading ------------------------------------------------------------------------------


def default_scene_path() -> Path:
    """The shipped default scene (the paper's sculpture with 8 red balls)."""
    return Path(str(resources.files("orbitscan.data").joinpath("scenes", "default.toml")))


def scene_names() -> list[str]:
    """Names of the shipped scenes (files in orbitscan/data/scenes)."""
    folder = resources.files("orbitscan.data").joinpath("scenes")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _resolve_path(path: Path | str) -> Path:
    p = Path(path)
    if p.is_file():
        return p
    # A bare name like "tower" means a shipped scene.
    if p.suffix in ("", ".toml") and p.parent == Path(".") and p.stem in scene_names():
        return Path(str(resources.files("orbitscan.data").joinpath("scenes", p.stem + ".toml")))
    raise ValueError(
        f"scene file {p} does not exist; give a TOML path or a shipped scene name "
        f"({', '.join(scene_names())})"
    )


def load_scene(path: Path | str | None = None) -> Scene:
    """Load and validate a scene TOML file (None: the shipped default).

    Raises
    ------
    ValueError
        Naming the file, the field and its line when the file is invalid.

    Examples
    --------
    >>> scene = load_scene()
    >>> scene.markers_in_world().shape, scene.camera
    ((8, 3), 'phantom4')
    """
    p = default_scene_path() if path is None else _resolve_path(path)
    text = p.read_text(encoding="utf-8")
    return parse_scene(
        text, source=str(p) if path is not None else "default.toml", base_dir=p.parent
    )


def parse_scene(text: str, *, source: str = "<scene>", base_dir: Path | None = None) -> Scene:
    """Validate scene TOML text into a :class:`Scene` (see :func:`load_scene`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML: {exc}") from exc
    try:
        cfg = SceneConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        field = ".".join(str(x) for x in loc) or "(file)"
        line = _find_line(text, loc)
        where = f"line {line}" if line else "line ?"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        extra = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        raise ValueError(f"{source}:{where}: {field}: {msg}{extra}") from None
    scene = Scene(config=cfg, source=source, base_dir=base_dir)
    try:
        scene.markers_in_world()
    except ValueError as exc:
        raise ValueError(f"{source}:line {_find_line(text, ('markers',)) or '?'}: {exc}") from None
    return scene


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"']+)\s*=")


def _find_line(text: str, loc: tuple[Any, ...]) -> int | None:
    """1-based line of the key at ``loc`` (e.g. ('markers', 'radius_m') or ('distractors', 1,
    'kind')); falls back to the enclosing table's header, then None."""
    table: list[str] = []
    counts: dict[str, int] = {}
    best: tuple[int, int] | None = None  # (matched depth, line)
    names = [str(x) for x in loc]
    for i, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0]
        h = _HEADER.match(line)
        if h:
            parts = [s.strip().strip("\"'") for s in h.group(2).split(".")]
            if h.group(1) == "[[":
                key = ".".join(parts)
                counts[key] = counts.get(key, -1) + 1
                parts = [*parts, str(counts[key])]
            table = parts
            depth = _prefix_len(table, names)
            if depth == len(table) and (best is None or depth > best[0]):
                best = (depth, i)
            continue
        k = _KEY.match(line)
        if k:
            # dotted keys (a.b = 1) extend the current table path
            keyparts = [s.strip().strip("\"'") for s in k.group(1).split(".")]
            full = [*table, *keyparts]
            depth = _prefix_len(full, names)
            if depth == len(full) and (best is None or depth > best[0]):
                best = (depth, i)
    return best[1] if best else None


def _prefix_len(path: list[str], loc: list[str]) -> int:
    n = 0
    for a, b in zip(path, loc, strict=False):
        if a != b:
            break
        n += 1
    return n
