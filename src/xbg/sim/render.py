"""Offscreen rendering of the head RGB-D camera and a third-person view (MuJoCo, EGL).

The head camera renders square images at the dataset size with a 58 deg vertical field of
view, the RealSense D450's. A 640x480 RealSense frame goes through "shorter side to 224,
centre crop" in ingestion, which keeps the full vertical field and a 58 deg wide centre:
exactly what a square 58 deg camera sees, so simulated and real frames match in geometry.
Shadows, reflections and multisampling are off, and robot meshes in geom group 3 are not
drawn by the head camera (forearms and hands are), which is what makes >= 60 fps possible
on llvmpipe (feasibility.md §4).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from xbg.dataset.image import depth_m_to_mm
from xbg.sim.robot_model import COLLISION_GROUP, HIDDEN_GROUP
from xbg.spec.errors import XbgError


class RenderUnavailable(XbgError):
    """No OpenGL context could be made (set MUJOCO_GL=egl on a headless machine)."""


def _make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # mujoco raises several types depending on the GL backend
        raise RenderUnavailable(f"cannot create a {width}x{height} MuJoCo renderer ({exc}); MUJOCO_GL={os.environ.get('MUJOCO_GL')}") from exc
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return renderer


class HeadCamera:
    """RGB uint8 (S, S, 3) and depth uint16 mm (S, S) from camera ``head_cam``."""

    def __init__(self, model: mujoco.MjModel, size_px: int, *, show_robot: bool = False) -> None:
        self.size_px = size_px
        self.rgb_renderer = _make_renderer(model, size_px, size_px)
        self.depth_renderer = _make_renderer(model, size_px, size_px)
        self.depth_renderer.enable_depth_rendering()
        self.option = mujoco.MjvOption()
        self.option.geomgroup[HIDDEN_GROUP] = 1 if show_robot else 0
        self.option.geomgroup[COLLISION_GROUP] = 0
        self.camera = model.camera("head_cam").id

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        self.rgb_renderer.update_scene(data, camera=self.camera, scene_option=self.option)
        rgb = self.rgb_renderer.render().copy()
        self.depth_renderer.update_scene(data, camera=self.camera, scene_option=self.option)
        depth_m = self.depth_renderer.render()
        return rgb, depth_m_to_mm(depth_m)

    def close(self) -> None:
        self.rgb_renderer.close()
        self.depth_renderer.close()


class SideCamera:
    """A third-person RGB view from camera ``side_cam`` with every robot mesh drawn."""

    def __init__(self, model: mujoco.MjModel, height_px: int = 240, width_px: int = 320) -> None:
        self.renderer = _make_renderer(model, height_px, width_px)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[HIDDEN_GROUP] = 1
        self.option.geomgroup[COLLISION_GROUP] = 0
        self.camera = model.camera("side_cam").id

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera, scene_option=self.option)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()
