"""The turn between the frame the drone flies its velocity commands in and the frame the marker
map measures, so that the servo's tangential speed is flown along the ring and not across it.

The servo commands speeds in the body frame (forward to the ring, left along it). The autopilot
turns them into its world frame with its compass, so a compass biased by ``b`` flies every
command turned by ``b`` about the true heading: the orbit's tangential speed ``v_t`` gets a
radial part ``v_t sin b`` (0.05 m/s at 10 deg), which the distance loop holds against with a
steady distance error of ``v_t sin b / k`` (5 cm at the servo's 1/s). The map does not see a
constant bias in its yaw correction (the start view is its gauge: it is built turned by the
start's bias), but it sees it in the camera's path: the camera's positions in the map are the
drone's position estimates (GNSS, which the bias does not turn) turned by the map frame's angle
``phi`` about the start. Fitted to the displacements since the first mapped frame (a 2-D
Procrustes angle, long displacements weighing most), ``phi`` less the frame's yaw correction
``theta`` is the turn the autopilot gives a command now (``phi - theta``, the compass bias at this
frame), and the servo sends its command turned back by it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

from orbitscan.core.markers.params import check_range

__all__ = ["TURN_PARAMS", "FrameTurn", "TurnParams", "body_command", "in_map", "update_turn"]


@dataclass(frozen=True, kw_only=True, slots=True)
class TurnParams:
    """When the fitted turn is believed."""

    # the fit waits until the drone has moved this far from the first mapped frame, and is
    # shrunk towards no turn by span^2 / (span^2 + shrink_span_m^2): believed at once, an
    # unbiased 16-shot flight's fit read 7 deg at 0.5 m, 2 deg at 1.5 m and 0.5-0.7 deg at
    # 2.5-3 m (the map's registration and the position estimate's 2 cm noise and wandering
    # bias), and the orbit went 10 cm out before the loop brought it back
    min_span_m: float = 0.5
    shrink_span_m: float = 1.5
    max_turn: float = math.radians(30.0)  # a larger fitted turn is not believed (no turn)
    max_step_m: float = 1.0  # a frame whose position jumps farther starts the fit again

    def __post_init__(self) -> None:
        check_range("min_span_m", self.min_span_m, 0.0, 100.0)
        check_range("shrink_span_m", self.shrink_span_m, 0.0, 100.0)
        check_range("max_turn", self.max_turn, 0.0, math.pi)
        check_range("max_step_m", self.max_step_m, 0.01, 100.0)


TURN_PARAMS: Final = TurnParams()  # the servo's (core/mission/servo.py)


@dataclass(frozen=True, kw_only=True, slots=True)
class FrameTurn:
    """The fit so far: the first mapped frame's position estimate and camera position in the
    map (east, north m), the last frame's position estimate, the sums of the displacements'
    cross and dot products (map after estimate, m^2) and the largest displacement (m)."""

    origin_m: tuple[float, float]
    origin_map_m: tuple[float, float]
    last_m: tuple[float, float]
    cross_m2: float = 0.0
    dot_m2: float = 0.0
    span_m: float = 0.0

    def angle(self, params: TurnParams) -> float:
        """The map frame's angle from the position estimate's (rad, counter-clockwise); 0 until
        the drone has moved ``min_span_m`` or when the fit is implausible; shrunk towards 0
        while the span is short (``shrink_span_m``)."""
        if self.span_m < params.min_span_m or self.dot_m2 <= 0.0:
            return 0.0
        phi = math.atan2(self.cross_m2, self.dot_m2)
        if not abs(phi) <= params.max_turn:
            return 0.0
        span2 = self.span_m * self.span_m
        return phi * span2 / (span2 + params.shrink_span_m * params.shrink_span_m)


def update_turn(
    memory: FrameTurn | None,
    position_m: tuple[float, float],
    correction: tuple[float, float, float],
    params: TurnParams,
) -> FrameTurn:
    """The fit after a mapped frame: the drone's position estimate ``position_m`` and the map's
    pose correction (t_e m, t_n m, theta rad) of that frame (the camera in the map is the
    position plus (t_e, t_n)).

    >>> turn = math.radians(10.0)
    >>> m = None
    >>> for k in range(8):  # the estimate moves east; the map sees it turned by 10 deg
    ...     x = 0.5 * k
    ...     in_map = (x * math.cos(turn), x * math.sin(turn))
    ...     m = update_turn(m, (x, 0.0), (in_map[0] - x, in_map[1], 0.0), TURN_PARAMS)
    >>> round(math.degrees(m.angle(TurnParams(shrink_span_m=0.0))), 6)
    10.0
    >>> round(math.degrees(m.angle(TURN_PARAMS)), 2)  # shrunk: 3.5 m travelled
    8.45
    """
    in_map = (position_m[0] + correction[0], position_m[1] + correction[1])
    if memory is None or math.dist(position_m, memory.last_m) > params.max_step_m:
        return FrameTurn(origin_m=position_m, origin_map_m=in_map, last_m=position_m)
    ax, ay = position_m[0] - memory.origin_m[0], position_m[1] - memory.origin_m[1]
    bx, by = in_map[0] - memory.origin_map_m[0], in_map[1] - memory.origin_map_m[1]
    return replace(
        memory,
        last_m=position_m,
        cross_m2=memory.cross_m2 + ax * by - ay * bx,
        dot_m2=memory.dot_m2 + ax * bx + ay * by,
        span_m=max(memory.span_m, math.hypot(ax, ay)),
    )


def in_map(
    memory: FrameTurn | None, position_m: tuple[float, float], params: TurnParams
) -> tuple[float, float]:
    """A position estimate (east, north m) in the map's frame: turned by the fitted angle about
    the first mapped frame (unchanged without a fit). It leaves out the frames' translation
    corrections, so it follows the position estimate, not what one frame's registration says.

    >>> m = FrameTurn(origin_m=(0.0, 0.0), origin_map_m=(1.0, 0.0), last_m=(0.0, 0.0),
    ...     cross_m2=1.0, dot_m2=0.0, span_m=5.0)
    >>> x, y = in_map(m, (2.0, 0.0), TURN_PARAMS)  # fitted 90 deg: beyond max_turn, no turn
    >>> round(x, 6), round(y, 6)
    (3.0, 0.0)
    """
    if memory is None:
        return position_m
    phi = memory.angle(params)
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = position_m[0] - memory.origin_m[0], position_m[1] - memory.origin_m[1]
    return memory.origin_map_m[0] + c * dx - s * dy, memory.origin_map_m[1] + s * dx + c * dy


def body_command(forward_m_s: float, left_m_s: float, turn: float) -> tuple[float, float]:
    """The body-frame speeds (forward, left m/s) to send so that an autopilot that turns them by
    ``turn`` (rad, counter-clockwise) flies the given ones.

    >>> f, l = body_command(0.0, 1.0, math.radians(90.0))
    >>> round(f, 6), round(l, 6)
    (1.0, 0.0)
    """
    c, s = math.cos(turn), math.sin(turn)
    return c * forward_m_s + s * left_m_s, -s * forward_m_s + c * left_m_s
