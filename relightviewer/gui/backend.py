"""The viewer's scene backend: the :class:`~relightviewer.gui.state.SceneBackend` protocol over GL.

A thin adaptor: the lighting is the :class:`~relightviewer.lighting.session.LightingSession`
(GL-free, shared with the panel through :attr:`RendererBackend.lighting`), the drawing is the
:class:`~relightviewer.render.renderer.SceneRenderer`, both held by a
:class:`~relightviewer.render.view.SceneView`.  The ``prepare_*`` methods are the CPU halves of
loading (reading files, decoding textures, trimesh) and run in background jobs; the other methods
apply their results on the main thread.  A failed prepare never touches the scene.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np

from relightviewer.render.camera import OrbitCamera
from relightviewer.scene import Material, Scene, default_scene, load_model, load_scene, load_texture

__all__ = ["RendererBackend"]


class RendererBackend:
    """The scene of the window: a :class:`~relightviewer.render.view.SceneView` over ``ctx``.

    Parameters
    ----------
    ctx : moderngl.Context
        The window's context.
    scene : Scene, optional
        The initial scene (default: :func:`relightviewer.scene.default_scene`).
    """

    def __init__(self, ctx, scene: Scene | None = None):
        from relightviewer.render.view import SceneView

        self.view = SceneView(ctx, scene if scene is not None else default_scene())
        self.renderer = self.view.renderer
        #: the one lighting state (probes, blend, time of day, sun splits)
        self.lighting = self.view.lighting
        #: bumped on every upload: the window re-reads the HDR value under the cursor
        self.revision = 0

    @property
    def scene(self) -> Scene:
        return self.renderer.scene

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.scene.bounds(focus_only=True)

    def framed_camera(self) -> OrbitCamera:
        """A camera framing the model (the home pose the reset button returns to)."""
        camera = OrbitCamera()
        camera.frame(*self.bounds())
        return camera

    # -- models --------------------------------------------------------------------------------
    def prepare_model(self, path: Path, progress) -> Scene:
        """Read a model (OBJ/glTF/GLB/PLY) or a scene (folder or scene.json) (worker thread)."""
        path = Path(path)
        progress(0.0, f"reading {path.name}")
        scene = load_scene(path) if path.is_dir() or path.suffix.lower() == ".json" else load_model(path)
        progress(1.0, "ready to upload")
        return scene

    def set_model(self, scene: Scene) -> None:
        """Show a new model: its meshes replace the old ones; a model with probes brings its own
        lighting, one without keeps the current lighting and the old probes selectable."""
        self.view.set_scene(scene)
        self.revision += 1

    # -- occlusion -----------------------------------------------------------------------------
    def prepare_occlusion(self, scene: Scene, progress, levels: int = 0):
        """The model's occlusion of its environment refined ``levels`` times (worker thread;
        cached by mesh); a refined one with its share tables built here, not on a frame."""
        from relightviewer.lighting.occlusion import scene_occlusion, with_shares
        from relightviewer.progress import sub_range

        if not levels:
            return scene_occlusion(scene.parts, progress, levels=0)
        occ = scene_occlusion(scene.parts, sub_range(progress, 0.0, 0.9), levels=levels)
        return with_shares(occ, sub_range(progress, 0.9, 1.0))

    def set_occlusion(self, prepared) -> bool:
        """Draw the parts with it; ignored (False) when the scene changed meanwhile."""
        applied = self.view.set_occlusion(prepared)
        self.revision += 1
        return applied

    # -- wall textures -------------------------------------------------------------------------
    def prepare_texture(self, path: Path, progress) -> np.ndarray:
        progress(0.0, f"reading {Path(path).name}")
        return self.prepare_texture_array(load_texture(path), progress)

    def prepare_texture_array(self, image, progress) -> np.ndarray:
        from relightviewer.validate import check_image

        return np.ascontiguousarray(check_image(image, "the texture"))

    def set_wall_texture(self, slot: str, image: np.ndarray) -> None:
        """Put ``image`` into the ``slot`` of every texture set of the scene (the wall switch);
        a model without texture sets gets it as every part's base texture (``texture`` slot)."""
        self.renderer.set_wall_texture(slot, image)
        self.revision += 1

    # -- per-part materials --------------------------------------------------------------------
    def part_materials(self) -> list[tuple[str, Material]]:
        """``[(part name, Material), ...]`` in draw order."""
        scene = self.renderer.scene
        return [(p.name, p.material) for p in scene.parts] if scene is not None else []

    def set_part_material(self, index: int, material: Material) -> None:
        """Give part ``index`` a new material (its shader variant is compiled first: a failure
        leaves the part as it was); shows on the next frame."""
        self.renderer.set_part_material(int(index), material)
        self.revision += 1

    def scene_snapshot(self) -> Scene | None:
        """A copy of the scene as shown, safe to read in a worker thread (saving) while the panel
        edits materials or textures: new Part / TextureSet / ProbeSource objects sharing the
        (never modified in place) arrays."""
        scene = self.renderer.scene
        if scene is None:
            return None
        return dataclasses.replace(
            scene,
            parts=[copy.copy(p) for p in scene.parts],
            texture_sets={k: copy.copy(v) for k, v in scene.texture_sets.items()},
            probes=[copy.copy(p) for p in scene.probes],
        )

    # -- frames --------------------------------------------------------------------------------
    def render(self, camera, settings, width: int, height: int, fbo):
        """Draw a frame into ``fbo``; sun shadows wait (``wait_for_sun=False``) until a worker has
        split the sun off (the returned :class:`~relightviewer.lighting.session.FrameLighting`
        lists what is pending)."""
        return self.view.render(camera, settings, width, height, fbo, wait_for_sun=False)

    def read_ldr(self) -> np.ndarray:
        return self.renderer.read_ldr()

    def read_hdr(self) -> np.ndarray:
        return self.renderer.read_hdr()

    def hdr_at(self, x: float, y: float):
        return self.renderer.hdr_at(x, y)

    def model_mask(self) -> np.ndarray | None:
        """``(H, W) bool`` of the last frame: True where the model was drawn (its depth is nearer
        than the far plane the background is drawn at), row 0 = top — the pixels automatic exposure
        meters on; None before the first frame."""
        t = self.renderer.targets
        if t.hdr_fbo is None:
            return None
        w, h = t.size
        data = t.hdr_fbo.read(components=1, dtype="f4", attachment=-1)
        depth = np.frombuffer(data, np.float32).reshape(h, w)
        return np.flipud(depth < 1.0).copy()

    def release(self) -> None:
        self.renderer.release()
