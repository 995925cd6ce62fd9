"""A ground vehicle driving a route in the simulated world: a car-sized painted body (box body,
cabin, windows, wheels), a mocap body whose pose follows the route's kinematics at the
simulated time. It collides with nothing (a mocap body drawn, not simulated)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.tracking.route import DriveRoute, TargetState, route_state

__all__ = ["CarTarget", "target_mjcf"]

TARGET_BODY = "target"


@dataclass(frozen=True, kw_only=True, slots=True)
class CarTarget:
    """The car: its route, when it departs (simulated time, s), paint and size (m)."""

    route: DriveRoute
    depart_s: float = 0.0
    rgb: tuple[int, int, int] = (210, 40, 180)  # magenta: far in hue from grass and red balls
    length_m: float = 4.5
    width_m: float = 1.8
    height_m: float = 1.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.depart_s) and self.depart_s >= 0):
            raise ValueError(f"depart_s must be >= 0, got {self.depart_s}")
        if not all(0 <= c <= 255 for c in self.rgb):
            raise ValueError(f"rgb must be three values in [0, 255], got {self.rgb}")
        for name in ("length_m", "width_m", "height_m"):
            if not 0.5 <= getattr(self, name) <= 20:
                raise ValueError(f"{name} must be in [0.5, 20] m, got {getattr(self, name)}")

    @property
    def centre_height_m(self) -> float:
        """Height of the point aimed at and reported as the target's centre."""
        return 0.5 * self.height_m

    def state_at(self, t_s: float) -> TargetState:
        """The car's state at simulated time ``t_s``."""
        return route_state(self.route, t_s - self.depart_s)

    def centre_at(self, t_s: float) -> NDArray[np.float64]:
        """(3,) centre of the car in the world at ``t_s`` (m, ENU)."""
        p = self.state_at(t_s).position_in_world
        return np.array([p[0], p[1], self.centre_height_m])


def _f(v: float) -> str:
    return f"{v:.6g}"


def target_mjcf(car: CarTarget) -> str:
    """MJCF of the car's mocap body (x forward, origin on the ground under its centre)."""
    rgba = " ".join(_f(c / 255.0) for c in car.rgb) + " 1"
    hl, hw, h = car.length_m / 2, car.width_m / 2, car.height_m
    wheel_r = 0.22 * h
    body_h = 0.6 * h - wheel_r * 0.7  # half of the painted lower body's height x 2
    z_body = wheel_r * 0.7 + body_h / 2
    cab_h = h - (z_body + body_h / 2)
    z_cab = h - cab_h / 2
    geom = 'contype="0" conaffinity="0" material="paint"'
    parts = [
        f'<body name="{TARGET_BODY}" mocap="true" pos="0 0 0">',
        f'<geom type="box" size="{_f(hl)} {_f(hw)} {_f(body_h / 2)}" pos="0 0 {_f(z_body)}" '
        f'rgba="{rgba}" {geom}/>',
        f'<geom type="box" size="{_f(0.5 * hl)} {_f(0.92 * hw)} {_f(cab_h / 2)}" '
        f'pos="{_f(-0.1 * hl)} 0 {_f(z_cab)}" rgba="{rgba}" {geom}/>',
        # windscreen and rear window: dark glass bands across the cabin
        f'<geom type="box" size="{_f(0.08 * hl)} {_f(0.9 * hw)} {_f(0.4 * cab_h)}" '
        f'pos="{_f(0.36 * hl)} 0 {_f(z_cab)}" rgba="0.12 0.14 0.18 1" {geom}/>',
        f'<geom type="box" size="{_f(0.06 * hl)} {_f(0.9 * hw)} {_f(0.4 * cab_h)}" '
        f'pos="{_f(-0.58 * hl)} 0 {_f(z_cab)}" rgba="0.12 0.14 0.18 1" {geom}/>',
        # a white roof stripe: texture the detector must not be fooled by
        f'<geom type="box" size="{_f(0.5 * hl)} {_f(0.15 * hw)} 0.01" '
        f'pos="{_f(-0.1 * hl)} 0 {_f(h + 0.005)}" rgba="0.95 0.95 0.95 1" {geom}/>',
    ]
    for wx in (-0.6 * hl, 0.6 * hl):
        for wy in (-hw, hw):
            parts.append(
                f'<geom type="cylinder" size="{_f(wheel_r)} {_f(0.12)}" '
                f'pos="{_f(wx)} {_f(wy)} {_f(wheel_r)}" euler="90 0 0" '
                f'rgba="0.08 0.08 0.08 1" {geom}/>'
            )
    parts.append("</body>")
    return "".join(parts)
