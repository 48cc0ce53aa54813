"""The viewer's scene backend: :class:`relightviewer.gui.state.SceneBackend` over the GL renderer.

The ``prepare_*`` methods are the CPU halves of loading (reading files, resampling a probe to
a cube map, its SH irradiance — the diffuse issue's fast method —, decoding textures, trimesh)
and run in background jobs; the other methods upload on the main thread.  A failed prepare
never touches the renderer, so the scene stays as it was.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.renderer import SceneRenderer
from relightviewer.render.settings import RenderSettings
from relightviewer.scene import Material, Scene, default_scene, load_model, load_scene, load_texture

__all__ = ["RendererBackend", "PreparedProbe", "PreparedDay", "PreparedSunSplit", "prepare_probe_image"]


@dataclass
class PreparedProbe:
    """A probe ready for upload: its cube map and the SH coefficients of its irradiance."""

    name: str
    cube: np.ndarray  # (6, N, N, 3) float32
    irradiance_sh: np.ndarray  # (9, 3) float32


@dataclass
class PreparedDay:
    """The scene's day of probes ready for upload: the :class:`~relightviewer.lighting.TimeOfDay`
    and its sun-free remainders as cube maps (converted in the worker, uploaded once)."""

    day: object  # TimeOfDay
    cubes: list  # (6, N, N, 3) float32 per probe, in day order

    @property
    def names(self):
        return self.day.names

    def at(self, hour: float, clamp: bool = False):
        return self.day.at(hour, clamp=clamp)


@dataclass
class PreparedSunSplit:
    """A probe's sun split off in a worker (:func:`relightviewer.render.lighting.split_probe_sun`):
    the sun-free remainder cube and its SH irradiance, or all ``None`` besides the name when the
    probe has no detected sun."""

    name: str
    cube: np.ndarray | None
    irradiance_sh: np.ndarray | None
    sun: object  # SunInfo or None
    version: int = 0  # of the upload it was computed from


def _scaled(progress, lo: float, hi: float):
    """A progress callback mapping [0, 1] into [lo, hi] of ``progress``."""
    if progress is None:
        return None
    return lambda fraction, message="": progress(lo + (hi - lo) * float(fraction), message)


def prepare_probe_image(name: str, image: np.ndarray, layout: str | None, cube_size: int | None,
                        progress=None, diffuse: np.ndarray | None = None,
                        sh_window: str | None = "dering") -> PreparedProbe:  # fmt: skip
    """CPU part of loading a probe of any layout: cube map + SH irradiance (worker thread).

    Parameters
    ----------
    image : (H, W, 3) or (6, N, N, 3) float32
        Radiance in ``layout`` (detected from the shape when None).
    cube_size : int or None
        Face size of the cube (None: the renderer's default for the layout).
    diffuse : (h, 2h, 3) or (6, n, n, 3) float32, optional
        A precomputed irradiance map E of this probe (the diffuse tool's result); its SH
        projection lights the scene.  Default: the SH irradiance of ``image`` (the renderer's
        fast method, Ramamoorthi & Hanrahan 2001).
    sh_window : str or None
        SH deringing window (the renderer's ``sh_window``), see
        :func:`relightviewer.render.lighting.probe_irradiance_sh`.
    """
    from relightviewer.render.lighting import diffuse_map_sh, guess_layout, probe_irradiance_sh, probe_to_cube

    image = np.asarray(image, dtype=np.float32)
    if not np.isfinite(image).all():
        raise InputError(f"probe {name!r}: has non-finite radiance values (NaN or inf)")
    layout = guess_layout(image, layout)
    if progress is not None:
        progress(0.1, f"{layout} -> cube map")
    cube = probe_to_cube(image, layout, None if layout == "cube" else cube_size)
    if progress is not None:
        progress(0.7, "diffuse irradiance (SH)")
    if diffuse is None:
        sh = probe_irradiance_sh(image, layout, sh_window)
    else:
        sh = diffuse_map_sh(np.asarray(diffuse, np.float32))
    if progress is not None:
        progress(1.0, "ready to upload")
    return PreparedProbe(name, cube, np.asarray(sh, dtype=np.float32).reshape(9, 3))


class RendererBackend:
    """The scene of the window: a :class:`SceneRenderer` plus the scene it draws.

    Parameters
    ----------
    ctx : moderngl.Context
        The window's context.
    scene : Scene, optional
        The initial scene (default: :func:`relightviewer.scene.default_scene`).
    """

    def __init__(self, ctx, scene: Scene | None = None):
        self.renderer = SceneRenderer(ctx)
        self.renderer.set_scene(scene if scene is not None else default_scene())
        #: bumped on every upload: the window re-reads the HDR value under the cursor
        self.revision = 0
        #: probes known to be on the GPU (the scene's others load on first use)
        self._uploaded: set[str] = {self.renderer.probe_name}
        #: probes of a replaced scene kept selectable after opening a model: name -> ProbeSource
        self._detached: dict = {}
        #: CPU copies of the probes uploaded through add_probe (blend sources): name -> PreparedProbe
        self._prepared: dict[str, PreparedProbe] = {}
        #: per uploaded whole probe: True / False once its sun was looked for (sun shadows)
        self._sun: dict[str, bool] = {}
        self._versions: dict[str, int] = {}  # bumped per upload under a name (stale splits are dropped)
        #: the time of day on the GPU (the day's remainders uploaded once, see set_time_of_day),
        #: its probe name in the switch and the last LightingState shown
        self._day_names: list[str] = []
        self._internal: set[str] = set()  # renderer probes not listed in the switch
        self._time_name: str | None = None
        self._time_state = None
        #: the GPU blend (renderer.set_blend): its probe name in the switch and (a, b, weight)
        self._blend_name: str | None = None
        self._blend: tuple[str, str, float] | None = None
        #: the derived probe (time of day or blend) the renderer's own mix shows, or None
        self._mode: str | None = None

    # -- queries -------------------------------------------------------------------------------
    @property
    def scene(self) -> Scene:
        return self.renderer.scene

    def probe_names(self) -> list[str]:
        """The probe switch's names: the renderer's probes (less the day's remainders uploaded for
        the time of day, which are no probes of their own) and a replaced scene's."""
        names = [n for n in self.renderer.probe_names() if n not in self._internal]
        return names + [n for n in self._detached if n not in names]

    def current_probe(self) -> str | None:
        if self._mode is not None:
            return self._mode
        return self.renderer.probe_name

    def probe_ready(self, name: str) -> bool:
        """Whether selecting ``name`` needs no CPU work (else :meth:`prepare_scene_probe` first)."""
        return name in self._uploaded

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.scene.bounds(focus_only=True)

    def framed_camera(self) -> OrbitCamera:
        """A camera framing the model (the home pose the reset button returns to)."""
        camera = OrbitCamera()
        camera.frame(*self.bounds())
        return camera

    # -- probes --------------------------------------------------------------------------------
    def prepare_probe(self, path: Path, progress) -> PreparedProbe:
        from relightviewer.probe.io import read_probe

        progress(0.0, f"reading {Path(path).name}")
        image, layout = read_probe(path)
        return self._prepare(Path(path).stem, image, layout, _scaled(progress, 0.2, 1))

    def prepare_probe_array(self, name: str, image, progress, diffuse=None) -> PreparedProbe:
        """A probe from an array (a tool's result); ``diffuse``: its precomputed irradiance map,
        which then lights the scene instead of the renderer's own SH fit."""
        return self._prepare(name, image, None, progress, diffuse=diffuse)

    def _prepare(self, name, image, layout, progress, diffuse=None) -> PreparedProbe:
        return prepare_probe_image(name, image, layout, self.renderer.cube_size, progress, diffuse=diffuse,
                                   sh_window=getattr(self.renderer, "sh_window", "dering"))  # fmt: skip

    def _source(self, name: str):
        scene = self.renderer.scene
        if scene is not None and name in scene.probe_names():
            return scene.probe(name)
        if name in self._detached:
            return self._detached[name]
        raise InputError(f"no probe named {name!r}; known: {', '.join(self.probe_names()) or 'none'}")

    def prepare_scene_probe(self, name: str, progress) -> PreparedProbe:
        """CPU part of selecting a scene probe that is not on the GPU yet (worker thread)."""
        source = self._source(name)
        progress(0.0, f"reading {source.file.name if source.file else name}")
        image, layout = source.load()
        return self._prepare(name, image, layout, _scaled(progress, 0.2, 1))

    def add_probe(self, prepared: PreparedProbe, select: bool = True) -> str:
        self.renderer.set_probe(prepared.name, prepared.cube, layout="cube", irradiance_sh=prepared.irradiance_sh,
                                select=select)  # fmt: skip
        self._uploaded.add(prepared.name)
        self._prepared[prepared.name] = prepared
        self._sun.pop(prepared.name, None)  # a new probe under that name: its sun is unknown
        self._versions[prepared.name] = self._versions.get(prepared.name, 0) + 1
        if select:
            self._mode = None
        self.revision += 1
        return prepared.name

    # -- the sun (sun shadows) -------------------------------------------------------------------
    def has_sun_api(self) -> bool:
        """Whether the renderer lights a split-off sun as a directional light with shadows."""
        return hasattr(self.renderer, "set_sun_split") and hasattr(RenderSettings(), "sun_shadows")

    def sun_status(self, name: str | None = None) -> bool | None:
        """Whether probe ``name`` (default: the current lighting) has a detected sun: True /
        False, or None while nobody has looked (:meth:`prepare_sun_split` in a worker)."""
        name = self.current_probe() if name is None else name
        if name is not None and name == self._time_name:
            return self._time_state is not None and self._time_state.sun is not None
        if name is not None and name == self._blend_name and self._blend is not None:
            found = [self._sun.get(n) for n in self._blend[:2]]
            return True if True in found else (None if None in found else False)
        return self._sun.get(name)

    def prepare_sun_split(self, name: str, progress) -> PreparedSunSplit:
        """Split the sun off probe ``name`` (worker thread): detect it, take it out, the
        remainder as a cube with its SH irradiance (~0.15 s for a 512×256 sky)."""
        from relightviewer.render.lighting import split_probe_sun

        version = self._versions.get(name, 0)
        prepared = self._prepared.get(name)
        if prepared is not None:
            image, layout = prepared.cube, "cube"
        else:
            source = self._source(name)
            progress(0.0, f"reading {source.file.name if source.file else name}")
            image, layout = source.load()
        progress(0.3, "looking for the sun")
        cube, sh, sun = split_probe_sun(image, layout, self.renderer.cube_size if layout != "cube" else None,
                                        getattr(self.renderer, "sh_window", "dering"))  # fmt: skip
        progress(1.0, "sun split off" if sun is not None else "no sun")
        return PreparedSunSplit(name, cube, sh, sun, version)

    def set_sun_split(self, prepared: PreparedSunSplit) -> bool:
        """Hand a worker's sun split to the renderer (main thread; uploads the remainder cube).
        Returns whether the probe has a sun.  A probe that is not uploaded (any more) is skipped."""
        if not self.renderer.is_uploaded(prepared.name) or prepared.version != self._versions.get(prepared.name, 0):
            return False  # gone, or replaced meanwhile (a blend's next weight): the next check redoes it
        self.renderer.set_sun_split(prepared.name, prepared.cube, prepared.sun, irradiance_sh=prepared.irradiance_sh,
                                    layout="cube")  # fmt: skip
        self._sun[prepared.name] = prepared.sun is not None
        self.revision += 1
        return prepared.sun is not None

    # -- blends and time of day (CPU halves run in workers) --------------------------------------
    def prepared_probe(self, name: str, progress) -> PreparedProbe:
        """The cube map and SH irradiance of probe ``name`` (worker thread): the copy kept when it
        was uploaded, else prepared from the scene's (or a replaced scene's) file."""
        prepared = self._prepared.get(name)
        if prepared is not None:
            return prepared
        return self.prepare_scene_probe(name, progress)

    @staticmethod
    def blend_prepared(a: PreparedProbe, b: PreparedProbe, weight: float, name: str) -> PreparedProbe:
        """``(1 − weight)·a + weight·b``: the cube maps blended
        (:func:`relightviewer.lighting.blend_probes`, resampled to the larger when their sizes
        differ) and — by linearity — the irradiance as the same blend of their SH coefficients
        (:func:`relightviewer.lighting.blend_irradiance`), not recomputed.  A few ms for 128²
        faces, so it runs on the main thread while the weight slider moves."""
        from relightviewer.lighting import blend_irradiance, blend_probes

        cube = blend_probes(a.cube, b.cube, weight, layout="cube")
        sh = blend_irradiance(a.irradiance_sh, b.irradiance_sh, weight)
        return PreparedProbe(name, cube, np.asarray(sh, dtype=np.float32))

    def show_blend(self, a: PreparedProbe, b: PreparedProbe, weight: float, name: str) -> str:
        """Light with ``(1 − weight)·a + weight·b`` on the GPU (main thread):
        :meth:`SceneRenderer.set_blend` mixes the two uploaded cubes per pixel and blends their SH
        irradiance (linearity) — nothing converted, nothing uploaded once both are on the GPU; with
        sun shadows the blend has one sun (moved between the two).  Shown under ``name`` in
        the probe switch.  A renderer without ``set_blend`` gets the CPU blend uploaded
        (:meth:`blend_prepared`)."""
        if not hasattr(self.renderer, "set_blend"):
            return self.add_probe(self.blend_prepared(a, b, weight, name))
        for p in (a, b):
            if not self.renderer.is_uploaded(p.name):
                self.add_probe(p, select=False)
        self.renderer.set_blend(a.name, b.name, float(weight))
        self._blend, self._blend_name, self._mode = (a.name, b.name, float(weight)), name, name
        self._uploaded.add(name)
        self.revision += 1
        return name

    def sun_sources(self, name: str | None) -> list[str]:
        """The uploaded probes whose sun split a frame lit by ``name`` needs (a blend: both)."""
        if name is None:
            return []
        if name == self._time_name:
            return []  # the day's remainders come with their suns
        if name == self._blend_name and self._blend is not None:
            return list(self._blend[:2])
        return [name]

    def probe_times(self) -> dict[str, float]:
        """``{probe name: capture hour}`` of the scene's probes that carry a time (the
        time-of-day slider's range)."""
        scene = self.renderer.scene
        if scene is None:
            return {}
        return {p.name: float(p.time) for p in scene.probes if p.time is not None}

    def prepare_time_of_day(self, progress):
        """The scene's day of probes (:meth:`relightviewer.lighting.TimeOfDay.from_scene`: each
        probe's sun split off, the solar path fitted) — worker thread, ~0.1–1 s.  With the
        renderer's sun light the sun-free remainders are also converted to cube maps here
        (a :class:`PreparedDay`), so uploading them (:meth:`set_time_of_day`) is all the main
        thread does, once."""
        from relightviewer.lighting import TimeOfDay
        from relightviewer.render.lighting import probe_to_cube

        scene = self.renderer.scene
        if scene is None:
            raise InputError("no scene, so no time of day")
        day = TimeOfDay.from_scene(scene, progress=_scaled(progress, 0.0, 0.6))
        if not self.has_sun_api():
            return day
        cubes = []
        for k, remainder in enumerate(day.remainders):
            progress(0.6 + 0.4 * k / len(day), f"cube map of {day.names[k]}")
            cubes.append(probe_to_cube(remainder, "latlong", self.renderer.cube_size))
        return PreparedDay(day, cubes)

    def set_time_of_day(self, prepared: PreparedDay, name: str) -> None:
        """Upload the day's remainders, each with its sun, once (main thread); the time-of-day
        probe ``name`` then lights through :meth:`show_hour` without converting anything."""
        self._day_names = self.renderer.set_time_of_day(prepared.day, prepared.cubes)
        self._internal.update(self._day_names)
        self._time_name, self._time_state = name, None
        self.revision += 1

    def show_hour(self, prepared: PreparedDay, hour: float):
        """Light with the day at ``hour`` (main thread, ~0.1 ms of CPU): the interpolated state
        (:meth:`TimeOfDay.at`) — two uploaded remainders cross-faded, their SH irradiance and the
        one moved sun as the renderer's directional light (shadowed with sun shadows on).
        Returns the :class:`~relightviewer.lighting.LightingState`."""
        if not self._day_names:
            raise InputError("the time of day is not uploaded yet")
        state = prepared.at(hour, clamp=True)
        self.renderer.set_lighting(state)
        self._time_state = state
        self._mode = self._time_name
        self._uploaded.add(self._time_name)
        self.revision += 1
        return state

    def prepare_hour(self, day, hour: float, name: str, progress) -> tuple[PreparedProbe, object]:
        """The lighting at ``hour`` as a probe (worker thread): the cross-faded sun-free
        remainder with the one interpolated sun painted back (moved along its path, never two
        half-bright suns), resampled and its SH irradiance computed like any opened probe.
        Returns ``(prepared, LightingState)``.

        The path for a renderer without a directional sun light: the sun then lights the scene
        through the probe and its SH irradiance, as in a captured probe.  With one, the window
        uses :meth:`set_time_of_day` once and :meth:`show_hour` per step instead (no probe is
        converted per step); the benchmark keeps this as the peer."""
        state = day.at(hour, clamp=True)
        image = state.probe_with_sun()
        return self._prepare(name, image, "latlong", progress), state

    # -- models --------------------------------------------------------------------------------
    def prepare_model(self, path: Path, progress):
        """Read a model (OBJ/glTF/GLB/PLY) or a scene (folder or scene.json) (worker thread).

        A model brings no probes; the renderer releases the old scene's probes with it, so the
        current one is prepared here to stay lit, and the others stay selectable (prepared when
        chosen)."""
        path = Path(path)
        progress(0.0, f"reading {path.name}")
        scene = load_scene(path) if path.is_dir() or path.suffix.lower() == ".json" else load_model(path)
        carried, detached = None, {}
        old = self.renderer.scene
        current = self.renderer.probe_name
        if not scene.probes and old is not None:
            detached = {**self._detached, **{p.name: p for p in old.probes}}
            if current in detached:
                progress(0.5, f"keeping probe {current}")
                image, layout = detached[current].load()
                carried = self._prepare(current, image, layout, _scaled(progress, 0.5, 1))
        progress(1.0, "ready to upload")
        return scene, carried, detached, current

    def set_model(self, prepared) -> None:
        scene, carried, detached, current = prepared
        old = self.renderer.scene
        released = set(old.probe_names()) if old is not None else set()
        self.renderer.set_scene(scene)  # releases the old scene's probes
        for name in released:  # a new scene's probe of the same name is another sky
            self._sun.pop(name, None)
            self._versions[name] = self._versions.get(name, 0) + 1
        self._time_name = self._time_state = self._mode = None
        self._day_names = []
        if self._blend is not None and not all(self.renderer.is_uploaded(n) for n in self._blend[:2]):
            self._blend = self._blend_name = None
        self._detached = detached
        self._uploaded = (self._uploaded - released) | {self.renderer.probe_name}
        if carried is not None:
            self.add_probe(carried)
        elif not scene.probes and current in self._uploaded:
            self.renderer.use_probe(current)
        self.revision += 1

    # -- wall textures -------------------------------------------------------------------------
    def prepare_texture(self, path: Path, progress):
        progress(0.0, f"reading {Path(path).name}")
        image = load_texture(path)
        return self.prepare_texture_array(image, progress)

    def prepare_texture_array(self, image, progress):
        image = np.ascontiguousarray(image, dtype=np.float32)
        if image.ndim != 3 or image.shape[2] != 3:
            raise InputError(f"a texture must be an (H, W, 3) image, got shape {image.shape}")
        if not np.isfinite(image).all():
            raise InputError("the texture has non-finite values (NaN or inf)")
        return image

    def set_wall_texture(self, slot: str, image: np.ndarray) -> None:
        """Put ``image`` into the ``slot`` of every texture set of the scene (the wall switch);
        a model without texture sets gets it as every part's base texture (``texture`` slot)."""
        self.renderer.set_wall_texture(slot, image)  # redraws on the next frame
        self.revision += 1

    # -- per-part materials --------------------------------------------------------------------
    def part_materials(self) -> list[tuple[str, Material]]:
        """``[(part name, Material), ...]`` in draw order."""
        scene = self.renderer.scene
        return [(p.name, p.material) for p in scene.parts] if scene is not None else []

    def set_part_material(self, index: int, material: Material) -> None:
        """Give part ``index`` a new material; shows on the next frame (main thread).

        Uses the renderer's ``set_part_material`` when it has one (requested in
        docs/gui_requests.md); until then the part's material is replaced in the scene and the
        renderer told to redraw (:meth:`SceneRenderer.invalidate`, "after editing the scene in
        place"), which it reads per draw.  The shader variant of a new type is compiled first,
        so a variant that fails to compile raises and leaves the part as it was.
        """
        scene = self.renderer.scene
        if scene is None or not 0 <= int(index) < len(scene.parts):
            raise InputError(f"no part {index} in the scene")
        if not isinstance(material, Material):
            raise InputError(f"part {index}: expected a Material, got {type(material).__name__}")
        native = getattr(self.renderer, "set_part_material", None)
        if native is not None:
            native(int(index), material)
        else:
            self.renderer.model_program(material.type)  # compile (or raise) before touching the scene
            scene.parts[int(index)].material = material
            self.renderer.invalidate()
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
    def render_settings(self, settings: RenderSettings) -> RenderSettings:
        """The settings the renderer draws a frame with: the panel's, except that the time of
        day is lit through the renderer's own mix (``probe=None`` keeps it) and sun shadows
        wait until the current probe's sun split is known (a worker computes it; the renderer
        would otherwise split it on the main thread)."""
        changes = {}
        if settings.probe is not None and settings.probe == self._time_name:
            if self._mode != self._time_name:  # selected again after another probe
                if self._time_state is None:
                    raise InputError("the time of day has not been computed yet")
                self.renderer.set_lighting(self._time_state)
                self._mode = self._time_name
            changes["probe"] = None
        elif settings.probe is not None and settings.probe == self._blend_name and self._blend is not None:
            if self._mode != self._blend_name:
                self.renderer.set_blend(*self._blend)
                self._mode = self._blend_name
            changes["probe"] = None
        elif settings.probe is not None:
            self._mode = None  # the renderer switches to that probe (ending its mix)
        if getattr(settings, "sun_shadows", False):
            name = settings.probe or self.current_probe()
            if self.sun_status(name) is None:
                changes["sun_shadows"] = False
        return settings.copy(**changes) if changes else settings

    def render(self, camera, settings, width: int, height: int, fbo) -> None:
        self.renderer.render(camera, self.render_settings(settings), width, height, fbo=fbo)
        if self._mode is None:
            self._uploaded.add(self.renderer.probe_name)

    def read_ldr(self) -> np.ndarray:
        return self.renderer.read_ldr()

    def read_hdr(self) -> np.ndarray:
        return self.renderer.read_hdr()

    def hdr_at(self, x: float, y: float):
        return self.renderer.hdr_at(x, y)

    def release(self) -> None:
        self.renderer.release()
