"""The MuJoCo world of a scene: MJCF building, model, and an offscreen renderer for any pose.

``SimWorld(scene).render(world_from_camera, intrinsics)`` draws the scene through a pinhole
camera given in the OpenCV optical frame, with the exact intrinsics (MuJoCo's camera
``sensorsize``/``focal``/``principal`` attributes, so non-square pixels and an off-centre
principal point are honoured), and returns the image and the ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import mujoco
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.telemetry import GroundTruth
from orbitscan.sim import objects, textures
from orbitscan.sim.drone.airframe import drone_mjcf
from orbitscan.sim.drone.params import QuadrotorParams
from orbitscan.sim.object_mesh import build_object_mesh, object_vertices_in_world
from orbitscan.sim.scene import Scene
from orbitscan.sim.target import TARGET_BODY, CarTarget, target_mjcf

__all__ = [
    "RenderResult",
    "SimWorld",
    "build_mjcf",
    "compile_model",
    "look_at",
]

# MuJoCo cameras look along -z with +y up; the optical frame looks along +z with +y down.
_MJCAM_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])
_VIEW = "view"
_DRONE_GROUP = 3
_GROUND_GRID_M = 0.1  # the ground plane's grid spacing (geom size[2]; MuJoCo caps it at 200x200)
# The fast renderer's ground grid (m). The plane is lit by a directional sun with no specular,
# so a coarse grid shades it the same; its texture coordinates and fog interpolate exactly
# across the larger quads. MuJoCo's fine grid (200 x 200 quads, 80,000 triangles) cost ~40 % of
# a 640x480 fast frame on llvmpipe; the coarse one changes a few pixels of the horizon only.
_FAST_GROUND_GRID_M = 10.0


def _nearest_mip_level(renderer: mujoco.Renderer, model: mujoco.MjModel) -> None:
    """Sample the 2D textures of ``renderer``'s GL context from the nearest mip level
    (``GL_LINEAR_MIPMAP_NEAREST``) instead of blending two (MuJoCo's
    ``GL_LINEAR_MIPMAP_LINEAR``): ~18 % less CPU of a 640x480 fast frame on llvmpipe, the
    textures' pixels 0.6 grey levels apart on average."""
    from OpenGL import GL  # after the renderer: MuJoCo chose PyOpenGL's platform (EGL)

    gl_context = getattr(renderer, "_gl_context", None)
    if gl_context is not None:
        gl_context.make_current()
    textures = renderer._mjr_context.texture
    for i in range(model.ntex):
        if int(model.tex_type[i]) == int(mujoco.mjtTexture.mjTEXTURE_2D):
            GL.glBindTexture(GL.GL_TEXTURE_2D, int(textures[i]))
            GL.glTexParameteri(
                GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_NEAREST
            )
    GL.glBindTexture(GL.GL_TEXTURE_2D, 0)


@lru_cache(maxsize=4)
def _ground_texture(kind: str, size_px: int, seed: int) -> NDArray[np.uint8]:
    return textures.ground_texture(kind, size_px, seed=seed)


def _f(v: float) -> str:
    return f"{v:.6g}"


def _vec(v: NDArray[np.float64] | tuple[float, ...] | list[float]) -> str:
    return " ".join(_f(float(x)) for x in v)


