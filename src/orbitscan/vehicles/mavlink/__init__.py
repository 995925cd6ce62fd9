"""The MAVLink backend: a PX4 (or ArduPilot) drone behind the Vehicle protocol, through MAVSDK 4.

Conventions are converted here and nowhere else: MAVLink speaks NED/FRD, degrees and clockwise
yaw; the rest of orbitscan speaks ENU/FLU, radians and counter-clockwise yaw.

One job per file:

- ``params.py``: :class:`MavlinkParams`, the timeouts and options.
- ``convert.py``: NED/FRD <-> ENU/FLU and the finite-field check of telemetry samples.
- ``link.py``: the connection, the telemetry streams, the link check and the guarded MAVSDK call.
- ``signing.py``: MAVLink 2 signing for MAVSDK: the loopback signing relay and the key file.
- ``telemetry.py``: the latest telemetry samples as one :class:`~orbitscan.core.telemetry.Telemetry`.
- ``offboard.py``: velocity setpoints (offboard ``VelocityBodyYawspeed``), ``send_stick``, hold.
- ``gimbal.py``: gimbal commands (gimbal manager pitch/yaw).
- ``video.py``: live-video frames read with OpenCV.
- ``camera.py``: still photos (MAVLink camera protocol, or the newest video frame).
- ``vehicle.py``: :class:`MavlinkVehicle`, take-off and landing, all of the above as a Vehicle.
"""

from orbitscan.vehicles.mavlink.convert import body_frd_from_flu, enu_from_ned
from orbitscan.vehicles.mavlink.link import LinkLostError
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.mavlink.vehicle import MavlinkVehicle

__all__ = [
    "LinkLostError",
    "MavlinkParams",
    "MavlinkVehicle",
    "body_frd_from_flu",
    "enu_from_ned",
]
