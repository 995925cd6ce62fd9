"""What the page may set before a flight, validated like CLI input (names from fixed sets,
numbers finite and in range, unknown keys refused by name)."""

from __future__ import annotations

import json
import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

__all__ = ["MAVLINK_URL", "FlightSettings", "SettingsError", "parse_settings", "shipped_scenes"]

MAVLINK_URL = re.compile(r"(udpin|udpout|udp|tcpin|tcpout|tcp)://[A-Za-z0-9.\-\[\]:]{1,80}:\d{1,5}")
_VIDEO_URL = re.compile(r"(rtsp|rtp|udp|http|https|tcp)://[\x21-\x7e]{1,200}")


class SettingsError(ValueError):
    """Page input refused (HTTP 422), with the field and what is accepted."""


def shipped_scenes() -> tuple[str, ...]:
    """The names of the shipped scenes (data/scenes/*.toml), the only ones the page may pick."""
    from importlib.resources import files

    root = files("orbitscan.data").joinpath("scenes")
    return tuple(
        sorted(p.name.removesuffix(".toml") for p in root.iterdir() if p.name.endswith(".toml"))
    )


class FlightSettings(BaseModel):
    """One request of ``POST /api/settings``; absent keys keep their value."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    scene: str | None = None
    vehicle: str | None = None  # "simulator" or a MAVLink URL (udpin://0.0.0.0:14540)
    video: str | None = None  # the MAVLink drone's video URL
    controller: Literal["paper", "servo"] | None = None
    detector: Literal["default", "paper", "truth"] | None = None
    shots: int | None = Field(None, ge=4, le=2000)
    side_overlap: float | None = Field(None, ge=0.0, lt=1.0)
    levels: int | None = Field(None, ge=1, le=10)
    force: list[str] | None = Field(None, max_length=16)  # pre-flight checks accepted failed

    @field_validator("force")
    @classmethod
    def _force(cls, v: list[str] | None) -> list[str] | None:
        from orbitscan.app.vehicle_checks import CHECK_NAMES

        bad = [n for n in v or [] if n not in CHECK_NAMES]
        if bad:
            raise ValueError(
                f"{', '.join(bad)[:80]} is not a pre-flight check; accepted: {', '.join(CHECK_NAMES)}"
            )
        return v

    @field_validator("scene")
    @classmethod
    def _scene(cls, v: str | None) -> str | None:
        if v is not None and v not in shipped_scenes():
            raise ValueError(f"scene must be one of {', '.join(shipped_scenes())}")
        return v

    @field_validator("vehicle")
    @classmethod
    def _vehicle(cls, v: str | None) -> str | None:
        if v is not None and v != "simulator" and not MAVLINK_URL.fullmatch(v):
            raise ValueError(
                "vehicle must be 'simulator' or a MAVLink URL like udpin://0.0.0.0:14540"
            )
        return v

    @field_validator("video")
    @classmethod
    def _video(cls, v: str | None) -> str | None:
        if v is not None and v != "" and not _VIDEO_URL.fullmatch(v):
            raise ValueError("video must be an rtsp/udp/http(s)/tcp URL")
        return v


def parse_settings(body: Any) -> dict[str, Any]:
    """The given settings of a request body (a JSON object), or :class:`SettingsError`.

    >>> parse_settings({"controller": "paper", "shots": 24})
    {'controller': 'paper', 'shots': 24}
    >>> parse_settings({"shots": float("nan")})
    Traceback (most recent call last):
    ...
    orbitscan.dashboard.settings.SettingsError: shots: Input should be a valid integer
    """
    if not isinstance(body, dict):
        raise SettingsError("settings must be a JSON object")
    try:  # JSON mode: arrays are tuples, whole numbers are floats, nothing else is coerced
        model = FlightSettings.model_validate_json(json.dumps(body))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "settings"
        msg = str(first["msg"]).removeprefix("Value error, ")
        raise SettingsError(f"{where}: {msg}") from exc
    out = model.model_dump(exclude_unset=True)
    if out.get("shots") is not None and out.get("side_overlap") is not None:
        raise SettingsError("give shots or side_overlap, not both")
    return out
