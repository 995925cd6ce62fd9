"""A scene at a glance: the start camera's view beside a top view with the plan drawn on it."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics, CameraSpec
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.telemetry import GroundTruth
from orbitscan.sim.scene import Scene

__all__ = ["render_preview"]

_WHITE = (255, 255, 255)
_TEXT = (235, 235, 235)
_TITLE_PX = 30  # title band above the two views
_GAP_PX = 10  # between the views


def render_preview(
    scene: Scene, spec: CameraSpec, *, width_px: int = 960
) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """Start view and top view side by side (RGB), and a summary of the scene.

    The start view uses the lens of ``spec`` (the scene's camera, looked up by the caller) at
    ``width_px``; the top view looks straight down from above the object, north up, with the
    balls, the start pose and its heading marked.
    """
    from orbitscan.sim.world import SimWorld  # heavy import

    k = spec.intrinsics.scaled(width_px, round(width_px * spec.height_px / spec.width_px))
    start = scene.start
    cam = world_from_camera(start.position_in_world, start.yaw, start.gimbal_pitch)
    reach = _reach_m(scene)
    k_top, top_pose = _top_camera(scene, k, reach)
    size = (max(k.width_px, k_top.width_px), max(k.height_px, k_top.height_px))
    with SimWorld(scene, offscreen_size=size) as world:
        view = world.render(cam, k)
        top = world.render(top_pose, k_top, show_drone=False)
    left = _mark_start_view(view.image.copy(), view.truth, k)
    right = _mark_top_view(top.image.copy(), scene, spec, k_top, top_pose, reach)
    canvas = np.full((size[1] + _TITLE_PX, k.width_px + k_top.width_px + _GAP_PX, 3), 30, np.uint8)
    canvas[_TITLE_PX : _TITLE_PX + k.height_px, : k.width_px] = left
    canvas[_TITLE_PX : _TITLE_PX + k_top.height_px, k.width_px + _GAP_PX :] = right
    _title(
        canvas,
        f"{scene.name}: start view ({spec.name}, gimbal "
        f"{math.degrees(start.gimbal_pitch):.0f} deg)",
        8,
    )
    _title(canvas, f"top view, north up, {2 * reach:.0f} m across", k.width_px + 18)
    return canvas, _summary(scene, view.truth)


def _reach_m(scene: Scene) -> float:
    """Half the top view's width: the farthest ball, the orbit or the object, with a margin."""
    markers = scene.markers_in_world()
    centre = scene.object_centre_in_world
    return (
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


def _top_camera(
    scene: Scene, k: CameraIntrinsics, reach: float
) -> tuple[CameraIntrinsics, NDArray[np.float64]]:
    """A square camera high above the object looking straight down, north up, ``reach`` metres
    from the centre to the image edge."""
    centre = scene.object_centre_in_world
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
    return k_top, top_pose


def _mark_start_view(
    image: NDArray[np.uint8], truth: GroundTruth, k: CameraIntrinsics
) -> NDArray[np.uint8]:
    """Rings round the visible balls and the image's vertical mid-line."""
    assert truth.markers_uv is not None and truth.markers_visible is not None
    for uv, vis in zip(truth.markers_uv, truth.markers_visible, strict=True):
        if vis:
            cv2.circle(image, (round(uv[0]), round(uv[1])), 12, _WHITE, 2, cv2.LINE_AA)
    mid = round(k.cx)
    cv2.line(image, (mid, 0), (mid, k.height_px - 1), _WHITE, 1, cv2.LINE_AA)
    return image


def _mark_top_view(
    image: NDArray[np.uint8],
    scene: Scene,
    spec: CameraSpec,
    k_top: CameraIntrinsics,
    top_pose: NDArray[np.float64],
    reach: float,
) -> NDArray[np.uint8]:
    """The orbit circle, the start pose with its heading and field-of-view edges, ball numbers."""
    inv = np.linalg.inv(top_pose)
    centre = scene.object_centre_in_world
    start = scene.start

    def px(p: NDArray[np.float64]) -> tuple[int, int]:
        uv = k_top.project(transform_points(inv, np.asarray(p, float).reshape(1, 3)))[0]
        return round(uv[0]), round(uv[1])

    ring = [
        centre + scene.orbit_radius_m * np.array([math.cos(a), math.sin(a), 0.0])
        for a in np.linspace(0, 2 * math.pi, 120)
    ]
    pts = np.array([px(p) for p in ring], np.int32)
    cv2.polylines(image, [pts], True, (255, 255, 0), 2, cv2.LINE_AA)
    p0 = start.position_in_world.copy()
    p0[2] = 0.0
    heading = np.array([math.cos(start.yaw), math.sin(start.yaw), 0.0])
    for side in (-1.0, 1.0):
        a = start.yaw + side * spec.intrinsics.hfov / 2
        edge = p0 + 3.0 * reach * np.array([math.cos(a), math.sin(a), 0.0])
        cv2.line(image, px(p0), px(edge), _WHITE, 1, cv2.LINE_AA)
    cv2.arrowedLine(image, px(p0), px(p0 + heading * reach * 0.4), (0, 200, 255), 3, cv2.LINE_AA)
    cv2.circle(image, px(p0), 9, (0, 120, 255), -1, cv2.LINE_AA)
    for i, m in enumerate(scene.markers_in_world()):
        cv2.putText(
            image,
            str(i),
            px(m + np.array([0.25, 0.25, 0.0])),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            _WHITE,
            1,
            cv2.LINE_AA,
        )
    return image


def _title(canvas: NDArray[np.uint8], text: str, x_px: int) -> None:
    cv2.putText(canvas, text, (x_px, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.6, _TEXT, 1, cv2.LINE_AA)


def _summary(scene: Scene, truth: GroundTruth) -> dict[str, Any]:
    start = scene.start
    assert truth.markers_visible is not None
    return {
        "scene": scene.name,
        "object": f"{scene.object.kind} {scene.object.height_m:g} m",
        "markers": len(scene.markers_in_world()),
        "markers_in_start_view": int(truth.markers_visible.sum()),
        "object_in_start_view_frac": truth.object_visible_frac,
        "start_orbit_radius_m": scene.orbit_radius_m,
        "start_height_m": start.height_m,
        "start_gimbal_pitch_deg": math.degrees(start.gimbal_pitch),
        "start_heading_deg": (90.0 - math.degrees(start.yaw)) % 360.0,
    }
