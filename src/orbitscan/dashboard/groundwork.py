"""The work around a flight that the page drives: the marker calibration before it (a reference
photo, the ball picked by a click, the thresholds shown and editable) and the reconstruction
after it (io/reconstruct in a worker thread, with its progress)."""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from orbitscan.dashboard.present import num
from orbitscan.dashboard.settings import SettingsError

__all__ = ["CalibrationEdit", "CalibrationStep", "ReconstructionJob", "parse_calibration_request"]

log = logging.getLogger(__name__)


class CalibrationEdit(BaseModel):
    """The thresholds the operator may edit (the colour itself comes from the clicked ball)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    hue_tol: float | None = Field(None, gt=0, le=128)  # HSV_FULL units
    saturation_min: float | None = Field(None, ge=0, le=255)
    value_min: float | None = Field(None, ge=0, le=255)
    delta_min: float | None = Field(None, gt=0, le=1)
    delta_max: float | None = Field(None, ge=1, le=10)


class CalibrationRequest(BaseModel):
    """``POST /api/calibration``: a click on the reference photo, or edited thresholds."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    marker_uv: tuple[float, float] | None = None
    edit: CalibrationEdit | None = None


def parse_calibration_request(body: dict[str, Any]) -> CalibrationRequest:
    """The validated request, or :class:`SettingsError` naming the field."""
    import json

    try:
        req = CalibrationRequest.model_validate_json(json.dumps(body))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "calibration"
        raise SettingsError(f"{where}: {first['msg']}") from exc
    if (req.marker_uv is None) == (req.edit is None):
        raise SettingsError("give marker_uv (a click on the photo) or edit, one of them")
    return req


@dataclass(slots=True)
class CalibrationStep:
    """The calibration the next flight uses, made on the page (kept as a file in ``folder``)."""

    folder: Path
    photo: np.ndarray | None = None
    calibration: Any = None  # MarkerCalibration
    found_uv: list[list[float]] = field(default_factory=list)
    version: int = 0

    @property
    def file(self) -> Path | None:
        """The calibration file the next flight is given (None: the runner calibrates itself)."""
        return self.folder / "calibration.toml" if self.calibration is not None else None

    def set_photo(self, image: np.ndarray) -> dict[str, Any]:
        """A new reference photo (RGB); the calibration made on the previous one is dropped."""
        self.photo = np.ascontiguousarray(image)
        self.calibration, self.found_uv = None, []
        self.version += 1
        return self.view()

    def pick(self, uv: tuple[float, float]) -> dict[str, Any]:
        """Calibrate on the ball at pixel ``uv`` of the reference photo."""
        from orbitscan.core.markers import calibrate_markers

        if self.photo is None:
            raise SettingsError("take the reference photo first")
        h, w = self.photo.shape[:2]
        if not (0 <= uv[0] <= w - 1 and 0 <= uv[1] <= h - 1):
            raise SettingsError(f"marker_uv {list(uv)} is outside the {w}x{h} photo")
        try:
            cal = calibrate_markers(self.photo, point=(float(uv[0]), float(uv[1])))
        except ValueError as exc:
            raise SettingsError(f"no marker at {list(uv)}: {exc}") from exc
        return self._keep(cal)

    def edit(self, edit: CalibrationEdit) -> dict[str, Any]:
        """Change the thresholds of the current calibration (checked by the calibration table)."""
        from orbitscan.core.markers.calibration_table import (
            calibration_from_table,
            calibration_to_table,
        )

        if self.calibration is None:
            raise SettingsError("pick the marker in the photo first")
        table = calibration_to_table(self.calibration)
        table.update(edit.model_dump(exclude_none=True))
        try:
            cal = calibration_from_table(table, "the edited calibration")
        except ValueError as exc:
            raise SettingsError(str(exc)) from exc
        return self._keep(cal)

    def _keep(self, cal: Any) -> dict[str, Any]:
        from orbitscan.core.markers import detect_markers
        from orbitscan.io.calibration import save_calibration

        self.folder.mkdir(parents=True, exist_ok=True)
        save_calibration(cal, self.folder / "calibration.toml")
        self.calibration = cal
        assert self.photo is not None
        found = detect_markers(self.photo, cal)
        self.found_uv = [[round(m.u, 1), round(m.v, 1)] for m in found]
        log.info("calibration from the page: %d marker(s) found in the reference photo", len(found))
        return self.view()

    def view(self) -> dict[str, Any]:
        """What the page shows: the photo's size and version, the table, the balls it finds."""
        from orbitscan.core.markers.calibration_table import calibration_to_table

        h, w = self.photo.shape[:2] if self.photo is not None else (0, 0)
        return {
            "photo": f"/api/calibration/photo.jpg?v={self.version}"
            if self.photo is not None
            else None,
            "width": int(w),
            "height": int(h),
            "table": calibration_to_table(self.calibration)
            if self.calibration is not None
            else None,
            "found_uv": self.found_uv,
        }


@dataclass(slots=True)
class ReconstructionJob:
    """One reconstruction of a finished run, run in a worker thread; the page polls its view."""

    run: str
    run_dir: Path
    state: str = "running"  # running | done | failed
    stage: str = "starting"
    done: int = 0
    total: int = 0
    t0: float = field(default_factory=time.monotonic)
    t1: float | None = None
    error: str | None = None
    result: dict[str, Any] | None = None

    def progress(self, stage: str, done: int, total: int) -> None:
        """io/reconstruct's progress callback (called from the worker thread)."""
        self.stage, self.done, self.total = stage, int(done), int(total)

    async def run_job(self, params: Any = None) -> None:
        from orbitscan.io.reconstruct import reconstruct_run

        try:
            report = await asyncio.to_thread(
                reconstruct_run, self.run_dir, params, progress=self.progress
            )
            self.result = {
                "ok": bool(report),
                "images_registered": report.images_registered,
                "images_total": report.images_total,
                "points": report.points,
                "reprojection_error_px": num(report.reprojection_error_px, 3),
                "problems": list(report.problems)[:5],
            }
            self.state = "done"
        except Exception as exc:  # the page shows why; the server goes on
            log.warning("reconstruction of %s failed: %s", self.run, exc)
            self.error = f"{type(exc).__name__}: {exc}"
            self.state = "failed"
        finally:
            self.t1 = time.monotonic()

    def view(self) -> dict[str, Any]:
        model = self.run_dir / "colmap" / "report.html"
        return {
            "run": self.run,
            "state": self.state,
            "stage": self.stage,
            "done": self.done,
            "total": self.total,
            "elapsed_s": round((self.t1 or time.monotonic()) - self.t0, 1),
            "error": self.error,
            "result": self.result,
            "model": f"/runs/{self.run}/colmap/report.html" if model.is_file() else None,
        }
