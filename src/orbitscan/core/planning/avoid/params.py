"""Parameters of the default planner and of the smoothing every planner shares."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AvoidParams"]


@dataclass(frozen=True, kw_only=True, slots=True)
class AvoidParams:
    """Parameters of the default planner and of the smoothing shared by all planners."""

    cell_m: float = 1.0  # grid resolution; finer grids are tried if no route is found
    min_cell_m: float = 0.25  # finest grid tried before declaring no route
    smoothing_buffer_m: float = 0.15  # extra keep-out while planning, room for the corner arcs
    max_heading_change_rad: float = math.radians(45.0)  # seed 003 §7.1: yaw change < 45 deg
    arc_step_rad: float = math.radians(22.5)  # heading change per vertex along a corner arc
    cruise_speed_m_s: float = 8.0
    max_lateral_accel_m_s2: float = 3.0  # turn radius at speed v: v^2 / a_lat
    refine_iterations: int = 6
    active_pad_m: float = 3.0  # obstacles this close to the taut path feed the visibility graph
    check_step_m: float = 0.1  # sampling of the clearance checks while planning
    fillet_check_step_m: float = 0.05  # 3D clearance sampling when a corner arc is accepted
    min_fillet_radius_m: float = 0.05  # a rejected arc is halved down to this radius, no further
    spike_turn_rad: float = math.radians(170.0)  # sharper turns are dropped: no fillet rounds them
    min_speed_m_s: float = 0.1  # the corner speeds never go below this
    max_grid_cells: int = 1_000_000  # memory cap of one grid search (~700 B per cell: < 1 GB)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_m) and 0 < self.min_cell_m <= self.cell_m):
            raise ValueError("cell_m must be > 0 and 0 < min_cell_m <= cell_m")
        if not (math.isfinite(self.smoothing_buffer_m) and self.smoothing_buffer_m >= 0):
            raise ValueError(f"smoothing_buffer_m must be >= 0, got {self.smoothing_buffer_m}")
        if not 0 < self.max_heading_change_rad <= math.pi:
            raise ValueError("max_heading_change_rad must be in (0, pi]")
        if not 0 < self.arc_step_rad <= self.max_heading_change_rad:
            raise ValueError("arc_step_rad must be in (0, max_heading_change_rad]")
        if not (
            math.isfinite(self.cruise_speed_m_s) and self.cruise_speed_m_s > 0
            and math.isfinite(self.max_lateral_accel_m_s2) and self.max_lateral_accel_m_s2 > 0
        ):  # fmt: skip
            raise ValueError("cruise_speed_m_s and max_lateral_accel_m_s2 must be > 0")
        if self.refine_iterations < 0:
            raise ValueError("refine_iterations must be >= 0")
        for name in ("check_step_m", "fillet_check_step_m"):
            if not 0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in (0, 1] m, got {getattr(self, name)}")
        if not (math.isfinite(self.active_pad_m) and self.active_pad_m >= 0):
            raise ValueError(
                f"active_pad_m must be a finite distance >= 0, got {self.active_pad_m}"
            )
        if not (math.isfinite(self.min_fillet_radius_m) and self.min_fillet_radius_m > 0):
            raise ValueError(f"min_fillet_radius_m must be > 0, got {self.min_fillet_radius_m}")
        if not 0 < self.spike_turn_rad <= math.pi:
            raise ValueError(f"spike_turn_rad must be in (0, pi], got {self.spike_turn_rad}")
        if not (math.isfinite(self.min_speed_m_s) and self.min_speed_m_s > 0):
            raise ValueError(f"min_speed_m_s must be > 0, got {self.min_speed_m_s}")
        if self.max_grid_cells < 1:
            raise ValueError(f"max_grid_cells must be >= 1, got {self.max_grid_cells}")

    @property
    def turn_radius_m(self) -> float:
        return self.cruise_speed_m_s**2 / self.max_lateral_accel_m_s2
