"""A scene, its lighting session and the renderer that draws them: what a window or an offscreen
render holds (moderngl).

:class:`SceneView` is glue with no policy of its own: the scene's probes go to the
:class:`~relightviewer.lighting.session.LightingSession`, its meshes and textures to the
:class:`~relightviewer.render.renderer.SceneRenderer`; a frame is ``lighting.resolve()`` drawn by
the renderer.  ``RenderSettings.probe`` (the probe switch) selects the session's lighting.
"""

from __future__ import annotations

from relightviewer.lighting.session import FrameLighting, LightingSession
from relightviewer.render.renderer import SceneRenderer
from relightviewer.render.settings import RenderSettings

__all__ = ["SceneView"]


class SceneView:
    """A :class:`SceneRenderer` and a :class:`LightingSession` over one scene.

    Parameters
    ----------
    ctx : moderngl.Context
    scene : Scene, optional
        Uploaded and its probes given to the session (:meth:`set_scene`).
    lighting : LightingSession, optional
        Default: a new session with ``session_options`` (``cube_size``, ``sh_window``).
    """

    def __init__(self, ctx, scene=None, *, lighting: LightingSession | None = None, **session_options) -> None:
        self.renderer = SceneRenderer(ctx)
        self.lighting = lighting if lighting is not None else LightingSession(**session_options)
        #: the lighting of the last frame drawn
        self.frame: FrameLighting | None = None
        self._uploaded_version = -1
        if scene is not None:
            self.set_scene(scene)

    @property
    def scene(self):
        return self.renderer.scene

    def set_scene(self, scene, *, keep_probes: bool = False) -> None:
        """Upload the scene's meshes and hand its probes to the session (see
        :meth:`LightingSession.set_scene`)."""
        self.renderer.set_scene(scene)
        self.lighting.set_scene(scene, keep=keep_probes)

    def prepare_occlusion(self, progress=None, levels: int | None = None):
        """The current scene's occlusion of its environment (CPU, worker-safe; cached by mesh:
        :func:`relightviewer.lighting.occlusion.scene_occlusion`), refined ``levels`` times near
        silhouettes (``None``: the library's default, none)."""
        from relightviewer.lighting.occlusion import scene_occlusion

        if self.renderer.scene is None:
            raise RuntimeError("no scene")
        return scene_occlusion(self.renderer.scene.parts, progress, levels=levels)

    def set_occlusion(self, occlusion) -> bool:
        """Draw the parts with ``occlusion`` (:meth:`prepare_occlusion`; ``None``: without)."""
        return self.renderer.set_occlusion(occlusion)

    def frame_lighting(self, settings: RenderSettings, *, wait_for_sun: bool = True) -> FrameLighting:
        """The session's lighting for a frame drawn with ``settings`` (``settings.probe`` selected)."""
        if settings.probe is not None and settings.probe != self.lighting.current:
            self.lighting.select(settings.probe)
        return self.lighting.resolve(settings.sun_shadows, wait_for_sun=wait_for_sun)

    def render(self, camera, settings: RenderSettings, width: int, height: int, fbo=None, viewport=None, *,
               wait_for_sun: bool = True):  # fmt: skip
        """Resolve the lighting and draw it (:meth:`SceneRenderer.render`, whose framebuffer is
        returned); :attr:`frame` holds the :class:`FrameLighting` drawn."""
        self.frame = self.frame_lighting(settings, wait_for_sun=wait_for_sun)
        if self.lighting.version != self._uploaded_version:  # every probe on the GPU before it is switched to
            self.renderer.environments.upload(self.lighting.environments())
            self._uploaded_version = self.lighting.version
        return self.renderer.render(camera, settings, width, height, self.frame, fbo=fbo, viewport=viewport)

    def read_hdr(self, max_size: int | None = None):
        return self.renderer.read_hdr(max_size)

    def read_ldr(self, settings: RenderSettings | None = None):
        return self.renderer.read_ldr(settings)

    def hdr_at(self, x: float, y: float):
        return self.renderer.hdr_at(x, y)

    @property
    def last_lighting(self) -> dict:
        return self.renderer.last_lighting

    @property
    def stats(self) -> dict:
        """GPU work (renderer) and CPU work (session) counters together."""
        return {**self.renderer.stats, **self.lighting.stats}

    def release(self) -> None:
        self.renderer.release()
