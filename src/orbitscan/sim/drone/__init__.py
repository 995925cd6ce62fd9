"""Quadrotor dynamics in MuJoCo with a commercial-autopilot velocity-mode controller.

The body is a rigid free body with four rotor thrust actuators (first-order motor lag), quadratic
aerodynamic drag against the air (mean wind + Gauss-Markov gusts), and a cascaded controller:
stick setpoints (velocity and yaw rate) are rate-limited like a DJI "P-mode" autopilot, tracked by
a PI velocity loop on the drone's own (biased) state estimate, turned into a thrust vector and an
attitude, and the attitude is tracked by a geometric PD law whose torques are mixed to the rotors.
The yaw-rate reference is a first-order lag of the stick (a short stick turns by its whole angle),
fed forward as acceleration, and the attitude loop tracks it as the lagging rotors can deliver it
(no overshoot past the stop). Sticks centred means brake, then hold position (at the point where
the drone stopped, not one it passed while braking) and altitude.

Execution error grows with command intensity (the seed paper tuned its stick values because
"more intense actions lead to bigger uncertainties"): every new setpoint draws a gain error and a
direction error whose spread grows linearly with the commanded speed / yaw rate.

Modules: ``params`` (the frozen parameter sets), ``state`` (what changes from step to step),
``airframe`` (rotor layout, MJCF, mixer), ``autopilot`` (the controller), ``quadrotor`` (the
MuJoCo body with wind, drag, estimator, gimbal and battery that runs the autopilot).
"""

from orbitscan.sim.drone.airframe import drone_mjcf
from orbitscan.sim.drone.params import (
    BatteryParams,
    ControllerParams,
    EstimatorParams,
    ExecutionErrorParams,
    G,
    GimbalParams,
    QuadrotorParams,
)
from orbitscan.sim.drone.quadrotor import Gusts, Quadrotor

__all__ = [
    "BatteryParams",
    "ControllerParams",
    "EstimatorParams",
    "ExecutionErrorParams",
    "G",
    "GimbalParams",
    "Gusts",
    "Quadrotor",
    "QuadrotorParams",
    "drone_mjcf",
]
