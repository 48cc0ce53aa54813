"""GPU side of the viewer (moderngl): shaders, textures, the scene renderer, headless render.

Importing this package does not import moderngl; :mod:`relightviewer.render.settings` and
:mod:`relightviewer.render.camera` are pure Python/numpy so GUI state can be tested without GL.
The GL pieces live in :mod:`relightviewer.render.renderer` (``SceneRenderer``),
:mod:`relightviewer.render.shaders` (``#include``/``#define`` preprocessor) and
:mod:`relightviewer.render.headless` (EGL context, one-call offscreen render);
:mod:`relightviewer.render.shadows` fits the sun's shadow-map projection (numpy).
"""

from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import MATERIAL_OVERRIDES, SHADINGS, TONEMAPS, WALL_MODES, RenderSettings

__all__ = ["OrbitCamera", "RenderSettings", "TONEMAPS", "SHADINGS", "WALL_MODES", "MATERIAL_OVERRIDES"]
