"""The ``[photo_checks]`` table of a `fly` config file: the thresholds of the in-flight photo
checks (core/photo_checks.py's ``PhotoCheckParams``, the group ``photo`` of ``MissionParams``),
validated like the other tables (app/config.py reads it).

Example::

    [photo_checks]
    min_sharpness_ratio = 0.5   # of the median of the last good photos
    max_reshoots = 1

Every key is a field of ``PhotoCheckParams`` under its own name (fractions, grey levels 0-255,
full-still pixels, counts); docs/mission.md ("Photo checks") says where each default comes from.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from orbitscan.core.photo_checks import PhotoCheckParams

__all__ = ["PhotoChecksModel", "photo_check_fields"]

_DEFAULT = PhotoCheckParams()


class PhotoChecksModel(BaseModel):
    """Photo-check thresholds as written in a file (the ``PhotoCheckParams`` fields)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    min_sharpness_ratio: float = Field(_DEFAULT.min_sharpness_ratio, ge=0, le=1)
    reference_photos: int = Field(_DEFAULT.reference_photos, ge=1, le=100)
    max_blur_px: float = Field(_DEFAULT.max_blur_px, gt=0, le=1000)
    dark_level: int = Field(_DEFAULT.dark_level, ge=0, le=255)
    bright_level: int = Field(_DEFAULT.bright_level, ge=0, le=255)
    max_clipped_dark: float = Field(_DEFAULT.max_clipped_dark, ge=0, le=1)
    max_clipped_bright: float = Field(_DEFAULT.max_clipped_bright, ge=0, le=1)
    min_brightness_ratio: float = Field(_DEFAULT.min_brightness_ratio, gt=0, le=1)
    max_brightness_ratio: float = Field(_DEFAULT.max_brightness_ratio, ge=1, le=100)
    min_markers: int = Field(_DEFAULT.min_markers, ge=0, le=100)
    object_fov_frac: float = Field(_DEFAULT.object_fov_frac, ge=0, le=1)
    min_overlap: float = Field(_DEFAULT.min_overlap, ge=0, le=1)
    max_reshoots: int = Field(_DEFAULT.max_reshoots, ge=0, le=10)
    same_view_sharpness: float = Field(_DEFAULT.same_view_sharpness, ge=0, lt=1)

    @model_validator(mode="after")
    def _consistent(self) -> PhotoChecksModel:
        PhotoCheckParams(**self.model_dump())  # the checks across fields (dark below bright)
        return self


def photo_check_fields(model: PhotoChecksModel) -> dict[str, Any]:
    """The thresholds the file sets, as flat ``MissionParams`` field names (the rest keep the
    tuned defaults).

    >>> photo_check_fields(PhotoChecksModel.model_validate({"max_reshoots": 1}))
    {'max_reshoots': 1}
    """
    return {name: getattr(model, name) for name in sorted(model.model_fields_set)}
