"""A GL-free scene backend for the GUI tests, implementing the real ``SceneBackend`` protocol.

The lighting is a real :class:`~relightviewer.lighting.session.LightingSession` (GL-free), so the
tests exercise the same lighting path as the window; only the drawing is left out.  Test hooks:
``gate`` (a ``threading.Event`` that blocks the CPU halves until set, for cancel tests),
``fail_upload`` (uploads raise), and records of what was asked (``model``, ``walls``,
``material_uploads``, ``frames``).
"""

from __future__ import annotations

import copy
import dataclasses
import threading
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError
from relightviewer.lighting.session import LightingSession
from relightviewer.render.camera import OrbitCamera
from relightviewer.scene import Material, Part, ProbeSource, Scene, TextureSet

__all__ = ["FakeBackend", "GatedSession", "small_scene", "write_probe", "finish", "settle", "tool_available",
           "clipped_wall"]


def small_scene(root=None) -> Scene:
    """Three quads (wall, window, rail) with materials, a wall texture set and two timed probes."""

    def quad(name, x, material, **kw):
        pos = np.array([[x, 0, 0], [x + 1, 0, 0], [x + 1, 1, 0], [x, 1, 0]], np.float32)
        return Part(name, pos, np.tile(np.float32([0, 0, 1]), (4, 1)), pos[:, :2], np.array([[0, 1, 2], [0, 2, 3]]),
                    material=material, **kw)  # fmt: skip

    painted = Material("painted", "diffuse", albedo=(0.9, 0.9, 0.9))
    parts = [quad("wall", 0, painted, texture_set="wall"), quad("window", 1, Material("glass", "glass"),
             texture_set="wall"), quad("rail", 2, painted)]  # fmt: skip
    sky = np.linspace(0.1, 4.0, 8 * 16 * 3, dtype=np.float32).reshape(8, 16, 3)
    return Scene("small", parts, {"wall": TextureSet(texture=np.full((4, 4, 3), 0.5, np.float32))},
                 [ProbeSource("noon", image=sky, layout="latlong", time=12.0),
                  ProbeSource("overcast", image=sky * 0.2, time=15.0)],
                 default_probe="noon", root=root)  # fmt: skip


def write_probe(path: Path, value: float = 1.0) -> Path:
    """A real 8×16 lat-long Radiance probe file."""
    from relightviewer.imageio import write_image

    write_image(path, np.full((8, 16, 3), value, np.float32))
    return path


class GatedSession(LightingSession):
    """A real lighting session whose CPU halves wait for the backend's gate and whose adds can fail."""

    def __init__(self, backend: FakeBackend) -> None:
        self.backend = backend
        self.prepared: list[str] = []  # names prepared from files or scene sources, in order
        super().__init__()

    def _wait(self, progress) -> None:
        gate = self.backend.gate
        if gate is not None:
            while not gate.wait(0.01):
                if progress is not None:
                    progress(0.5, "waiting")

    def prepare_file(self, path, progress=None, *, name=None, preview=None):
        self._wait(progress)
        prepared = super().prepare_file(path, progress, name=name, preview=preview)
        self.prepared.append(prepared.name)
        return prepared

    def prepare_source(self, name, progress=None):
        self._wait(progress)
        prepared = super().prepare_source(name, progress)
        self.prepared.append(name)
        return prepared

    def prepare_sun_split(self, name, progress=None):
        self._wait(progress)
        return super().prepare_sun_split(name, progress)

    def add_probe(self, prepared, *, select=True, listed=True):
        if self.backend.fail_upload:
            raise FormatError("upload failed")
        return super().add_probe(prepared, select=select, listed=listed)