def _distractor_geoms(scene: Scene) -> str:
    out = []
    for i, d in enumerate(scene.distractors):
        rgba = _vec([c / 255.0 for c in d.rgb] + [1.0])
        x, y = d.position
        yaw = d.yaw_deg
        parts = [f'<body name="distractor{i}" pos="{_f(x)} {_f(y)} 0" euler="0 0 {_f(yaw)}">']
        if d.kind == "car":
            parts += [
                f'<geom type="box" size="2.1 0.9 0.35" pos="0 0 0.55" rgba="{rgba}" material="paint"/>',
                f'<geom type="box" size="1.1 0.8 0.3" pos="-0.2 0 1.15" rgba="{rgba}" material="paint"/>',
                '<geom type="box" size="0.5 0.78 0.22" pos="0.75 0 1.1" rgba="0.2 0.25 0.3 1" material="paint"/>',
            ]
            for wx in (-1.3, 1.3):
                for wy in (-0.85, 0.85):
                    parts.append(
                        f'<geom type="cylinder" size="0.33 0.12" pos="{wx} {wy} 0.33" '
                        'euler="90 0 0" rgba="0.08 0.08 0.08 1" material="paint"/>'
                    )
        elif d.kind == "bench":
            parts += [
                f'<geom type="box" size="0.9 0.22 0.03" pos="0 0 0.45" rgba="{rgba}" material="paint"/>',
                f'<geom type="box" size="0.9 0.03 0.2" pos="0 0.22 0.75" rgba="{rgba}" material="paint"/>',
            ]
            for lx in (-0.8, 0.8):
                parts.append(
                    f'<geom type="box" size="0.03 0.2 0.22" pos="{lx} 0 0.22" '
                    'rgba="0.2 0.2 0.2 1" material="paint"/>'
                )
        else:  # sign: a red octagon-ish plate on a pole
            parts += [
                '<geom type="cylinder" size="0.03 1.1" pos="0 0 1.1" rgba="0.6 0.6 0.6 1" material="paint"/>',
                f'<geom type="cylinder" size="0.35 0.015" pos="0 0.05 2.2" euler="90 0 0" rgba="{rgba}" material="paint"/>',
            ]
        parts.append("</body>")
        out.append("".join(parts))
    return "".join(out)


def _shadow_half_m(scene: Scene) -> float:
    """Half the sun's shadow box (m), centred on the line through the light's pos.

    The box covers what casts shadows onto the ground near the object (object, balls,
    distractors) and the shadows' length; a tight box keeps shadow texels small.
    """
    obj = scene.object
    reach = obj.radius_m
    if len(scene.markers_in_world()):
        reach = max(
            reach,
            float(
                np.max(
                    np.linalg.norm(
                        scene.markers_in_world()[:, :2] - scene.object_centre_in_world[:2], axis=1
                    )
                )
            ),
        )
    for d in scene.distractors:
        reach = max(
            reach, float(np.hypot(*(np.array(d.position) - scene.object_centre_in_world[:2]))) + 2.5
        )
    tan_el = max(math.tan(math.radians(scene.sun.elevation_deg)), 0.2)
    # Beyond the box's edge the ground gets speckled (shadow-map clamping): at least 20 m, and
    # distance fog fades what lies further out.
    return max(20.0, reach + min(obj.height_m / tan_el, 3.0 * obj.height_m) + 5.0)


