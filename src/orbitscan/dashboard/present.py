"""What the page is sent, as plain JSON: telemetry, command labels, frame overlays, the scene."""

from __future__ import annotations

import base64
import math
from typing import Any

import numpy as np

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import heading_deg_from_yaw
from orbitscan.core.guidance import YtEstimate, estimate_yt
from orbitscan.core.telemetry import Frame, Telemetry

__all__ = [
    "command_entry",
    "encode_jpeg",
    "encode_jpeg_bytes",
    "format_command",
    "frame_overlay",
    "num",
    "record_overlay",
    "scene_view",
    "shrink_image",
    "target_overlay",
    "telemetry_view",
]


def num(x: Any, nd: int = 3) -> float | None:
    """A finite float rounded for the page, or None."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return round(v, nd) if math.isfinite(v) else None


def _signed(
    rec: dict[str, Any], key: str, unit: str, scale: float = 1.0, nd: int = 2
) -> str | None:
    v = rec.get(key)
    if v is None or abs(float(v)) < 1e-9:
        return None
    return f"{float(v) * scale:+.{nd}f} {unit}"


def _axes(rec: dict[str, Any], axes: tuple[tuple[str, str, str, float, int], ...]) -> list[str]:
    """``label value`` of each non-zero axis (key, label, unit, scale, decimals)."""
    texts = ((label, _signed(rec, key, unit, scale, nd)) for key, label, unit, scale, nd in axes)
    return [f"{label} {text}" for label, text in texts if text is not None]


_DEG_S = 180 / math.pi
_STICK_AXES = (
    ("pitch", "pitch", "m/s", 1.0, 2),
    ("roll", "roll", "m/s", 1.0, 2),
    ("yaw", "yaw", "deg/s", _DEG_S, 1),
    ("throttle", "throttle", "m/s", 1.0, 2),
)
_VELOCITY_AXES = (
    ("forward_m_s", "fwd", "m/s", 1.0, 2),
    ("left_m_s", "left", "m/s", 1.0, 2),
    ("up_m_s", "up", "m/s", 1.0, 2),
    ("yaw_rate_rad_s", "yaw", "deg/s", _DEG_S, 1),
)


def format_command(rec: dict[str, Any]) -> tuple[str, str]:
    """A one-line label and a kind (move, photo, gimbal, land, warn, hover) of a command record.

    >>> format_command({"command": "Stick", "pitch": 0.3, "roll": 0.0, "yaw": 0.0,
    ...                 "throttle": 0.0, "duration_s": 1.5})
    ('STICK pitch +0.30 m/s, 1.50 s', 'move')
    >>> format_command({"command": "Land", "reason": "operator abort"})
    ('LAND: operator abort', 'land')
    """
    name = str(rec.get("command", "?"))
    if name == "Stick":
        parts = _axes(rec, _STICK_AXES)
        body = " ".join(parts) if parts else "neutral"
        return f"STICK {body}, {float(rec.get('duration_s') or 0.0):.2f} s", "move"
    if name == "Velocity":
        parts = _axes(rec, _VELOCITY_AXES)
        return "VEL " + (" ".join(parts) if parts else "zero"), "move"
    if name == "Hover":
        return "HOVER", "hover"
    if name == "Capture":
        return "CAPTURE", "photo"
    if name == "SetGimbal":
        return f"GIMBAL pitch {math.degrees(float(rec.get('pitch') or 0.0)):+.1f} deg", "gimbal"
    if name == "Land":
        reason = rec.get("reason") or ""
        return ("LAND: " + reason) if reason else "LAND", "land"
    if name == "Warn":
        return f"WARN {rec.get('message', '')}", "warn"
    return name.upper(), "other"


def command_entry(rec: dict[str, Any], index: int, photo_number: int) -> dict[str, Any]:
    """The history entry of a ``command`` record; a capture is numbered ``photo_number``."""
    label, kind = format_command(rec)
    if kind == "photo":
        label = f"CAPTURE #{photo_number}"
    skip = {"kind", "t_s", "command"}
    return {
        "i": index,
        "t_s": num(rec.get("t_s"), 2),
        "label": label,
        "kind": kind,
        "command": rec.get("command"),
        "args": {k: v for k, v in rec.items() if k not in skip},
    }


def telemetry_view(t: Telemetry) -> dict[str, Any]:
    """The telemetry panel: position, height, heading, speeds, battery, wind."""
    p = np.asarray(t.position_in_world, float)
    v = np.asarray(t.velocity_in_world, float)
    wind = np.asarray(t.wind_in_world, float)
    return {
        "t_s": num(t.t_s, 2),
        "position_m": [num(x, 2) for x in p[:3]],
        "height_m": num(t.height_agl_m, 2),
        "heading_deg": num(heading_deg_from_yaw(t.yaw), 1),
        "gimbal_pitch_deg": num(math.degrees(t.gimbal_pitch), 1),
        "speed_m_s": num(float(np.linalg.norm(v[:2])), 2),
        "climb_m_s": num(v[2], 2),
        "battery_frac": num(t.battery_frac, 4),
        "wind_m_s": num(float(np.linalg.norm(wind[:2])), 1),
        "in_air": bool(t.in_air),
    }


def frame_overlay(rec: dict[str, Any], frame: Frame, y_t0: float | None) -> dict[str, Any]:
    """What the page draws over ``frame`` from its ``frame`` record: the marker centres, the
    mid-line, the target row ``y_t0``, the near segment, and the mission's figures."""
    size = (int(frame.image.shape[1]), int(frame.image.shape[0]))
    return record_overlay(rec, frame.intrinsics, y_t0, size=size)


