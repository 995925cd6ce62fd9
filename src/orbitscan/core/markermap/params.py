"""Tuning of the marker map: association gates, the drone's bias process, the curve."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MarkerMapParams"]


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerMapParams:
    """How detections become balls and the frame's pose is corrected against them.

    The drone's bias is the rigid correction (east, north, yaw about the camera) that takes a
    frame's cast, from its own position estimate and compass, onto the map; it wanders slowly
    (GNSS bias ~0.15 m over ~40 s, a compass that drifts), so each frame's correction has the
    previous one as a prior.
    """

    pixel_sigma_px: float = 0.5  # centroid noise of the detector (notes/markers.md)
    point_floor_m: float = 0.01  # a cast ball centre is never trusted closer than this
    gate_m: float = 0.35  # a detection within this of a mapped ball is that ball
    gate_sigmas: float = 4.0  # ... or within this many sigmas of it
    # two mapped balls closer than this are one ball mapped twice (laid balls are apart by
    # more than their diameter: two 7.5 cm balls touching are 15 cm apart)
    merge_m: float = 0.15
    confirm_sightings: int = 3  # a ball is in the map once seen this many times
    stale_frames: int = 12  # a candidate not seen again within this many frames is dropped
    max_range_m: float = 40.0  # casts farther than this are not balls of ours
    bias_step_m: float = 0.03  # one-sigma change of the position correction per frame
    # ... of the yaw correction per frame: a compass drifts slowly (10 deg over a round is
    # 0.025 deg per frame); 0.4 deg let the casts' noise through (irregular14: heading RMS
    # 1.84 deg at 0.4, 1.25 at 0.1; tower, 6 m standoff: 1.40 and 1.15)
    bias_step_yaw: float = math.radians(0.1)
    # the cast scale (the height estimate's drift, see model.py): one-sigma change per frame,
    # and its one-sigma about 1 (the start view's scale); the simulated height bias wanders by
    # 5 cm (1.3 % of a 4 m height) over ~40 s
    scale_step: float = 0.001
    scale_sigma: float = 0.03
    closure_frames: int = 40  # a ball unseen this long and seen again closes the loop
    refine_every: int = 40  # frames between batch least-squares refinements
    refine_window: int = 800  # frames the batch refinement keeps (the latest)
    # a gap between neighbouring mapped balls wider than this many times the two beside it
    # is open (a ball not yet mapped makes about 2)
    open_gap: float = 1.6

    def step_info(self) -> tuple[float, float, float, float]:
        """The information (1/sigma^2) of one frame's step of the bias process, per unknown
        (t_e, t_n, theta, s): the prior of a frame's registration (update.py) and between
        consecutive frames in the batch refinement (refine.py), one model in both."""
        return (
            1 / self.bias_step_m**2,
            1 / self.bias_step_m**2,
            1 / self.bias_step_yaw**2,
            1 / self.scale_step**2,
        )

    def __post_init__(self) -> None:
        for name in (
            "pixel_sigma_px",
            "point_floor_m",
            "gate_m",
            "gate_sigmas",
            "merge_m",
            "max_range_m",
            "bias_step_m",
            "bias_step_yaw",
            "scale_step",
            "scale_sigma",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("confirm_sightings", "stale_frames", "closure_frames", "refine_every"):
            if not getattr(self, name) >= 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.refine_window >= 10:
            raise ValueError(f"refine_window must be >= 10 frames, got {self.refine_window}")
        if not 1 < self.open_gap < 10:
            raise ValueError(f"open_gap must be in (1, 10) median gaps, got {self.open_gap}")