def build_mjcf(
    scene: Scene,
    mesh: objects.TexturedMesh,
    *,
    quad: QuadrotorParams | None = None,
    physics_hz: float = 200.0,
    offscreen_size: tuple[int, int] = (1600, 1200),
    shadow_size: int = 8192,
    multisamples: int = 4,
    car: CarTarget | None = None,
) -> str:
    """MJCF text of a scene with the drone in it, without the object mesh and the textures
    (:func:`compile_model` adds those from arrays: no image files are encoded). ``car``
    adds the car's mocap body (without one the text is that of the scene alone)."""
    quad = quad or QuadrotorParams()
    sun = scene.sun
    g = scene.ground
    obj = scene.object
    extent = 20.0
    shadow_half = _shadow_half_m(scene)
    target = scene.object_centre_in_world
    to_sun = sun.direction_to_sun
    light_pos = target + to_sun * (shadow_half + obj.height_m + 20.0)
    amb = sun.ambient
    diffuse = sun.intensity
    body_xml, act_xml = drone_mjcf(quad)
    markers = scene.markers_in_world()
    mrgba = _vec([c / 255.0 for c in scene.marker_rgb] + [1.0])
    marker_geoms = "".join(
        f'<geom name="marker{i}" type="sphere" size="{_f(scene.marker_radius_m)}" '
        f'pos="{_vec(p)}" rgba="{mrgba}" material="ball"/>'
        for i, p in enumerate(markers)
    )
    w, h = offscreen_size
    tile = g.tile_m
    xml = f"""
<mujoco model="orbitscan-{scene.name}">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{_f(1.0 / physics_hz)}" gravity="0 0 -9.81" integrator="implicitfast"/>
  <statistic extent="{_f(extent)}" center="{_vec(target)}"/>
  <visual>
    <global offwidth="{w}" offheight="{h}" fovy="60"/>
    <quality shadowsize="{shadow_size}" offsamples="{multisamples}"/>
    <headlight ambient="{_f(amb)} {_f(amb)} {_f(amb)}" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="{_f(0.05 / extent)}" zfar="{_f(2000.0 / extent)}"
         shadowclip="{_f(shadow_half / extent)}" shadowscale="0.6" haze="0.15"
         fogstart="{_f(25.0 / extent)}" fogend="{_f(400.0 / extent)}"/>
    <rgba haze="0.85 0.9 0.97 1" fog="0.78 0.85 0.95 1"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.92"
             rgb2="0.95 0.97 1.0" width="512" height="512"/>
    <material name="ground" texture="ground" texrepeat="{_f(1.0 / tile)} {_f(1.0 / tile)}"
              texuniform="true" specular="0" shininess="0" reflectance="0"/>
    <material name="object" texture="object" specular="0" shininess="0" reflectance="0"/>
    <material name="ball" rgba="{mrgba}" specular="0.25" shininess="0.3" reflectance="0"/>
    <material name="paint" specular="0.3" shininess="0.5" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" castshadow="{"true" if sun.shadows else "false"}"
           pos="{_vec(light_pos)}" dir="{_vec(-to_sun)}" diffuse="{_f(diffuse)} {_f(diffuse)} {_f(diffuse * 0.97)}"
           specular="0.1 0.1 0.1" ambient="0 0 0"/>
    <geom name="ground" type="plane" size="{_f(g.size_m / 2)} {_f(g.size_m / 2)} {_f(_GROUND_GRID_M)}"
          material="ground" friction="1 0.01 0.001"/>
    {marker_geoms}
    {_distractor_geoms(scene)}{target_mjcf(car) if car is not None else ""}
    {body_xml}
    <body name="viewer" mocap="true" pos="0 0 10">
      <camera name="{_VIEW}" mode="fixed" sensorsize="4000 3000" resolution="4000 3000"
              focal="2340 2380" principal="0 0"/>
    </body>
  </worldbody>
  <actuator>{act_xml}</actuator>
</mujoco>
"""
    return xml


def compile_model(scene: Scene, mesh: objects.TexturedMesh, xml: str) -> mujoco.MjModel:
    """Compile the MJCF of :func:`build_mjcf` plus the ground texture, object texture and mesh."""
    spec = mujoco.MjSpec.from_string(xml)
    g = scene.ground
    ground = _ground_texture(g.texture, g.texture_px, scene.seed + 101)
    for name, image in (("ground", ground), ("object", mesh.texture)):
        tex = spec.add_texture(
            name=name,
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=int(image.shape[1]),
            height=int(image.shape[0]),
            nchannel=3,
        )
        tex.data = np.ascontiguousarray(image).tobytes()
    m = spec.add_mesh(name="object")
    m.uservert = mesh.vertices.ravel()
    m.userface = mesh.faces.ravel()
    m.usertexcoord = mesh.uv.ravel()
    m.userfacetexcoord = mesh.faces.ravel()
    yaw = math.radians(scene.object.yaw_deg)
    spec.worldbody.add_geom(
        name="object",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="object",
        material="object",
        pos=scene.object_centre_in_world.tolist(),
        quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
    )
    return spec.compile()