class FakeBackend:
    """The ``SceneBackend`` protocol without GL: a real lighting session, a recorded scene."""

    def __init__(self, scene: Scene | None = None):
        self.gate: threading.Event | None = None
        self.fail_upload = False
        self.revision = 0
        self._scene = scene if scene is not None else small_scene()
        self.lighting = GatedSession(self)
        self.lighting.set_scene(self._scene)
        self.model = None
        self.walls: dict[str, object] = {}
        self.material_uploads = 0
        self.frames: list = []
        self.mask = None
        self.occlusion = None
        self.occlusions_prepared = 0
        self.occlusion_levels: list[int] = []

    @property
    def scene(self) -> Scene:
        return self._scene

    def bounds(self):
        return self._scene.bounds(focus_only=True)

    def framed_camera(self) -> OrbitCamera:
        camera = OrbitCamera()
        camera.frame(*self.bounds())
        return camera

    def _upload(self) -> None:
        if self.fail_upload:
            raise FormatError("upload failed")
        self.revision += 1

    def prepare_model(self, path, progress):
        self.lighting._wait(progress)
        path = Path(path)
        if path.suffix.lower() == ".json" or path.is_dir():
            from relightviewer.scene import load_scene

            return load_scene(path)
        return ("model", path.name)

    def prepare_occlusion(self, scene, progress, levels=0):
        from relightviewer.lighting.occlusion import scene_occlusion, with_shares

        self.occlusions_prepared += 1
        self.occlusion_levels.append(levels)
        occ = scene_occlusion(scene.parts, progress, samples=4, levels=levels)
        return with_shares(occ) if levels else occ

    def set_occlusion(self, prepared) -> bool:
        self.occlusion = prepared
        return prepared is not None

    def set_model(self, prepared) -> None:
        self._upload()
        self.model = prepared
        if isinstance(prepared, Scene):
            self._scene = prepared
            self.lighting.set_scene(prepared)

    def prepare_texture(self, path, progress):
        return ("texture", Path(path).name)

    def prepare_texture_array(self, image, progress):
        return ("texture", np.asarray(image).shape)

    def set_wall_texture(self, slot, prepared) -> None:
        self._upload()
        self.walls[slot] = prepared

    def part_materials(self):
        return [(p.name, p.material) for p in self._scene.parts]

    def set_part_material(self, index, material) -> None:
        self._upload()
        self._scene.parts[index].material = material
        self.material_uploads += 1

    def scene_snapshot(self):
        return dataclasses.replace(self._scene, parts=[copy.copy(p) for p in self._scene.parts])

    def render(self, camera, settings, width, height, fbo):
        if settings.probe is not None and settings.probe != self.lighting.current:
            self.lighting.select(settings.probe)
        frame = self.lighting.resolve(settings.sun_shadows, wait_for_sun=False)
        self.frames.append(frame)
        return frame

    def read_ldr(self):
        return np.zeros((2, 2, 3), np.uint8)

    def read_hdr(self):
        return np.ones((2, 2, 3), np.float32)

    def hdr_at(self, x, y):
        return None

    def model_mask(self):
        return self.mask  # a test sets it to the frame's model pixels (None: no model drawn)

    def release(self) -> None:
        pass


def finish(state, timeout: float = 5.0) -> None:
    """Wait for the state's background jobs and apply them."""
    assert state.runner.wait_all(timeout), "background job did not finish"
    state.poll()


def settle(state) -> None:
    """Finish jobs until none is left (a finished job may start the next, e.g. the latest hour)."""
    for _ in range(6):
        finish(state)


def tool_available(key) -> None:
    """Skip the test when the offline tool ``key`` cannot run here (its module is missing)."""
    import pytest

    from relightviewer.gui import tools

    ok, reason = tools.get_tool(key).availability()
    if not ok:
        pytest.skip(reason)


def clipped_wall(tmp_path, h=32, w=40):
    """7 LDR photos (codes/255 linear) of a wall whose right half is in the sun, clipped at code
    255, in the first four; a shadow edge moves across it.  Returns (reflectance, codes/255 list)."""
    rng = np.random.default_rng(5)
    reflectance = rng.uniform(0.35, 0.9, size=(h, w, 3))
    photos = []
    for t in range(7):
        light = np.full((h, w, 3), 0.7 + 0.05 * t)
        light[:, : 5 * t + 2] *= 0.45
        if t < 4:
            light[:, w // 2 :] *= 3.0
        codes = np.clip(np.round(255 * reflectance * light), 0, 255).astype(np.uint8)
        from relightviewer.imageio import write_image

        write_image(tmp_path / f"wall_{t}.png", codes)
        photos.append(codes / 255.0)
    return reflectance, photos
