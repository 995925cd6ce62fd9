"""The geofence on setpoints: limits clamped, leaving the fence is a breach, coming back is not."""

from __future__ import annotations

import math

import pytest

from orbitscan.core.geofence import Geofence, fence_setpoint

FENCE = Geofence(max_distance_m=20.0, max_height_m=30.0, min_height_m=1.0, max_speed_m_s=3.0)


def decide(setpoint, position=(0.0, 0.0), height=5.0, yaw=0.0, fence=FENCE):
    return fence_setpoint(
        fence, setpoint, home_in_world=(0.0, 0.0), position_in_world=position, height_m=height,
        yaw=yaw,
    )  # fmt: skip


def test_speed_and_yaw_rate_are_clamped_keeping_the_direction() -> None:
    d = decide((3.0, 3.0, 0.0, math.radians(90)))
    assert math.hypot(d.forward_m_s, d.left_m_s) == pytest.approx(3.0)
    assert d.forward_m_s == pytest.approx(d.left_m_s)
    assert d.yaw_rate_rad_s == pytest.approx(math.radians(60))
    assert d.clamped == ("speed", "yaw rate") and d.breach is None


def test_leaving_the_fence_is_a_breach_in_the_world_frame() -> None:
    # facing north (yaw 90 deg) 19.5 m north of home: forward leaves, backward comes back
    north = (0.0, 19.5)
    assert decide((1.0, 0.0, 0.0, 0.0), north, yaw=math.pi / 2).breach is not None
    assert decide((-1.0, 0.0, 0.0, 0.0), north, yaw=math.pi / 2).breach is None
    # facing east, the same forward setpoint runs along the edge: allowed
    assert decide((0.4, 0.0, 0.0, 0.0), north, yaw=0.0).breach is None


def test_ceiling_floor_and_outside() -> None:
    assert "ceiling" in decide((0.0, 0.0, 2.0, 0.0), height=29.0).breach
    assert decide((0.0, 0.0, -2.0, 0.0), height=29.0).breach is None
    assert "floor" in decide((0.0, 0.0, -1.0, 0.0), height=1.5).breach
    outside = decide((0.0, 0.0, 0.0, 0.0), position=(25.0, 0.0))
    assert outside.breach.startswith("outside the fence") and "25.0 m" in outside.breach
    assert decide((math.nan, 0.0, 0.0, 0.0)).breach is not None


def test_default_ceiling_is_120_m() -> None:
    assert Geofence().max_height_m == 120.0
    assert "ceiling of 120 m" in decide((0.0, 0.0, 0.0, 0.0), height=121.0, fence=Geofence()).breach


@pytest.mark.parametrize(
    "bad",
    [
        {"max_height_m": math.nan},
        {"max_distance_m": 0.0},
        {"max_speed_m_s": math.inf},
        {"min_height_m": 200.0},
        {"lookahead_s": -1.0},
    ],
)
def test_bad_fences_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="Geofence"):
        Geofence(**bad)
