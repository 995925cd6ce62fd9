"""A scene at a glance: the start camera's view beside a top view with the plan drawn on it."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.io.cameras import find_camera
from orbitscan.sim.scene import Scene

__all__ = ["render_preview"]


def render_preview(
    scene: Scene, *, width_px: int = 960
) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """Start view and top view side by side (RGB), and a summary of the scene.

    The start view uses the scene camera's lens at ``width_px``; the top view looks straight down
    from above the object, north up, with the balls, the start pose and its heading marked.
    """
    from orbitscan.sim.world import SimWorld  # heavy import

    spec = find_camera(scene.camera)
    k = spec.intrinsics.scaled(width_px, round(width_px * spec.height_px / spec.width_px))
    start = scene.start
    cam = world_from_camera(start.position_in_world, start.yaw, start.gimbal_pitch)
    markers = scene.markers_in_world()
    centre = scene.object_centre_in_world
    reach = (
        max(
            float(np.max(np.linalg.norm(markers[:, :2] - centre[:2], axis=1)))
            if len(markers)
            else 0,
            scene.orbit_radius_m,
            scene.object.radius_m,
            1.0,
        )
        * 1.25
    )
    top_h = max(60.0, 3.0 * scene.object.height_m)
    f = (k.height_px / 2.0) * top_h / reach
    k_top = CameraIntrinsics(
        fx=f,
        fy=f,
        cx=(k.height_px - 1) / 2.0,
        cy=(k.height_px - 1) / 2.0,
        width_px=k.height_px,
        height_px=k.height_px,
    )
    top_pose = world_from_camera([centre[0], centre[1], top_h], math.pi / 2, -math.pi / 2)
    size = (max(k.width_px, k_top.width_px), max(k.height_px, k_top.height_px))
    with SimWorld(scene, offscreen_size=size) as world:
        view = world.render(cam, k)
        top = world.render(top_pose, k_top, show_drone=False)
    left = view.image.copy()
    right = top.image.copy()
    truth = view.truth
    for uv, vis in zip(truth.markers_uv, truth.markers_visible, strict=True):
        if vis:
            cv2.circle(left, (round(uv[0]), round(uv[1])), 12, (255, 255, 255), 2, cv2.LINE_AA)
    mid = round(k.cx)
    cv2.line(left, (mid, 0), (mid, k.height_px - 1), (255, 255, 255), 1, cv2.LINE_AA)
    # Top view overlay: orbit circle, start pose and its heading, field of view edges.
    inv = np.linalg.inv(top_pose)

    def px(p: NDArray[np.float64]) -> tuple[int, int]:
        uv = k_top.project(transform_points(inv, np.asarray(p, float).reshape(1, 3)))[0]
        return round(uv[0]), round(uv[1])

    ring = [
        centre + scene.orbit_radius_m * np.array([math.cos(a), math.sin(a), 0.0])
        for a in np.linspace(0, 2 * math.pi, 120)
    ]
    pts = np.array([px(p) for p in ring], np.int32)
    cv2.polylines(right, [pts], True, (255, 255, 0), 2, cv2.LINE_AA)
    p0 = start.position_in_world.copy()
    p0[2] = 0.0
    heading = np.array([math.cos(start.yaw), math.sin(start.yaw), 0.0])
    for side in (-1.0, 1.0):
        a = start.yaw + side * spec.intrinsics.hfov / 2
        edge = p0 + 3.0 * reach * np.array([math.cos(a), math.sin(a), 0.0])
        cv2.line(right, px(p0), px(edge), (255, 255, 255), 1, cv2.LINE_AA)
    cv2.arrowedLine(right, px(p0), px(p0 + heading * reach * 0.4), (0, 200, 255), 3, cv2.LINE_AA)
    cv2.circle(right, px(p0), 9, (0, 120, 255), -1, cv2.LINE_AA)
    for i, m in enumerate(markers):
        cv2.putText(
            right,
            str(i),
            px(m + np.array([0.25, 0.25, 0.0])),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    canvas = np.full((size[1] + 30, k.width_px + k_top.width_px + 10, 3), 30, np.uint8)
    canvas[30 : 30 + k.height_px, : k.width_px] = left
    canvas[30 : 30 + k_top.height_px, k.width_px + 10 :] = right
    cv2.putText(
        canvas,
        f"{scene.name}: start view ({spec.name}, gimbal "
        f"{math.degrees(start.gimbal_pitch):.0f} deg)",
        (8, 21),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (235, 235, 235),
        1,
        cv2.LINE_AA,
    )
    cv2.putText(
        canvas,
        f"top view, north up, {2 * reach:.0f} m across",
        (k.width_px + 18, 21),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (235, 235, 235),
        1,
        cv2.LINE_AA,
    )
    summary = {
        "scene": scene.name,
        "object": f"{scene.object.kind} {scene.object.height_m:g} m",
        "markers": len(markers),
        "markers_in_start_view": int(truth.markers_visible.sum()),
        "object_in_start_view_frac": truth.object_visible_frac,
        "start_orbit_radius_m": scene.orbit_radius_m,
        "start_height_m": start.height_m,
        "start_gimbal_pitch_deg": math.degrees(start.gimbal_pitch),
        "start_heading_deg": (90.0 - math.degrees(start.yaw)) % 360.0,
    }
    return canvas, summary
