"""The end of a flight: its summary (the last flight.jsonl record), the truth mesh, the report."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.record import FlightRecord
from orbitscan.core.frames import rot_z
from orbitscan.core.orbit_metrics import reference_curve, spacing_cv, trajectory_metrics
from orbitscan.io.markermap_io import save_mission_map
from orbitscan.io.ply import write_ply
from orbitscan.sim.drone.params import QuadrotorParams

__all__ = ["finish_flight", "finish_outputs", "summarise"]

log = logging.getLogger(__name__)


async def finish_flight(rec: FlightRecord) -> dict[str, Any]:
    """Close what the flight wrote and return its summary, whether it flew to the end or not.

    Every step is tried whatever the one before did, and none raises while the flight's own
    error is on its way (a full disk that stopped the flight must not be hidden by the same
    full disk failing the clean-up): a step that fails is logged in one clear line and named
    in the summary's ``not_written``. After a flight that went well, the first failure is
    raised once everything else is done.
    """
    failures: list[tuple[str, Exception]] = []

    def attempt(what: str, action: Callable[[], object]) -> None:
        try:
            action()
        except Exception as exc:
            failures.append((what, exc))

    attempt("the dataset's last files", rec.writer.close)
    summary = summarise(rec, time.monotonic() - rec.wall0)
    battery_last = rec.battery_last
    summary["battery_last_frame"] = battery_last if math.isfinite(battery_last) else None
    summary.update(_job_figures(rec))
    status = "error" if rec.error is not None else ("landed" if rec.landed else "stopped")
    attempt("mission.json", lambda: rec.save_state(status))
    if failures:  # what the summary record itself can still say
        summary["not_written"] = [f"{what}: {err}" for what, err in failures]
    attempt(
        "the summary in flight.jsonl",
        lambda: rec.log.write("event", rec.t_end, message="summary", **summary),
    )
    attempt("flight.jsonl", rec.log.close)
    marker_map = getattr(rec.state, "marker_map", None)  # M2: the mission's marker map
    attempt("markers.csv", lambda: save_mission_map(marker_map, rec.run_dir))
    if rec.own_vehicle:
        try:
            await rec.vehicle.close()
        except Exception as exc:
            failures.append(("the vehicle's close", exc))
    if not failures:
        finish_outputs(rec.run_dir, rec.scene, summary, report=rec.cfg.report)
    else:
        # the disk refused part of the end: the report would fail the same way or be wrong
        summary["not_written"] = [f"{what}: {err}" for what, err in failures]
        for what, err in failures:
            log.error(
                "%s not written (%s); the photos and poses.csv before it are valid, "
                "report.html is not written",
                what,
                err,
            )
        if rec.error is None:
            raise failures[0][1]
    return summary


def _job_figures(rec: FlightRecord) -> dict[str, Any]:
    """What the summary says about the whole job: the battery plan made before take-off, the
    sortie and the photos of earlier ones, the faults the simulator injected."""
    out: dict[str, Any] = {}
    plan = rec.battery_plan
    if plan is not None:
        out["battery_plan"] = {
            "batteries": plan.batteries,
            "photos": plan.photos,
            "time_s": round(plan.time_s, 1),
            "energy_wh": round(plan.energy_wh, 2),
            "sorties": [
                {
                    "sortie": s.number,
                    "photos": [s.first_photo, s.last_photo],
                    "level": s.level,
                    "ends_at_deg": round(s.ends_at_deg, 1),
                    "battery_left": round(s.battery_left, 3),
                }
                for s in plan.sorties
            ],
            "text": plan.describe(),
        }
    if rec.sortie > 1:
        out["sortie"] = rec.sortie
        out["images_total"] = rec.images_before + len(rec.photos_t)
        out["round_closed"] = rec.mission_state("landed")["round_closed"]
    injected = getattr(rec.vehicle, "injected", None)
    if rec.cfg.faults:
        out["faults"] = [f.spec for f in rec.cfg.faults]
        out["faults_injected"] = list(injected or [])
    return out


def start_camera_xy(rec: FlightRecord) -> np.ndarray:
    """Where the camera is (m, ENU, horizontal) when the drone holds the scene's start pose.

    The mission holds the distance its camera measures, and a photo's position is its camera's,
    so the intended orbit starts at the camera too: judged from the body's start, a flight that
    holds its distance perfectly would read the camera's forward offset (6 cm, -1.33 % on the
    default scene) as an error. The offset is the flying airframe's (the default one's when
    the vehicle does not say, as over MAVLink), turned by the start yaw, the body level.
    """
    start = rec.scene.start
    params = getattr(getattr(rec.vehicle, "quad", None), "p", None)
    offset = getattr(params, "camera_offset_in_body", QuadrotorParams().camera_offset_in_body)
    body = np.asarray(start.position_in_world, float)[:2]
    return body + rot_z(start.yaw)[:2, :2] @ np.asarray(offset, float)[:2]


def summarise(rec: FlightRecord, wall_s: float) -> dict[str, Any]:
    """The flight's figures: photos, rounds, times, and the photos' true camera path against
    the markers' trajectory; ``wall_s`` the wall-clock seconds the flight took."""
    cfg, scene, state, params = rec.cfg, rec.scene, rec.state, rec.params
    xy = np.array(rec.photos_xy).reshape(-1, 2)
    heading = np.array(rec.photos_heading)
    t = np.array(rec.photos_t)
    level = np.array(rec.photos_level)
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    markers = np.asarray(scene.markers_in_world(), float)
    out: dict[str, Any] = {
        "images": len(t),
        "rounds": state.rounds_done,
        "levels": state.level,
        "duration_s": float(rec.t_end - rec.t_takeoff),
        "capture_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "corrections": state.corrections,
        # balls that crossed the counting line (net, from the markers alone) and the rounds they
        # make with the scene's ball count: a check of the compass's round count
        "marker_crossings": state.marker_crossings,
        "rounds_from_markers": state.marker_crossings / len(markers) if len(markers) else None,
        "controller": cfg.controller,
        "shots_per_round": cfg.shots_per_round,
    }
    # the scene's orbit radius divides the errors; the camera's start is the intended distance
    standoff = float(np.linalg.norm(np.asarray(scene.start.position_in_world, float)[:2] - centre))
    if len(markers) >= 3:
        curve = reference_curve(markers[:, :2], centre)
        # the top cap's photos aim at the roof's middle from a circle inside the ring
        aim_centre = (
            level > params.levels if params is not None and params.framing.top_cap else None
        )
        out.update(
            trajectory_metrics(curve, xy, heading, start_camera_xy(rec), standoff, aim_centre)
        )
        ring = xy if aim_centre is None else xy[~aim_centre]
        if len(ring) >= 2:
            # the same radial error against the distance at the first photo: the drone reaches
            # the start pose only as well as its own position estimate (GNSS bias), and the
            # mission holds the distance it measured there
            d, _ = curve.signed_distance(ring)
            rms = float(np.sqrt(np.mean((d - d[0]) ** 2)))
            out["radial_error_rms_from_first_m"] = rms
            out["radial_error_rms_from_first_pct"] = 100.0 * rms / standoff
    cvs = [spacing_cv(xy[level == lv]) for lv in np.unique(level)] if len(level) else []
    cvs = [c for c in cvs if math.isfinite(c)]
    out["spacing_cv"] = float(np.mean(cvs)) if cvs else float("nan")
    interval = params.camera.min_photo_interval_s if params is not None else float("nan")
    out["camera_floor_s"] = max(0, len(t) - 1) * interval
    out["seconds_per_image"] = out["capture_s"] / (len(t) - 1) if len(t) > 1 else float("nan")
    out["markers_lost_events"] = state.lost_events
    out["land_reason"] = state.land_reason or (rec.error or "")
    out["landed"] = bool(rec.landed)
    out["wall_s"] = round(wall_s, 1)
    out["run_dir"] = str(rec.run_dir)
    return out


def finish_outputs(
    run_dir: Path, scene: Any, summary: dict[str, Any], *, report: bool = True
) -> None:
    """Truth mesh for reconstruction checks, and the report (``report=False``: none, as in a
    campaign, whose own report replaces it); failures here are logged only."""
    try:
        from orbitscan.sim.object_mesh import object_mesh_in_world

        v, f = object_mesh_in_world(scene)
        write_ply(run_dir / "truth" / "object.ply", v, faces=f, precision="<f8")
    except Exception as exc:
        log.warning("truth mesh not written: %s", exc)
    if not report:
        return
    try:
        from orbitscan.io.report import write_report

        write_report(run_dir, scene=scene, summary=summary)
    except Exception as exc:
        log.warning("report not written: %s", exc)
