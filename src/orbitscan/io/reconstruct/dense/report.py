"""What the dense stage made and how good it is: :class:`DenseReport` (``model/report.json``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["DenseReport", "DenseStageError"]


class DenseStageError(RuntimeError):
    """A dense stage that could not go on: which stage, which images, and why."""

    def __init__(self, stage: str, images: str, reason: str) -> None:
        super().__init__(f"dense stage '{stage}' failed ({images}): {reason}")
        self.stage = stage
        self.images = images
        self.reason = reason


@dataclass(frozen=True, kw_only=True, slots=True)
class DenseReport:
    """The dense model of a run; ``bool(report)`` is True when a cleaned mesh was written."""

    quality: str
    backend: str  # how the depth maps were made
    problems: list[str]
    failed_stage: str | None = None
    views: int = 0
    pairs: int = 0
    image_size_px: list[int] = field(default_factory=list)
    voxel_m: float = 0.0
    # Scale and orientation: how the model reached metres with z up, and how sure that is.
    scale_source: str = "none"
    scale_residual_rmse_m: float | None = None  # camera centres vs recorded positions
    scale_std_pct: float | None = None  # 1-sigma scale uncertainty of that fit
    scale_error_pct: float | None = None  # against the truth, when known
    ground_normal: list[float] = field(default_factory=list)
    ground_height_m: float | None = None
    ground_support_points: int = 0
    ring_radius_m: float | None = None
    object_box_m: list[list[float]] = field(default_factory=list)
    depth_pixels: int = 0  # pixels with a depth from every pair of their view
    confirmed_pixels: int = 0  # ... that other views confirmed
    points: int = 0  # points.ply
    faces_marching_cubes: int = 0
    faces_cut_ground_or_outside: int = 0
    faces_cut_floating: int = 0
    faces: int = 0  # mesh.ply / mesh.glb after decimation
    vertices: int = 0
    uncoloured_vertices: int = 0
    glb_bytes: int = 0
    camera_centres_m: list[list[float]] = field(default_factory=list)  # world, for the viewer
    wall_s: float = 0.0
    cpu_s: float = 0.0
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    stage_cpu_s: dict[str, float] = field(default_factory=dict)
    stage_peak_rss_mb: dict[str, float] = field(default_factory=dict)
    truth: dict[str, float] = field(default_factory=dict)  # accuracy/completeness, when known
    outputs: dict[str, str] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.failed_stage is None and self.faces > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
