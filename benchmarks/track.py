"""Tracking benchmark: `orbitscan track` over the shipped routes at heights from 20 to 60 m.

Each run flies the simulator (follow mode at 8 m/s unless --mode/--speed say otherwise, video
640x480 at 15 frames/s, stills 1600x1200) and prints, per route and height,
``track.<route>.<height>.<figure>: value unit`` lines: frames, in-view fraction, the centre
error's RMS / p95 / max (% of the image width), the target's blur (px at the camera's full
4000x3000 still resolution, from the true relative motion over the still's exposure, chosen by
shutter priority: 1/500 s or shorter) in the photos and in every video frame as if it were a
still taken then, the photos' shortest and median shutter, the target GSD, photos, lost
events, wall time;
then the worst figures over all runs against the issue's floors (in view 100 %, RMS <= 3 %,
p95 <= 6 %, blur <= 1 px). The photos of the moving car are counted apart (simulator truth:
faster than 2 m/s): the car stands still before its departure and after its stop, and a
photo then is sharp whatever the drone does.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/track.py [--routes block,uturn,mixed]
[--heights 20,30,40,50,60] [--mode follow] [--out /tmp/track-bench]``
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from orbitscan.app.track import TrackConfig, track
from orbitscan.core.tracking.follow import FollowParams

_FIGURES = (
    ("frames", "frames", ""),
    ("in_view_frac", "in_view_frac", ""),
    ("centre_error_rms_pct_width", "centre_error_rms", "%"),
    ("centre_error_p95_pct_width", "centre_error_p95", "%"),
    ("centre_error_max_pct_width", "centre_error_max", "%"),
    ("blur_photos_max_px", "blur_photos_max", "px"),
    ("blur_video_max_px", "blur_video_frames_max", "px"),
    ("target_gsd_mm", "target_gsd", "mm"),
    ("photos", "photos", ""),
    ("lost_events", "lost_events", ""),
    ("outcome", "outcome", ""),
)


def moving_photos(run_dir: Path, min_speed_m_s: float = 2.0) -> tuple[int, float]:
    """The photos taken while the car truly drove (simulator truth of the nearest frames,
    faster than ``min_speed_m_s``) and their largest blur (px at full resolution; NaN if none):
    a photo of the car standing before its departure or after its stop says nothing about
    keeping a moving target sharp."""
    from orbitscan.io.flightlog import read_flight_log

    records = read_flight_log(run_dir / "flight.jsonl")
    frames = [r for r in records if r["kind"] == "frame" and (r.get("truth") or {}).get("target_m")]
    times = [float(r["t_s"]) for r in frames]
    blurs = []
    for photo in (r for r in records if r["kind"] == "photo"):
        i = min(range(len(times)), key=lambda k: abs(times[k] - photo["t_s"]), default=None)
        if i is None or i < 3:
            continue
        a, b = frames[i - 3], frames[i]
        dist = math.dist(a["truth"]["target_m"][:2], b["truth"]["target_m"][:2])
        if dist / max(1e-3, times[i] - times[i - 3]) > min_speed_m_s:
            blurs.append(float(photo["blur_full_px"]))
    return len(blurs), max(blurs, default=math.nan)


def _line(name: str, value: object, unit: str) -> None:
    if isinstance(value, float):
        value = f"{value:.4g}"
    print(f"{name}: {value} {unit}".rstrip(), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", default="block,uturn,mixed")
    ap.add_argument("--heights", default="20,30,40,50,60")
    ap.add_argument("--mode", default="follow")
    ap.add_argument("--speed", type=float, default=8.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="track-bench-"))
    worst = {"in_view_frac": 1.0, "rms": 0.0, "p95": 0.0, "blur_photos": 0.0, "blur_video": 0.0,
             "blur_moving": 0.0, "moving_photos_min": math.inf}  # fmt: skip
    for route in args.routes.split(","):
        for h in (float(x) for x in args.heights.split(",")):
            cfg = TrackConfig(
                route=route,
                out=str(out / f"{route}-{h:g}"),
                follow=FollowParams(mode=args.mode, height_m=h, speed_m_s=args.speed),
            )
            t0 = time.monotonic()
            s = track(cfg).summary
            key = f"track.{route}.{h:g}"
            for field, name, unit in _FIGURES:
                _line(f"{key}.{name}", s.get(field), unit)
            shutter = s.get("shutter_photos_s") or {}
            _line(f"{key}.shutter_photos_min", shutter.get("min", math.nan), "s")
            _line(f"{key}.shutter_photos_median", shutter.get("median", math.nan), "s")
            n_moving, blur_moving = moving_photos(Path(cfg.out))
            _line(f"{key}.photos_of_the_moving_car", n_moving, "")
            _line(f"{key}.blur_photos_of_the_moving_car_max", blur_moving, "px")
            _line(f"{key}.wall", time.monotonic() - t0, "s")
            if math.isfinite(blur_moving):
                worst["blur_moving"] = max(worst["blur_moving"], blur_moving)
            worst["moving_photos_min"] = min(worst["moving_photos_min"], n_moving)
            worst["in_view_frac"] = min(worst["in_view_frac"], s["in_view_frac"])
            worst["rms"] = max(worst["rms"], s["centre_error_rms_pct_width"])
            worst["p95"] = max(worst["p95"], s["centre_error_p95_pct_width"])
            for k, f in (
                ("blur_photos", "blur_photos_max_px"),
                ("blur_video", "blur_video_max_px"),
            ):
                if math.isfinite(s[f]):
                    worst[k] = max(worst[k], s[f])
    _line("track.worst.in_view_frac", worst["in_view_frac"], "(floor 1.0)")
    _line("track.worst.centre_error_rms", worst["rms"], "% (floor 3)")
    _line("track.worst.centre_error_p95", worst["p95"], "% (floor 6)")
    _line("track.worst.blur_photos_max", worst["blur_photos"], "px (floor 1)")
    _line("track.worst.blur_photos_of_the_moving_car_max", worst["blur_moving"], "px (floor 1)")
    _line("track.fewest_photos_of_the_moving_car", worst["moving_photos_min"], "")
    _line("track.worst.blur_video_frames_max", worst["blur_video"], "px (video frames as stills)")


if __name__ == "__main__":
    main()
