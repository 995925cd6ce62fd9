"""A marker calibration as the plain table a calibration file stores (its ``[marker]`` table),
and back, with every field checked; the file itself is read and written by
:mod:`orbitscan.io.calibration`."""

from __future__ import annotations

from typing import Any

from orbitscan.core.markers.colour import MarkerCalibration, hsv_of_rgb

#: The fields of a calibration table, in the order they are written.
CALIBRATION_FIELDS = (
    "mean_rgb",
    "std_rgb",
    "n_pixels",
    "hue_full",
    "hue_tol",
    "saturation_min",
    "value_min",
    "delta_min",
    "delta_max",
    "ball_radius_px",
    "image_width_px",
    "image_height_px",
    "hue_offset",
    "n_ground_px",
    "ground_leak",
    "ground_margin_deg",
    "best_colour",
    "best_colour_margin_deg",
)
_COLOURS = ("mean_rgb", "std_rgb")  # required, three numbers each


def calibration_to_table(calibration: MarkerCalibration) -> dict[str, Any]:
    """The calibration's fields as numbers and lists (colours rounded to 4 decimals)."""
    table: dict[str, Any] = {}
    for name in CALIBRATION_FIELDS:
        value = getattr(calibration, name)
        table[name] = [round(float(x), 4) for x in value] if isinstance(value, tuple) else value
    return table


def calibration_from_table(table: dict[str, Any], source: str) -> MarkerCalibration:
    """The calibration a table describes; ``ValueError`` naming ``source`` and the bad field.

    A table without ``hue_full`` (an older file) gets the hue of its mean colour; one without the
    ground fields (``hue_offset``, ``n_ground_px``, ...) a hue window centred on it and no ground
    measured.
    """
    unknown = sorted(set(table) - set(CALIBRATION_FIELDS))
    if unknown:
        raise ValueError(
            f"{source}: unknown field(s) {unknown}; accepted: {list(CALIBRATION_FIELDS)}"
        )
    kwargs: dict[str, Any] = {}
    for name in CALIBRATION_FIELDS:
        if name not in table:
            if name in _COLOURS:
                raise ValueError(f"{source}: missing field {name}")
            continue
        value = table[name]
        if name in _COLOURS:
            if not isinstance(value, list) or len(value) != 3:
                raise ValueError(f"{source}: field {name} must be 3 numbers, got {value!r}")
            value = tuple(value)
        kwargs[name] = value
    if "hue_full" not in kwargs:
        kwargs["hue_full"] = (
            hsv_of_rgb(kwargs["mean_rgb"])[0] if _valid_rgb(kwargs["mean_rgb"]) else 0.0
        )
    try:
        return MarkerCalibration(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{source}: {exc}") from None


def _valid_rgb(value: Any) -> bool:
    return isinstance(value, tuple) and all(isinstance(x, int | float) for x in value)
