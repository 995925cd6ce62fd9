"""Campaign files: a TOML naming factors, levels, seeds and a design -> the list of missions.

Example (benchmarks/campaigns/ has more)::

    name = "smoke"
    seeds = 2                       # or a list: [0, 7, 9]
    images = "none"                 # none | low | full: what each mission keeps

    [fly]                           # fly config keys for every mission (no out, seed, scene)
    shots = 8
    still_size = [320, 240]

    [scene]                         # the base scene: a shipped name or a file, plus overrides
    base = "default"
    wind = { gust_time_s = 3.0 }

    [scenes.ellipse12]              # a named scene variant, a level of the `scene` factor
    base = "default"
    markers = { layout = "ellipse", semi_axes_m = [2.5, 1.9], count = 12 }

    [factors]
    wind_speed_m_s = [0.0, 3.0]
    controller = ["servo", "paper"]

    [linked.controller.paper]       # fly keys set together with one factor level
    shots = 96

    [design]
    kind = "full"                   # full | orthogonal | random
    # array = "L9"; crossed = ["controller"]   (orthogonal)   draws = 20; seed = 1 (random)

Every mission's fly configuration and scene are built and validated here (the same models as
``orbitscan fly``), so a bad level fails before anything runs.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, model_validator

from orbitscan.app.campaign.factors import apply_levels, check_level
from orbitscan.app.config import FlyModel, load_fly_config
from orbitscan.core.campaign_design import (
    cross_runs,
    full_factorial,
    orthogonal_design,
    random_design,
)
from orbitscan.io.textfile import load_toml, read_text_file
from orbitscan.sim.scene import parse_scene, scene_names

__all__ = ["Campaign", "Mission", "load_campaign", "parse_campaign"]

_RESERVED_FLY = ("out", "seed", "scene")
MAX_MISSIONS = 100_000  # 10,000 an hour is the scale aimed at (issue 20): ten hours of it
_SEED = Annotated[int, Field(ge=0, le=2**63 - 1)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class DesignModel(_Model):
    kind: Literal["full", "orthogonal", "random"] = "full"
    array: str | None = None  # orthogonal: L4, L8, L9, L16, L27, L32 (default: the smallest)
    crossed: list[str] = []  # orthogonal: factors crossed with the array (every level each run)
    draws: int | None = Field(None, ge=1, le=MAX_MISSIONS)  # random: distinct draws
    seed: int = Field(0, ge=0, le=2**63 - 1)  # random: the draws' seed

    @model_validator(mode="after")
    def _fits_kind(self) -> DesignModel:
        if self.kind == "random" and self.draws is None:
            raise ValueError("kind = 'random' needs draws = N")
        if self.kind != "random" and self.draws is not None:
            raise ValueError("draws is for kind = 'random'")
        if self.kind != "orthogonal" and (self.array is not None or self.crossed):
            raise ValueError("array and crossed are for kind = 'orthogonal'")
        return self


class CampaignModel(_Model):
    name: str = Field("campaign", pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    seeds: (
        Annotated[int, Field(ge=1, le=MAX_MISSIONS)]
        | Annotated[list[_SEED], Field(min_length=1, max_length=MAX_MISSIONS)]
    ) = 1
    images: Literal["none", "low", "full"] = "none"
    mission_report: StrictBool = False  # each mission's report.html (the campaign's replaces it)
    memory_mb: int = Field(1500, ge=100, le=256_000)  # declared per mission (Ray packs by it)
    max_retries: int = Field(2, ge=0, le=10)  # re-runs of a mission whose worker died
    fly: dict[str, Any] = {}
    scene: dict[str, Any] = {}
    scenes: dict[str, dict[str, Any]] = {}
    factors: dict[
        str, Annotated[list[Any], Field(max_length=10_000)]
    ] = {}  # app/campaign/factors.py checks each level
    linked: dict[str, dict[str, dict[str, Any]]] = {}
    design: DesignModel = Field(default_factory=lambda: DesignModel.model_validate({}))

    @model_validator(mode="after")
    def _consistent(self) -> CampaignModel:
        seeds = self.seeds_list
        if len(set(seeds)) != len(seeds):
            raise ValueError("seeds: a count >= 1 or a list of distinct seeds >= 0")
        reserved = [k for k in _RESERVED_FLY if k in self.fly]
        if reserved:
            raise ValueError(f"[fly] sets {reserved}; the campaign sets those itself")
        unknown_fly = sorted(set(self.fly) - set(FlyModel.model_fields))
        if unknown_fly:
            raise ValueError(
                f"[fly] {unknown_fly[:5]}: not keys of the fly configuration; accepted: "
                f"{', '.join(k for k in FlyModel.model_fields if k not in _RESERVED_FLY)}"
            )
        for name, levels in self.factors.items():
            if not levels or len({json.dumps(v) for v in levels}) != len(levels):
                raise ValueError(f"factor {name}: accepted a list of distinct levels")
        for name, by_level in self.linked.items():
            if name not in self.factors:
                raise ValueError(f"[linked.{name}]: {name} is not a factor")
            for level in by_level:
                if level not in {str(v) for v in self.factors[name]}:
                    raise ValueError(f"[linked.{name}.{level}]: {level!r} is not a level of it")
        unknown = [c for c in self.design.crossed if c not in self.factors]
        if unknown:
            raise ValueError(f"design.crossed names {unknown}, which are not factors")
        return self

    @property
    def seeds_list(self) -> list[int]:
        if isinstance(self.seeds, int):
            return list(range(self.seeds))
        return list(self.seeds)


@dataclass(frozen=True, kw_only=True, slots=True)
class Mission:
    """One mission of a campaign: its levels, seed, fly document and scene document."""

    index: int
    mission_id: str
    levels: dict[str, Any]
    seed: int
    fly: dict[str, Any]  # fly config keys as in a file (no out, no seed)
    scene: dict[str, Any]  # a scene file's tables
    faults: tuple[str, ...] = ()

    @property
    def fly_toml(self) -> str:
        return tomli_w.dumps(self.fly)

    @property
    def scene_toml(self) -> str:
        return tomli_w.dumps(self.scene)


@dataclass(frozen=True, kw_only=True, slots=True)
class Campaign:
    """A validated campaign: its settings, design name and missions in design order."""

    name: str
    source: str
    text: str
    images: Literal["none", "low", "full"]
    memory_mb: int
    max_retries: int
    design: str  # "full", "random", or the orthogonal array's name
    factors: dict[str, list[Any]]
    missions: list[Mission] = field(default_factory=list)
    mission_report: bool = False  # a report.html per mission (not a mission input: a replay
    # through `orbitscan fly` writes one whatever this says)

    def fingerprint(self) -> str:
        """A hash of every mission's inputs: a resumed campaign must have the same."""
        h = hashlib.sha256()
        for m in self.missions:
            fly = {k: v for k, v in m.fly.items() if k != "images"}
            h.update(json.dumps([m.mission_id, fly, m.scene, m.faults], sort_keys=True).encode())
        return h.hexdigest()[:16]


