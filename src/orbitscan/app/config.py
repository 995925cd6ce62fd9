"""Configuration of `orbitscan fly`: TOML file + CLI flags -> validated dataclasses.

The file and the flags use degrees and explicit units (``alpha_min_deg``); everything built here
is SI and radians. :func:`write_config` stores the resolved configuration in the run folder.

Example file::

    controller = "servo"
    shots = 48
    [mission]
    alpha_min_deg = 2.0
    overlap_deg = 10.0
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from orbitscan.app.photo_config import PhotoChecksModel, photo_check_fields
from orbitscan.core.mission.params import MissionParams

__all__ = [
    "FlyConfig",
    "flat_mission_fields",
    "load_fly_config",
    "mission_params",
    "mission_params_from_flat",
    "write_config",
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class MissionModel(_Model):
    """Mission tuning as written in a file (degrees, explicit units)."""

    overlap_deg: float = Field(10.0, ge=0, le=180)
    round_fraction: float = Field(1.0, gt=0, le=1)
    lateral_step_m: float | None = Field(None, gt=0)
    layer_step_m: float | None = Field(None, gt=0)
    vertical_overlap: float = Field(0.6, ge=0, lt=1)
    alpha_min_deg: float = Field(2.0, ge=0, le=45)
    k_p: float = Field(0.8, gt=0, le=2)
    dy_min_frac: float = Field(0.05, ge=0, le=0.5)
    k_s_m_per_px: float | None = Field(None, gt=0)
    yaw_opt_deg_s: float = Field(10.0, gt=0, le=180)  # tuned for the simulated drone (mission)
    pitch_opt_m_s: float = Field(0.3, gt=0, le=5)
    roll_opt_m_s: float = Field(0.3, gt=0, le=5)
    # paper: the yaw the orbit needs per shot, after the lateral shift, in it, or none (Table 1)
    shift_yaw: Literal["none", "after", "arc"] = "after"
    shift_yaw_rate: float = Field(0.2, gt=0, le=1)  # weight of one shift in the learnt yaw
    learn_shift: bool = False  # paper: scale the shift duration by the heading each achieved
    max_corrections: int = Field(6, ge=0, le=50)
    paper_confirm_deg: float = Field(8.0, ge=0, le=90)  # paper: look again above this alpha
    paper_sigma_band: float = Field(2.0, ge=0, le=10)  # paper: no correction within k sigma
    paper_scatter_band: float = Field(1.5, ge=0, le=10)  # paper: ... nor within k x scatter
    paper_scatter_rate: float = Field(0.2, gt=0, le=1)  # weight of one sample of that scatter
    latency_compensation: bool = True  # estimate the pose after the analysis time (odometry)
    odometry_sigma_m: float = Field(0.015, ge=0, le=5)  # noise of that odometry (two readings)
    odometry_sigma_yaw_deg: float = Field(0.15, ge=0, le=10)
    blur_max_px: float = Field(0.5, gt=0, le=10)
    interval_margin: float = Field(0.03, ge=0, le=2)
    loop_gain: float = Field(0.25, gt=0, le=1)
    min_time_constant_s: float = Field(0.8, gt=0, le=30)
    max_speed_m_s: float = Field(2.0, gt=0, le=20)
    max_yaw_rate_deg_s: float = Field(30.0, gt=0, le=180)
    lost_hover_s: float = Field(1.0, ge=0, le=60)
    coast_s: float = Field(1.5, ge=0, le=10)
    search_rate_deg_s: float = Field(15.0, gt=0, le=90)
    search_amplitude_deg: float = Field(35.0, gt=0, le=180)
    lost_timeout_s: float = Field(25.0, gt=0, le=600)
    battery_reserve: float = Field(0.2, ge=0, lt=1)
    wind_limit_m_s: float = Field(10.0, gt=0, le=40)
    wind_hold_timeout_s: float = Field(30.0, gt=0, le=3600)
    top_cap: bool = False  # multi-level: one more level over the top (core/mission/shoot.py)
    # a planned standoff whose ring ahead is below the frame: the guidance may look this much
    # lower than the start's pitch to see it (0: never; core/mission/approach.guidance_pitch)
    max_guidance_tilt_deg: float = Field(20.0, ge=0, le=45)


class FlyModel(_Model):
    """The whole `fly` configuration (file keys = CLI flags with underscores)."""

    scene: str | None = None
    controller: Literal["paper", "servo"] = "servo"
    levels: int = Field(1, ge=1, le=10)
    shots: int | None = Field(None, ge=4, le=2000)
    step_deg: float | None = Field(None, gt=0, le=90)
    side_overlap: float | None = Field(None, ge=0, lt=1)
    # the camera's distance to the ring of balls to orbit at (m), measured by the markers: the
    # drone moves to it before the first photo (None: the distance at the start pose)
    standoff: float | None = Field(None, ge=0.2, le=200)
    # the camera centre's height above the ground with the drone standing on it (m): the balls
    # are cast to the ground from the reported height plus this (None: the simulator's airframe
    # knows it; over MAVLink it counts as 0, with a warning)
    camera_height_landed: float | None = Field(None, ge=0, le=3)
    out: str = "runs/fly"
    realtime: bool = False
    analysis_latency_s: float = Field(0.0, ge=0, le=30)
    seed: int = 0
    video_size: tuple[int, int] = (640, 480)
    still_size: tuple[int, int] = (1600, 1200)
    video_rate_hz: float = Field(4.0, gt=0, le=60)
    detector: Literal["default", "paper", "truth"] = "default"
    max_duration_s: float = Field(3600.0, gt=0)
    images: Literal["full", "low", "none"] = "full"  # the stills kept (FlyConfig.images)
    render: Literal["full", "fast"] = "full"  # the simulator's video frames (FlyConfig.render)
    mission: MissionModel = Field(default_factory=lambda: MissionModel.model_validate({}))
    photo_checks: PhotoChecksModel = Field(
        default_factory=lambda: PhotoChecksModel.model_validate({})
    )

    @model_validator(mode="after")
    def _one_spacing(self) -> FlyModel:
        given = [k for k in ("shots", "step_deg", "side_overlap") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of shots, step_deg and side_overlap, not {given}")
        if self.side_overlap is not None and self.mission.lateral_step_m is not None:
            raise ValueError("give side_overlap or mission.lateral_step_m, not both")
        for name in ("video_size", "still_size"):
            w, h = getattr(self, name)
            if not (16 <= w <= 8000 and 16 <= h <= 6000):
                raise ValueError(f"{name} must be [width, height] in 16..8000 x 16..6000 px")
        return self


@dataclass(frozen=True, kw_only=True, slots=True)
class FlyConfig:
    """The resolved configuration of one flight (SI, radians)."""

    scene: str | None = None
    controller: Literal["paper", "servo"] = "servo"
    levels: int = 1
    shots_per_round: int = 48  # demo default; --step-deg D gives round(360 / D)
    # photos per round from this side overlap at the start pose instead (app/fly.py)
    side_overlap: float | None = None
    # the camera's height above the ground when landed (m; app/camera_height.py); None: the
    # vehicle's own figure (the simulator's airframe), else 0
    camera_height_landed_m: float | None = None
    out: Path = Path("runs/fly")
    realtime: bool = False
    analysis_latency_s: float = 0.0
    seed: int = 0
    video_size: tuple[int, int] = (640, 480)
    still_size: tuple[int, int] = (1600, 1200)
    video_rate_hz: float = 4.0
    detector: Literal["default", "paper", "truth"] = "default"
    max_duration_s: float = 3600.0
    # the stills: "full" at still_size; "low" at video_size; "none" not rendered nor written
    # (poses.csv, flight.jsonl, the summary and report still are; vehicles/sim.py)
    images: Literal["full", "low", "none"] = "full"
    # the simulator's video frames: "full" with shadows and anti-aliasing; "fast" without
    # either (~6x cheaper to render, the detector within its own noise; campaigns)
    render: Literal["full", "fast"] = "full"
    # report.html at the end (no file key: a campaign task sets it from its `mission_report`;
    # the campaign's own report replaces the per-mission pages, app/campaign/tasks.py)
    report: bool = True
    mission: dict[str, Any] = field(default_factory=dict)  # MissionParams fields, SI/radians
    source: dict[str, Any] = field(default_factory=dict)  # the validated file + flags, as given
    faults: tuple[Any, ...] = ()  # vehicles/faults.py Faults the simulator injects (--fault)
    # an earlier run in `out`: "replace" it, refuse ("new"), continue it ("resume", app/resume.py)
    run_folder: Literal["replace", "new", "resume"] = "replace"


def _mission_fields(m: MissionModel) -> dict[str, Any]:
    rad = math.radians
    return {
        "overlap": rad(m.overlap_deg),
        "round_fraction": m.round_fraction,
        "lateral_step_m": m.lateral_step_m,
        "layer_step_m": m.layer_step_m,
        "vertical_overlap": m.vertical_overlap,
        "alpha_min": rad(m.alpha_min_deg),
        "k_p": m.k_p,
        "dy_min_frac": m.dy_min_frac,
        "k_s_m_per_px": m.k_s_m_per_px,
        "yaw_opt": rad(m.yaw_opt_deg_s),
        "pitch_opt": m.pitch_opt_m_s,
        "roll_opt": m.roll_opt_m_s,
        "shift_yaw": m.shift_yaw,
        "shift_yaw_rate": m.shift_yaw_rate,
        "learn_shift": m.learn_shift,
        "max_corrections": m.max_corrections,
        "paper_confirm": rad(m.paper_confirm_deg),
        "paper_sigma_band": m.paper_sigma_band,
        "paper_scatter_band": m.paper_scatter_band,
        "scatter_rate": m.paper_scatter_rate,
        "latency_compensation": m.latency_compensation,
        "odometry_sigma_m": m.odometry_sigma_m,
        "odometry_sigma_yaw": rad(m.odometry_sigma_yaw_deg),
        "blur_max_px": m.blur_max_px,
        "interval_margin": m.interval_margin,
        "loop_gain": m.loop_gain,
        "min_time_constant_s": m.min_time_constant_s,
        "max_speed_m_s": m.max_speed_m_s,
        "max_yaw_rate": rad(m.max_yaw_rate_deg_s),
        "lost_hover_s": m.lost_hover_s,
        "coast_s": m.coast_s,
        "search_rate": rad(m.search_rate_deg_s),
        "search_amplitude": rad(m.search_amplitude_deg),
        "lost_timeout_s": m.lost_timeout_s,
        "battery_reserve": m.battery_reserve,
        "wind_limit_m_s": m.wind_limit_m_s,
        "wind_hold_timeout_s": m.wind_hold_timeout_s,
        "top_cap": m.top_cap,
        "max_guidance_tilt": rad(m.max_guidance_tilt_deg),
    }


def load_fly_config(path: Path | None = None, **flags: Any) -> FlyConfig:
    """Merge a TOML file (optional) with CLI flags (None = not given) and validate.

    Raises
    ------
    ValueError
        Naming the file, the key and what is accepted.

    Examples
    --------
    >>> cfg = load_fly_config(step_deg=3.0, controller="paper")
    >>> cfg.shots_per_round, cfg.controller, round(cfg.mission["alpha_min"], 6)
    (120, 'paper', 0.034907)
    """
    data: dict[str, Any] = {}
    source = "flags"
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"config file {p} does not exist")
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"config file {p}: not valid TOML ({exc})") from exc
        source = str(p)
        # a run's config.toml carries what the runner resolved, for the record: not an input
        data.pop("resolved", None)
    given = {k: v for k, v in flags.items() if v is not None}
    spacing_keys = ("shots", "step_deg", "side_overlap")
    if any(k in given for k in spacing_keys):
        # a spacing flag replaces the file's spacing, whichever of the three it gave
        for k in spacing_keys:
            if k not in given:
                data.pop(k, None)
    merged = {**data, **given}
    try:
        model = FlyModel.model_validate(merged)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "config"
        raise ValueError(f"{source}: {where}: {first['msg']}") from exc
    if model.shots is not None:
        shots = model.shots
    elif model.step_deg is not None:
        shots = max(4, round(360.0 / model.step_deg))
    else:
        shots = 48
    return FlyConfig(
        scene=model.scene,
        controller=model.controller,
        levels=model.levels,
        shots_per_round=shots,
        side_overlap=model.side_overlap,
        camera_height_landed_m=model.camera_height_landed,
        out=Path(model.out),
        realtime=model.realtime,
        analysis_latency_s=model.analysis_latency_s,
        seed=model.seed,
        video_size=model.video_size,
        still_size=model.still_size,
        video_rate_hz=model.video_rate_hz,
        detector=model.detector,
        max_duration_s=model.max_duration_s,
        images=model.images,
        render=model.render,
        mission={
            **_mission_fields(model.mission),
            **photo_check_fields(model.photo_checks),
            **({"standoff_m": model.standoff} if model.standoff is not None else {}),
        },
        source=model.model_dump(mode="json", exclude_none=True),
    )


def mission_params(cfg: FlyConfig, **known: Any) -> MissionParams:
    """MissionParams from the config plus what the runner knows (camera, marker size, rates),
    both as flat field names (see :func:`mission_params_from_flat`)."""
    return mission_params_from_flat(
        {
            "controller": cfg.controller,
            "shots_per_round": cfg.shots_per_round,
            "levels": cfg.levels,
            **cfg.mission,
            **known,
        }
    )


def _groups() -> dict[str, str]:
    """Flat field name -> the MissionParams group holding it ("" for the top level)."""
    out: dict[str, str] = {}
    for f in dataclasses.fields(MissionParams):
        default = f.default_factory() if callable(f.default_factory) else f.default
        if f.name != "guidance" and dataclasses.is_dataclass(default):
            out.update({g.name: f.name for g in dataclasses.fields(default)})
        else:
            out[f.name] = ""
    return out


def mission_params_from_flat(fields: dict[str, Any]) -> MissionParams:
    """MissionParams from flat field names (``alpha_min``, ``battery_reserve``, ...; SI and
    radians), each put into the group that holds it; unknown names are refused.

    >>> p = mission_params_from_flat({"controller": "paper", "alpha_min": 0.05, "coast_s": 2.0})
    >>> p.controller, p.paper.alpha_min, p.safety.coast_s
    ('paper', 0.05, 2.0)
    """
    groups = _groups()
    unknown = sorted(set(fields) - set(groups))
    if unknown:
        raise ValueError(f"unknown mission parameter(s) {unknown}; known: {sorted(groups)}")
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for name, value in fields.items():
        group = groups[name]
        if group:
            nested.setdefault(group, {})[name] = value
        else:
            top[name] = value
    for group, values in nested.items():
        top[group] = replace(getattr(MissionParams(), group), **values)
    return MissionParams(**top)


def flat_mission_fields(params: MissionParams) -> dict[str, Any]:
    """The flat field names and values of ``params`` (the groups' fields, the guidance
    estimator's left out): what :func:`mission_params_from_flat` takes back."""
    groups = _groups()
    return {
        name: getattr(getattr(params, group), name) if group else getattr(params, name)
        for name, group in groups.items()
        if name != "guidance"
    }


def write_config(cfg: FlyConfig, path: Path, **resolved: Any) -> None:
    """Write the resolved configuration as TOML (flags merged, defaults filled, SI extras)."""
    doc: dict[str, Any] = dict(cfg.source)
    doc["shots"] = cfg.shots_per_round
    doc.pop("step_deg", None)
    doc.pop("side_overlap", None)  # resolved into shots (the runner records it under resolved)
    extra = {k: v for k, v in resolved.items() if v is not None}
    if extra:
        doc["resolved"] = extra
    Path(path).write_text(tomli_w.dumps(_toml_safe(doc)), encoding="utf-8")


def _toml_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _toml_safe(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple):
        return [_toml_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def with_out(cfg: FlyConfig, out: Path) -> FlyConfig:
    return replace(cfg, out=out)
