"""A simulated drone served as a MAVLink vehicle (PX4 dialect) on UDP, with an MJPEG video stream."""

from orbitscan.sitl.server import PX4_MODES, Sitl, SitlParams, px4_custom_mode

__all__ = ["PX4_MODES", "Sitl", "SitlParams", "px4_custom_mode"]
