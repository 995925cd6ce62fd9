"""The figures of a tracking run: in view, centre error, blur, GSD, and the verdict."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitscan.app.track.record import TrackRecord
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.tracking.geometry import centre_error_stats

__all__ = ["FLOORS", "summarise"]

# the floors: in view in every frame, centre error RMS <= 3 % and p95 <= 6 % of the
# image width, blur of the target in the photos <= 1 px (at the camera's full resolution)
FLOORS = {
    "in_view_frac": 1.0,
    "centre_error_rms_pct_width": 3.0,
    "centre_error_p95_pct_width": 6.0,
    "blur_max_px": 1.0,
}


def _nanmax(values: list[float]) -> float:
    a = np.asarray(values, float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else math.nan


def _spread(values: list[float]) -> dict[str, float]:
    """Shortest, median and longest of ``values`` (NaN without any)."""
    a = np.asarray(values, float)
    if not a.size:
        return {"min": math.nan, "median": math.nan, "max": math.nan}
    return {"min": float(a.min()), "median": float(np.median(a)), "max": float(a.max())}


def summarise(
    rec: TrackRecord, k: CameraIntrinsics, *, landed: bool, duration_s: float, outcome: str
) -> dict[str, Any]:
    """The run's summary dict (the JSON keys of ``orbitscan track --json``).

    Centre errors use the simulator's true projected centre when there is one, else the
    detection; frames before the target was first found are not counted."""
    rows = [r for r in rec.rows if r.phase != "acquire"]
    has_truth = any(math.isfinite(r.true_uv[0]) for r in rows)
    if has_truth:
        uv = [r.true_uv for r in rows]
        seen = [r.true_visible for r in rows]
    else:
        uv = [r.det_uv for r in rows]
        seen = [r.detected for r in rows]
    st = centre_error_stats(np.array(uv).reshape(-1, 2), seen, k)
    gsd = [p["target_gsd_mm"] for p in rec.photos if math.isfinite(p["target_gsd_mm"])]
    blur_frames = _nanmax([r.blur_full_px for r in rows])
    blur_photos = _nanmax([p["blur_full_px"] for p in rec.photos])
    s: dict[str, Any] = {
        "frames": st.frames,
        "in_view_frac": st.in_view_frac,
        "centre_error_rms_pct_width": st.rms_pct_width,
        "centre_error_p95_pct_width": st.p95_pct_width,
        "centre_error_max_pct_width": st.max_pct_width,
        "target_gsd_mm": float(np.median(gsd)) if gsd else math.nan,
        "blur_max_px": blur_photos,
        "blur_photos_max_px": blur_photos,
        "blur_video_max_px": blur_frames,
        "shutter_photos_s": _spread([p["shutter_s"] for p in rec.photos]),
        "detected_frac": float(np.mean([r.detected for r in rows])) if rows else math.nan,
        "lost_events": rec.lost_events,
        "photos": len(rec.photos),
        "landed": landed,
        "duration_s": duration_s,
        "outcome": outcome,
        "errors_from": "simulator truth" if has_truth else "detections",
        "route": rec.cfg.route,
        "mode": rec.cfg.follow.mode,
        "height_m": rec.cfg.follow.height_m,
        "speed_m_s": rec.cfg.follow.speed_m_s,
        "video_px": f"{k.width_px}x{k.height_px}",
    }
    s["verdict"] = verdict(s)
    return s


def verdict(s: dict[str, Any]) -> str:
    """One line: the floors met, or which were missed by how much."""
    missed = []
    if not s["in_view_frac"] >= FLOORS["in_view_frac"]:
        missed.append(f"in view {s['in_view_frac']:.1%} < 100 %")
    for key, label in (
        ("centre_error_rms_pct_width", "RMS"),
        ("centre_error_p95_pct_width", "p95"),
    ):
        if not s[key] <= FLOORS[key]:
            missed.append(f"centre error {label} {s[key]:.2f} % > {FLOORS[key]:g} %")
    if math.isfinite(s["blur_max_px"]) and s["blur_max_px"] > FLOORS["blur_max_px"]:
        missed.append(f"blur {s['blur_max_px']:.2f} px > 1 px")
    if s["outcome"] != "done":
        missed.append(s["outcome"])
    return "all floors met" if not missed else "missed: " + "; ".join(missed)
