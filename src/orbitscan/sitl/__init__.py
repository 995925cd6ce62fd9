"""A simulated drone served as a MAVLink vehicle (PX4 or ArduPilot Copter dialect) on UDP, with
a MAVLink camera and gimbal, and its video and photos over HTTP.

Modules: ``server`` (the :class:`Sitl` thread), ``endpoint`` (message dispatch per tick, link
faults), ``state`` (what the endpoint knows), ``px4`` (PX4 modes and MAVLink constants),
``dialect`` (PX4 vs ArduPilot on the wire), ``params`` (settings, faults), ``commands``,
``modes``, ``setpoints``, ``parameters``, ``mission``, ``streams``, ``camera`` (camera and
gimbal components), ``video`` (the HTTP server).
"""

from orbitscan.sitl.params import NavParams, SitlParams
from orbitscan.sitl.px4 import PX4_MODES, px4_custom_mode
from orbitscan.sitl.server import Sitl

__all__ = ["PX4_MODES", "NavParams", "Sitl", "SitlParams", "px4_custom_mode"]
