"""report.html and plots/*.png of a flight, from its flight.jsonl and summary.

Plots: top view of the flown path against the marker ring; distance and heading error over time
(estimated by the mission, and true when the simulator recorded it); corrections per shot; time
per loop (between consecutive photos).
"""

from __future__ import annotations

import html
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.core.frames import wrap_angles
from orbitscan.core.orbit_metrics import reference_curve
from orbitscan.io.flightlog import read_flight_log

__all__ = ["write_report"]


def _num(x: Any) -> float:
    return float(x) if isinstance(x, int | float) else float("nan")


def write_report(
    run_dir: Path, *, scene: Any = None, summary: dict[str, Any] | None = None
) -> Path:
    """Write ``plots/*.png`` and ``report.html`` into ``run_dir``; returns the HTML path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    records = read_flight_log(run_dir / "flight.jsonl")
    if summary is None:
        summaries = [r for r in records if r.get("message") == "summary"]
        summary = summaries[-1] if summaries else {}
    plots = run_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    frames = [r for r in records if r["kind"] == "frame"]
    photos = [r for r in records if r["kind"] == "photo"]
    commands = [r for r in records if r["kind"] == "command"]
    written: list[tuple[str, str]] = []

    # top view
    fig, ax = plt.subplots(figsize=(6, 6))
    path = np.array(
        [r["true_position"][:2] for r in frames if r.get("true_position")] or np.empty((0, 2))
    )
    if len(path):
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1, label="flown path")
    shots = np.array([r["position_in_world"][:2] for r in photos] or np.empty((0, 2)))
    if len(shots):
        ax.plot(shots[:, 0], shots[:, 1], "o", ms=3, color="tab:green", label="photos")
    if scene is not None:
        m = np.asarray(scene.markers_in_world(), float)
        ax.plot(m[:, 0], m[:, 1], "o", color="tab:red", ms=7, label="markers")
        c = np.asarray(scene.object_centre_in_world, float)
        ax.plot([c[0]], [c[1]], "k^", label="object")
        if len(m) >= 3:  # a closed curve needs three markers
            curve = reference_curve(m[:, :2], c[:2])
            d0 = _num(summary.get("intended_distance_m"))
            ring = np.vstack([curve.points, curve.points[:1]])
            ax.plot(ring[:, 0], ring[:, 1], ":", color="tab:red", lw=1, label="marker trajectory")
            if math.isfinite(d0):
                orbit = curve.points + d0 * curve.normals_out
                orbit = np.vstack([orbit, orbit[:1]])
                ax.plot(orbit[:, 0], orbit[:, 1], "--", color="gray", lw=1, label="intended orbit")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("Top view")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(plots / "top_view.png", dpi=110)
    plt.close(fig)
    written.append(("top_view.png", "Top view: flown path, photos, marker ring, intended orbit"))

    # errors over time
    t = np.array([r["t_s"] for r in frames], float)
    d_err = np.array([_num(r.get("distance_error_m")) for r in frames])
    h_err = np.array([_num(r.get("heading_error")) for r in frames])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    used = np.array(
        [
            str(r.get("decision", "")).startswith(
                ("servo", "capture", "attitude", "distance", "baseline")
            )
            for r in frames
        ],
        bool,
    )
    a1.plot(t[used], d_err[used], ".", ms=2, label="estimated (markers), used")
    a2.plot(t[used], np.degrees(h_err[used]), ".", ms=2, label="estimated (markers), used")
    a1.plot(t[~used], d_err[~used], "x", ms=3, color="0.7", label="rejected (gated / < 3 markers)")
    a2.plot(t[~used], np.degrees(h_err[~used]), "x", ms=3, color="0.7", label="rejected")
    if scene is not None and len(path):
        m = np.asarray(scene.markers_in_world(), float)
        c = np.asarray(scene.object_centre_in_world, float)
        if len(m) >= 3:  # a closed curve needs three markers
            curve = reference_curve(m[:, :2], c[:2])
            d0 = _num(summary.get("intended_distance_m"))
            tt = np.array([r["t_s"] for r in frames if r.get("true_position")], float)
            dist, k = curve.signed_distance(path)
            inward = -curve.normals_out[k]
            want = np.arctan2(inward[:, 1], inward[:, 0])
            hd = np.array([_num(r.get("true_heading")) for r in frames if r.get("true_position")])
            # as the estimate: the counter-clockwise rotation that would face the normal
            herr = wrap_angles(want - hd)
            a1.plot(tt, dist - d0, "-", lw=1, color="tab:orange", label="true")
            a2.plot(tt, np.degrees(herr), "-", lw=1, color="tab:orange", label="true")
    a1.set_ylabel("distance error (m)")
    a2.set_ylabel("heading error (deg)")
    a2.set_xlabel("time (s, vehicle clock)")
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(plots / "errors.png", dpi=110)
    plt.close(fig)
    written.append(
        (
            "errors.png",
            "Distance and heading error over time. The estimate is the distance to the local "
            "circle through the nearest balls, the truth the distance to the spline through all "
            "of them: between two balls (about 2 m apart on the default ring) the two curves "
            "differ by a few centimetres, and the telemetry height's bias (a few centimetres, "
            "wandering) scales every ground distance by bias / height",
        )
    )

    # corrections per shot and time per loop
    photo_t = np.array([r["t_s"] for r in photos], float)
    corr_t = np.array(
        [r["t_s"] for r in commands if r.get("command") == "Stick" and not _num(r.get("roll")) > 0],
        float,
    )
    per_shot = (
        np.array([np.sum((corr_t > a) & (corr_t <= b)) for a, b in itertools.pairwise(photo_t)])
        if len(photo_t) > 1
        else np.empty(0)
    )
    fig, (b1, b2) = plt.subplots(1, 2, figsize=(9, 3.5))
    b1.bar(np.arange(2, len(per_shot) + 2), per_shot, color="tab:purple")
    b1.set_xlabel("shot")
    b1.set_ylabel("stick corrections before it")
    b1.set_title("Corrections per shot")
    loop = np.diff(photo_t)
    b2.plot(np.arange(2, len(loop) + 2), loop, "o-", ms=3)
    b2.set_xlabel("shot")
    b2.set_ylabel("s since previous photo")
    b2.set_title("Time per loop")
    b2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(plots / "loops.png", dpi=110)
    plt.close(fig)
    written.append(("loops.png", "Corrections per shot and time per loop"))

    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
        for k, v in summary.items()
    )
    imgs = "".join(
        f'<figure><img src="plots/{name}" alt="{html.escape(cap)}"><figcaption>{html.escape(cap)}'
        "</figcaption></figure>"
        for name, cap in written
    )
    page = (
        "<!doctype html><html><head><meta charset='utf-8'><title>orbitscan flight report</title>"
        "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}"
        "table{border-collapse:collapse}th,td{padding:2px 10px;border-bottom:1px solid #ddd;"
        "text-align:left}img{max-width:100%}</style></head><body>"
        f"<h1>Flight report: {html.escape(run_dir.name)}</h1>"
        f"<table>{rows}</table>{imgs}"
        "<p>Errors are measured from the simulator's ground truth against the intended orbit "
        "(the closed spline through the true markers offset by the start distance); see "
        "orbitscan.core.orbit_metrics for the exact definitions.</p></body></html>"
    )
    out = run_dir / "report.html"
    out.write_text(page, encoding="utf-8")
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)
