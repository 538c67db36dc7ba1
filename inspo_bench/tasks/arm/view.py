"""A robosuite task for people: a MuJoCo camera picture with the obstacle sphere shown (geom group 5, which no policy
camera draws), the end effector's executed path (grey) and the current plan's predicted path (blue)."""

from __future__ import annotations

import atexit
from typing import Any

import numpy as np

from inspo_bench.tasks.arm.sim import OBSTACLE_GROUP

CAMERA = "frontview"
PATH_RGBA = np.array([0.45, 0.45, 0.45, 1.0], dtype=np.float32)
PLAN_RGBA = np.array([0.15, 0.35, 0.95, 1.0], dtype=np.float32)
DOT_RADIUS = 0.012  # m


class OffscreenRenderers:
    """MuJoCo renderers of one model by size, made on first use and closed before EGL at exit (Mesa's
    software renderer here)."""

    def __init__(self, model: Any) -> None:
        self.model = model
        self.renderers: dict[int, Any] = {}

    def get(self, size: int) -> Any:
        import mujoco

        if size not in self.renderers:
            vis = self.model.vis.global_
            vis.offwidth, vis.offheight = max(vis.offwidth, size), max(vis.offheight, size)  # the offscreen buffer
            first = not self.renderers
            self.renderers[size] = mujoco.Renderer(self.model, size, size)
            if first:  # after MuJoCo's own EGL exit hook (made with the first renderer), so this one runs first
                atexit.register(self.close)
        return self.renderers[size]

    def close(self) -> None:
        """Free the renderers' GL buffers now (also what runs at exit); the object can then be collected."""
        for renderer in self.renderers.values():
            renderer.close()
        self.renderers.clear()
        atexit.unregister(self.close)
        self.renderers.clear()


def scene_option(shown: dict[int, int] | None = None) -> Any:
    """MuJoCo's visual options with robosuite's collision geoms (group 0) hidden, as its own renderer hides
    them, then the given geom groups switched on (1) or off (0)."""
    import mujoco

    option = mujoco.MjvOption()
    option.geomgroup[0] = 0
    for group, on in (shown or {}).items():
        option.geomgroup[group] = on
    return option


FAST_OFF = ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX")  # policy cameras: the software renderer's cost


def policy_renderers(model: Any) -> OffscreenRenderers:
    """Renderers for a policy's cameras, multisampling off (with FAST_OFF, what Mesa's software renderer costs
    least for: docs/tasks/can.md)."""
    model.vis.quality.offsamples = 0
    return OffscreenRenderers(model)


def policy_frame(renderers: OffscreenRenderers, data: Any, camera: str, size: int,
                 groups: dict[int, int] | None = None) -> np.ndarray:
    """One policy camera's frame of `data` (size x size RGB), shadows, reflections and skybox off."""
    import mujoco

    renderer = renderers.get(size)
    renderer.update_scene(data, camera=camera, scene_option=scene_option(groups))
    for flag in FAST_OFF:
        renderer.scene.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
    return renderer.render().copy()


class ArmView:
    """The people's camera, one renderer per size, reused for every frame."""

    def __init__(self) -> None:
        self.renderers: OffscreenRenderers | None = None

    def frame(self, env: Any, size: int, planned: np.ndarray | None, executed: np.ndarray) -> np.ndarray:
        model, data = env.sim.model._model, env.sim.data._data
        if self.renderers is None:
            self.renderers = OffscreenRenderers(model)
        renderer = self.renderers.get(size)
        renderer.update_scene(data, camera=CAMERA, scene_option=scene_option({OBSTACLE_GROUP: 1}))
        for points, rgba in ((executed, PATH_RGBA), (planned, PLAN_RGBA)):
            if points is not None:
                _add_dots(renderer.scene, np.asarray(points).reshape(-1, np.asarray(points).shape[-1])[:, :3], rgba)
        return renderer.render().copy()


def _add_dots(scene: Any, points: np.ndarray, rgba: np.ndarray) -> None:
    import mujoco

    size = np.array([DOT_RADIUS, 0.0, 0.0])
    for point in points:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, size,
                            np.asarray(point, dtype=np.float64), np.eye(3).ravel(), rgba)
        scene.ngeom += 1
