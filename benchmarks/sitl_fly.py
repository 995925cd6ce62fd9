"""The marker orbit flown over MAVLink against the same orbit flown in-process, side by side.

One run flies the default scene and seed twice with the servo controller:

1. in-process (the simulator paused during the analysis, as ``orbitscan fly`` flies it);
2. over MAVLink: MAVSDK -> UDP -> ``orbitscan``'s SITL in a child process (its own interpreter,
   as an autopilot is its own computer), live video over HTTP MJPEG with capture times, stills
   through the camera protocol v2 (``--stills camera``, the default) or grabbed from the video
   (``--stills video``), the gimbal through the gimbal manager with its attitude read back.

Both flights are judged on the TRUE camera poses of their photos (the in-process summary uses the
simulator's truth; for the SITL flight the child records the true camera pose every tick and each
photo's capture instant, on the autopilot's boot clock, picks it) against the summary's intended
orbit (the distance of the camera at the scene's start pose, ``app/summary.start_camera_xy``,
on both sides), so the ratio compares how well the two flew, not how good the drone's own
position estimate is. The SITL photos' figures on
the drone's telemetry (what ``orbitscan fly --connect``'s summary prints) follow for reference.

The SITL flight runs in real time; the machine's load slows the SITL's simulated clock
(``sitl_fly.sim_realtime_factor``). The MAVLink backend times everything on the vehicle's clock
(its telemetry's time_boot_ms), as on a real drone, so a slow SITL is a slow world, not a
ground station running ahead of it; what load still changes is how much vehicle time the
ground station's own work (decoding, detection, photos) takes. The marker calibration is the in-process run's (from the
simulator's reference photo, what the operator shoots before take-off).

``--seeds`` flies the pair for each seed (the first is the floor's; the default 0 1 2): one
seed's ratio is a draw of where the drifting estimate left the drone at the start and of its
altitude bias over the round, so the medians over the seeds follow the default seed's lines.

Prints ``name: value unit`` lines. Usage::

    python benchmarks/sitl_fly.py [--shots 48] [--stills camera|video] [--fps 15]
        [--still-size 640 480] [--link-timeout 10] [--lead on|off] [--command-delay S]
        [--keep DIR] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import math
import multiprocessing
import os
import socket
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from orbitscan.app.config import load_fly_config
from orbitscan.app.fly import run_flight
from orbitscan.app.summary import start_camera_xy
from orbitscan.core.orbit_metrics import reference_curve, trajectory_metrics
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# --- the SITL in a child process -------------------------------------------------------------
def _sitl_child(conn: Any, params: dict[str, Any], truth_path: str) -> None:
    """Run the SITL until told to stop; record the true camera pose every tick (benchmark
    instrumentation: the endpoint's tick is wrapped in this process only)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import orbitscan.sitl.endpoint as endpoint
    from orbitscan.sitl import Sitl, SitlParams

    t_ms: list[int] = []
    poses: list[np.ndarray] = []
    ticks: list[tuple[float, float]] = []
    tick = endpoint.Px4Endpoint.tick

    def recording_tick(self: Any) -> None:
        tick(self)
        st = self.state
        t_ms.append(round(st.t * 1000))
        poses.append(st.sim.camera_pose())
        ticks.append((time.monotonic(), st.t))

    endpoint.Px4Endpoint.tick = recording_tick  # type: ignore[method-assign]
    setpoints: list[tuple[float, float, float]] = []  # simulated s, forward m/s, yaw rad/s
    handle = endpoint.handle_position_target

    def recording_handle(st: Any, m: Any) -> None:
        handle(st, m)
        if st.setpoint is not None:
            setpoints.append((st.t, float(st.setpoint[0]), float(st.setpoint[3])))

    endpoint.handle_position_target = recording_handle
    with Sitl(params=SitlParams(**params)) as sitl:
        conn.send({"video_url": sitl.video_url})
        conn.recv()  # "stop"
        final = {
            "armed": sitl.armed,
            "in_air": sitl.in_air,
            "received": dict(sitl.received),
            "video_frames": getattr(sitl, "video_frames", 0),
        }
    tk = np.array(ticks)
    np.savez(
        truth_path, t_ms=np.array(t_ms), poses=np.array(poses), ticks=tk,
        setpoints=np.array(setpoints).reshape(-1, 3),
    )  # fmt: skip
    conn.send(final)


class _Timed(MavlinkVehicle):
    """A MavlinkVehicle that times its setpoint calls (for the setpoint figures)."""

    setpoint_calls: list[tuple[float, float]]
    setpoint_clock: list[tuple[float, float, float]]  # vehicle clock s, forward, yaw rate
    photo_calls: list[float]
    frame_states: list[tuple[float, float, float, float, float]]  # boot s, x, y, yaw, height

    async def _frame_from(self, vf: Any) -> Any:
        frame = await super()._frame_from(vf)
        tel = frame.telemetry
        p = tel.position_in_world
        self.frame_states.append(
            (self._capture_boot_s(vf), float(p[0]), float(p[1]), tel.yaw, tel.height_agl_m)
        )
        return frame

    async def capture_photo(self) -> Any:
        t0 = time.monotonic()
        photo = await super().capture_photo()
        self.photo_calls.append(time.monotonic() - t0)
        return photo

    async def set_velocity(self, *args: float) -> None:
        t0 = time.monotonic()
        self.setpoint_clock.append((self._clock_s(), float(args[0]), float(args[3])))
        await super().set_velocity(*args)
        self.setpoint_calls.append((t0, time.monotonic() - t0))


async def _fly_sitl(
    args: argparse.Namespace, out: Path, calibration: Path, seed: int
) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe()
    port = free_udp_port()
    truth_path = str(out / "truth.npz")
    cfg0 = load_fly_config(None, shots=args.shots, out=str(out / "x"), seed=seed)
    sitl_params = {
        "port": port,
        "video_port": 0,
        "video_size": tuple(cfg0.video_size),
        "video_fps": args.fps,
        # stills render off the SITL's loop, but compete for the 2 cores; the figures use
        # true poses, not pixels, so a small still is enough
        "still_size": tuple(args.still_size),
        "seed": cfg0.seed,
    }
    proc = ctx.Process(target=_sitl_child, args=(child, sitl_params, truth_path), daemon=True)
    proc.start()
    try:
        if not parent.poll(600):  # a loaded machine builds the scene slowly
            raise RuntimeError("the SITL did not start within 600 s")
        video_url = parent.recv()["video_url"]
        camera = args.stills == "camera"
        params = MavlinkParams(
            video_url=None if camera else video_url,  # camera: found by VIDEO_STREAM_INFORMATION
            stills_from_video=not camera,
            link_timeout_s=args.link_timeout,
            latency_lead=args.lead == "on",
            command_delay_s=args.command_delay,
            camera=load_scene().camera,  # as `orbitscan fly --connect` (the camera's lens wins)
        )
        veh = await _Timed.connect(f"udpin://127.0.0.1:{port}", params)
        assert isinstance(veh, _Timed)
        veh.setpoint_calls = []
        veh.setpoint_clock = []
        veh.photo_calls = []
        veh.frame_states = []
        cfg = load_fly_config(None, shots=args.shots, out=str(out / "sitl"), seed=seed)
        t0 = time.monotonic()
        try:
            result = await run_flight(cfg, vehicle=veh, scene=load_scene(), calibration=calibration)
        finally:
            await veh.close()
        wall = time.monotonic() - t0
        parent.send("stop")
        final = parent.recv() if parent.poll(60) else {}
    finally:
        proc.join(30)
        if proc.is_alive():
            proc.terminate()
    truth = np.load(truth_path)
    return {
        "summary": dict(result.summary),
        "wall_s": wall,
        "final": final,
        "truth": {k: truth[k] for k in truth.files},
        "photo_boot_s": list(veh.photo_boot_s),
        "frame_ages_s": list(veh.frame_ages_s),
        "setpoint_calls": veh.setpoint_calls,
        "setpoint_clock": veh.setpoint_clock,
        "gimbal_statuses": veh.gimbal_statuses,
        "captures": len(veh.captures),
        "exposure_delays_s": [c["time_boot_ms"] / 1000.0 - c["asked_boot_s"] for c in veh.captures],
        "photo_calls": veh.photo_calls,
        "frame_states": veh.frame_states,
        "video_frames_read": veh.video_frames_read,
        "stale_setpoints": veh.stale_setpoints,
    }


# --- figures ---------------------------------------------------------------------------------
def _truth_at(truth: dict[str, np.ndarray], boot_s: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """True camera (x, y) and heading (rad) at each boot time, interpolated between ticks."""
    t = truth["t_ms"] / 1000.0
    poses = truth["poses"]
    axis = poses[:, :3, :3] @ np.array([0.0, 0.0, 1.0])
    heading = np.unwrap(np.arctan2(axis[:, 1], axis[:, 0]))
    q = np.asarray(boot_s, float)
    xy = np.stack([np.interp(q, t, poses[:, 0, 3]), np.interp(q, t, poses[:, 1, 3])], axis=1)
    return xy, np.interp(q, t, heading)


def _camera_start_xy() -> np.ndarray:
    """Where the summary's intended orbit starts: the camera at the scene's start pose, with
    the default airframe's camera offset (the summary's own function, as over MAVLink)."""
    return start_camera_xy(SimpleNamespace(scene=load_scene(), vehicle=None))  # type: ignore[arg-type]


def _metrics(xy: np.ndarray, heading: np.ndarray) -> dict[str, float]:
    """The summary's trajectory figures (the floor's) of photos at ``xy`` facing ``heading``."""
    return trajectory_metrics(
        _curve(), xy.reshape(-1, 2), heading, _camera_start_xy(), _standoff_m()
    )  # fmt: skip


def _radial_pct(xy: np.ndarray) -> np.ndarray:
    """Each photo's signed radial error (% of the standoff; + outside), as the floor's."""
    curve = _curve()
    d0, _ = curve.signed_distance(_camera_start_xy().reshape(1, 2))
    d, _ = curve.signed_distance(np.asarray(xy, float).reshape(-1, 2))
    return np.asarray(100.0 * (d - d0[0]) / _standoff_m(), float)


def _radial_mean_pct(xy: np.ndarray) -> float:
    """The signed mean radial error of the photos (% of the standoff; + outside): a scale
    error of the estimate (lens, height, gimbal pitch) or a start offset shows here, a loop's
    wobble does not."""
    return float(np.mean(_radial_pct(xy)))


def _poses(run: Path) -> dict[str, np.ndarray]:
    """poses.csv of a run folder as columns of floats (empty cells NaN)."""
    with open(run / "poses.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cols = ("east_m", "north_m", "up_m", "gimbal_pitch_deg", "true_east_m", "true_north_m",
            "true_up_m", "true_pitch_deg")  # fmt: skip
    return {c: np.array([float(r[c]) if r.get(c) else math.nan for r in rows]) for c in cols}


def _curve() -> Any:
    scene = load_scene()
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    return reference_curve(np.asarray(scene.markers_in_world(), float)[:, :2], centre)


def _standoff_m() -> float:
    scene = load_scene()
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    return float(np.linalg.norm(np.asarray(scene.start.position_in_world, float)[:2] - centre))


def _frames_in_truth(
    run: Path, truth: dict[str, np.ndarray] | None
) -> tuple[list[dict[str, Any]], np.ndarray, np.ndarray]:
    """The analysed frames with a distance estimate, the true camera (x, y) and z at each: from
    the frame record (in-process) or the SITL's truth at the frame's capture instant."""
    frames = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "frame"]
    frames = [r for r in frames if r.get("distance_m") is not None and r["phase"] != "start"]
    if truth is None:
        pos = np.array([r["true_position"] for r in frames], float).reshape(-1, 3)
        return frames, pos[:, :2], pos[:, 2]
    q = [float(r["t_s"]) for r in frames]
    xy, _ = _truth_at(truth, q)
    return frames, xy, np.interp(q, truth["t_ms"] / 1000.0, truth["poses"][:, 2, 3])


def _distance_bias(run: Path, truth: dict[str, np.ndarray] | None) -> dict[str, float]:
    """The estimated distance to the marker trajectory minus the true camera's (m) over the
    analysed frames: its median (the estimate's bias, flown as a radial offset) and, over the
    SITL (whose frame records carry the telemetry's position), its correlation with the
    height estimate's error (the telemetry's height minus the true camera's, constant offsets
    aside): the altitude estimate's slow bias scales every distance the markers give."""
    frames, xy, true_z = _frames_in_truth(run, truth)
    if not frames:
        return {"median": math.nan}
    d, _ = _curve().signed_distance(xy)
    bias = np.array([float(r["distance_m"]) for r in frames]) - np.abs(d)
    out = {"median": float(np.nanmedian(bias))}
    if truth is not None and len(frames) > 2:
        height_bias = np.array([float(r["true_position"][2]) for r in frames]) - true_z
        out["height_corr"] = float(np.corrcoef(bias, height_bias)[0, 1])
    return out


def _start_offset_pct(run: Path, truth: dict[str, np.ndarray] | None) -> float:
    """Where the orbit began: the true camera's signed distance to the marker trajectory at the
    first analysed frame minus the intended one (the camera's at the scene's start; % of the
    standoff; + outside). The servo holds the distance it measured there, so this offset is
    flown all round as a radial error."""
    frames, xy, _ = _frames_in_truth(run, truth)
    if not frames:
        return math.nan
    d, _ = _curve().signed_distance(np.stack([xy[0], _camera_start_xy()]))
    return float(100.0 * (d[0] - d[1]) / _standoff_m())


def _photo_errors(out: Path, sitl: dict[str, Any]) -> dict[str, float]:
    """The photos' own height and gimbal pitch (what the estimate is scaled by) against the
    true camera, medians, for both flights; the signed radial means, the start offsets and
    the radial RMS about them; the frames' distance bias."""
    inp = _poses(out / "inprocess")
    figures = {
        "inprocess_radial_mean": _radial_mean_pct(np.c_[inp["true_east_m"], inp["true_north_m"]]),
        "inprocess_photo_up_error_median": float(np.nanmedian(inp["up_m"] - inp["true_up_m"])),
        "inprocess_photo_pitch_error_median": float(
            np.nanmedian(inp["gimbal_pitch_deg"] - inp["true_pitch_deg"])
        ),
    }
    figures["inprocess_frame_distance_bias_median"] = _distance_bias(out / "inprocess", None)[
        "median"
    ]
    bias = _distance_bias(out / "sitl", sitl["truth"])
    figures["sitl_frame_distance_bias_median"] = bias["median"]
    if "height_corr" in bias:
        figures["sitl_frame_distance_bias_height_corr"] = bias["height_corr"]
    figures["inprocess_start_radial_offset"] = _start_offset_pct(out / "inprocess", None)
    figures["sitl_start_radial_offset"] = _start_offset_pct(out / "sitl", sitl["truth"])
    # the loop's own radial error: about the distance it started at, not the intended one
    r_in = _radial_pct(np.c_[inp["true_east_m"], inp["true_north_m"]])
    about_in = float(np.sqrt(np.mean((r_in - figures["inprocess_start_radial_offset"]) ** 2)))
    figures["inprocess_radial_rms_about_start"] = about_in
    t = sitl["truth"]["t_ms"] / 1000.0
    poses = sitl["truth"]["poses"]
    q = np.asarray(sitl["photo_boot_s"], float)
    if len(q) == 0:
        return figures
    xy, _ = _truth_at(sitl["truth"], list(q))
    axis = poses[:, :3, :3] @ np.array([0.0, 0.0, 1.0])
    true_pitch = np.degrees(np.interp(q, t, np.arcsin(np.clip(axis[:, 2], -1.0, 1.0))))
    true_up = np.interp(q, t, poses[:, 2, 3])
    est = _poses(out / "sitl")
    n = min(len(q), len(est["up_m"]))
    about = float(np.sqrt(np.mean((_radial_pct(xy) - figures["sitl_start_radial_offset"]) ** 2)))
    figures.update(
        sitl_radial_rms_about_start=about,
        radial_rms_about_start_ratio=about / about_in,
        sitl_radial_mean=_radial_mean_pct(xy),
        sitl_photo_up_error_median=float(np.nanmedian(est["up_m"][:n] - true_up[:n])),
        sitl_photo_pitch_error_median=float(
            np.nanmedian(est["gimbal_pitch_deg"][:n] - true_pitch[:n])
        ),
    )
    return figures


def _first_photo(photos: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    """The first photo's heading error (deg, absolute) and the heading RMS of the others: the
    first is shot at the start pose, before the loop has turned the camera onto the markers,
    so its error is where the drifting estimate left the drone (its tangential offset turns
    the trajectory's normal), not how the loop flies."""
    xy, heading = photos
    if len(xy) < 2:
        return {}
    return {
        "first_photo_heading_error": _metrics(xy[:1], heading[:1])["heading_error_rms_deg"],
        "heading_rms_after_first_photo": _metrics(xy[1:], heading[1:])["heading_error_rms_deg"],
    }


def _command_delays(sent: list[tuple[float, float, float]], held: np.ndarray) -> np.ndarray:
    """For each setpoint the loop sent (vehicle clock, forward, yaw rate), the time until the
    SITL first held one of the same values (float32 on the wire); unmatched ones left out."""
    out = []
    for t, fwd, yaw_rate in sent:
        same = (np.abs(held[:, 1] - fwd) < 1e-3) & (np.abs(held[:, 2] - yaw_rate) < 1e-4)
        later = np.flatnonzero(same & (held[:, 0] >= t - 0.5))
        if len(later):
            out.append(held[later[0], 0] - t)
    return np.asarray(out, float)


def _line(name: str, value: Any, unit: str = "") -> None:
    if isinstance(value, float):
        value = f"{value:.3f}" if math.isfinite(value) else "nan"
    print(f"sitl_fly.{name}: {value}{' ' + unit if unit else ''}")


def _inprocess_photos(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """The in-process photos' true camera (x, y) and heading (rad), from the flight log."""
    photos = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "photo"]
    xy = np.array([r["position_in_world"][:2] for r in photos], float).reshape(-1, 2)
    return xy, np.array([float(r["heading"]) for r in photos])


def _pair(inproc: dict[str, Any], sitl: dict[str, Any], out: Path) -> dict[str, Any]:
    """The floor's figures of one seed's two flights: the in-process summary's radial and
    heading RMS, the same of the SITL photos' true camera poses, their ratios, the verdict's
    conditions; and the first photo's heading apart (:func:`_first_photo`)."""
    s = sitl["summary"]
    photos = _truth_at(sitl["truth"], sitl["photo_boot_s"])
    m = _metrics(*photos) if len(photos[0]) >= 2 else {}
    r_in, h_in = inproc["radial_error_rms_pct"], inproc["heading_error_rms_deg"]
    r_sitl = m.get("radial_error_rms_pct", math.nan)
    h_sitl = m.get("heading_error_rms_deg", math.nan)
    landed = bool(s.get("landed")) and not sitl["final"].get("armed", True)
    first = {
        f"{side}_{k}": v
        for side, photos_of in (
            ("inprocess", _inprocess_photos(out / "inprocess")),
            ("sitl", photos),
        )
        for k, v in _first_photo(photos_of).items()
    }
    after = "heading_rms_after_first_photo"
    if f"inprocess_{after}" in first and f"sitl_{after}" in first:
        first[f"{after}_ratio"] = first[f"sitl_{after}"] / first[f"inprocess_{after}"]
    return {
        "r_in": r_in, "h_in": h_in, "r_sitl": r_sitl, "h_sitl": h_sitl,
        "radial_rms_ratio": r_sitl / r_in, "heading_rms_ratio": h_sitl / h_in, "landed": landed,
        "ok": r_sitl <= 1.5 * r_in and h_sitl <= 1.5 * h_in and s.get("rounds", 0) >= 1
        and landed,
        **first,
    }  # fmt: skip


def _report(sitl: dict[str, Any], photo: dict[str, float], pair: dict[str, Any]) -> None:
    s = sitl["summary"]
    r_in, h_in, r_sitl, h_sitl = pair["r_in"], pair["h_in"], pair["r_sitl"], pair["h_sitl"]
    landed, ok = pair["landed"], pair["ok"]
    final = sitl["final"]
    ticks = sitl["truth"]["ticks"]
    rtf = math.nan
    if len(ticks) > 2:
        rtf = float((ticks[-1, 1] - ticks[0, 1]) / (ticks[-1, 0] - ticks[0, 0]))
    verdict = "floor met" if ok else "floor NOT met"
    if not rtf >= 0.9:  # the ground station's clock ran ahead of the vehicle's
        verdict += f" (the SITL ran at {rtf:.2f}x real time: a loaded machine, not comparable)"
    _line("verdict", verdict)
    _line("inprocess_images", pair["inprocess_images"])
    _line("sitl_images", s.get("images"))
    _line("sitl_rounds", s.get("rounds"))
    _line("sitl_landed", landed)
    _line("inprocess_radial_rms", float(r_in), "%")
    _line("sitl_radial_rms", float(r_sitl), "%")
    _line("radial_rms_ratio", float(r_sitl / r_in), "x")
    _line("inprocess_heading_rms", float(h_in), "deg")
    _line("sitl_heading_rms", float(h_sitl), "deg")
    _line("heading_rms_ratio", float(h_sitl / h_in), "x")
    for side in ("inprocess", "sitl"):
        for name in ("first_photo_heading_error", "heading_rms_after_first_photo"):
            if f"{side}_{name}" in pair:
                _line(f"{side}_{name}", float(pair[f"{side}_{name}"]), "deg")
    if "heading_rms_after_first_photo_ratio" in pair:
        _line(
            "heading_rms_after_first_photo_ratio", pair["heading_rms_after_first_photo_ratio"], "x"
        )
    for name, value in photo.items():
        unit = "x" if name.endswith("ratio") else "deg" if "pitch" in name else "m"
        unit = "" if name.endswith("corr") else unit
        _line(name, value, "%" if "radial" in name and unit != "x" else unit)
    _line("sitl_radial_rms_on_telemetry", float(s.get("radial_error_rms_pct", math.nan)), "%")
    _line("sitl_heading_rms_on_telemetry", float(s.get("heading_error_rms_deg", math.nan)), "deg")
    _line("inprocess_duration", float(pair["inprocess_duration_s"]), "s")
    _line("sitl_duration", float(s.get("duration_s", math.nan)), "s")
    _line("sitl_wall", float(sitl["wall_s"]), "s")
    if len(ticks) > 2:
        _line("sim_realtime_factor", rtf, "x")
        _line("sitl_tick_gap_p95", float(np.percentile(np.diff(ticks[:, 0]), 95)), "s")
    fs = np.asarray(sitl["frame_states"], float).reshape(-1, 5)
    if len(fs):  # the frames' telemetry against the true camera at their capture instants
        txy, th = _truth_at(sitl["truth"], list(fs[:, 0]))
        dyaw = np.degrees(np.abs(np.remainder(fs[:, 3] - th + np.pi, 2 * np.pi) - np.pi))
        _line("frame_yaw_error_median", float(np.median(dyaw)), "deg")
        _line("frame_position_error_median", float(np.median(np.hypot(*(fs[:, 1:3] - txy).T))), "m")
        t = sitl["truth"]["t_ms"] / 1000.0
        up = np.interp(fs[:, 0], t, sitl["truth"]["poses"][:, 2, 3])
        # the height the estimate is scaled by against the true camera's (leg and camera
        # offsets included: a perfect height_agl_m reads minus their sum)
        _line("frame_height_minus_camera_z_median", float(np.median(fs[:, 4] - up)), "m")
    ages = np.asarray(sitl["frame_ages_s"], float).reshape(-1, 2)
    if len(ages):  # capture -> analysis on the vehicle's clock
        _line("frame_age_at_analysis_median", float(np.median(ages[:, 1])), "s")
        _line("frame_age_at_analysis_p95", float(np.percentile(ages[:, 1], 95)), "s")
    _line("video_frames_read", sitl["video_frames_read"])
    _line("video_fps_read", float(sitl["video_frames_read"] / max(sitl["wall_s"], 1e-9)), "fps")
    calls = np.asarray(sitl["setpoint_calls"], float)
    if len(calls) > 2:
        gaps = np.diff(calls[:, 0])
        _line("setpoint_calls_per_s", float(len(calls) / (calls[-1, 0] - calls[0, 0])), "Hz")
        _line("setpoint_gap_median", float(np.median(gaps)), "s")
        _line("setpoint_gap_p95", float(np.percentile(gaps, 95)), "s")
        _line("setpoint_await_p95", float(np.percentile(calls[:, 1], 95)), "s")
    delays = _command_delays(sitl["setpoint_clock"], sitl["truth"]["setpoints"])
    if len(delays):  # decision (vehicle clock) -> the SITL holding the setpoint (its clock)
        _line("command_delay_median", float(np.median(delays)), "s")
        _line("command_delay_p95", float(np.percentile(delays, 95)), "s")
    received = final.get("received", {})
    _line("sitl_setpoints_received", received.get("SET_POSITION_TARGET_LOCAL_NED", 0))
    _line("stale_setpoints_zeroed", sitl["stale_setpoints"])
    _line("gimbal_statuses_read", sitl["gimbal_statuses"])
    _line("camera_captures", sitl["captures"])
    delays = np.asarray(sitl["exposure_delays_s"], float)
    if len(delays):  # request -> exposure, on the vehicle clock
        _line("capture_exposure_delay_median", float(np.median(delays)), "s")
    calls = np.asarray(sitl["photo_calls"], float)
    if len(calls):  # capture_photo() whole: command, exposure, report, fetch, decode
        _line("capture_photo_median", float(np.median(calls)), "s")
        _line("capture_photo_p95", float(np.percentile(calls, 95)), "s")
    if s.get("error"):
        _line("sitl_error", str(s["error"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shots", type=int, default=48)
    ap.add_argument("--stills", choices=("camera", "video"), default="camera")
    ap.add_argument("--fps", type=float, default=15.0, help="SITL video rate")
    ap.add_argument("--still-size", type=int, nargs=2, default=(640, 480), help="SITL stills (W H)")
    ap.add_argument("--link-timeout", type=float, default=10.0,
                    help="s without telemetry = link lost (the SITL stalls while it renders on "
                    "a busy machine)")  # fmt: skip
    ap.add_argument(
        "--lead", choices=("on", "off"), default="on",
        help="steer on the drone's predicted place when the command acts (MavlinkParams."
        "latency_lead) or on the frame",
    )  # fmt: skip
    ap.add_argument("--command-delay", type=float, default=MavlinkParams().command_delay_s,
                    help="s from the newest telemetry until a setpoint acts (the lead)")  # fmt: skip
    ap.add_argument("--keep", metavar="DIR", help="keep the run folders in DIR (default: none)")
    ap.add_argument(
        "--seeds", type=int, nargs="+", default=(0, 1, 2),
        help="fly the pair for each seed; the first is the floor's, the medians are over all",
    )  # fmt: skip
    args = ap.parse_args()
    pairs = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, seed in enumerate(args.seeds):
            out = Path(args.keep or tmp) / (f"seed{seed}" if len(args.seeds) > 1 else "")
            cfg = load_fly_config(None, shots=args.shots, out=str(out / "inprocess"), seed=seed)
            inproc = dict(asyncio.run(run_flight(cfg)).summary)
            sitl = asyncio.run(_fly_sitl(args, out, out / "inprocess" / "calibration.json", seed))
            pair = _pair(inproc, sitl, out)
            pair.update(inprocess_images=inproc["images"],
                        inprocess_duration_s=inproc["duration_s"])  # fmt: skip
            pairs.append(pair)
            if i == 0:  # the floor's seed: every line
                try:
                    photo = _photo_errors(out, sitl)
                except Exception as exc:  # the diagnostics never cost the run's main figures
                    print(f"sitl_fly.diagnostics_error: {type(exc).__name__}: {exc}")
                    photo = {}
                _report(sitl, photo, pair)
            else:
                _seed_lines(seed, pair)
    if len(pairs) > 1:
        _line("seeds", len(pairs))
        for name in _RATIOS:
            median = float(np.median([p.get(name, math.nan) for p in pairs]))
            _line(f"{name}_median_of_seeds", median, "x")
        _line("seeds_floor_met", sum(bool(p["ok"]) for p in pairs))


_RATIOS = ("radial_rms_ratio", "heading_rms_ratio", "heading_rms_after_first_photo_ratio")


def _seed_lines(seed: int, pair: dict[str, Any]) -> None:
    """A further seed's floor figures, one line each."""
    names = {"r_in": "inprocess_radial_rms", "r_sitl": "sitl_radial_rms",
             "h_in": "inprocess_heading_rms", "h_sitl": "sitl_heading_rms"}  # fmt: skip
    for key, name in names.items():
        _line(f"seed{seed}_{name}", float(pair[key]), "%" if "radial" in name else "deg")
    for name in ("inprocess_first_photo_heading_error", "sitl_first_photo_heading_error", *_RATIOS):
        if name in pair:
            _line(f"seed{seed}_{name}", float(pair[name]), "x" if "ratio" in name else "deg")
    _line(f"seed{seed}_floor", "met" if pair["ok"] else "NOT met")


if __name__ == "__main__":
    main()