def record_overlay(
    rec: dict[str, Any],
    k: CameraIntrinsics,
    y_t0: float | None,
    *,
    size: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """:func:`frame_overlay` from a ``frame`` record and the video intrinsics (replay);
    ``size`` (width, height px) defaults to the intrinsics' image size."""
    width, height = size if size is not None else (k.width_px, k.height_px)
    uv = np.asarray(rec.get("markers_uv") or [], float).reshape(-1, 2)
    pair = estimate_yt(uv, k)
    seg = None
    if isinstance(pair, YtEstimate):
        seg = [list(pair.left_uv), list(pair.right_uv)]
    alpha = rec.get("alpha")
    return {
        "width": int(width),
        "height": int(height),
        "cx": round(k.cx, 2),
        "cy": round(k.cy, 2),
        "markers_uv": uv.round(1).tolist(),
        "rejected": [int(i) for i in rec.get("rejected") or []],
        "segment": seg,
        "y_t": num(rec.get("y_t"), 1),
        "y_t0": num(y_t0, 1),
        "alpha_deg": num(math.degrees(alpha), 2) if alpha is not None else None,
        "heading_error_deg": (
            num(math.degrees(rec["heading_error"]), 2)
            if rec.get("heading_error") is not None
            else None
        ),
        "distance_error_m": num(rec.get("distance_error_m"), 3),
        "phase": rec.get("phase"),
        "decision": rec.get("decision") or "",
        "failure": rec.get("failure"),
        "target": target_overlay(rec) if "detection" in rec else None,
    }


def target_overlay(rec: dict[str, Any]) -> dict[str, Any]:
    """A tracking frame's target for the page (app/track/record.py's ``frame`` record): the
    detected box and centre (px), the point the gimbal law aims at (the filter's prediction over
    the latency, px), the filter's ground position (m, for the top view) and the phase."""
    det = rec.get("detection") or {}
    box = det.get("box")
    est = rec.get("estimate") or {}
    pos = est.get("position_m")
    pred = rec.get("predicted_uv")
    return {
        "box": [num(x, 1) for x in box] if isinstance(box, list) and len(box) == 4 else None,
        "uv": [num(det.get("u"), 1), num(det.get("v"), 1)] if "u" in det else None,
        "predicted_uv": [num(x, 1) for x in pred] if isinstance(pred, list) else None,
        "missed": det.get("reason"),
        "estimate_xy": [num(x, 2) for x in pos[:2]] if isinstance(pos, list) else None,
        "speed_m_s": num(est.get("speed_m_s"), 2),
        "phase": rec.get("phase"),
    }


def scene_view(scene: Any) -> dict[str, Any]:
    """Static top-view context: markers, object, start (simulator truth)."""
    markers = np.asarray(scene.markers_in_world(), float).reshape(-1, 3)
    centre = np.asarray(scene.object_centre_in_world, float)
    start = scene.start
    return {
        "name": scene.name,
        "markers_xy": markers[:, :2].round(3).tolist(),
        "centre_xy": [round(float(centre[0]), 3), round(float(centre[1]), 3)],
        "object_radius_m": num(scene.object.radius_m, 3),
        "start_xy": np.asarray(start.position_in_world, float)[:2].round(3).tolist(),
    }


def encode_jpeg(image: np.ndarray) -> str:
    """An RGB image as a base64 JPEG (quality 82: a live view, not a photo)."""
    return base64.b64encode(encode_jpeg_bytes(image)).decode("ascii")


def shrink_image(image: np.ndarray, width_px: int) -> np.ndarray:
    """``image`` (H x W x 3) shrunk to ``width_px`` wide, aspect kept (area averaging)."""
    import cv2

    h, w = image.shape[:2]
    height = max(1, round(h * width_px / w))
    return np.asarray(cv2.resize(image, (width_px, height), interpolation=cv2.INTER_AREA))


def encode_jpeg_bytes(image: np.ndarray) -> bytes:
    """An RGB image as JPEG bytes (quality 82)."""
    import cv2

    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 82]
    )
    if not ok:
        raise RuntimeError("JPEG encoding of the live frame failed")
    return bytes(buf.tobytes())
