"""The simulator with faults injected (vehicles/faults.py): bad photos, a battery drop, hidden
markers, a gust, a killed process. Only the vehicle changes; the mission and the runner see
what a real drone would show them."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.telemetry import Photo
from orbitscan.sim.camera import motion_blur
from orbitscan.sim.drone.params import EstimatorParams
from orbitscan.sim.scene import Scene
from orbitscan.vehicles.faults import Fault, FaultParams
from orbitscan.vehicles.sim import SimVehicle

__all__ = ["FaultySimVehicle"]

log = logging.getLogger(__name__)

_TIMED = ("battery", "markers-hidden", "gust", "kill")


class FaultySimVehicle(SimVehicle):
    """A :class:`SimVehicle` that injects ``faults``; ``injected`` lists what struck, when.

    Timed faults strike at the first 50 ms physics chunk at or after their time. ``kill``
    calls ``on_kill`` (default: ``os._exit`` with ``fault_params.kill_exit_code``, no clean-up
    at all, like SIGKILL). Other arguments are :class:`SimVehicle`'s.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        faults: Iterable[Fault] = (),
        fault_params: FaultParams | None = None,
        on_kill: Callable[[], None] | None = None,
        **kwargs: Any,
    ) -> None:
        faults = tuple(faults)
        # the compass reads bias_deg clockwise of the true heading: the yaw (counter-clockwise)
        # estimate is that much less, from take-off on (the estimator's wandering bias about it)
        bias = -sum(math.radians(f.bias_deg or 0.0) for f in faults if f.kind == "compass-bias")
        # ... and a drifting one runs on clockwise from there
        rate = -sum(
            math.radians(f.drift_deg_min or 0.0) / 60.0 for f in faults if f.kind == "compass-drift"
        )
        if bias or rate:
            kwargs["estimator"] = replace(
                kwargs.get("estimator") or EstimatorParams(), yaw_bias_mean=bias, yaw_bias_rate=rate
            )
        super().__init__(scene, **kwargs)
        self.faults = faults
        self.fault_params = fault_params or FaultParams()
        self.injected: list[dict[str, Any]] = []
        self._on_kill = on_kill
        self._photos = 0
        # (time, action, fault), earliest first; markers-hidden and gust also end
        events: list[tuple[float, str, Fault]] = []
        for f in self.faults:
            if f.kind in _TIMED:
                events.append((f.t_s, "start", f))
            if f.kind == "markers-hidden" and f.until_s is not None:
                events.append((f.until_s, "end", f))
            if f.kind == "gust":
                events.append((f.t_s + self.fault_params.gust_s, "end", f))
        self._events = sorted(events, key=lambda e: e[0])
        self._marker_z0: NDArray[np.float64] | None = None
        self._fire_due()

    # --- timed faults ------------------------------------------------------------------
    async def _pace(self) -> None:
        self._fire_due()
        await super()._pace()

    def _fire_due(self) -> None:
        while self._events and self._events[0][0] <= self.t_s + 1e-9:
            _, action, fault = self._events.pop(0)
            self._fire(action, fault)

    def _fire(self, action: str, fault: Fault) -> None:
        self._record(fault, action)
        if fault.kind == "kill":
            log.warning("fault %s: the process exits now", fault.spec)
            if self._on_kill is not None:
                self._on_kill()
                return
            os._exit(self.fault_params.kill_exit_code)
        if fault.kind == "battery":
            q = self.quad
            frac = float(fault.battery_frac or 0.0)
            # the charge is 1 - used / capacity: drop it by using the difference
            q.s.energy_used_wh = max(q.s.energy_used_wh, (1.0 - frac) * q.b.capacity_wh)
            q.s.battery_frac = min(q.s.battery_frac, frac)
        elif fault.kind == "markers-hidden":
            self._hide_markers(action == "start")
        elif fault.kind == "gust":
            self._gust(action == "start")

    def _hide_markers(self, hidden: bool) -> None:
        """Move the balls under the ground (not drawn, not seen by the truth's rays) and back."""
        model, ids = self.world.model, self.world.marker_geom_ids
        if self._marker_z0 is None:
            self._marker_z0 = np.array(model.geom_pos[ids, 2], float)
        depth = self.fault_params.hidden_depth_m
        model.geom_pos[ids, 2] = self._marker_z0 - (depth if hidden else 0.0)

    def _gust(self, blowing: bool) -> None:
        """Set the mean wind to the gust's speed along the scene's wind (east if calm)."""
        q = self.quad
        mean = np.asarray(q.wind_mean, float)
        if blowing:
            horizontal = float(np.hypot(mean[0], mean[1]))
            d = mean[:2] / horizontal if horizontal > 1e-6 else np.array([1.0, 0.0])
            speed = self.fault_params.gust_m_s
            mean = np.array([d[0] * speed, d[1] * speed, mean[2]])
        # the quadrotor reads its mean wind from this list every control tick
        q._wind_mean = mean.tolist()

    # --- photo faults ------------------------------------------------------------------
    async def capture_photo(self) -> Photo:
        photo = await super().capture_photo()
        self._photos += 1
        for f in self.faults:
            if f.photo == self._photos and f.kind in ("blur-photo", "dark-photo"):
                photo = self._spoil(photo, f)
        return photo

    def _spoil(self, photo: Photo, fault: Fault) -> Photo:
        image = np.asarray(photo.image)
        if image.size == 0:  # no still rendered (--images none): nothing to spoil
            self._record(fault, "no still to spoil")
            return photo
        p = self.fault_params
        if fault.kind == "blur-photo":
            length = p.blur_frac * image.shape[1]
            image = motion_blur(image, np.array([length, 0.0]))
        else:
            image = np.clip(image.astype(np.float32) * p.dark_gain, 0, 255).astype(np.uint8)
        quality = self.photometrics.jpeg_quality_still
        ok, buf = cv2.imencode(".jpg", image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 RGB
            raise RuntimeError("JPEG encoding failed")
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        assert bgr is not None
        decoded: NDArray[np.uint8] = np.ascontiguousarray(bgr[:, :, ::-1])
        self._record(fault, "photo")
        log.warning("fault %s: photo %d spoilt", fault.spec, self._photos)
        return replace(photo, image=decoded, jpeg=buf.tobytes())

    def _record(self, fault: Fault, action: str) -> None:
        entry: dict[str, Any] = {"fault": fault.spec, "action": action, "t_s": round(self.t_s, 3)}
        if fault.photo is not None:
            entry["photo"] = fault.photo
        self.injected.append(entry)
