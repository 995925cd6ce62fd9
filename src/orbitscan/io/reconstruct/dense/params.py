"""Settings of the dense stage (:class:`DenseParams`) and the three quality presets."""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = ["QUALITIES", "DenseParams", "dense_params_for"]

QUALITIES = ("draft", "normal", "high")


@dataclass(frozen=True, kw_only=True, slots=True)
class DenseParams:
    """Settings of the dense model: depth maps, their filter, the TSDF, the mesh and its cleaning.

    Lengths are metres in the georeferenced world frame (ENU, z up). A run without recorded
    positions is scaled so that its cameras lie ``reference_distance_m`` from their centroid
    (the report then says the model has no real scale).
    """

    quality: str = "normal"
    max_image_size: int = 1200  # longest side of the undistorted images (px); 0 = as captured
    # Stereo partners of each view: on each side along the ring, the view whose bearing about the
    # object is nearest each of these angles (each pair gives one depth map of the reference
    # view, and the pairs must agree). 15 deg = 2 steps of the 48-image orbit.
    pair_angles_deg: tuple[float, ...] = (15.0,)
    sgbm_block_px: int = 5
    sgbm_uniqueness_pct: int = 10
    depth_margin_frac: float = 0.15  # depth search range: sparse points' range grown by this
    pair_agree_frac: float = 0.004  # two pairs' depths agree within this fraction of the depth
    min_views_agree: int = 2  # other views whose depth maps confirm a pixel's point
    check_angle_deg: float = 25.0  # views checked for that confirmation: this near on the ring
    voxel_m: float = 0.006
    trunc_voxels: float = 4.0  # TSDF truncation distance in voxels
    free_space_trunc: float = 1.0  # free space marked this many truncations in front (see tsdf)
    min_weight: float = 3.0  # TSDF voxels seen by fewer depth maps are left out of the surface
    ground_clearance_m: float = 0.02  # mesh below the ground plane + this is cut away
    crop_radius_frac: float = 0.7  # object region: this fraction of the orbit radius
    keep_component_frac: float = 0.05  # mesh pieces smaller than this share of the largest go
    target_faces: int = 200_000  # decimated size (a browser draws 200k triangles smoothly)
    reference_distance_m: float = 5.0
    num_threads: int = -1

    def __post_init__(self) -> None:
        if self.quality not in QUALITIES:
            raise ValueError(f"quality must be one of {', '.join(QUALITIES)}, got {self.quality!r}")
        if self.max_image_size < 0 or 0 < self.max_image_size < 100:
            raise ValueError(f"max_image_size must be 0 or >= 100 px, got {self.max_image_size}")
        if not self.pair_angles_deg or any(not 1.0 <= a <= 60.0 for a in self.pair_angles_deg):
            raise ValueError(
                f"pair_angles_deg must each be in [1, 60] deg, got {self.pair_angles_deg}"
            )
        if not 1.0 <= self.check_angle_deg <= 90.0:
            raise ValueError(f"check_angle_deg must be in [1, 90] deg, got {self.check_angle_deg}")
        if self.sgbm_block_px < 1 or self.sgbm_block_px % 2 == 0:
            raise ValueError(f"sgbm_block_px must be odd and >= 1, got {self.sgbm_block_px}")
        if not 0 <= self.sgbm_uniqueness_pct <= 100:
            raise ValueError(
                f"sgbm_uniqueness_pct must be in [0, 100], got {self.sgbm_uniqueness_pct}"
            )
        if not 0 < self.depth_margin_frac < 1:
            raise ValueError(f"depth_margin_frac must be in (0, 1), got {self.depth_margin_frac}")
        if not 0 < self.pair_agree_frac < 0.2:
            raise ValueError(f"pair_agree_frac must be in (0, 0.2), got {self.pair_agree_frac}")
        if self.min_views_agree < 0:
            raise ValueError(f"min_views_agree must be >= 0, got {self.min_views_agree}")
        if not 0.0005 <= self.voxel_m <= 0.5:
            raise ValueError(f"voxel_m must be in [0.0005, 0.5] m, got {self.voxel_m}")
        if not 1.0 <= self.trunc_voxels <= 50.0:
            raise ValueError(f"trunc_voxels must be in [1, 50], got {self.trunc_voxels}")
        if not self.free_space_trunc >= 1.0:
            raise ValueError(f"free_space_trunc must be >= 1, got {self.free_space_trunc}")
        if not self.min_weight >= 1.0:
            raise ValueError(f"min_weight must be >= 1, got {self.min_weight}")
        if not 0.0 <= self.ground_clearance_m <= 1.0:
            raise ValueError(
                f"ground_clearance_m must be in [0, 1] m, got {self.ground_clearance_m}"
            )
        if not 0.1 <= self.crop_radius_frac <= 1.0:
            raise ValueError(f"crop_radius_frac must be in [0.1, 1], got {self.crop_radius_frac}")
        if not 0.0 <= self.keep_component_frac <= 1.0:
            raise ValueError(
                f"keep_component_frac must be in [0, 1], got {self.keep_component_frac}"
            )
        if self.target_faces < 100:
            raise ValueError(f"target_faces must be >= 100, got {self.target_faces}")
        if not self.reference_distance_m > 0:
            raise ValueError(f"reference_distance_m must be > 0, got {self.reference_distance_m}")


# Presets. Measured on the default 48-image 1600x1200 sculpture orbit (benchmarks/reconstruct.py,
# mesh against the truth within 1 cm): draft 99.0 % accurate / 92.6 % complete, dense CPU 30 s;
# normal 99.7 % / 93.4 %, dense CPU 79-99 s, peak 1.2 GB (fusion). high: not measured yet.
_PRESETS: dict[str, dict[str, object]] = {
    "draft": dict(max_image_size=800, voxel_m=0.010, target_faces=80_000),
    "normal": {},
    "high": dict(
        max_image_size=0, voxel_m=0.004, target_faces=400_000, pair_angles_deg=(7.5, 15.0)
    ),
}


def dense_params_for(quality: str, **overrides: object) -> DenseParams:
    """The preset ``quality`` (draft, normal, high) with ``overrides`` applied."""
    if quality not in QUALITIES:
        raise ValueError(f"quality must be one of {', '.join(QUALITIES)}, got {quality!r}")
    base = replace(DenseParams(), quality=quality, **_PRESETS[quality])  # type: ignore[arg-type]
    return replace(base, **overrides)  # type: ignore[arg-type]
