"""Simulator video frames of a scene's start orbit with the truth of every ball, for the marker
detector's tests and benchmark.

:func:`render_orbit_frames` flies no mission: it puts a :class:`SimVehicle` at the start height
and gimbal pitch at bearings around the orbit and renders through its renderer and camera model,
with each ball's projected centre, image radius and unoccluded fraction (from a segmentation
render), and the reference photo the mission calibrates from. :func:`score_orbit_frame` matches
detections to that truth.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.sim.camera import apply_photometrics
from orbitscan.sim.scene import Scene
from orbitscan.vehicles.sim import SimVehicle

__all__ = ["OrbitFrame", "render_orbit_frames", "score_orbit_frame"]


@dataclass(frozen=True, kw_only=True, slots=True)
class OrbitFrame:
    """A rendered video frame and the truth of every ball of the scene.

    ``markers_uv`` (N, 2): projected ball centres (px). ``radius_px`` (N,): image radius
    ``fx * R / depth``. ``visible_frac`` (N,): fraction of the ball's projected disc that shows
    the ball itself (0 outside the image or hidden, < 1 partly hidden or cut by the border).
    """

    image: NDArray[np.uint8]
    bearing_deg: float
    intrinsics: CameraIntrinsics  # of the video frame
    height_m: float
    gimbal_pitch: float
    markers_uv: NDArray[np.float64]
    radius_px: NDArray[np.float64]
    visible_frac: NDArray[np.float64]


def render_orbit_frames(
    scene: Scene,
    size: tuple[int, int],
    bearings_deg: tuple[float, ...],
    *,
    seed: int = 0,
    still_size: tuple[int, int] = (1600, 1200),
) -> tuple[NDArray[np.uint8], list[OrbitFrame]]:
    """Reference photo and video frames of ``scene``.

    Frames are taken on the start orbit (radius, height, gimbal pitch of ``scene.start``) at the
    compass ``bearings_deg`` from the object, facing it, through the simulator's renderer and
    camera model (glare, exposure, noise, video JPEG), without motion blur. The reference photo
    is :meth:`SimVehicle.reference_photo` at ``still_size``.
    """
    veh = SimVehicle(scene, seed=seed, video_size=size, still_size=still_size, shadow_size=4096)
    try:
        ref = asyncio.run(veh.reference_photo()).image
        rng = np.random.default_rng(seed)
        frames = [_orbit_frame(veh, scene, rng, bearing) for bearing in bearings_deg]
        return ref, frames
    finally:
        asyncio.run(veh.close())


def _orbit_frame(
    veh: SimVehicle, scene: Scene, rng: np.random.Generator, bearing: float
) -> OrbitFrame:
    """The video frame at compass ``bearing`` from the object, and its balls' truth."""
    k = veh.video_intrinsics
    world = veh.world
    st = scene.start
    c = scene.object_centre_in_world
    r_orbit = scene.orbit_radius_m
    markers = scene.markers_in_world()
    sun = scene.sun.direction_to_sun
    b = math.radians(90.0 - bearing)  # compass bearing -> ENU angle
    pos = c + np.array([r_orbit * math.cos(b), r_orbit * math.sin(b), st.height_m])
    yaw = math.atan2(c[1] - pos[1], c[0] - pos[0])
    pose = world_from_camera(pos, yaw, st.gimbal_pitch)
    res = world.render(pose, k, segmentation=True)
    d_cam = pose[:3, :3].T @ sun
    off_axis = math.acos(max(-1.0, min(1.0, float(d_cam[2]))))
    sun_uv = None
    if d_cam[2] > 0:
        uv = k.project(d_cam.reshape(1, 3) * 1e4)[0]
        sun_uv = (float(uv[0]), float(uv[1]))
    image, _jpeg, _gain = apply_photometrics(
        res.image, rng, veh.photometrics, sun_uv=sun_uv, sun_off_axis=off_axis, still=False
    )
    cam = np.linalg.inv(pose)
    pc = markers @ cam[:3, :3].T + cam[:3, 3]
    uv = res.truth.markers_uv
    rad = k.fx * scene.marker_radius_m / np.maximum(pc[:, 2], 1e-6)
    frac = np.zeros(len(markers))
    assert res.geom_ids is not None
    h, w = res.geom_ids.shape
    yy, xx = np.mgrid[0:h, 0:w]
    for i in range(len(markers)):
        if pc[i, 2] <= 0:
            continue
        disc = (xx - uv[i, 0]) ** 2 + (yy - uv[i, 1]) ** 2 <= (0.8 * rad[i]) ** 2
        n_all = math.pi * (0.8 * rad[i]) ** 2
        own = disc & (res.geom_ids == int(world.marker_geom_ids[i]))
        frac[i] = min(1.0, float(own.sum()) / max(n_all, 1.0))
    return OrbitFrame(
        image=image,
        bearing_deg=float(bearing),
        intrinsics=k,
        height_m=float(st.height_m),
        gimbal_pitch=float(st.gimbal_pitch),
        markers_uv=np.asarray(uv, float),
        radius_px=rad,
        visible_frac=frac,
    )


def score_orbit_frame(
    frame: OrbitFrame,
    centres_uv: NDArray[np.float64],
    *,
    min_radius_px: float = 3.0,
    min_visible_frac: float = 0.9,
    tol_px: float = 3.0,
) -> tuple[int, int, int, list[float]]:
    """Match detected centres (M, 2) to the balls of ``frame``.

    A ball counts as required when its image radius is >= ``min_radius_px`` and at least
    ``min_visible_frac`` of its disc shows; detections within ``tol_px`` of any ball that shows
    at all are not false positives. Returns (required found, required, false positives, centre
    errors of the required balls found).
    """
    c = np.asarray(centres_uv, float).reshape(-1, 2)
    uv = frame.markers_uv
    shows = frame.visible_frac > 0.05
    req = (frame.radius_px >= min_radius_px) & (frame.visible_frac >= min_visible_frac)
    used = np.zeros(len(c), bool)
    errors: list[float] = []
    for i in np.flatnonzero(shows):
        if len(c) == 0:
            break
        d = np.hypot(c[:, 0] - uv[i, 0], c[:, 1] - uv[i, 1])
        j = int(np.argmin(d))
        if d[j] < tol_px:
            used[j] = True
            if req[i]:
                errors.append(float(d[j]))
    return len(errors), int(req.sum()), int((~used).sum()), errors
