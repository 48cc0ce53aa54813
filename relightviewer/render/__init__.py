"""GPU side of the viewer (moderngl): what draws a scene lit by a lighting session.

GL code:

- :mod:`.renderer` — :class:`~relightviewer.render.renderer.SceneRenderer`: draws a scene lit by
  one :class:`~relightviewer.lighting.session.FrameLighting` (it decides nothing about lighting);
- :mod:`.programs` (compiled variants, strict uniforms), :mod:`.targets` (HDR/LDR frame targets,
  read-back), :mod:`.textures` (base textures), :mod:`.meshes` (vertex buffers),
  :mod:`.environments` (environment cubes uploaded from the session's values);
- :mod:`.view` — :class:`~relightviewer.render.view.SceneView`: renderer + lighting session;
- :mod:`.headless` — the EGL context and the one-call offscreen render of ``relightviewer render``.

CPU modules that live here because they exist only to feed the GPU (none imports moderngl, so
GUI state and tests use them without a context):

- :mod:`.camera` — the orbit camera's view/projection matrices (uploaded as ``mat4`` uniforms);
- :mod:`.settings` — :class:`RenderSettings`, what a frame is drawn with (the panel edits it);
- :mod:`.shaders` — the GLSL preprocessor: ``#include``, variant ``#define`` s, declared uniforms;
- :mod:`.shadows` — the sun's shadow-map projection fit and the shadow-caster rule;
- :mod:`.tonemap` — the tone-mapper id table the shaders are compiled with, and its numpy twin.

Importing this package does not import moderngl.
"""

from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import MATERIAL_OVERRIDES, SHADINGS, TONEMAPS, WALL_MODES, RenderSettings

__all__ = ["OrbitCamera", "RenderSettings", "TONEMAPS", "SHADINGS", "WALL_MODES", "MATERIAL_OVERRIDES"]
