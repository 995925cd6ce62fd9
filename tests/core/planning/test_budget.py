"""Flight budget: time by hand, battery split, photo expansion."""

import numpy as np
import pytest

from orbitscan.core.planning.budget import BudgetParams, estimate_flight, route_photos
from orbitscan.core.planning.route import Route, Waypoint
from orbitscan.io.cameras import find_camera

P4 = find_camera("phantom4")  # cruise 10 m/s, 174 W hover, 28 min


def test_time_by_hand():
    r = Route(waypoints=(Waypoint(position_in_world=(0, 0, 30)),
                         Waypoint(position_in_world=(100, 0, 30), take_photo=True)))  # fmt: skip
    b = estimate_flight(r, P4, BudgetParams(turn_s=1.0, photo_stop_s=2.0))
    # climb 30 m at 3 m/s = 10 s; 100 m at 10 m/s = 10 s; back 100 m / descend 30 m at 2 m/s:
    # max(10, 15) = 15 s; 2 waypoint stops 1 s each; one photo stop 2 s -> 39 s
    assert b.time_s == pytest.approx(39.0)
    assert b.photos == 1 and b.one_battery and b.split_after is None and not b.warning
    assert b.energy_wh == pytest.approx(174 * 1.1 * 39 / 3600)


def test_long_route_warns_with_split_point():
    legs = [Waypoint(position_in_world=(x, 0, 50)) for x in (0, 3000, 0, 3000, 0, 3000, 0, 3000)]
    r = Route(waypoints=tuple(legs))
    b = estimate_flight(r, P4)
    assert not b.one_battery and b.batteries >= 2
    assert b.split_after is not None and 0 < b.split_after < len(legs) - 1
    assert "one battery is not enough" in b.warning and f"waypoint {b.split_after}" in b.warning
    # the first part plus the way home fits one battery with the reserve; one more leg does not
    usable = P4.hover_power_w * P4.battery_min * 60 / 3600 * 0.8
    head = Route(waypoints=tuple(legs[: b.split_after + 1]))
    assert estimate_flight(head, P4).energy_wh <= usable
    longer = Route(waypoints=tuple(legs[: b.split_after + 2]))
    assert estimate_flight(longer, P4).energy_wh > usable


def test_distance_triggered_photos():
    r = Route(
        waypoints=(
            Waypoint(position_in_world=(0, 0, 20), trigger_distance_m=10.0),
            Waypoint(position_in_world=(25, 0, 20)),
            Waypoint(position_in_world=(25, 17, 20), trigger_distance_m=0.0),
            Waypoint(position_in_world=(0, 17, 20)),
        )
    )
    shots = route_photos(r)
    xy = [s.position_in_world[:2] for s in shots]
    # every 10 m of path from the start: 0, 10, 20 on the first leg; 30 -> (25, 5), 40 -> (25, 15)
    assert np.allclose(xy, [(0, 0), (10, 0), (20, 0), (25, 5), (25, 15)])


def test_every_battery_change_is_listed():
    legs = [Waypoint(position_in_world=(x, 0, 50)) for x in [0, 3000] * 6]
    b = estimate_flight(Route(waypoints=tuple(legs)), P4)
    usable = P4.hover_power_w * P4.battery_min * 60 / 3600 * 0.8
    assert b.batteries == len(b.split_points) + 1 >= 3
    assert list(b.split_points) == sorted(set(b.split_points))
    assert b.split_points[0] == b.split_after
    # sorties add a trip home and back each, so they never beat the energy bound
    assert b.batteries >= b.energy_wh / usable
    assert ", ".join(str(i) for i in b.split_points) in b.warning
