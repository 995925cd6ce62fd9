"""How well a flown orbit kept its distance and heading, against the simulator's truth.

Trajectory metrics (ground truth, simulator only), as reported by ``--json``:

- the *reference curve* is the closed periodic cubic spline through the true marker centres
  (ordered by angle around the object); the *intended orbit* is that curve offset outwards by
  ``D0``, the true horizontal distance from the camera at the start pose to the curve (the
  camera's, not the body's: the photos' positions are the camera's);
- radial error of an image = (true horizontal distance of its camera to the curve, positive
  outside) - ``D0``; ``radial_error_*_pct`` divide by the *standoff*, the horizontal distance
  from the start pose to the object's vertical axis (the scene's orbit radius);
- heading error of an image = true camera heading minus the direction of the curve's inward
  normal at the nearest point; a photo that aims at the object's centre instead (``aim_centre``:
  a top cap, flown on a circle inside the ring and looking at the roof's middle) is judged
  against the direction to the centre, and is left out of the radial figures (its circle is
  not the ring's offset);
- ``radial_error_rms_from_first_*``: the same against the distance of the first photo (the
  start pose as reached on the drone's own, biased, position estimate);
- ``spacing_cv`` = std / mean of the distances between consecutive images of one level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angles

__all__ = ["ReferenceCurve", "reference_curve", "spacing_cv", "trajectory_metrics"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ReferenceCurve:
    """Dense samples of the closed curve through the markers, with outward unit normals."""

    points: NDArray[np.float64]  # (M, 2)
    normals_out: NDArray[np.float64]  # (M, 2)
    centre: NDArray[np.float64]  # (2,)

    def signed_distance(
        self, xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Horizontal distance of points (N, 2) to the curve (> 0 outside) and nearest sample."""
        p = np.asarray(xy, float).reshape(-1, 2)
        d2 = ((p[:, None, :] - self.points[None, :, :]) ** 2).sum(axis=2)
        k = np.argmin(d2, axis=1)
        sign = np.sign(((p - self.points[k]) * self.normals_out[k]).sum(axis=1))
        return np.sqrt(d2[np.arange(len(p)), k]) * np.where(sign == 0, 1.0, sign), k


def reference_curve(
    markers_xy: NDArray[np.float64], centre_xy: NDArray[np.float64], samples: int = 2000
) -> ReferenceCurve:
    """Periodic cubic spline (chord-length parameter) through markers ordered around ``centre``."""
    from scipy.interpolate import CubicSpline

    m = np.asarray(markers_xy, float).reshape(-1, 2)
    c = np.asarray(centre_xy, float).reshape(2)
    order = np.argsort(np.arctan2(m[:, 1] - c[1], m[:, 0] - c[0]))
    m = m[order]
    closed = np.vstack([m, m[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    spline = CubicSpline(s, closed, bc_type="periodic")
    t = np.linspace(0.0, s[-1], samples, endpoint=False)
    pts = spline(t)
    tan = spline(t, 1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    normals = np.c_[tan[:, 1], -tan[:, 0]]  # CCW order: right of the tangent is outside
    outward = ((pts - c) * normals).sum(axis=1) >= 0
    normals[~outward] *= -1
    return ReferenceCurve(points=pts, normals_out=normals, centre=c)


def trajectory_metrics(
    curve: ReferenceCurve,
    photo_xy: NDArray[np.float64],
    photo_heading: NDArray[np.float64],
    start_xy: NDArray[np.float64],
    standoff_m: float,
    aim_centre: NDArray[np.bool_] | None = None,
) -> dict[str, float]:
    """Radial and heading errors of the images against the intended orbit (see module doc);
    ``aim_centre`` (one bool per image, default none) marks the images that aim at the centre."""
    d0, _ = curve.signed_distance(np.asarray(start_xy, float).reshape(1, 2))
    out: dict[str, float] = {"intended_distance_m": float(d0[0]), "standoff_m": float(standoff_m)}
    xy = np.asarray(photo_xy, float).reshape(-1, 2)
    centred = np.zeros(len(xy), bool) if aim_centre is None else np.asarray(aim_centre, bool)
    if centred.shape != (len(xy),):
        raise ValueError(f"aim_centre: {centred.shape} flags for {len(xy)} images; one per image")
    nan = float("nan")
    out.update(
        radial_error_rms_m=nan,
        radial_error_rms_pct=nan,
        radial_error_max_pct=nan,
        heading_error_rms_deg=nan,
        heading_error_max_deg=nan,
    )
    if len(xy) == 0:
        return out
    d, k = curve.signed_distance(xy)
    inward = -curve.normals_out[k]
    inward[centred] = (curve.centre[None, :] - xy)[centred]
    herr = wrap_angles(np.asarray(photo_heading, float) - np.arctan2(inward[:, 1], inward[:, 0]))
    out.update(
        heading_error_rms_deg=math.degrees(float(np.sqrt(np.mean(herr**2)))),
        heading_error_max_deg=math.degrees(float(np.max(np.abs(herr)))),
    )
    radial = (d - d0[0])[~centred]
    if len(radial):
        rms = float(np.sqrt(np.mean(radial**2)))
        out.update(
            radial_error_rms_m=rms,
            radial_error_rms_pct=100.0 * rms / standoff_m,
            radial_error_max_pct=100.0 * float(np.max(np.abs(radial))) / standoff_m,
        )
    return out


def spacing_cv(xy: NDArray[np.float64]) -> float:
    p = np.asarray(xy, float).reshape(-1, 2)
    if len(p) < 3:
        return float("nan")
    gaps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return float(np.std(gaps) / np.mean(gaps)) if np.mean(gaps) > 0 else float("nan")
