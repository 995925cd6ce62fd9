"""The plots of a flight report (``plots/*.png``), drawn from the records of its flight.jsonl:
top view of the flown path against the marker ring; distance and heading error over time
(estimated by the mission, and true when the simulator recorded it); corrections per shot and
time per loop (between consecutive photos)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angles
from orbitscan.core.orbit_metrics import ReferenceCurve, reference_curve
from orbitscan.io.figures import load_pyplot, save_figure
from orbitscan.io.markermap_io import MARKERS_CSV, marker_positions

__all__ = [
    "FlightRecords",
    "MarkerReference",
    "marker_reference",
    "plot_errors",
    "plot_loops",
    "plot_top_view",
]

# Decisions of a frame whose marker estimate the mission used (the rest were gated or had too
# few markers).
_USED_DECISIONS = ("servo", "capture", "attitude", "distance", "baseline")


def num(x: Any) -> float:
    """A logged number as a float; anything else (None for a NaN, text) as NaN."""
    return float(x) if isinstance(x, int | float) else float("nan")


@dataclass(frozen=True, kw_only=True, slots=True)
class FlightRecords:
    """The records of a flight log by kind, in log order."""

    frames: list[dict[str, Any]]
    photos: list[dict[str, Any]]
    commands: list[dict[str, Any]]

    @classmethod
    def of(cls, records: list[dict[str, Any]]) -> FlightRecords:
        return cls(
            frames=[r for r in records if r["kind"] == "frame"],
            photos=[r for r in records if r["kind"] == "photo"],
            commands=[r for r in records if r["kind"] == "command"],
        )

    def true_path(self) -> NDArray[np.float64]:
        """(N, 2) true horizontal positions of the frames the simulator recorded them for."""
        return np.array(
            [r["true_position"][:2] for r in self.frames if r.get("true_position")]
            or np.empty((0, 2))
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerReference:
    """The scene's true markers (N, 3), object centre (3,), the closed curve through the
    markers (None with fewer than three: a closed curve needs three) and the intended distance
    to it (m, NaN when the summary does not say)."""

    markers: NDArray[np.float64]
    centre: NDArray[np.float64]
    curve: ReferenceCurve | None
    intended_distance_m: float


def marker_reference(scene: Any, summary: dict[str, Any]) -> MarkerReference | None:
    """What the flight is measured against; None without a scene."""
    if scene is None:
        return None
    m = np.asarray(scene.markers_in_world(), float)
    c = np.asarray(scene.object_centre_in_world, float)
    return MarkerReference(
        markers=m,
        centre=c,
        curve=reference_curve(m[:, :2], c[:2]) if len(m) >= 3 else None,
        intended_distance_m=num(summary.get("intended_distance_m")),
    )


def plot_top_view(path: Path, recs: FlightRecords, ref: MarkerReference | None) -> None:
    """Flown path, photos, markers, object, marker trajectory and intended orbit, from above."""
    fig, ax = load_pyplot().subplots(figsize=(6, 6))
    flown = recs.true_path()
    if len(flown):
        ax.plot(flown[:, 0], flown[:, 1], "-", color="tab:blue", lw=1, label="flown path")
    shots = np.array([r["position_in_world"][:2] for r in recs.photos] or np.empty((0, 2)))
    if len(shots):
        ax.plot(shots[:, 0], shots[:, 1], "o", ms=3, color="tab:green", label="photos")
    if ref is not None:
        m, c = ref.markers, ref.centre
        ax.plot(m[:, 0], m[:, 1], "o", color="tab:red", ms=7, label="markers")
        ax.plot([c[0]], [c[1]], "k^", label="object")
        if ref.curve is not None:
            curve, d0 = ref.curve, ref.intended_distance_m
            ring = np.vstack([curve.points, curve.points[:1]])
            ax.plot(ring[:, 0], ring[:, 1], ":", color="tab:red", lw=1, label="marker trajectory")
            if math.isfinite(d0):
                orbit = curve.points + d0 * curve.normals_out
                orbit = np.vstack([orbit, orbit[:1]])
                ax.plot(orbit[:, 0], orbit[:, 1], "--", color="gray", lw=1, label="intended orbit")
    mapped = marker_positions(path.parent.parent / MARKERS_CSV)  # M2: the flight's marker map
    if len(mapped):
        ax.plot(mapped[:, 0], mapped[:, 1], "x", color="k", ms=6, label="mapped balls")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("Top view")
    ax.legend(loc="upper right", fontsize=7)
    save_figure(fig, path)


def plot_errors(path: Path, recs: FlightRecords, ref: MarkerReference | None) -> None:
    """Distance and heading error over time: the mission's estimates (used or rejected) and,
    with a scene and the simulator's true positions, the true errors against the intended
    orbit."""
    frames = recs.frames
    t = np.array([r["t_s"] for r in frames], float)
    d_err = np.array([num(r.get("distance_error_m")) for r in frames])
    h_err = np.array([num(r.get("heading_error")) for r in frames])
    fig, (a1, a2) = load_pyplot().subplots(2, 1, figsize=(8, 5), sharex=True)
    used = np.array([str(r.get("decision", "")).startswith(_USED_DECISIONS) for r in frames], bool)
    a1.plot(t[used], d_err[used], ".", ms=2, label="estimated (markers), used")
    a2.plot(t[used], np.degrees(h_err[used]), ".", ms=2, label="estimated (markers), used")
    a1.plot(t[~used], d_err[~used], "x", ms=3, color="0.7", label="rejected (gated / < 3 markers)")
    a2.plot(t[~used], np.degrees(h_err[~used]), "x", ms=3, color="0.7", label="rejected")
    flown = recs.true_path()
    if ref is not None and ref.curve is not None and len(flown):
        curve, d0 = ref.curve, ref.intended_distance_m
        true_frames = [r for r in frames if r.get("true_position")]
        tt = np.array([r["t_s"] for r in true_frames], float)
        dist, k = curve.signed_distance(flown)
        inward = -curve.normals_out[k]
        want = np.arctan2(inward[:, 1], inward[:, 0])
        hd = np.array([num(r.get("true_heading")) for r in true_frames])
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
    save_figure(fig, path)


def plot_loops(path: Path, recs: FlightRecords) -> None:
    """Stick commands counted as corrections (those without a positive roll) between each shot
    and the one before, and the time between consecutive photos."""
    photo_t = np.array([r["t_s"] for r in recs.photos], float)
    corr_t = np.array(
        [
            r["t_s"]
            for r in recs.commands
            if r.get("command") == "Stick" and not num(r.get("roll")) > 0
        ],
        float,
    )
    per_shot = (
        np.array([np.sum((corr_t > a) & (corr_t <= b)) for a, b in itertools.pairwise(photo_t)])
        if len(photo_t) > 1
        else np.empty(0)
    )
    fig, (b1, b2) = load_pyplot().subplots(1, 2, figsize=(9, 3.5))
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
    save_figure(fig, path)
