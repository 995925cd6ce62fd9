"""A simulated drone served as a MAVLink vehicle (PX4 dialect) on UDP, with an MJPEG video stream.

Modules: ``server`` (the :class:`Sitl` thread), ``endpoint`` (message dispatch per tick),
``state`` (what the endpoint knows), ``px4`` (modes and MAVLink constants), ``params``,
``commands``, ``modes``, ``setpoints``, ``parameters``, ``mission``, ``streams``, ``video``.
"""

from orbitscan.sitl.params import NavParams, SitlParams
from orbitscan.sitl.px4 import PX4_MODES, px4_custom_mode
from orbitscan.sitl.server import Sitl

__all__ = ["PX4_MODES", "NavParams", "Sitl", "SitlParams", "px4_custom_mode"]
