"""What a reconstruction gave and how good it is: :class:`ReconstructionReport` (report.json)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["ReconstructionReport"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ReconstructionReport:
    """What a reconstruction gave and how good it is; ``bool(report)`` is True when every image
    registered in a single model and, when the dense model was asked for, it was made."""

    images_total: int
    images_registered: int
    models: int
    model_sizes: list[int]
    unregistered: list[str]
    reprojection_error_px: float
    points: int
    mean_track_length: float
    wall_s: float
    stage_wall_s: dict[str, float]
    matcher: str
    pairs: int
    focal_prior_px: float
    focal_px: float
    problems: list[str]
    suggestions: list[str]
    cloud_frame: str = "colmap"
    camera_model: str = ""
    sift_upright: bool = False
    # Points: what the final model keeps (see ReconstructParams.max_point_error_px); every
    # figure (points, track length, reprojection, accuracy, completeness, cloud.ply) counts these.
    points_mapped: int = 0  # points the incremental mapper left in the model, before filtering
    model_images: list[list[str]] = field(default_factory=list)  # per model, ranges of names
    max_point_error_px: float = float("inf")
    min_track_length: int = 2
    min_tri_angle_deg: float = 0.0
    cpu_s: float = 0.0  # process CPU time, all threads: comparable on a shared machine
    stage_cpu_s: dict[str, float] = field(default_factory=dict)
    stage_peak_rss_mb: dict[str, float] = field(default_factory=dict)  # sampled, per stage
    camera_rmse_m: float | None = None
    camera_rmse_pct_radius: float | None = None
    orbit_radius_m: float | None = None
    alignment_scale: float | None = None
    accuracy_frac_within_1cm: float | None = None
    completeness_frac: float | None = None
    object_points: int | None = None
    median_point_error_m: float | None = None
    # The accuracy measure on all points the mapper made (before the point filter), for scale.
    accuracy_frac_within_1cm_mapped: float | None = None
    object_points_mapped: int | None = None
    tolerance_m: float = 0.01
    outputs: dict[str, str] = field(default_factory=dict)
    dense: dict[str, Any] | None = None  # the dense model's report (DenseReport.to_dict())

    def __bool__(self) -> bool:
        sparse_ok = self.models == 1 and self.images_registered == self.images_total
        dense_ok = self.dense is None or (
            self.dense.get("failed_stage") is None and self.dense.get("faces", 0) > 0
        )
        return sparse_ok and dense_ok

    @property
    def sparse_complete(self) -> bool:
        """Every image registered in one model (whatever the dense stage did)."""
        return self.models == 1 and self.images_registered == self.images_total

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