def mission_id(levels: dict[str, Any], seed: int) -> str:
    """A stable hash of a mission's factor levels and seed (16 hex digits).

    >>> mission_id({"wind_speed_m_s": 3.0}, 0) == mission_id({"wind_speed_m_s": 3.0}, 0)
    True
    """
    text = json.dumps({"levels": levels, "seed": seed}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_campaign(path: Path) -> Campaign:
    """Read and expand a campaign file; a ValueError names the file and what is wrong."""
    p = Path(path)
    text = read_text_file(p, "campaign file", max_bytes=16 * 2**20)
    return parse_campaign(text, source=str(p), base_dir=p.parent)


def parse_campaign(
    text: str, *, source: str = "<campaign>", base_dir: Path | None = None
) -> Campaign:
    """Validate campaign TOML text and expand it into missions (see the module's example)."""
    data = load_toml(text, f"campaign file {source}")
    try:
        model = CampaignModel.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "campaign"
        raise ValueError(f"campaign file {source}: {where}: {first['msg']}") from exc
    try:
        factors = {n: [check_level(n, v) for v in levels] for n, levels in model.factors.items()}
        planned = _design_size(model, factors) * len(model.seeds_list)
        if planned > MAX_MISSIONS:
            raise ValueError(f"{planned} missions; accepted at most {MAX_MISSIONS}")
        design, runs = _design_runs(model, factors)
        scenes = _SceneSource(model, base_dir or Path("."))
        missions: list[Mission] = []
        for run in runs:
            fly, scene, faults = _documents(model, scenes, run, len(missions))
            for seed in model.seeds_list:
                missions.append(Mission(
                    index=len(missions), mission_id=mission_id(run, seed), levels=run,
                    seed=seed, fly=fly, scene=scene, faults=faults,
                ))  # fmt: skip
    except ValueError as exc:
        raise ValueError(f"campaign file {source}: {exc}") from exc
    return Campaign(
        name=model.name, source=source, text=text, images=model.images,
        mission_report=model.mission_report, memory_mb=model.memory_mb,
        max_retries=model.max_retries, design=design, factors=factors, missions=missions,
    )  # fmt: skip


def _design_size(model: CampaignModel, factors: dict[str, list[Any]]) -> int:
    """How many runs the design has, counted before any is built."""
    d = model.design
    if d.kind == "random":
        return d.draws or 0
    crossed = math.prod(len(factors[n]) for n in d.crossed)
    varied = math.prod(len(v) for n, v in factors.items() if n not in d.crossed)
    return varied * crossed if d.kind == "full" else min(varied, 32) * crossed


def _design_runs(
    model: CampaignModel, factors: dict[str, list[Any]]
) -> tuple[str, list[dict[str, Any]]]:
    """The design's runs as {factor: level}, in design order."""
    names = list(factors)
    counts = [len(factors[n]) for n in names]
    d = model.design
    if d.kind == "full":
        runs, label = full_factorial(counts), "full"
        return label, [{n: factors[n][i] for n, i in zip(names, r, strict=True)} for r in runs]
    if d.kind == "random":
        assert d.draws is not None
        runs = random_design(counts, d.draws, d.seed)
        return "random", [{n: factors[n][i] for n, i in zip(names, r, strict=True)} for r in runs]
    inner = [n for n in names if n not in d.crossed]
    label, inner_runs = orthogonal_design([len(factors[n]) for n in inner], d.array)
    outer_runs = full_factorial([len(factors[n]) for n in d.crossed])
    out = []
    for i_run, o_run in cross_runs(inner_runs, outer_runs):
        levels = {n: factors[n][i] for n, i in zip(inner, i_run, strict=True)}
        levels.update({n: factors[n][i] for n, i in zip(d.crossed, o_run, strict=True)})
        out.append({n: levels[n] for n in names})
    return label or "constant", out


class _SceneSource:
    """Scene documents by name: the campaign's variants, shipped scenes and files."""

    def __init__(self, model: CampaignModel, base_dir: Path) -> None:
        self.model = model
        self.base_dir = base_dir
        self._cache: dict[str, dict[str, Any]] = {}

    def _file(self, name: str) -> dict[str, Any]:
        if name not in self._cache:
            p = (self.base_dir / name) if not Path(name).is_absolute() else Path(name)
            if p.suffix == ".toml" and p.is_file():
                path = p
            elif name in scene_names():
                from orbitscan.sim.scene import load_scene

                path = Path(load_scene(name).source)
            else:
                raise ValueError(
                    f"scene {name!r}: not a [scenes] variant, a shipped scene "
                    f"({', '.join(scene_names())}) or a scene file"
                )
            doc = load_toml(read_text_file(path, "scene file", max_bytes=16 * 2**20), path)
            mesh = doc.get("object", {}).get("mesh")
            if mesh and not Path(mesh).is_absolute():  # resolve against the scene's own folder
                doc["object"]["mesh"] = str((path.parent / mesh).resolve())
            self._cache[name] = doc
        return copy.deepcopy(self._cache[name])

    def document(self, name: str | None) -> dict[str, Any]:
        """The base scene, the campaign's [scene] overrides, then the variant's own."""
        base = self.model.scene.get("base", "default")
        variant: dict[str, Any] = {}
        if name is not None and name in self.model.scenes:
            variant = dict(self.model.scenes[name])
            base = variant.pop("base", base)
        elif name is not None:
            base = name
        doc = self._file(str(base))
        _merge(doc, {k: v for k, v in self.model.scene.items() if k != "base"})
        _merge(doc, variant)
        return doc


def _merge(doc: dict[str, Any], overrides: dict[str, Any]) -> None:
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(doc.get(key), dict):
            _merge(doc[key], value)
        else:
            doc[key] = copy.deepcopy(value)


def _documents(
    model: CampaignModel, scenes: _SceneSource, levels: dict[str, Any], index: int
) -> tuple[dict[str, Any], dict[str, Any], tuple[str, ...]]:
    """The fly document, scene document and fault specs of a design run, validated (the
    seed does not change them)."""
    scene = scenes.document(levels.get("scene"))
    fly = copy.deepcopy(model.fly)
    for name, by_level in model.linked.items():
        _merge(fly, by_level.get(str(levels[name]), {}))
    faults = apply_levels({k: v for k, v in levels.items() if k != "scene"}, fly, scene)
    if "images" in FlyModel.model_fields:
        fly["images"] = model.images
    where = ", ".join(f"{k}={v}" for k, v in levels.items()) or "the base mission"
    try:
        load_fly_config(None, **fly)
        parse_scene(tomli_w.dumps(scene), source="scene")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"mission {index} ({where}): {exc}") from exc
    return fly, scene, faults
