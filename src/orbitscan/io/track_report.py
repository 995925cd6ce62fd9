"""report.html and plots/*.png of a tracking run, from its flight.jsonl and summary: the verdict,
the summary table, the top view of both tracks, the angle curves over time and the image error."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.tracking.route import DriveRoute, sample_route
from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.figures import load_pyplot, save_figure
from orbitscan.io.flightlog import read_flight_log

__all__ = ["write_track_report"]

_FIGURES = (
    (
        "track_top_view.png",
        "Top view: the car's true track (and the route), the filtered "
        "estimate, the drone's true path, photos",
    ),
    (
        "track_angles.png",
        "Gimbal pitch and camera yaw over time: commanded, reported, and the "
        "closed-form aim at the predicted target; the eq. 6-1 turning angle of the filtered track",
    ),
    (
        "track_error.png",
        "The target's distance from the image centre (% of the image width): "
        "true projected centre and detection, with the 3 % RMS and 6 % p95 floors",
    ),
)


def _num(x: Any) -> float:
    return float(x) if isinstance(x, int | float) else math.nan


def _xy(rows: list[dict[str, Any]], *path: str) -> NDArray[np.float64]:
    out = []
    for r in rows:
        v: Any = r
        for key in path:
            v = v.get(key) if isinstance(v, dict) else None
        out.append(
            [_num(v[0]), _num(v[1])]
            if isinstance(v, list) and len(v) >= 2
            else [math.nan, math.nan]
        )
    return np.array(out).reshape(-1, 2)


def _field(rows: list[dict[str, Any]], *path: str) -> NDArray[np.float64]:
    out = []
    for r in rows:
        v: Any = r
        for key in path:
            v = v.get(key) if isinstance(v, dict) else None
        out.append(_num(v))
    return np.array(out)


def _figure(path: Path, draw: Any, size: tuple[float, float]) -> None:
    plt = load_pyplot()
    fig = plt.figure(figsize=size)
    try:
        draw(fig)
        save_figure(fig, path)
    finally:
        plt.close(fig)


def _plot_top(
    path: Path, frames: list[dict[str, Any]], photos: list[dict[str, Any]], route: DriveRoute | None
) -> None:
    def draw(fig: Any) -> None:
        ax = fig.add_subplot(111)
        if route is not None:
            r = sample_route(route, 0.2)
            ax.plot(r[:, 0], r[:, 1], color="0.8", lw=4, label="route")
        tgt, est = _xy(frames, "truth", "target_m"), _xy(frames, "estimate", "position_m")
        cam = _xy(frames, "truth", "camera_m")
        if not np.isfinite(cam).any():
            cam = _xy(frames, "telemetry", "position_m")
        ax.plot(tgt[:, 0], tgt[:, 1], "m-", lw=1.5, label="car (true)")
        ax.plot(est[:, 0], est[:, 1], "k--", lw=1, label="car (filter)")
        ax.plot(cam[:, 0], cam[:, 1], "b-", lw=1, label="drone (true)")
        t_frames = _field(frames, "t_s")
        for p in photos:
            i = int(np.argmin(np.abs(t_frames - _num(p["t_s"])))) if len(t_frames) else None
            if i is not None:
                ax.plot(*cam[i], "bo", ms=4)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.legend(loc="best", fontsize=8)

    _figure(path, draw, (6.5, 6.0))


def _plot_angles(path: Path, frames: list[dict[str, Any]]) -> None:
    t = _field(frames, "t_s")

    def draw(fig: Any) -> None:
        ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
        deg = np.degrees
        ax1.plot(t, deg(_field(frames, "command", "pitch")), label="commanded")
        ax1.plot(t, deg(_field(frames, "telemetry", "gimbal_pitch")), label="reported")
        ax1.plot(t, deg(_field(frames, "command", "aim_pitch")), ":", label="aim (geometry)")
        ax1.set_ylabel("gimbal pitch (deg)")
        ax1.legend(fontsize=8)
        cam_yaw = _field(frames, "telemetry", "yaw") + _field(frames, "telemetry", "gimbal_yaw")
        ax2.plot(t, deg(np.unwrap(cam_yaw)), label="camera yaw (body + gimbal)")
        ax2.plot(t, deg(_field(frames, "command", "gimbal_yaw")), label="gimbal yaw cmd")
        ax2.set_ylabel("yaw (deg, ENU)")
        ax2.legend(fontsize=8)
        ax3.plot(t, deg(_field(frames, "estimate", "turn_angle")), label="eq. 6-1 angle")
        turning = _field(frames, "estimate", "turning")
        ax3.fill_between(
            t, 0, np.where(turning > 0, 1, 0) * 30, color="orange", alpha=0.3, label="turn segment"
        )
        ax3.set_ylabel("turn angle (deg)")
        ax3.set_xlabel("time (s)")
        ax3.legend(fontsize=8)

    _figure(path, draw, (8.0, 7.5))


def _plot_error(path: Path, frames: list[dict[str, Any]]) -> None:
    t = _field(frames, "t_s")
    w = _field(frames, "image_width_px")
    h = _field(frames, "image_height_px")
    cx, cy = (w - 1) / 2, (h - 1) / 2

    def draw(fig: Any) -> None:
        ax = fig.add_subplot(111)
        for key, label, style in (
            ("truth", "true centre", "m-"),
            ("detection", "detection", "k."),
        ):
            if key == "truth":
                uv = _xy(frames, "truth", "target_uv")
            else:
                uv = np.column_stack(
                    [_field(frames, "detection", "u"), _field(frames, "detection", "v")]
                )
            err = np.hypot(uv[:, 0] - cx, uv[:, 1] - cy) / w * 100
            ax.plot(t, err, style, ms=2, lw=1, label=label)
        ax.axhline(3.0, color="g", ls="--", lw=1, label="RMS floor 3 %")
        ax.axhline(6.0, color="r", ls="--", lw=1, label="p95 floor 6 %")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("distance from centre (% width)")
        ax.legend(fontsize=8)

    _figure(path, draw, (8.0, 3.8))


def write_track_report(
    run_dir: Path, *, summary: dict[str, Any], route: DriveRoute | None = None
) -> Path:
    """Write ``plots/track_*.png`` and ``report.html`` into ``run_dir``; returns the page."""
    run_dir = Path(run_dir)
    records = read_flight_log(run_dir / "flight.jsonl")
    frames = [r for r in records if r.get("kind") == "frame" and r.get("phase") != "acquire"]
    photos = [r for r in records if r.get("kind") == "photo"]
    plots = run_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    _plot_top(plots / _FIGURES[0][0], frames, photos, route)
    _plot_angles(plots / _FIGURES[1][0], frames)
    _plot_error(plots / _FIGURES[2][0], frames)
    out = run_dir / "report.html"
    write_text_atomic(out, _page(run_dir.name, summary))
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _page(title: str, summary: dict[str, Any]) -> str:
    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
        for k, v in summary.items()
        if k != "verdict"
    )
    imgs = "".join(
        f'<figure><img src="plots/{name}" alt="{html.escape(cap)}"><figcaption>'
        f"{html.escape(cap)}</figcaption></figure>"
        for name, cap in _FIGURES
    )
    verdict = html.escape(str(summary.get("verdict", "")))
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>orbitscan tracking report"
        "</title><style>body{font-family:sans-serif;max-width:60em;margin:2em auto}"
        "table{border-collapse:collapse}th,td{padding:2px 10px;border-bottom:1px solid #ddd;"
        "text-align:left}img{max-width:100%}</style></head><body>"
        f"<h1>Tracking report: {html.escape(title)}</h1><p><b>{verdict}</b></p>"
        f"<table>{rows}</table>{imgs}"
        "<p>Centre errors are the target's true projected centre (simulator ground truth) "
        "against the image centre, in % of the image width, over every frame after the "
        "target was first found. Blur is the target's image motion during the exposure "
        "(relative motion of car and camera), scaled to the camera's full still resolution; "
        "each still's exposure is chosen for the car's predicted image speed (shutter "
        "priority; shutter_photos_s, and each photo's EXIF ExposureTime)."
        "</p></body></html>"
    )
