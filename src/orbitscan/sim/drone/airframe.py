"""The quadrotor's X airframe: rotor layout, its MJCF body and actuators, and the mixer."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.sim.drone.params import QuadrotorParams

__all__ = ["drone_mjcf", "mixer_inverse", "rotor_layout"]


def rotor_layout(p: QuadrotorParams) -> list[tuple[float, float, float]]:
    """(x, y, spin) of each rotor in the body frame (m; spin +1 CCW reaction, -1 CW).

    X layout: front-left, back-left, back-right, front-right; spin alternates.
    """
    a = p.arm_m / math.sqrt(2.0)
    out = []
    for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        spin = 1.0 if i % 2 == 0 else -1.0
        out.append((sx * a, sy * a, spin))
    return out


def mixer_inverse(p: QuadrotorParams) -> NDArray[np.float64]:
    """Rotor thrusts from (thrust, roll torque, pitch torque, yaw torque): the inverse of the
    rotors' allocation matrix."""
    rows = []
    for x, y, spin in rotor_layout(p):
        # thrust, roll torque (y*f), pitch torque (-x*f), yaw torque (spin*k*f)
        rows.append([1.0, y, -x, spin * p.yaw_moment_m])
    return np.linalg.inv(np.array(rows).T)


def drone_mjcf(p: QuadrotorParams, name: str = "drone") -> tuple[str, str]:
    """MJCF fragments (worldbody body, actuators) for the airframe; visual geoms in group 3."""
    ix, iy, iz = p.inertia_kg_m2
    rotors = []
    acts = []
    for i, (x, y, spin) in enumerate(rotor_layout(p)):
        rotors.append(
            f'<site name="rotor{i}" pos="{x} {y} 0.03" size="0.01"/>'
            f'<geom type="cylinder" size="0.12 0.004" pos="{x} {y} 0.035" rgba="0.8 0.8 0.8 0.5" '
            f'contype="0" conaffinity="0" group="3" mass="0"/>'
            f'<geom type="capsule" fromto="0 0 0 {x} {y} 0.01" size="0.012" rgba="0.95 0.95 0.95 1" '
            f'contype="0" conaffinity="0" group="3" mass="0"/>'
        )
        acts.append(
            f'<general name="{name}_rotor{i}" site="rotor{i}" gear="0 0 1 0 0 {spin * p.yaw_moment_m}" '
            f'dyntype="filter" dynprm="{p.motor_tau_s}" ctrllimited="true" '
            f'ctrlrange="0 {p.max_thrust_n}"/>'
        )
    h = p.leg_height_m
    legs = "".join(
        f'<geom type="sphere" size="0.015" pos="{lx} {ly} {-h + 0.015}" group="3" mass="0" '
        f'rgba="0.3 0.3 0.3 1" friction="1.0 0.01 0.001"/>'
        for lx, ly in ((0.09, 0.08), (0.09, -0.08), (-0.09, 0.08), (-0.09, -0.08))
    )
    body = (
        f'<body name="{name}" pos="0 0 {h}">'
        f'<freejoint name="{name}_free"/>'
        f'<inertial pos="0 0 0" mass="{p.mass_kg}" diaginertia="{ix} {iy} {iz}"/>'
        f'<geom type="box" size="0.1 0.07 0.05" rgba="0.95 0.95 0.95 1" group="3" mass="0"/>'
        f"{''.join(rotors)}{legs}"
        f'<site name="{name}_camera" pos="{" ".join(str(v) for v in p.camera_offset_in_body)}" '
        f'size="0.01"/>'
        f"</body>"
    )
    return body, "".join(acts)
