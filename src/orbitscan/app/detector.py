"""The flight's marker detector: ground truth, or the colour calibrated from a reference photo."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.camera_height import camera_height_landed_m, camera_height_m
from orbitscan.app.params import RunnerParams
from orbitscan.app.record import FlightRecord
from orbitscan.core.telemetry import Frame

__all__ = ["Detector", "make_detector", "truth_detector"]

log = logging.getLogger(__name__)

Detector = Callable[[Frame], NDArray[np.float64]]


def truth_detector(frame: Frame) -> NDArray[np.float64]:
    """The visible markers' true image positions (px), from a backend that reports them."""
    if frame.truth is None:
        raise ValueError("detector 'truth' needs a backend that reports ground truth")
    uv = np.asarray(frame.truth.markers_uv, float).reshape(-1, 2)
    vis = np.asarray(frame.truth.markers_visible, bool)
    return uv[vis] if len(vis) == len(uv) else uv


async def make_detector(rec: FlightRecord, runner: RunnerParams) -> Detector:
    """``rec.cfg.detector``'s detector; a colour detector is calibrated first (paper §3.2.1).

    The calibration is the file the flight was given, else the vehicle's reference photo of one
    ball; it is saved to the run folder as calibration.json.
    """
    cfg = rec.cfg
    if cfg.detector == "truth":
        return truth_detector
    from orbitscan.core.markers import (
        DetectionParams,
        calibrate_markers,
        detect_markers,
        radius_limits_from_geometry,
    )
    from orbitscan.core.markers.ground import ground_advice
    from orbitscan.io.calibration import save_calibration

    if rec.calibration is not None:
        marker_cal = rec.calibration
    else:
        ref_photo = getattr(rec.vehicle, "reference_photo", None)
        if ref_photo is None:
            raise ValueError(
                "this vehicle cannot take a reference photo: give a marker calibration "
                "file (--calibration) or use detector 'truth'"
            )
        ref = await ref_photo()
        # the operator frames one ball in the middle of the photo and taps it
        h_ref, w_ref = ref.image.shape[:2]
        marker_cal = calibrate_markers(ref.image, point=((w_ref - 1) / 2, (h_ref - 1) / 2))
    save_calibration(marker_cal, rec.run_dir / "calibration.json")
    advice = ground_advice(marker_cal)
    if advice:  # the ball's colour against the reference photo's ground (core/markers/ground.py)
        log.warning("marker colour: %s", advice)
        rec.log.write("event", float("nan"), message="marker colour", advice=advice)
    method: Literal["default", "paper"] = "paper" if cfg.detector == "paper" else "default"

    ball_radius_m = float(rec.scene.marker_radius_m)
    landed_m = camera_height_landed_m(rec.vehicle, cfg.camera_height_landed_m)

    def detector(frame: Frame) -> NDArray[np.float64]:
        # the ball's expected image size per row, from the height and gimbal pitch,
        # rejects red blobs of the wrong size (notes/markers.md: false discs)
        tel_f = frame.telemetry
        try:
            limits = radius_limits_from_geometry(
                frame.intrinsics,
                height_m=camera_height_m(tel_f, landed_m),
                gimbal_pitch=float(tel_f.gimbal_pitch),
                ball_radius_m=ball_radius_m,
                tolerance=runner.detector_size_tolerance,
                height_tolerance_m=runner.detector_height_tolerance_m,
            )
            det_params: DetectionParams | None = DetectionParams(radius_limits=limits)
        except ValueError:  # on the ground or looking up: no geometric bound
            det_params = None
        found = detect_markers(frame.image, marker_cal, method=method, params=det_params)
        return np.array([[m.u, m.v] for m in found], float).reshape(-1, 2)

    return detector
