"""cli/common.py's MavlinkFlags: the MAVLink flags `fly` and `track` share, checked once."""

from __future__ import annotations

import pytest

from orbitscan.cli.common import CliError, MavlinkFlags


def test_params_carry_every_flag():
    link = MavlinkFlags(
        connect="udpin://127.0.0.1:14540",
        video_url="http://127.0.0.1:8080/video.mjpg",
        stills_from_video=True,
        force=("gps",),
        system_id=7,
        geofence="max-height=60,max-speed=3",
    )
    params = link.params("phantom4")
    assert params.video_url == "http://127.0.0.1:8080/video.mjpg"
    assert params.stills_from_video and params.system_id == 7 and params.camera == "phantom4"
    assert params.geofence.max_height_m == 60 and params.geofence.max_speed_m_s == 3


def test_without_connect_nothing_else_is_accepted_and_the_message_names_the_verbs_flag():
    MavlinkFlags(connect=None)  # the simulator: nothing to check
    with pytest.raises(CliError, match=r"^--video, --stills-from-video, .* need --connect URL$"):
        MavlinkFlags(connect=None, video_url="http://127.0.0.1:1/v.mjpg", video_flag="--video")
    with pytest.raises(CliError, match="need --connect URL"):
        MavlinkFlags(connect=None, system_id=0)  # a falsy value is still a given flag


@pytest.mark.parametrize(
    ("changes", "says"),
    [
        ({"connect": "udpin://127.0.0.1:0"}, "not a MAVLink connection URL"),
        ({"system_id": 256}, "--system-id 256 is not accepted"),
        ({"force": ("gps", "wings")}, "--force wings"),
        ({"geofence": "max-height"}, "--geofence"),
    ],
)
def test_bad_flags_are_refused_before_anything_connects(changes, says):
    flags = {"connect": "udpin://127.0.0.1:14540", **changes}
    with pytest.raises(ValueError, match=says):
        MavlinkFlags(**flags)
