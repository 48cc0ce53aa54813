"""The scene renderer (moderngl): environment background, shaded model, GPU tone mapping.

A frame is one pass with two colour attachments (``shaders/include/output.glsl``): a float32
``RGBA32F`` HDR target (never float16: a sun is brighter than 65504) and an 8-bit target with
the same pixel tone-mapped.  The model is drawn first (one shader variant per material type,
``shaders/model.glsl``), then the environment cube map as background at the far plane
(``shaders/background.glsl``, depth test ``<=`` so covered pixels are skipped).  The 8-bit frame
is blitted into the caller's framebuffer (the GUI draws ImGui over it) or read back.

Exposure, gamma and tone mapper are uniforms; when only they changed since the last frame,
:meth:`SceneRenderer.render` skips the scene and runs one full-screen tone-mapping pass over the
kept HDR target (``shaders/tonemap.glsl``): no uploads, a fraction of a millisecond of CPU.

Frame time on llvmpipe (issue 7: ≤ 33 ms at 1920×1080)
-------------------------------------------------------
Every choice below was measured A/B in one process (benchmarks/render.md) and leaves the frame
the same up to float rounding: flat-shaded parts (each triangle's vertex normals equal — every
part of the default scene) evaluate the SH irradiance and the shadow-map coordinates per
vertex (``SH_PER_VERTEX``, :attr:`SceneRenderer.sh_per_vertex`); base textures and probe cubes
are RGBA32F (:attr:`SceneRenderer.texel_components`); the background reads its cube through a
``LINEAR`` sampler at level 0 (:attr:`SceneRenderer.background_sampler`) with the view
direction interpolated from the vertices; the tone curve gets ``2^exposure`` and ``1/gamma``
from the CPU.  Still in place from before: tone mapping fused into the scene pass (second
colour attachment), depth-only clear, the background after the model (early depth test rejects
covered pixels), shader variants instead of run-time branches.

Lighting beyond one probe (issue 9)
-----------------------------------
* **Sun shadows** (``RenderSettings.sun_shadows``): the current probe's sun
  (:func:`relightviewer.diffuse.sun.split_sun`) becomes a directional light with a shadow map
  (:mod:`relightviewer.render.shadows`: depth pass from the sun, orthographic fit to the scene,
  4-tap hardware PCF, slope-scaled polygon offset + normal offset; glass parts cast none).  The sun's energy is taken
  out of the probe: the diffuse part is lit by the SH of the sun-free remainder plus
  ``max(0, n·s) · E_sun · visibility``; mirror and glass reflect the remainder plus the
  (shadowed) disc, glossy materials get a GGX highlight.  The background shows the remainder
  with the disc drawn back analytically at its radiance ``E_sun / Ω_sun`` and angular radius —
  so the visible sky keeps its sun, sharp at any cube resolution, while the lighting counts it
  once.  A whole probe is split lazily the first time a shadowed frame needs it (cached; the
  GUI can split in a worker with :func:`relightviewer.render.lighting.split_probe_sun` and hand
  it over with :meth:`SceneRenderer.set_sun_split`).  Without a detected sun, or with shadows
  off, the program variants and the frame are the ones without these features.
* **Blends** (:meth:`SceneRenderer.set_blend`): two uploaded probes mixed by a weight on the
  GPU (the background and reflections read both cubes, ``ENV_BLEND``); the SH irradiance is the
  same blend of the two coefficient sets (linearity) — no probe is converted or uploaded.
* **Time of day** (:meth:`SceneRenderer.set_time_of_day` once, then
  :meth:`SceneRenderer.set_lighting` per slider step): the day's sun-free remainders are
  uploaded once; a :class:`~relightviewer.lighting.LightingState` then only sets the blend
  weight, the (9, 3) SH uniform and the one moved sun (and re-renders the shadow map when the
  sun moved).

Example
-------
>>> import moderngl                                                 # doctest: +SKIP
>>> from relightviewer.render import OrbitCamera, RenderSettings
>>> from relightviewer.render.renderer import SceneRenderer
>>> from relightviewer.scene import default_scene
>>> ctx = moderngl.create_context(standalone=True, backend="egl")  # doctest: +SKIP
>>> r = SceneRenderer(ctx); r.set_scene(default_scene())            # doctest: +SKIP
>>> cam = OrbitCamera(); cam.frame(*r.scene.bounds(focus_only=True)) # doctest: +SKIP
>>> r.render(cam, RenderSettings(exposure=-1), 640, 360)           # doctest: +SKIP
>>> hdr, ldr = r.read_hdr(), r.read_ldr()                           # doctest: +SKIP
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import moderngl
import numpy as np

from relightviewer.diffuse.sun import SunInfo
from relightviewer.errors import InputError, RelightError
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.lighting import (
    SH_WINDOW,
    diffuse_map_sh,
    guess_layout,
    probe_irradiance_sh,
    probe_to_cube,
    split_probe_sun,
    yaw_matrix,
)
from relightviewer.render.settings import RenderSettings
from relightviewer.render.shaders import program_sources
from relightviewer.render.shadows import SunProjection, fit_sun_projection
from relightviewer.render.tonemap import TONEMAP_IDS
from relightviewer.scene.model import MATERIAL_TYPES, Material, Part, ProbeSource, Scene, default_material

__all__ = ["SceneRenderer", "ShaderCompileError", "GpuProbe", "MAX_GLOSSY_LEVELS", "SHADOW_POLYGON_OFFSET",
           "SHADOW_NORMAL_OFFSET_TEXELS"]

_UNIT_ENV, _UNIT_TEX0, _UNIT_TEX1, _UNIT_TEX2, _UNIT_HDR = 0, 1, 2, 3, 4
_UNIT_GLOSSY = 5  # and 6
_UNIT_ENV_B, _UNIT_SHADOW = 7, 8

#: Whole probes up to this size keep a reference to their source array for the lazy sun split.
_MAX_KEPT_SOURCE_BYTES = 64 << 20
#: Largest sun region (sr) accepted when splitting a cube read back from the GPU: resampling
#: (lat-long → cube → lat-long) spreads a 0.5° sun over a few texels (4× detect_sun's default).
_READ_BACK_SUN_SOLID_ANGLE = 2e-2

#: Slope-scaled depth offset of the shadow depth pass (``glPolygonOffset(factor, units)``).
SHADOW_POLYGON_OFFSET = (2.0, 4.0)
#: Normal offset of the shadow lookup, in shadow-map texels (world size of a texel × this).
SHADOW_NORMAL_OFFSET_TEXELS = 1.5

#: Prefiltered glossy levels a probe may carry.
MAX_GLOSSY_LEVELS = 16


class ShaderCompileError(RelightError):
    """A GLSL program failed to compile or link (names the file and the driver's log)."""


@dataclass
class GpuProbe:
    """A probe on the GPU: the float32 environment cube and the SH irradiance coefficients.

    With ``sun`` set the cube and the SH are the sun-free remainder and the sun is lit as a
    directional light.  A whole probe (``sun is None``) keeps its ``source`` so that its sun can
    be split off when a shadowed frame first needs it; the result is cached in ``split``
    (``split_checked`` once looked for: ``split`` stays ``None`` when there is no sun).
    """

    name: str
    cube: moderngl.TextureCube
    sh: np.ndarray  # (9, 3) float32, coefficients of E
    size: int
    max_lod: float
    glossy: list = field(default_factory=list)  # prefiltered glossy cubes, roughness 0 … 1
    sun: SunInfo | None = None
    source: tuple | None = None  # (image, layout) of a whole probe, for the lazy sun split
    split: GpuProbe | None = None
    split_checked: bool = False

    def release(self) -> None:
        self.cube.release()
        for t in self.glossy:
            t.release()
        if self.split is not None:
            self.split.release()
            self.split = None


@dataclass
class _GpuTexture:
    texture: moderngl.Texture
    scale: float = 1.0


@dataclass
class _GpuPart:
    part: Part
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    vaos: dict = field(default_factory=dict)
    bounds: tuple = ()  # (lo (3,), hi (3,)) of the uploaded positions
    flat: bool = False  # every triangle's three vertex normals are equal (SH_PER_VERTEX applies)

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vbo.release()
        self.ibo.release()


@dataclass
class _Lighting:
    """What one frame lights with (resolved from the current probe, blend or time of day)."""

    a: GpuProbe
    b: GpuProbe | None
    weight: float
    sh: np.ndarray
    sun: SunInfo | None
    shadows: bool


def _flat_shaded(part: Part, tol: float = 1e-6) -> bool:
    """Whether every triangle of a part has three equal vertex normals (within ``tol``)."""
    normals = np.asarray(part.normals, dtype=np.float32)
    tri = np.asarray(part.indices, dtype=np.int64).reshape(-1, 3)
    if tri.size == 0:
        return False
    corners = normals[tri]  # (T, 3, 3)
    return bool(np.abs(corners - corners[:, :1]).max() <= tol)


def _set(prog: moderngl.Program, name: str, value) -> None:
    member = prog.get(name, None)
    if member is not None:
        member.value = value


def _write(prog: moderngl.Program, name: str, data: bytes) -> None:
    member = prog.get(name, None)
    if member is not None:
        member.write(data)


class SceneRenderer:
    """Draws a :class:`~relightviewer.scene.model.Scene` lit by a probe into float32 + 8-bit targets.

    Parameters
    ----------
    ctx : moderngl.Context
        A GL 3.3+ core context (a window's, or ``moderngl.create_context(standalone=True, backend="egl")``).
    cube_size : int, optional
        Face size for probes converted from other layouts (default: lat-long width / 4).
    sh_window : str or None
        SH window for the on-the-fly diffuse lighting (see
        :func:`relightviewer.diffuse.sh.sh_irradiance_coeffs`); ``None`` is the plain series.
    """

    def __init__(self, ctx: moderngl.Context, *, cube_size: int | None = None, sh_window=SH_WINDOW) -> None:
        self.ctx = ctx
        self.cube_size = cube_size
        self.sh_window = sh_window
        renderer_name = str(ctx.info.get("GL_RENDERER", "")).lower()
        #: True on a software rasteriser (Mesa llvmpipe/softpipe, SwiftShader): base textures then
        #: use bilinear filtering within the nearest mip level (≈30 % cheaper than trilinear on
        #: llvmpipe) and no anisotropic filtering; on a GPU trilinear + 8× anisotropic.
        self.software_gl = any(k in renderer_name for k in ("llvmpipe", "softpipe", "swiftshader"))
        self.texture_min_filter = moderngl.LINEAR_MIPMAP_NEAREST if self.software_gl else moderngl.LINEAR_MIPMAP_LINEAR
        self.anisotropy = 1.0 if self.software_gl else 8.0
        #: Flat-shaded parts (each triangle's vertex normals equal) evaluate the SH irradiance
        #: per vertex (``SH_PER_VERTEX``): on a flat triangle the normal, and so E(n), is one
        #: value, and which side faces the eye is the same at every point of its plane, so the
        #: frame is the per-pixel one up to float rounding — 12–16 ms less per 1080p frame of the
        #: default scene on llvmpipe (benchmarks/render.md).  ``False`` forces per-pixel SH
        #: everywhere (benchmarks, tests).  Smooth parts always evaluate per pixel.
        self.sh_per_vertex = True
        #: Channels of the float32 base textures and probe cubes uploaded from now on: 4 (RGBA32F,
        #: alpha 1) — llvmpipe filters 4-channel float32 texels on a faster path than RGB32F
        #: (-15 % per bilinear 2D lookup, a few % per cube lookup; the values are the same) — or
        #: 3 (the layout before, kept for A/B benchmarks).
        self.texel_components = 4
        #: The background reads the environment at mip level 0 through a sampler object without
        #: mipmap filtering (``LINEAR``/``LINEAR``): the same texels as the cube's own
        #: ``LINEAR_MIPMAP_LINEAR`` filter at level 0, but llvmpipe then skips its mip-filter
        #: code (-3 ms per 1080p screen of background).  ``False``: the cube's own filter.
        self.background_sampler = True
        self._lod0_sampler = ctx.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                         repeat_y=False, repeat_z=False)
        self.scene: Scene | None = None
        self._programs: dict[tuple, moderngl.Program] = {}
        self._parts: list[_GpuPart] = []
        self._textures: dict[int, _GpuTexture] = {}
        self._texture_refs: list[np.ndarray] = []  # keep arrays alive while their id() keys are used
        self._probes: dict[str, GpuProbe] = {}
        self.probe_name: str | None = None
        self._size: tuple[int, int] | None = None
        self._hdr_tex = self._depth = self._hdr_fbo = self._ldr_tex = self._ldr_fbo = None
        self._hdr_key = None
        self._ldr_key = None
        self._last_settings = RenderSettings()
        self._fullscreen_vaos: dict[int, moderngl.VertexArray] = {}
        self._fullscreen("background.glsl", "gamma")
        self._fullscreen("tonemap.glsl", "gamma")
        self._copy = self._program("copy.glsl")
        self._copy_vao = ctx.vertex_array(self._copy, [])
        self._white = ctx.texture((1, 1), 4, np.ones(4, np.float32).tobytes(), dtype="f4")
        self._scene_version = 0
        #: Current mix: ``None`` (the current probe alone) or ``(name_a, name_b, weight)``.
        self._mix: tuple[str, str, float] | None = None
        #: Name of the current blend / time-of-day mix (``None`` when one probe lights).
        self.mix_name: str | None = None
        #: Time-of-day override: ``(irradiance_sh (9, 3) float32, SunInfo or None)`` or None.
        self._override: tuple[np.ndarray, SunInfo | None] | None = None
        self._lighting_version = 0
        self._time_of_day_names: list[str] = []
        self._shadow_tex = self._shadow_fbo = None
        self._shadow_key = None
        self._shadow_proj: SunProjection | None = None
        #: What the last frame lit with (for tests and the GUI's status line): the probe names,
        #: the blend weight, whether a directional sun and a shadow map were used.
        self.last_lighting: dict = {}
        #: Counters of work done outside a plain frame (for benchmarks and tests).
        self.stats = {"probe_uploads": 0, "sun_splits": 0, "shadow_passes": 0}
        #: Names of the parts drawn into the last shadow map.
        self.shadow_casters: tuple[str, ...] = ()
        # a neutral constant probe so a frame can be drawn before any probe is given
        self.set_probe("neutral", np.full((6, 4, 4, 3), 0.5, np.float32))

    # -- programs ----------------------------------------------------------------------------
    def _program(self, name: str, defines: dict | None = None) -> moderngl.Program:
        key = (name, tuple(sorted((defines or {}).items())))
        prog = self._programs.get(key)
        if prog is None:
            vs, fs, files = program_sources(name, defines)
            try:
                prog = self.ctx.program(vertex_shader=vs, fragment_shader=fs)
            except moderngl.Error as exc:
                listing = ", ".join(f"{i}={f.name}" for i, f in enumerate(files))
                raise ShaderCompileError(f"shaders/{name} {defines or ''}: {exc} (source numbers: {listing})") from exc
            self._programs[key] = prog
        return prog

    def model_program(
        self,
        material_type: str,
        tonemap: str = "gamma",
        compare: bool = False,
        *,
        env_blend: bool = False,
        sun: bool = False,
        shadows: bool = False,
        single_tap: bool = False,
        flat: bool = False,
    ) -> moderngl.Program:
        """The compiled ``model.glsl`` variant for a material type, tone mapper and wall mode
        (compiled on first use, then cached); ``env_blend``, ``sun`` and ``shadows`` select the
        ``ENV_BLEND``, ``SUN_LIGHT`` and ``SUN_SHADOWS`` variants (shadows imply the sun;
        ``single_tap``: one 2×2 PCF tap, ``SHADOW_SINGLE_TAP``); ``flat``: the ``SH_PER_VERTEX``
        variant for flat-shaded parts (the SH irradiance evaluated per vertex — the same value
        as per pixel where a triangle's vertex normals are equal, at a fraction of the cost on
        llvmpipe; see :attr:`sh_per_vertex`)."""
        if material_type not in MATERIAL_TYPES:
            raise ValueError(f"unknown material type {material_type!r}")
        defines = {f"MATERIAL_{material_type.upper()}": None, "TONEMAP_OP": TONEMAP_IDS[tonemap]}
        if compare:
            defines["WALL_COMPARE"] = None
        if env_blend:
            defines["ENV_BLEND"] = None
        if sun or shadows:
            defines["SUN_LIGHT"] = None
        if shadows:
            defines["SUN_SHADOWS"] = None
            if single_tap:
                defines["SHADOW_SINGLE_TAP"] = None
        if flat:
            defines["SH_PER_VERTEX"] = None
        return self._program("model.glsl", defines)

    def _fullscreen(
        self, name: str, tonemap: str, extra: dict | None = None
    ) -> tuple[moderngl.Program, moderngl.VertexArray]:
        """A full-screen program variant for a tone mapper and its (attribute-less) VAO."""
        prog = self._program(name, {"TONEMAP_OP": TONEMAP_IDS[tonemap], **(extra or {})})
        vao = self._fullscreen_vaos.get(id(prog))
        if vao is None:
            vao = self.ctx.vertex_array(prog, [])
            self._fullscreen_vaos[id(prog)] = vao
        return prog, vao

    @property
    def compiled_defines(self) -> set[tuple[str, tuple]]:
        """``(program file, sorted defines)`` of every compiled program (variant bookkeeping)."""
        return set(self._programs)

    def material_types_in_use(self) -> set[str]:
        """Material types the current scene's parts use (the variants a frame draws with,
        before ``RenderSettings.material_override``)."""
        return set() if self.scene is None else self.scene.material_types()

    @property
    def compiled_variants(self) -> set[str]:
        """Material types whose model variant has been compiled."""
        return {
            name.split("_", 1)[1].lower()
            for program, defines in self._programs
            if program == "model.glsl"
            for name, _ in defines
            if name.startswith("MATERIAL_")
        }

    # -- scene -------------------------------------------------------------------------------
    def set_scene(self, scene: Scene, *, keep_probes: bool = False) -> None:
        """Upload a scene's meshes (replacing the previous scene) and compile the shader variants
        of the material types it uses; base textures are uploaded when a frame first needs them.
        When the scene has probes, its default probe is loaded and becomes current (the others
        load when selected); the previous scene's probes are released, probes given with
        :meth:`set_probe` are kept.

        ``keep_probes=True`` keeps every uploaded probe (the previous scene's too) and the
        current lighting (probe, blend or time of day); the new scene's default probe is then
        only made current when nothing but the neutral probe was current.
        """
        if keep_probes:
            self._release_scene(release_probes=False)
        else:
            self._release_scene()
        self.scene = scene
        for part in scene.parts:
            data = np.concatenate([part.positions, part.normals, part.uvs], axis=1).astype(np.float32)
            vbo = self.ctx.buffer(np.ascontiguousarray(data).tobytes())
            ibo = self.ctx.buffer(np.ascontiguousarray(part.indices, dtype=np.uint32).tobytes())
            self._parts.append(_GpuPart(part, vbo, ibo, bounds=part.bounds(), flat=_flat_shaded(part)))
        for kind, flat in sorted({(gp.part.material.type, gp.flat and self.sh_per_vertex) for gp in self._parts}):
            self.model_program(kind, self._last_settings.tonemap, flat=flat)
        if scene.probes and (not keep_probes or self.probe_name in (None, "neutral")):
            name = scene.default_probe or scene.probes[0].name
            self.use_probe(name)
        self._scene_version += 1
        self._shadow_key = None

    def is_uploaded(self, name: str) -> bool:
        """Whether a probe of that name is on the GPU (selecting it needs no conversion)."""
        return name in self._probes

    def set_part_material(self, part: int | str, material: Material) -> None:
        """Give one part of the current scene a new material (per-part materials, issue 9).

        ``part`` is an index into ``scene.parts`` or a part name.  The material is validated
        and its shader variant compiled for the current tone mapper first, so a failure leaves
        the part as it was; the next frame shows it.
        """
        if self.scene is None:
            raise RuntimeError("no scene")
        parts = self.scene.parts
        if isinstance(part, str):
            index = next((i for i, p in enumerate(parts) if p.name == part), None)
            if index is None:
                raise InputError(f"no part named {part!r}; parts: {', '.join(p.name for p in parts)}")
        elif isinstance(part, (int, np.integer)) and not isinstance(part, bool):
            index = int(part)
            if not 0 <= index < len(parts):
                raise InputError(f"part index {index} out of range: the scene has {len(parts)} parts")
        else:
            raise InputError(f"a part is an index or a name, got {type(part).__name__}")
        if not isinstance(material, Material):
            raise InputError(f"a material must be a relightviewer.scene.Material, got {type(material).__name__}")
        if material.type not in MATERIAL_TYPES:
            raise InputError(f"material {material.name!r}: unknown type {material.type!r}; "
                             f"types: {', '.join(MATERIAL_TYPES)}")
        gp = self._parts[index] if index < len(self._parts) else None
        self.model_program(material.type, self._last_settings.tonemap,
                           flat=gp is not None and gp.flat and self.sh_per_vertex)
        parts[index].material = material
        self.invalidate()

    def invalidate(self, textures: bool = False) -> None:
        """Force the next :meth:`render` to redraw the scene (after editing the scene in place).

        ``textures=True`` also drops the uploaded base textures so they are uploaded again from
        the scene's current arrays (needed after changing an array's contents in place; a new
        array object is uploaded on first use anyway).
        """
        self._hdr_key = None
        self._ldr_key = None
        if textures:
            for t in self._textures.values():
                t.texture.release()
            self._textures = {}
            self._texture_refs = []

    def set_wall_texture(self, slot: str, image: np.ndarray) -> None:
        """Replace one map of every texture set of the scene (the wall switch's ``slot``:
        ``"radiance"``, ``"reflectance"`` or ``"texture"``) by a linear ``(H, W, 3)`` image; a scene
        without texture sets gets it as every part's base texture (``"texture"`` only)."""
        if self.scene is None:
            raise RuntimeError("no scene")
        if slot not in ("radiance", "reflectance", "texture"):
            raise ValueError(f"slot must be radiance, reflectance or texture, got {slot!r}")
        image = np.ascontiguousarray(image, dtype=np.float32)
        if image.ndim != 3 or image.shape[2] != 3:
            raise InputError(f"a texture must be an (H, W, 3) image, got shape {image.shape}")
        if not np.isfinite(image).all():
            raise InputError("the texture has non-finite values (NaN or inf)")
        if self.scene.texture_sets:
            for ts in self.scene.texture_sets.values():
                setattr(ts, slot, image)
        elif slot == "texture":
            for part in self.scene.parts:
                part.texture = image
        else:
            raise InputError(f"this model has no wall texture set, so it has no {slot} map to replace")
        self.invalidate(textures=True)

    def _release_scene(self, release_probes: bool = True) -> None:
        for gp in self._parts:
            gp.release()
        self._parts = []
        for t in self._textures.values():
            t.texture.release()
        self._textures = {}
        self._texture_refs = []
        if self.scene is not None and release_probes:
            for p in self.scene.probes:
                gp = self._probes.pop(p.name, None)
                if gp is not None:
                    gp.release()
                    if self.probe_name == p.name:
                        self.probe_name = None
            if self.probe_name is None:
                self.probe_name = "neutral" if "neutral" in self._probes else next(iter(self._probes), None)
            if self._mix is not None and not (self._mix[0] in self._probes and self._mix[1] in self._probes):
                self._clear_mix()
        self.scene = None

    def _texture(self, image: np.ndarray | None, kind: str = "texture") -> _GpuTexture:
        if image is None:
            return _GpuTexture(self._white, 1.0)
        key = id(image)
        tex = self._textures.get(key)
        if tex is None:
            img = np.ascontiguousarray(np.flipud(np.asarray(image, dtype=np.float32)))  # v = 0 at the bottom
            if not np.isfinite(img).all():
                bad = int((~np.isfinite(img)).any(axis=2).sum())
                warnings.warn(f"base texture ({kind}): {bad} non-finite texels set to 0", RuntimeWarning, stacklevel=3)
                img = np.nan_to_num(img, nan=0.0, posinf=0.0, neginf=0.0)
            h, w = img.shape[:2]
            rgba = np.ones((h, w, self.texel_components), np.float32)
            rgba[..., :3] = img[..., :3] if img.ndim == 3 else img[..., None]
            t = self.ctx.texture((w, h), self.texel_components, rgba.tobytes(), dtype="f4")
            t.repeat_x = t.repeat_y = True
            t.build_mipmaps()
            t.filter = (self.texture_min_filter, moderngl.LINEAR)
            t.anisotropy = self.anisotropy
            scale = 1.0
            if kind == "radiance":
                # a radiance map is shown as a base texture: normalise its bright end to 1
                peak = float(np.percentile(img.max(axis=2), 99.0))
                scale = 1.0 / peak if peak > 0 else 1.0
            tex = _GpuTexture(t, scale)
            self._textures[key] = tex
            self._texture_refs.append(image)
        return tex

    # -- probes ------------------------------------------------------------------------------
    def set_probe(
        self,
        name: str,
        probe=None,
        *,
        layout: str | None = None,
        irradiance_sh: np.ndarray | None = None,
        diffuse: np.ndarray | None = None,
        glossy_levels: list[np.ndarray] | None = None,
        select: bool = True,
        sun: SunInfo | None = None,
    ) -> GpuProbe:
        """Upload a probe under ``name`` (replacing one of that name) and make it current.

        Parameters
        ----------
        name : str
        probe : ndarray, path-like, ProbeSource or None
            ``(H, 2H, 3)`` lat-long, ``(6, N, N, 3)`` cube, an image in ``layout``, a file any
            layout of which the probe module reads, or ``None`` to select an already uploaded probe
            (or a probe of the current scene) by name.
        layout : str, optional
            Source layout when it cannot be told from the shape.
        irradiance_sh : (9, 3) array, optional
            SH coefficients of the irradiance E (basis of :func:`relightviewer.render.lighting.sh9_basis`);
            computed from the probe on the fly when neither this nor ``diffuse`` is given.
        diffuse : (6, N, N, 3) or lat-long array, optional
            A precomputed diffuse (irradiance) probe; projected to SH for per-pixel evaluation.
        glossy_levels : list of probe arrays, optional
            Up to :data:`MAX_GLOSSY_LEVELS` prefiltered glossy probes (cubes or lat-longs, any
            sizes), level ``i`` prefiltered for roughness ``i / (len − 1)``; glossy materials
            interpolate between them.  Without them glossy materials read the environment's
            box-filtered mip chain at level ``roughness · log2(N)``.
        select : bool
            Make it the current lighting (ending a blend or time of day).
        sun : SunInfo, optional
            The probe given is already sun-free (e.g. ``LightingState`` or
            :func:`relightviewer.render.lighting.split_probe_sun`) and this is its sun, lit as a
            directional light (shadowed when ``RenderSettings.sun_shadows``), drawn back into
            the background as a disc.  ``irradiance_sh`` should then be the remainder's.
        """
        if sun is not None and not isinstance(sun, SunInfo):
            raise InputError(f"probe {name!r}: sun must be a SunInfo (relightviewer.diffuse.sun) or None, "
                             f"got {type(sun).__name__}")
        if probe is None:
            return self.use_probe(name)
        if isinstance(probe, ProbeSource):
            image, layout = probe.load()
        elif isinstance(probe, (str, Path)):
            from relightviewer.probe.io import read_probe

            image, layout = read_probe(probe, layout)
        else:
            image = np.asarray(probe)
        if not np.isfinite(image).all():
            raise InputError(f"probe {name!r}: non-finite radiance values")
        layout = guess_layout(image, layout)
        cube = probe_to_cube(image, layout, None if layout == "cube" else self.cube_size)
        if irradiance_sh is not None:
            sh = np.asarray(irradiance_sh, dtype=np.float32).reshape(9, 3)
        elif diffuse is not None:
            sh = diffuse_map_sh(np.asarray(diffuse))
        else:
            sh = probe_irradiance_sh(image, layout, self.sh_window)
        n = cube.shape[1]
        tex = self._cube_texture(cube)
        levels = float(math.floor(math.log2(n)))
        glossy = []
        if glossy_levels:
            if len(glossy_levels) > MAX_GLOSSY_LEVELS:
                raise InputError(f"probe {name!r}: at most {MAX_GLOSSY_LEVELS} glossy levels, got {len(glossy_levels)}")
            try:
                glossy = [self._cube_texture(probe_to_cube(np.asarray(g))) for g in glossy_levels]
            except (ValueError, RelightError) as exc:
                for t in glossy:
                    t.release()
                tex.release()
                raise InputError(f"probe {name!r}: bad glossy level ({exc})") from exc
        old = self._probes.pop(name, None)
        if old is not None:
            old.release()
        # keep a reference to the source for the lazy sun split (no copy: it is the caller's array
        # or the scene's cached one) unless it is large; a large one is read back from the GPU then
        source = (image, layout) if sun is None and image.nbytes <= _MAX_KEPT_SOURCE_BYTES else None
        gp = GpuProbe(name, tex, sh, n, levels, glossy, sun=sun, source=source, split_checked=sun is not None)
        self._probes[name] = gp
        self.stats["probe_uploads"] += 1
        if select:
            self.probe_name = name
            self._clear_mix()
        elif self._mix is not None and name in self._mix[:2]:
            self._lighting_version += 1
        self._hdr_key = None
        return gp

    def set_sun_split(self, name: str, remainder, sun: SunInfo | None, *, irradiance_sh=None,
                      layout: str | None = None) -> None:
        """Attach a sun split computed elsewhere (a worker: :func:`~relightviewer.render.lighting.split_probe_sun`)
        to the uploaded whole probe ``name``, so shadowed frames do not split it on the main thread.

        ``sun=None`` records "this probe has no sun" (``remainder`` is then ignored).
        """
        gp = self._probes.get(name)
        if gp is None:
            raise InputError(f"no uploaded probe named {name!r}")
        if gp.split is not None:
            gp.split.release()
            gp.split = None
        if sun is not None:
            gp.split = self._upload_split(name, remainder, layout, irradiance_sh, sun, gp)
        gp.split_checked = True
        self._lighting_version += 1
        self._hdr_key = None

    def _upload_split(self, name, remainder, layout, irradiance_sh, sun, whole: GpuProbe) -> GpuProbe:
        remainder = np.asarray(remainder)
        layout = guess_layout(remainder, layout)
        cube = probe_to_cube(remainder, layout, whole.size if layout != "cube" else None)
        sh = (np.asarray(irradiance_sh, np.float32).reshape(9, 3) if irradiance_sh is not None
              else probe_irradiance_sh(remainder, layout, self.sh_window))
        tex = self._cube_texture(cube)
        self.stats["probe_uploads"] += 1
        return GpuProbe(f"{name} (sun split off)", tex, sh, cube.shape[1], float(math.floor(math.log2(cube.shape[1]))),
                        sun=sun)

    def _split_of(self, gp: GpuProbe) -> GpuProbe:
        """The sun-split version of a whole probe (split now on first use), or ``gp`` itself
        when it is already split or has no sun."""
        if gp.sun is not None:
            return gp
        if not gp.split_checked:
            options = {}
            if gp.source is not None:
                image, layout = gp.source
            else:  # read the cube back (6 faces, +X … −Z, as uploaded)
                c = gp.cube.components
                faces = [np.frombuffer(gp.cube.read(f), np.float32).reshape(gp.size, gp.size, c)[..., :3]
                         for f in range(6)]
                image, layout = np.stack(faces), "cube"
                # the sun of a resampled cube is spread over more pixels than the capture's
                options["max_solid_angle"] = _READ_BACK_SUN_SOLID_ANGLE
            cube, sh, sun = split_probe_sun(image, layout, gp.size, self.sh_window, **options)
            self.stats["sun_splits"] += 1
            if sun is not None:
                gp.split = self._upload_split(gp.name, cube, "cube", sh, sun, gp)
            gp.split_checked = True
            gp.source = None
        return gp.split if gp.split is not None else gp

    def sun_checked(self, name: str) -> bool | None:
        """Whether an uploaded probe has a sun for the sun light: ``True`` (given with it, or split
        off), ``False`` (looked for, none), ``None`` (a whole probe not looked at yet: the first
        shadowed frame, or :meth:`set_sun_split`, decides)."""
        gp = self._probes.get(name)
        if gp is None:
            raise InputError(f"no uploaded probe named {name!r}")
        if gp.sun is not None:
            return True
        if not gp.split_checked:
            return None
        return gp.split is not None

    def _clear_mix(self) -> None:
        if self._mix is not None or self._override is not None:
            self._mix = None
            self._override = None
            self.mix_name = None
            self._lighting_version += 1

    def set_blend(self, a: str, b: str, weight: float, *, name: str = "blend") -> None:
        """Light with a blend of two uploaded probes: ``(1 − weight) · a + weight · b``.

        Nothing is converted or uploaded: the background and reflections mix the two cubes on
        the GPU, the SH irradiance is the same blend of the two probes' coefficients (irradiance
        is linear in radiance).  With sun shadows the blend has **one** sun
        (:func:`relightviewer.lighting.interpolate_sun`: moved between two suns, faded with its
        weight when only one probe has one).  Ends with :meth:`use_probe` / :meth:`set_probe`.

        ``name`` names the mix: ``RenderSettings.probe == name`` keeps it (any other probe name
        selects that probe and ends the mix); :attr:`mix_name` holds it while the mix lights.
        """
        from relightviewer.lighting import check_weight

        w = float(check_weight(weight))
        for n in (a, b):
            if n not in self._probes:
                if self.scene is not None and n in self.scene.probe_names():
                    self.set_probe(n, self.scene.probe(n), select=False)
                else:
                    raise InputError(f"no probe named {n!r}; known: {', '.join(self.probe_names()) or 'none'}")
        self._mix = (a, b, w)
        self._override = None
        self.mix_name = str(name)
        self.probe_name = a
        self._lighting_version += 1
        self._hdr_key = None

    def set_time_of_day(self, day, cubes=None, *, prefix: str = "time of day") -> list[str]:
        """Upload the sun-free remainders of a :class:`~relightviewer.lighting.TimeOfDay` once
        (each with its sun), for :meth:`set_lighting`.

        Parameters
        ----------
        day : TimeOfDay
        cubes : list of (6, N, N, 3) arrays, optional
            The remainders already converted to cubes (e.g. in a worker with
            :func:`relightviewer.render.lighting.probe_to_cube`), in ``day``'s order.
        prefix : str
            Probe names are ``f"{prefix} {i}"``; earlier ones under the prefix are replaced.

        Returns the probe names, in ``day``'s order.
        """
        n = len(day)
        if cubes is not None and len(cubes) != n:
            raise InputError(f"time of day: {n} probes but {len(cubes)} cubes")
        names = [f"{prefix} {i}" for i in range(n)]
        for k, name in enumerate(names):
            image = day.remainders[k] if cubes is None else cubes[k]
            sh = day.at(day.times[k]).irradiance_sh
            self.set_probe(name, image, layout=None if cubes is None else "cube", irradiance_sh=sh,
                           sun=day.suns[k], select=False)
            # a remainder with no sun is still "split" (nothing to split off)
            self._probes[name].split_checked = True
        self._time_of_day_names = names
        return names

    def set_lighting(self, state, names: tuple[str, str] | None = None, *, name: str = "time of day") -> None:
        """Light with a :class:`~relightviewer.lighting.LightingState` (a time-of-day step).

        Uses the remainders uploaded by :meth:`set_time_of_day` (or ``names`` = the uploaded
        probes for ``state.lower`` and ``state.upper``): sets the blend weight, the SH uniform
        ``state.irradiance_sh`` and the one moved sun ``state.sun``.  Nothing is converted or
        uploaded; the shadow map is re-rendered on the next frame only when the sun moved.
        ``name`` names the mix as in :meth:`set_blend` (``RenderSettings.probe == name`` keeps it).
        """
        if names is None:
            if not self._time_of_day_names:
                raise RuntimeError("set_time_of_day() first (or pass the probe names)")
            try:
                names = (self._time_of_day_names[state.lower], self._time_of_day_names[state.upper])
            except IndexError:
                raise InputError(f"the lighting state refers to probes {state.lower} and {state.upper}, but "
                                 f"{len(self._time_of_day_names)} are uploaded") from None
        for n in names:
            if n not in self._probes:
                raise InputError(f"no uploaded probe named {n!r}")
        sh = np.asarray(state.irradiance_sh, dtype=np.float32)
        if sh.shape != (9, 3):
            raise InputError(f"the renderer needs order-2 SH irradiance (9, 3), got {sh.shape}")
        if state.sun is not None and not isinstance(state.sun, SunInfo):
            raise InputError(f"state.sun must be a SunInfo or None, got {type(state.sun).__name__}")
        self._mix = (names[0], names[1], float(state.weight))
        self._override = (sh, state.sun)
        self.mix_name = str(name)
        self.probe_name = names[0]
        self._lighting_version += 1
        self._hdr_key = None

    def _cube_texture(self, cube: np.ndarray) -> moderngl.TextureCube:
        cube = np.ascontiguousarray(cube, dtype=np.float32)
        if not np.isfinite(cube).all():
            raise InputError("probe: non-finite radiance values")
        n = cube.shape[1]
        if self.texel_components == 4:
            cube = np.concatenate([cube[..., :3], np.ones(cube.shape[:3] + (1,), np.float32)], axis=-1)
        tex = self.ctx.texture_cube((n, n), self.texel_components, cube.tobytes(), dtype="f4")
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return tex

    def use_probe(self, name: str) -> GpuProbe:
        """Make an uploaded probe (or one of the scene's, loading it now) current."""
        gp = self._probes.get(name)
        if gp is None:
            if self.scene is None or name not in self.scene.probe_names():
                raise InputError(f"no probe named {name!r}; known: {', '.join(self.probe_names()) or 'none'}")
            gp = self.set_probe(name, self.scene.probe(name))
        self.probe_name = name
        self._clear_mix()
        self._hdr_key = None
        return gp

    def probe_names(self) -> list[str]:
        """Uploaded probes plus the current scene's (not yet loaded) ones."""
        names = [n for n in self._probes if n != "neutral"]
        if self.scene is not None:
            names += [n for n in self.scene.probe_names() if n not in names]
        return names

    @property
    def probe(self) -> GpuProbe:
        return self._probes[self.probe_name]

    # -- targets -----------------------------------------------------------------------------
    def _ensure_targets(self, width: int, height: int) -> None:
        if width < 1 or height < 1:
            raise ValueError(f"render size must be positive, got {width}x{height}")
        if self._size == (width, height):
            return
        for obj in (self._hdr_fbo, self._hdr_tex, self._depth, self._ldr_fbo, self._ldr_tex):
            if obj is not None:
                obj.release()
        self._hdr_tex = self.ctx.texture((width, height), 4, dtype="f4")
        self._hdr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._ldr_tex = self.ctx.texture((width, height), 4)
        self._ldr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._depth = self.ctx.depth_renderbuffer((width, height))
        self._hdr_fbo = self.ctx.framebuffer([self._hdr_tex, self._ldr_tex], self._depth)
        self._ldr_fbo = self.ctx.framebuffer([self._ldr_tex])
        self._size = (width, height)
        self._hdr_key = self._ldr_key = None

    @property
    def size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the current render targets."""
        return self._size

    @property
    def hdr_texture(self) -> moderngl.Texture | None:
        """The float32 HDR colour texture of the last frame (RGBA32F, linear)."""
        return self._hdr_tex

    @property
    def ldr_texture(self) -> moderngl.Texture | None:
        """The internal 8-bit tone-mapped texture (filled by :meth:`render` without ``fbo`` or by :meth:`read_ldr`)."""
        return self._ldr_tex

    # -- drawing -----------------------------------------------------------------------------
    def _frame_key(self, camera: OrbitCamera, s: RenderSettings, width: int, height: int) -> tuple:
        return (
            width, height, self._scene_version, self.probe_name,
            camera.azimuth, camera.elevation, camera.distance, tuple(camera.target), camera.fov_y,
            s.shading, s.wall_mode, s.env_yaw, s.show_background, tuple(s.background_color),
            s.material_override, s.thesis_reflection, s.show_model,
            self._lighting_version, s.sun_shadows, s.shadow_map_size, s.shadow_softness,
        )

    def _resolve_lighting(self, settings: RenderSettings) -> _Lighting:
        """The probes, blend weight, SH and sun a frame lights with."""
        if self._mix is None:
            a, b, w = self.probe, None, 0.0
        else:
            a, b, w = self._probes[self._mix[0]], self._probes[self._mix[1]], self._mix[2]
            if b is a or w == 0.0:
                b, w = None, 0.0
            elif w == 1.0:
                a, b, w = b, None, 0.0
        if settings.sun_shadows:
            a = self._split_of(a)
            b = self._split_of(b) if b is not None else None
        if self._override is not None:
            sh, sun = self._override
        elif b is None:
            sh, sun = a.sh, a.sun
        else:
            from relightviewer.lighting import interpolate_sun

            sh = ((1.0 - w) * a.sh.astype(np.float64) + w * b.sh.astype(np.float64)).astype(np.float32)
            sun = interpolate_sun(a.sun, b.sun, w) if (a.sun is not None or b.sun is not None) else None
        return _Lighting(a, b, w, sh, sun, bool(settings.sun_shadows and sun is not None))

    def render_hdr(self, camera: OrbitCamera, settings: RenderSettings, width: int, height: int) -> moderngl.Texture:
        """Draw the scene into the float32 HDR target (and its tone-mapped 8-bit twin); returns
        the HDR texture.

        Skipped (the previous frame kept) when nothing but tone-mapping settings changed.

        The lighting is the current probe, blend (:meth:`set_blend`) or time-of-day state
        (:meth:`set_lighting`).  With ``settings.sun_shadows`` and a sun (detected in a whole
        probe on first use, or given with the probe) the sun is a shadowed directional light
        and the probe's SH is the sun-free remainder's; the shadow map is re-rendered only when
        the sun's world direction (probe sun turned by ``env_yaw``), the scene or the map size
        changed.  :attr:`last_lighting` records what the frame used.
        """
        settings.validate()
        if settings.probe is not None and settings.probe != self.probe_name and (
                self._mix is None or settings.probe != self.mix_name):
            self.use_probe(settings.probe)
        self._ensure_targets(width, height)
        key = self._frame_key(camera, settings, width, height)
        if key == self._hdr_key:
            return self._hdr_tex
        ctx = self.ctx
        self._hdr_fbo.use()
        ctx.viewport = (0, 0, width, height)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        # depth only: the background pass writes every pixel the model leaves (clearing two
        # 1080p colour targets costs more on llvmpipe than drawing the background)
        self._hdr_fbo.color_mask = ((False,) * 4, (False,) * 4)
        self._hdr_fbo.clear(depth=1.0)
        self._hdr_fbo.color_mask = ((True,) * 4, (True,) * 4)
        env_rot = yaw_matrix(settings.env_yaw)
        light = self._resolve_lighting(settings)
        probe = light.a
        sun_world = None
        if light.sun is not None:
            d = np.asarray(light.sun.direction, dtype=np.float64)
            sun_world = env_rot.T.astype(np.float64) @ (d / np.linalg.norm(d))  # probe -> world
        shadows = light.shadows and settings.show_model and bool(self._parts)
        if shadows:
            self._shadow_pass(sun_world, settings.shadow_map_size, settings.material_override)
            self._hdr_fbo.use()
            ctx.viewport = (0, 0, width, height)
            ctx.enable(moderngl.DEPTH_TEST)
        probe.cube.use(_UNIT_ENV)
        if light.b is not None:
            light.b.cube.use(_UNIT_ENV_B)
        aspect = width / height
        self.last_lighting = {
            "probes": (probe.name,) if light.b is None else (probe.name, light.b.name),
            "weight": light.weight, "sun": light.sun is not None, "shadows": shadows,
        }
        if settings.show_model and self._parts:
            self._draw_parts(camera, settings, env_rot, light, aspect, sun_world, shadows)
        # background at the far plane, only where nothing was drawn
        ctx.depth_func = "<="
        right, up, forward = camera.basis()
        t = math.tan(math.radians(camera.fov_y) / 2.0)
        extra = {}
        if light.b is not None:
            extra["ENV_BLEND"] = None
        if light.sun is not None:
            extra["SUN_LIGHT"] = None
        if extra:
            bg, bg_vao = self._fullscreen("background.glsl", settings.tonemap, extra)
        else:
            bg, bg_vao = self._fullscreen("background.glsl", settings.tonemap)
        _set(bg, "u_env", _UNIT_ENV)
        if light.b is not None:
            _set(bg, "u_env_b", _UNIT_ENV_B)
            _set(bg, "u_env_mix", float(light.weight))
        if light.sun is not None:
            self._set_sun(bg, light.sun, sun_world)
        _write(bg, "u_env_rot", np.ascontiguousarray(env_rot.T).tobytes())
        _set(bg, "u_cam_right", tuple(right * t * aspect))
        _set(bg, "u_cam_up", tuple(up * t))
        _set(bg, "u_cam_forward", tuple(forward))
        _set(bg, "u_show_background", bool(settings.show_background))
        _set(bg, "u_background_color", tuple(float(c) for c in settings.background_color))
        self._set_tonemap(bg, settings)
        units = (_UNIT_ENV,) if light.b is None else (_UNIT_ENV, _UNIT_ENV_B)
        if self.background_sampler:
            for unit in units:
                self._lod0_sampler.use(unit)
        try:
            bg_vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            if self.background_sampler:
                for unit in units:
                    self._lod0_sampler.clear(unit)
        ctx.depth_func = "<"
        ctx.disable(moderngl.DEPTH_TEST)
        self._hdr_key = key
        self._ldr_key = self._tonemap_key(settings)
        return self._hdr_tex

    @staticmethod
    def _set_sun(prog: moderngl.Program, sun: SunInfo, sun_world: np.ndarray) -> None:
        e = np.asarray(sun.irradiance, dtype=np.float64)
        omega = max(float(sun.solid_angle), 1e-12)
        _set(prog, "u_sun_dir", tuple(float(v) for v in sun_world))
        _set(prog, "u_sun_e", tuple(float(v) for v in e))
        _set(prog, "u_sun_l", tuple(float(v) for v in e / omega))
        _set(prog, "u_sun_cos_radius", float(math.cos(float(sun.angular_radius))))

    def _shadow_pass(self, sun_world: np.ndarray, size: int, override: str | None) -> None:
        """Render the scene's depth from the sun into the shadow map (skipped when the sun,
        the scene, the casting parts and the map size are those of the kept map).

        Glass parts do not cast: a window transmits most of the sun (the wall or the interior
        behind it casts the shadow); every other material is opaque to the sun.  A flat part
        lying in the scene's lowest horizontal plane (the ground) cannot shadow anything while
        the sun is above the horizon — every point of the scene is at or above it and its ray
        to the sun goes up — so it is left out of the depth pass (on llvmpipe it would be most
        of the map's fragments).
        """
        lo_scene, hi_scene = self.scene.bounds()
        eps = 1e-6 * max(float(np.max(hi_scene - lo_scene)), 1.0)
        casters = tuple(
            i for i, gp in enumerate(self._parts)
            if (override if override is not None else gp.part.material.type) != "glass"
            and not (sun_world[1] > 0.0 and gp.bounds[1][1] - gp.bounds[0][1] <= eps
                     and gp.bounds[0][1] <= lo_scene[1] + eps)
        )
        key = (self._scene_version, tuple(np.round(sun_world, 9)), size, casters)
        if key == self._shadow_key:
            return
        ctx = self.ctx
        if self._shadow_tex is None or self._shadow_tex.size != (size, size):
            if self._shadow_fbo is not None:
                self._shadow_fbo.release()
                self._shadow_tex.release()
            self._shadow_tex = ctx.depth_texture((size, size))
            self._shadow_tex.compare_func = "<="
            self._shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._shadow_tex.repeat_x = self._shadow_tex.repeat_y = False
            self._shadow_fbo = ctx.framebuffer(depth_attachment=self._shadow_tex)
        self._shadow_proj = fit_sun_projection(sun_world, self.scene.bounds(), self.scene.bounds(focus_only=True), size)
        prog = self._program("shadow_depth.glsl")
        _write(prog, "u_light_view_proj", OrbitCamera.gl_bytes(self._shadow_proj.light_view_proj))
        self._shadow_fbo.use()
        ctx.viewport = (0, 0, size, size)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self._shadow_fbo.clear(depth=1.0)
        ctx.polygon_offset = SHADOW_POLYGON_OFFSET
        try:
            for i in casters:
                gp = self._parts[i]
                vao = gp.vaos.get(id(prog))
                if vao is None:
                    vao = ctx.vertex_array(prog, [(gp.vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv")],
                                           index_buffer=gp.ibo, index_element_size=4, skip_errors=True)
                    gp.vaos[id(prog)] = vao
                vao.render(moderngl.TRIANGLES)
        finally:
            ctx.polygon_offset = (0.0, 0.0)
        self._shadow_key = key
        self.shadow_casters = tuple(self._parts[i].part.name for i in casters)
        self.stats["shadow_passes"] += 1

    def _draw_parts(self, camera, settings, env_rot, light: _Lighting, aspect: float, sun_world, shadows: bool) -> None:
        probe = light.a
        blend = light.b is not None
        sun = light.sun is not None
        vp = camera.gl_bytes(camera.view_projection(aspect))
        eye = tuple(float(v) for v in camera.eye())
        rot = np.ascontiguousarray(env_rot.T).tobytes()
        sh = [tuple(float(v) for v in row) for row in light.sh]
        if shadows:
            self._shadow_tex.use(_UNIT_SHADOW)
            shadow_matrix = OrbitCamera.gl_bytes(self._shadow_proj.texture_matrix)
            size = self._shadow_tex.size[0]
        for gp in self._parts:
            part = gp.part
            material = part.material
            if settings.material_override is not None and settings.material_override != material.type:
                material = default_material(settings.material_override)
            compare = settings.wall_mode == "compare" and part.texture_set is not None
            prog = self.model_program(material.type, settings.tonemap, compare, env_blend=blend, sun=sun,
                                      shadows=shadows, single_tap=settings.shadow_softness == 0,
                                      flat=gp.flat and self.sh_per_vertex)
            vao = gp.vaos.get(id(prog))
            if vao is None:
                vao = self.ctx.vertex_array(
                    prog,
                    [(gp.vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv")],
                    index_buffer=gp.ibo,
                    index_element_size=4,
                    skip_errors=True,  # a variant may not read every attribute
                )
                gp.vaos[id(prog)] = vao
            _write(prog, "u_view_proj", vp)
            _write(prog, "u_env_rot", rot)
            _set(prog, "u_eye", eye)
            _set(prog, "u_sh_irradiance", sh)
            _set(prog, "u_shading", 0 if settings.shading == "physical" else 1)
            _set(prog, "u_thesis_k", float(settings.thesis_reflection))
            _set(prog, "u_albedo", material.albedo)
            _set(prog, "u_f0", material.f0)
            _set(prog, "u_ior", float(material.ior))
            _set(prog, "u_tint", material.tint)
            _set(prog, "u_roughness", float(material.roughness))
            _set(prog, "u_env", _UNIT_ENV)
            if blend:
                _set(prog, "u_env_b", _UNIT_ENV_B)
                _set(prog, "u_env_mix", float(light.weight))
            if sun:
                self._set_sun(prog, light.sun, sun_world)
            if shadows:
                _set(prog, "u_shadow_map", _UNIT_SHADOW)
                _write(prog, "u_shadow_matrix", shadow_matrix)
                _set(prog, "u_shadow_texel", 1.0 / size)
                _set(prog, "u_shadow_radius", 0.5 * float(settings.shadow_softness))
                _set(prog, "u_shadow_normal_offset", SHADOW_NORMAL_OFFSET_TEXELS * self._shadow_proj.texel_world)
            if material.type == "glossy":
                lo, hi, mix, lod = self._glossy_levels(probe, material.roughness)
                if blend:  # both probes' box-filtered mip chains
                    lo = hi = probe.cube
                    mix, lod = 0.0, float(material.roughness) * min(probe.max_lod, light.b.max_lod)
                lo.use(_UNIT_GLOSSY)
                hi.use(_UNIT_GLOSSY + 1)
                _set(prog, "u_glossy_lo", _UNIT_GLOSSY)
                _set(prog, "u_glossy_hi", _UNIT_GLOSSY + 1)
                _set(prog, "u_glossy_mix", mix)
                _set(prog, "u_glossy_lod", lod)
            texs = self._part_textures(part, settings.wall_mode)
            for unit, tex, uname in zip((_UNIT_TEX0, _UNIT_TEX1, _UNIT_TEX2), texs, ("u_tex0", "u_tex1", "u_tex2"),
                                        strict=True):
                tex.texture.use(unit)
                _set(prog, uname, unit)
            scales = prog.get("u_tex_scale", None)
            if scales is not None:  # the compiler may trim the array to the entries a variant reads
                values = [(t.scale,) * 3 for t in texs]
                scales.value = values[0] if scales.array_length == 1 else values[: scales.array_length]
            self._set_tonemap(prog, settings)
            vao.render(moderngl.TRIANGLES)

    @staticmethod
    def _glossy_levels(probe: GpuProbe, roughness: float):
        """``(cube_lo, cube_hi, mix, lod)`` for a roughness: the two prefiltered levels around it
        and their blend, or the environment at mip ``roughness · max_lod`` without levels."""
        if not probe.glossy:
            return probe.cube, probe.cube, 0.0, float(roughness) * probe.max_lod
        x = min(max(float(roughness), 0.0), 1.0) * (len(probe.glossy) - 1)
        lo = int(math.floor(x))
        hi = min(lo + 1, len(probe.glossy) - 1)
        return probe.glossy[lo], probe.glossy[hi], x - lo, 0.0

    def _part_textures(self, part: Part, wall_mode: str) -> tuple[_GpuTexture, _GpuTexture, _GpuTexture]:
        ts = self.scene.texture_sets.get(part.texture_set) if (self.scene and part.texture_set) else None
        if ts is None:
            t = self._texture(part.texture)
            return t, t, t
        def pick(mode):
            image = ts.get(mode)
            kind = "radiance" if image is not None and image is ts.radiance else "texture"
            return self._texture(image, kind)
        if wall_mode == "compare":
            return pick("radiance"), pick("reflectance"), pick("texture")
        t = pick(wall_mode)
        return t, t, t

    @staticmethod
    def _set_tonemap(prog: moderngl.Program, settings: RenderSettings) -> None:
        # the 8-bit targets store LDR / N (N = LDR_LEVELS); 2^E and 1/gamma once per frame
        with np.errstate(over="ignore"):  # a huge exposure is +inf, as exp2 on the GPU
            scale = float(np.exp2(np.float32(settings.exposure)))
        _set(prog, "u_exposure_scale", scale)
        _set(prog, "u_inv_gamma", float(1.0 / float(settings.gamma)))

    def _tonemap_pass(self, source: moderngl.Texture, settings: RenderSettings, fbo, viewport) -> None:
        ctx = self.ctx
        fbo.use()
        ctx.viewport = viewport
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        source.use(_UNIT_HDR)
        tm, tm_vao = self._fullscreen("tonemap.glsl", settings.tonemap)
        _set(tm, "u_hdr", _UNIT_HDR)
        _set(tm, "u_offset", (int(viewport[0]), int(viewport[1])))
        self._set_tonemap(tm, settings)
        tm_vao.render(moderngl.TRIANGLES, vertices=3)

    def render(
        self,
        camera: OrbitCamera,
        settings: RenderSettings,
        width: int,
        height: int,
        fbo: moderngl.Framebuffer | None = None,
        viewport: tuple[int, int, int, int] | None = None,
    ) -> moderngl.Framebuffer:
        """Draw a frame of ``width`` × ``height`` pixels.

        The scene is redrawn only when something besides exposure/gamma/tone mapper changed;
        otherwise the kept HDR frame is tone-mapped again.  With ``fbo`` the 8-bit frame is then
        copied into it at ``viewport`` (``(x, y, width, height)`` in GL window coordinates,
        origin bottom-left; default ``(0, 0, width, height)``, a plain blit) and ``fbo`` is left
        bound with that viewport, ready for ImGui to draw over.  Returns the framebuffer holding
        the frame (``fbo``, or the internal 8-bit one).

        Leaves depth test, blending and culling disabled.
        """
        self.render_hdr(camera, settings, width, height)
        self._last_settings = settings.copy()
        key = self._tonemap_key(settings)
        if self._ldr_key != key:
            self._tonemap_pass(self._hdr_tex, settings, self._ldr_fbo, (0, 0, width, height))
            self._ldr_key = key
        if fbo is None:
            return self._ldr_fbo
        vp = tuple(int(v) for v in viewport) if viewport is not None else (0, 0, width, height)
        if (vp[2], vp[3]) != (width, height):
            raise ValueError(f"viewport {vp} must have the render size {width}x{height}")
        if vp[:2] == (0, 0):
            self.ctx.copy_framebuffer(fbo, self._ldr_fbo)
            fbo.use()
            self.ctx.viewport = vp
        else:
            fbo.use()
            self.ctx.viewport = vp
            self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
            self._ldr_tex.use(_UNIT_HDR)
            _set(self._copy, "u_src", _UNIT_HDR)
            _set(self._copy, "u_offset", vp[:2])
            self._copy_vao.render(moderngl.TRIANGLES, vertices=3)
        return fbo

    @staticmethod
    def _tonemap_key(s: RenderSettings) -> tuple:
        return (s.exposure, s.gamma, s.tonemap)

    # -- readback ----------------------------------------------------------------------------
    def read_hdr(self, max_size: int | None = None) -> np.ndarray:
        """The last frame's linear HDR values before tone mapping, ``(H, W, 3) float32``, row 0 = top.

        ``max_size``: read a mip level of the frame instead, the first whose width and height
        are ``<= max_size`` — each texel the mean of a ``2^L × 2^L`` block (the GL box-filtered
        mip chain, built on the GPU), e.g. for auto exposure without reading the whole frame.
        """
        if self._hdr_fbo is None:
            raise RuntimeError("nothing rendered yet")
        w, h = self._size
        if max_size is not None:
            if isinstance(max_size, bool) or int(max_size) != max_size or max_size < 1:
                raise ValueError(f"max_size must be a positive integer, got {max_size!r}")
            level = 0
            while max(w >> level, 1) > max_size or max(h >> level, 1) > max_size:
                level += 1
            if level > 0:
                self._hdr_tex.build_mipmaps(0, level)
                self._hdr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
                lw, lh = max(w >> level, 1), max(h >> level, 1)
                data = self._hdr_tex.read(level=level)
                return np.flipud(np.frombuffer(data, np.float32).reshape(lh, lw, 4)[..., :3]).copy()
        data = self._hdr_fbo.read(components=3, dtype="f4", attachment=0)
        return np.flipud(np.frombuffer(data, np.float32).reshape(h, w, 3)).copy()

    def read_ldr(self, settings: RenderSettings | None = None) -> np.ndarray:
        """The last frame tone-mapped, ``(H, W, 3) uint8``, row 0 = top (re-tone-maps with
        ``settings`` or the last frame's settings when the internal target is stale)."""
        if self._hdr_fbo is None:
            raise RuntimeError("nothing rendered yet")
        settings = settings or self._last_settings
        w, h = self._size
        if self._ldr_key != self._tonemap_key(settings):
            self._tonemap_pass(self._hdr_tex, settings, self._ldr_fbo, (0, 0, w, h))
            self._ldr_key = self._tonemap_key(settings)
        data = self._ldr_fbo.read(components=3, attachment=0)
        return np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, 3)).copy()

    def hdr_at(self, x: float, y: float) -> np.ndarray | None:
        """Linear HDR value ``(3,) float32`` of the last frame at pixel ``(x, y)`` (top-left
        origin), or ``None`` outside the frame — the cursor readout."""
        if self._hdr_fbo is None:
            return None
        w, h = self._size
        ix, iy = int(math.floor(x)), int(math.floor(y))
        if not (0 <= ix < w and 0 <= iy < h):
            return None
        data = self._hdr_fbo.read(viewport=(ix, h - 1 - iy, 1, 1), components=3, dtype="f4", attachment=0)
        return np.frombuffer(data, np.float32).copy()

    def tonemap_image(self, hdr: np.ndarray, settings: RenderSettings) -> np.ndarray:
        """Tone-map an ``(H, W, 3)`` HDR array on the GPU with the shader the frames use →
        ``(H, W, 3) uint8`` (row 0 = top)."""
        hdr = np.ascontiguousarray(np.flipud(np.asarray(hdr, dtype=np.float32)))
        h, w = hdr.shape[:2]
        settings.validate()
        src = self.ctx.texture((w, h), 3, hdr.tobytes(), dtype="f4")
        src.filter = (moderngl.NEAREST, moderngl.NEAREST)
        dst = self.ctx.texture((w, h), 4)
        fbo = self.ctx.framebuffer([dst])
        try:
            self._tonemap_pass(src, settings, fbo, (0, 0, w, h))
            data = fbo.read(components=3, attachment=0)
        finally:
            fbo.release()
            dst.release()
            src.release()
        return np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, 3)).copy()

    # -- lifetime ----------------------------------------------------------------------------
    def release(self) -> None:
        """Free every GL object this renderer made (the context itself stays)."""
        self._release_scene()
        for gp in self._probes.values():
            gp.release()
        self._probes = {}
        for obj in (self._hdr_fbo, self._hdr_tex, self._depth, self._ldr_fbo, self._ldr_tex):
            if obj is not None:
                obj.release()
        self._hdr_fbo = self._hdr_tex = self._depth = self._ldr_fbo = self._ldr_tex = None
        self._size = None
        if self._shadow_fbo is not None:
            self._shadow_fbo.release()
            self._shadow_tex.release()
        self._shadow_fbo = self._shadow_tex = None
        self._shadow_key = None
        for vao in self._fullscreen_vaos.values():
            vao.release()
        self._fullscreen_vaos = {}
        self._copy_vao.release()
        for prog in self._programs.values():
            prog.release()
        self._programs = {}
        self._white.release()
        self._lod0_sampler.release()