@dataclass(frozen=True, kw_only=True, slots=True)
class RenderResult:
    image: NDArray[np.uint8]  # (H, W, 3) RGB
    truth: GroundTruth
    depth_m: NDArray[np.float32] | None = None  # (H, W) distance along the optical axis
    geom_ids: NDArray[np.int32] | None = None  # (H, W) MuJoCo geom id per pixel, -1 = sky


class SimWorld:
    """Model, physics data and renderers of one scene. Create once: compiling takes ~1 s.

    Parameters
    ----------
    scene
        The resolved scene.
    offscreen_size
        Largest (width, height) that will be rendered (the offscreen buffer is this big).
    physics_hz
        Physics rate; the drone controller runs every step.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        offscreen_size: tuple[int, int] = (1600, 1200),
        physics_hz: float = 200.0,
        quad: QuadrotorParams | None = None,
        shadow_size: int = 8192,
        target: CarTarget | None = None,
    ) -> None:
        if physics_hz < 50 or physics_hz > 2000:
            raise ValueError(f"physics_hz must be in [50, 2000], got {physics_hz}")
        self.scene = scene
        self.quad = quad or QuadrotorParams()
        self.mesh = build_object_mesh(scene)
        xml = build_mjcf(
            scene,
            self.mesh,
            quad=self.quad,
            physics_hz=physics_hz,
            offscreen_size=offscreen_size,
            shadow_size=shadow_size,
            car=target,
        )
        self.target = target
        self.xml = xml
        self.model = compile_model(scene, self.mesh, xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self._rdata = mujoco.MjData(self.model)
        self.offscreen_size = offscreen_size
        self._renderers: dict[tuple[int, int, bool], mujoco.Renderer] = {}  # w, h, fast
        self._cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, _VIEW)
        self._viewer_mocap = int(
            self.model.body_mocapid[
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "viewer")
            ]
        )
        self._drone_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "drone")
        self._ground_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        self._target_body = -1
        self._target_mocap = -1
        if target is not None:
            self._target_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, TARGET_BODY)
            self._target_mocap = int(self.model.body_mocapid[self._target_body])
        self.marker_geom_ids = np.array(
            [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"marker{i}")
                for i in range(len(scene.markers_in_world()))
            ],
            dtype=int,
        )
        rng = np.random.default_rng(0)
        verts = object_vertices_in_world(scene, self.mesh.vertices)
        k = min(len(verts), 2000)
        self._object_samples = verts[rng.choice(len(verts), size=k, replace=False)]

    # --- rendering -----------------------------------------------------------------------
    def _renderer(self, width: int, height: int, fast: bool = False) -> mujoco.Renderer:
        ow, oh = self.offscreen_size
        if width > ow or height > oh:
            raise ValueError(
                f"render size {width}x{height} exceeds the offscreen buffer {ow}x{oh}; "
                "create SimWorld with a larger offscreen_size"
            )
        key = (width, height, fast)
        if key not in self._renderers:
            # The GL context sizes its offscreen buffers from the model's offwidth/offheight:
            # give each renderer a buffer of its own size, not the largest one.
            # The shadow map likewise: about 2.5 shadow texels per image pixel across, so small
            # live frames do not pay for the full-resolution stills' shadow map.
            # The fast renderer also builds its ground plane's display list on a coarse grid,
            # and samples its textures from the nearest mip level.
            g = self.model.vis.global_
            q = self.model.vis.quality
            full_shadow, samples = int(q.shadowsize), int(q.offsamples)
            ground = self.model.geom_size[self._ground_geom]
            grid = float(ground[2])
            want = 1 << math.ceil(math.log2(2.5 * max(width, height)))
            g.offwidth, g.offheight = width, height
            q.shadowsize = min(full_shadow, max(1024, want))
            if fast:  # no multisampling (render(fast=True) also drops the shadows)
                q.offsamples = 0
                q.shadowsize = 0  # so no shadow map either (16 MB at 640x480; same pixels)
                ground[2] = _FAST_GROUND_GRID_M
            try:
                renderer = mujoco.Renderer(self.model, height=height, width=width)
            finally:
                g.offwidth, g.offheight = ow, oh
                q.shadowsize, q.offsamples = full_shadow, samples
                ground[2] = grid
            if fast:
                _nearest_mip_level(renderer, self.model)
            self._renderers[key] = renderer
        return self._renderers[key]

    def _set_camera(self, world_from_camera: NDArray[np.float64], k: CameraIntrinsics) -> None:
        cid = self._cam_id
        m = self.model
        # Intrinsics in pixel units: sensor = image size, focal = fx, fy. MuJoCo's principal
        # offset moves the frustum, so the image content moves the other way (checked by
        # rendering: tests/sim/test_world.py).
        m.cam_sensorsize[cid] = [k.width_px, k.height_px]
        m.cam_resolution[cid] = [k.width_px, k.height_px]
        m.cam_intrinsic[cid] = [
            k.fx,
            k.fy,
            -(k.cx - (k.width_px - 1) / 2.0),
            -(k.cy - (k.height_px - 1) / 2.0),
        ]
        rot = np.asarray(world_from_camera, float)[:3, :3] @ _MJCAM_FROM_OPTICAL
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.reshape(-1))
        self._rdata.mocap_pos[self._viewer_mocap] = np.asarray(world_from_camera)[:3, 3]
        self._rdata.mocap_quat[self._viewer_mocap] = quat

    def sync_from_physics(self) -> None:
        """Copy the physics state (the drone's pose) into the render data."""
        self._rdata.qpos[:] = self.data.qpos
        self._rdata.time = self.data.time
        if self.target is not None:  # the car where its route has it at this time
            st = self.target.state_at(float(self.data.time))
            h = st.heading
            self._rdata.mocap_pos[self._target_mocap] = [*st.position_in_world, 0.0]
            self._rdata.mocap_quat[self._target_mocap] = [math.cos(h / 2), 0, 0, math.sin(h / 2)]

    def render(
        self,
        world_from_camera: NDArray[np.float64],
        intrinsics: CameraIntrinsics,
        *,
        show_drone: bool = False,
        depth: bool = False,
        segmentation: bool = False,
        truth: bool = True,
        fast: bool = False,
    ) -> RenderResult:
        """Render the scene from a camera pose (4x4, OpenCV optical frame, world ENU).

        The renderer is a pinhole: intrinsics with lens distortion are refused (ValueError).
        ``depth`` adds the depth map (m), ``segmentation`` the geom id of every pixel.
        ``fast`` draws without shadows and without anti-aliasing: ~6x less CPU with the
        software renderer at 640x480 (benchmarks/sim_speed.py), a different image (shading of
        the balls and the ground under them; edges not smoothed; textures from the nearest mip
        level), and the ground plane drawn on a coarse grid (the same pixels but a few on the
        horizon).
        """
        k = intrinsics
        if k.has_distortion:
            raise ValueError(
                "the simulator renders pinhole cameras only; use intrinsics with "
                "k1 = k2 = p1 = p2 = 0"
            )
        self.sync_from_physics()
        self._set_camera(world_from_camera, k)
        mujoco.mj_forward(self.model, self._rdata)
        r = self._renderer(k.width_px, k.height_px, fast)
        opt = mujoco.MjvOption()
        opt.geomgroup[_DRONE_GROUP] = 1 if show_drone else 0
        r.update_scene(self._rdata, camera=_VIEW, scene_option=opt)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_FOG] = 1
        if fast:
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        image = r.render()  # a new array each call
        depth_m = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(self._rdata, camera=_VIEW, scene_option=opt)
            d = r.render().copy()
            r.disable_depth_rendering()
            depth_m = d.astype(np.float32)
        geom_ids = None
        if segmentation:
            r.enable_segmentation_rendering()
            r.update_scene(self._rdata, camera=_VIEW, scene_option=opt)
            seg = r.render().copy()
            r.disable_segmentation_rendering()
            # channel 0: object id, channel 1: object type (mjOBJ_GEOM = 5)
            geom_ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
            geom_ids = geom_ids.astype(np.int32)
        gt = (
            self.ground_truth(world_from_camera, k)
            if truth
            else GroundTruth(world_from_camera=np.asarray(world_from_camera, float).copy())
        )
        return RenderResult(image=image, truth=gt, depth_m=depth_m, geom_ids=geom_ids)

    def truth_now(
        self, world_from_camera: NDArray[np.float64], intrinsics: CameraIntrinsics
    ) -> GroundTruth:
        """The ground truth :meth:`render` returns for this pose now, without rendering."""
        self.sync_from_physics()
        self._set_camera(world_from_camera, intrinsics)
        mujoco.mj_forward(self.model, self._rdata)
        return self.ground_truth(world_from_camera, intrinsics)

    def ground_truth(
        self, world_from_camera: NDArray[np.float64], k: CameraIntrinsics
    ) -> GroundTruth:
        """Projected ball centres, their visibility (in frame and not hidden), object in view."""
        t = np.asarray(world_from_camera, float)
        cam_from_world = np.linalg.inv(t)
        markers = self.scene.markers_in_world()
        pc = markers @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        uv = k.project(pc) if len(markers) else np.empty((0, 2))
        visible = np.zeros(len(markers), dtype=bool)
        origin = t[:3, 3].copy()
        geomid = np.zeros(1, dtype=np.int32)
        for i, p in enumerate(markers):
            if not (pc[i, 2] > 0 and k.in_image(uv[i : i + 1])[0]):
                continue
            vec = p - origin
            dist = float(np.linalg.norm(vec))
            d = mujoco.mj_ray(
                self.model, self._rdata, origin, vec / dist, None, 1, self._drone_body, geomid
            )
            visible[i] = int(geomid[0]) == int(self.marker_geom_ids[i]) or d < 0
        ps = self._object_samples @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        inside = (ps[:, 2] > 0) & k.in_image(k.project(ps))
        truth = GroundTruth(
            world_from_camera=t.copy(),
            markers_uv=uv,
            markers_visible=visible,
            markers_in_world=markers,
            object_visible_frac=float(np.mean(inside)),
        )
        if self.target is None:
            return truth
        return self._target_truth(truth, t, k)

    def _target_truth(
        self, truth: GroundTruth, world_from_camera: NDArray[np.float64], k: CameraIntrinsics
    ) -> GroundTruth:
        """The car's centre, its projection, and whether it is in frame and not hidden."""
        assert self.target is not None
        centre = self.target.centre_at(float(self._rdata.time))
        cam_from_world = np.linalg.inv(world_from_camera)
        pc = cam_from_world[:3, :3] @ centre + cam_from_world[:3, 3]
        uv = k.project(pc.reshape(1, 3))[0]
        visible = bool(pc[2] > 0 and k.in_image(uv.reshape(1, 2))[0])
        if visible:
            origin = world_from_camera[:3, 3].copy()
            vec = centre - origin
            geomid = np.zeros(1, dtype=np.int32)
            mujoco.mj_ray(
                self.model,
                self._rdata,
                origin,
                vec / np.linalg.norm(vec),
                None,
                1,
                self._drone_body,
                geomid,
            )
            hit = int(geomid[0])
            visible = hit < 0 or int(self.model.geom_bodyid[hit]) == self._target_body
        return replace(truth, target_in_world=centre, target_uv=uv, target_visible=visible)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def look_at(
    eye_in_world: NDArray[np.float64] | list[float],
    target_in_world: NDArray[np.float64] | list[float],
) -> NDArray[np.float64]:
    """world_from_camera (optical frame) for a camera at ``eye`` looking at ``target``, level."""
    eye = np.asarray(eye_in_world, float)
    z = np.asarray(target_in_world, float) - eye
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0])
    if abs(z @ up) > 0.999:
        up = np.array([0.0, 1.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, y, z])
    t[:3, 3] = eye
    return t
