"""A finished run as the page replays it: the flight.jsonl timeline with its overlays and photos.

The run folder is all there is: ``flight.jsonl`` (frame analyses, commands, photos, events),
``config.toml`` (the video size and scene, for the overlay geometry), ``images/`` (the photos:
the replay shows, at each moment, the newest photo taken by then under the overlays of the frame
analysed then), ``report.html`` and a 3D model when there is one (``colmap/`` from `orbitscan
reconstruct`, or a ``model/`` folder). The page plays the timeline itself (a time slider), so a
replay costs the server one read of the log.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orbitscan.app.config import FlyConfig, load_fly_config
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.dashboard.live import LiveFlight
from orbitscan.dashboard.present import num, record_overlay, scene_view
from orbitscan.io.jsonable import to_jsonable

__all__ = ["RUN_NAME", "ReplayFlight", "find_runs", "load_replay", "run_links"]

RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,120}")
_MODEL_FILES = ("*.ply", "*.obj", "*.glb", "*.gltf", "*.stl")


@dataclass(slots=True)
class ReplayFlight(LiveFlight):
    """A LiveFlight that keeps every analysed frame's overlay instead of the newest view."""

    intrinsics: CameraIntrinsics | None = None
    timeline: list[dict[str, Any]] = field(default_factory=list)
    summary_record: dict[str, Any] | None = None

    def _publish_view(self, rec: dict[str, Any]) -> None:
        t = num(rec.get("t_s"), 3) or 0.0
        entry: dict[str, Any] = {
            "t_s": t,
            "battery_frac": num(rec.get("battery"), 4),
            "wind_m_s": num(rec.get("wind_m_s"), 1),
            "level": rec.get("level"),
        }
        if self.intrinsics is not None:
            entry.update(record_overlay(rec, self.intrinsics, self.y_t0))
        pos = rec.get("true_position")
        if isinstance(pos, list) and len(pos) >= 3:
            xy = [num(pos[0], 3), num(pos[1], 3), num(rec.get("true_heading"), 4) or 0.0]
            self.path.append(xy)  # type: ignore[arg-type]
            entry["height_m"] = num(pos[2], 2)
            entry["path_n"] = len(self.path)
        self.timeline.append(entry)

    def _record(self, rec: dict[str, Any]) -> None:
        if rec.get("kind") == "event" and rec.get("message") == "summary":
            self.summary_record = {k: v for k, v in rec.items() if k not in ("kind", "message")}
        LiveFlight._record(self, rec)


def _video_intrinsics(cfg: FlyConfig, scene: Any) -> CameraIntrinsics | None:
    from orbitscan.io.cameras import find_camera

    try:
        return find_camera(scene.camera).intrinsics.scaled(*cfg.video_size)
    except (KeyError, ValueError):
        return None


def run_links(run_dir: Path) -> dict[str, str | None]:
    """Links (relative to ``/runs/NAME/``) to the run's report and its 3D model, if any."""
    name = run_dir.name
    report = f"/runs/{name}/report.html" if (run_dir / "report.html").is_file() else None
    model = None
    for folder in ("colmap", "model"):
        d = run_dir / folder
        if not d.is_dir():
            continue
        if (d / "report.html").is_file():
            model = f"/runs/{name}/{folder}/report.html"
            break
        found = sorted(p for pattern in _MODEL_FILES for p in d.glob(pattern))
        if found:
            model = f"/runs/{name}/{folder}/{found[0].name}"
            break
    return {"report": report, "model": model}


def find_runs(root: Path) -> list[dict[str, Any]]:
    """The replayable runs under ``root`` (folders holding a flight.jsonl), newest first."""
    if not root.is_dir():
        return []
    runs: list[dict[str, Any]] = []
    for d in root.iterdir():
        log = d / "flight.jsonl"
        if d.is_dir() and RUN_NAME.fullmatch(d.name) and log.is_file():
            images = d / "images"
            runs.append(
                {
                    "name": d.name,
                    "modified": log.stat().st_mtime,
                    "images": len(list(images.glob("*.jpg"))) if images.is_dir() else 0,
                    **run_links(d),
                }
            )
    runs.sort(key=lambda r: float(r["modified"]), reverse=True)
    return runs


def load_replay(run_dir: Path) -> dict[str, Any]:
    """Everything the page needs to replay ``run_dir`` (plain JSON).

    Raises
    ------
    ValueError
        When the folder holds no flight.jsonl.
    """
    from orbitscan.sim.scene import load_scene

    run_dir = Path(run_dir)
    if not (run_dir / "flight.jsonl").is_file():
        raise ValueError(f"{run_dir} holds no flight.jsonl: not a run folder")
    config = run_dir / "config.toml"
    cfg = load_fly_config(config) if config.is_file() else load_fly_config()
    scene = load_scene(cfg.scene)
    flight = ReplayFlight(number=0, cfg=cfg, run_dir=run_dir)
    flight.intrinsics = _video_intrinsics(cfg, scene)
    flight.ingest()
    photo_t = [p["t_s"] or 0.0 for p in flight.photos]
    for entry in flight.timeline:  # the newest photo taken by then (photos follow their frame)
        entry["photo"] = bisect.bisect_right(photo_t, entry["t_s"] + 1e-6) - 1
    for p in flight.photos + flight.rejected:
        p["url"] = f"/runs/{run_dir.name}/images/{p['image']}" if p.get("image") else None
    times = [e["t_s"] for e in flight.timeline] + [c["t_s"] or 0.0 for c in flight.commands]
    times += [e["t_s"] or 0.0 for e in flight.events]
    return {
        "name": run_dir.name,
        "config": {
            "controller": cfg.controller,
            "shots_per_round": cfg.shots_per_round,
            "levels": cfg.levels,
            "scene": scene.name,
            "video_size": list(cfg.video_size),
        },
        "scene": scene_view(scene),
        "t0_s": min(times, default=0.0),
        "t1_s": max(times, default=0.0),
        "timeline": flight.timeline,
        "commands": flight.commands,
        "photos": flight.photos,
        "rejected": flight.rejected,
        "path": flight.path,
        "events": flight.events,
        "summary": to_jsonable(flight.summary_record),
        **run_links(run_dir),
    }
